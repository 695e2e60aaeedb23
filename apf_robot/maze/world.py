"""World files: parsing and validation.

A world is a TOML file whose only required key is ``map``, a picture of the maze::

    name = "tiny"                     # optional, defaults to the file stem
    description = "..."               # optional
    map = \"\"\"
    #####
    #S.G#
    #####
    \"\"\"
    [rewards]                         # optional; defaults are the paper's
    goal = 10.0
    obstacle = -1.0
    [field]                           # optional
    rho0 = 3.0                        # influence distance of repulsive sources (eq. 6)
    quadratic_radius = inf            # d in eq. 5; the paper uses +infinity
    [planner]                         # optional
    fill_speed = 2.0                  # v in eq. 8

and the robot's tables (``[continuous]``, ``[robot]``, ``[controller]``). Every table, key,
default, unit and range is defined once, in [`apf_robot.params`][apf_robot.params].

Map legend: ``#`` wall, ``.`` free, ``S`` start (exactly one), ``G`` goal (exactly one),
``K`` key (at most one), ``D`` door cell (any number, only with a key). Cells outside the
map count as walls. Rows and columns are 0-based in the API and 1-based in error messages
(the way an editor counts lines).

Every problem is reported as a [`WorldError`][apf_robot.errors.WorldError] whose message is one line
naming the file, what is wrong, where, and how to fix it. Nothing here evaluates the file's content.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import stat
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import numpy as np

from apf_robot import params as P
from apf_robot.budget import check_states
from apf_robot.errors import ArgumentError, WorldError
from apf_robot.maze.components import joined
from apf_robot.maze.toml_cut import toml_loads
from apf_robot.messages import cut, cut_path, limit, one_line, size, suggest
from apf_robot.params import TABLES

if TYPE_CHECKING:
    from apf_robot.maze.map_world import OccupancyMap
    from apf_robot.maze.team import TeamRobot

WALL, FREE, START, GOAL, KEY, DOOR = "#", ".", "S", "G", "K", "D"
LEGEND = WALL + FREE + START + GOAL + KEY + DOOR
_LEGEND_CODES = np.array([ord(ch) for ch in LEGEND], dtype=np.uint32)

BUNDLED_DIR_CANDIDATES = (
    Path(__file__).resolve().parent.parent / "worlds",  # installed wheel (force-included)
    Path(__file__).resolve().parent.parent.parent / "worlds",  # source checkout / editable
)


TOP_LEVEL_STRINGS = ("name", "description", "map")
OCCUPANCY = "occupancy"  # the table of a world made from an occupancy map
ROBOTS = "robots"  # [[robots]]: more robots in the world (apf_robot.maze.team)
EVENTS = "events"  # [[events]]: worlds that change (apf_robot.maze.events)
MOVERS = "movers"  # [[movers]]: moving discs on the robot (apf_robot.maze.movers)


@dataclass(frozen=True, eq=False)
class World:
    """A parsed, validated world.

    ``cells`` is the map as a ``(rows, cols)`` array of single-character strings (the legend
    above). Positions are ``(row, col)`` tuples, 0-based. ``params[table][key]`` holds every
    world-file parameter of `apf_robot.params.TABLES`, defaults filled in;
    [`table`][apf_robot.maze.world.World.table] gives a table as its dataclass.

    Attributes:
        name: the world's name (its file's stem unless the file names it).
        description: the file's free-text description.
        cells: ``(rows, cols)`` array of single-character strings, the map (the legend above).
        start: the start cell ``(row, col)``.
        goal: the goal cell ``(row, col)``.
        key: the key's cell, or None in a world without a door.
        doors: the door cells, ``((row, col), ...)``; a door opens with the key.
        params: ``params[table][key]``, every parameter with defaults filled in (units in
            `apf_robot.params`: cells, metres, seconds, radians).
        source: where the world came from (a file's path, ``"<string>"``).
        occupancy: the map a world of an ``[occupancy]`` table was made from, or None.
        lava: MiniGrid lava: wall cells that end an episode (``failed``).
        has_lidar: the world's robot has a lidar: the file has a ``[lidar]`` table, or a run
            set one of its keys (`World.lidar` is then its parameters).
        robots: the ``[[robots]]`` entries, the robots beyond the map's own (``S``, ``G``),
            as `apf_robot.maze.team.TeamRobot` (docs/teams.md); empty for one robot.
        events: the file's ``[[events]]`` (`apf_robot.maze.events.Event`), in file order;
            ``()`` for a world that never changes.
        movers: the file's ``[[movers]]`` (`apf_robot.maze.movers.Mover`), discs moving on
            the robot, in file order; ``()`` without them.
    """

    name: str
    description: str
    cells: np.ndarray
    start: tuple[int, int]
    goal: tuple[int, int]
    key: tuple[int, int] | None
    doors: tuple[tuple[int, int], ...]
    params: dict[str, dict[str, float]] = field(repr=False)
    source: str = "<string>"
    occupancy: OccupancyMap | None = field(default=None, repr=False)
    lava: tuple[tuple[int, int], ...] = ()  # MiniGrid lava: wall cells that end an episode
    has_lidar: bool = False  # the file has a [lidar] table (or a run set one of its keys)
    robots: tuple[TeamRobot, ...] = ()  # [[robots]]: the team beyond S and G (maze/team.py)
    events: tuple = ()  # [[events]] (apf_robot.maze.events.Event): a world that changes
    movers: tuple = ()  # [[movers]] (apf_robot.maze.movers.Mover): discs moving on the robot

    @property
    def shape(self) -> tuple[int, int]:
        return self.cells.shape

    def size_m(self, cell_size: float) -> tuple[float, float]:
        """``(width, height)`` in metres of the world driven with cells of ``cell_size``
        metres: an occupancy map's own extent, else the grid's columns and rows."""
        if self.occupancy is not None:
            return self.occupancy.size
        rows, cols = self.shape
        return cols * cell_size, rows * cell_size

    @property
    def has_key(self) -> bool:
        return self.key is not None

    @property
    def walls(self) -> np.ndarray:
        """``(rows, cols)`` bool, True on wall cells."""
        return _cells_equal(self.cells, WALL)

    @property
    def door_mask(self) -> np.ndarray:
        """``(rows, cols)`` bool, True on door cells (``doors``; a goal may be one, as in
        MiniGrid's Unlock, where the goal is to open the door)."""
        mask = np.zeros(self.cells.shape, dtype=bool)
        if self.doors:
            r, c = np.array(self.doors).T
            mask[r, c] = True
        return mask

    @property
    def lava_mask(self) -> np.ndarray:
        """``(rows, cols)`` bool, True on lava cells (``lava``, from MiniGrid; the ``cells``
        keep them as walls)."""
        mask = np.zeros(self.cells.shape, dtype=bool)
        if self.lava:
            r, c = np.array(self.lava).T
            mask[r, c] = True
        return mask

    @property
    def lidar(self) -> P.LidarParams | None:
        """The ``[lidar]`` table as `apf_robot.params.LidarParams`, or None when the
        world has no lidar (no ``[lidar]`` table: ``params["lidar"]`` then holds the
        defaults, unused)."""
        return self.table("lidar") if self.has_lidar else None

    def param(self, table: str, key: str) -> float:
        return self.params[table][key]

    def table(self, name: str):
        """A table as its [`apf_robot.params`][apf_robot.params] dataclass:
        ``world.table("robot")``."""
        return P.build(TABLES[name], self.params[name])

    def with_params(self, **overrides: dict[str, Any]) -> World:
        """A copy with some parameters replaced: ``world.with_params(field={"rho0": 2.0})``.

        Setting any ``[lidar]`` key gives the copy a lidar (`lidar`)."""
        params = {t: dict(v) for t, v in self.params.items()}
        for table, values in overrides.items():
            for key, value in values.items():
                params[table][key] = _check_param(self.source, table, key, value)
        _check_robot_fits(self.source, params)
        _check_lidar(self.source, params)
        _check_knowledge(self.source, params)
        _check_estimator(self.source, params, self.has_lidar or bool(overrides.get("lidar")))
        if self.occupancy is not None and (
            params["continuous"]["cell_size"] != self.params["continuous"]["cell_size"]
            or params["robot"]["radius"] != self.params["robot"]["radius"]
        ):
            raise WorldError(
                f"{self.source}: the planning cells of an occupancy map are fixed when it is "
                "loaded; set [occupancy] cell and [robot] radius in the world file instead"
            )
        cell = params["continuous"]["cell_size"]
        if self.movers and cell != self.params["continuous"]["cell_size"]:
            from apf_robot.maze.movers import check_movers_fit  # paths in metres: re-checked

            check_movers_fit(self.source, self.movers, self.size_m(cell))
        return World(
            self.name,
            self.description,
            self.cells,
            self.start,
            self.goal,
            self.key,
            self.doors,
            params,
            self.source,
            self.occupancy,
            self.lava,
            self.has_lidar or bool(overrides.get("lidar")),
            self.robots,
            self.events,
            self.movers,
        )


def _cells_equal(cells: np.ndarray, ch: str) -> np.ndarray:
    """``cells == ch``, on the code points when the cells are single UTF-32 characters (an
    integer comparison, which is cheaper than numpy's string one)."""
    if cells.dtype.kind == "U" and cells.dtype.itemsize == 4:
        codes = cells.view(cells.dtype.byteorder.replace("|", "=") + "u4")
        return codes == ord(ch)
    out: np.ndarray = cells == ch
    return out


def bundled_worlds() -> dict[str, Path]:
    """The world files shipped with the package, by name (file stem)."""
    for folder in BUNDLED_DIR_CANDIDATES:
        if folder.is_dir():
            return {p.stem: p for p in sorted(folder.glob("*.toml"))}
    return {}


def resolve_world(spec: str | Path) -> Path:
    """A path to a world file: ``spec`` itself if it exists, else a bundled world's name.

    Raises:
        ArgumentError: ``spec`` is neither a string nor a path.
        WorldError: no such file or bundled world.
    """
    if not isinstance(spec, str | os.PathLike):
        raise ArgumentError(
            f"world: must be a World, a bundled world's name or a world file's path, got "
            f"{type(spec).__name__}"
        )
    path = Path(spec)
    try:
        if path.exists():
            return path
    except OSError as exc:  # a name too long for the file system (ENAMETOOLONG)
        raise WorldError(
            f"{cut_path(spec)}: cannot read the file ({exc.strerror or exc}); give a .toml file"
        ) from None
    if path.is_symlink():  # a link that leads nowhere: say so rather than "no such file"
        try:
            path.resolve(strict=True)
        except RuntimeError:  # Python 3.11 raises RuntimeError on a loop
            raise WorldError(
                f"{cut_path(spec)}: is a symbolic link loop; point it at a world file"
            ) from None
        except OSError as err:
            if err.errno == errno.ELOOP:
                raise WorldError(
                    f"{cut_path(spec)}: is a symbolic link loop; point it at a world file"
                ) from None
        raise WorldError(
            f"{cut_path(spec)}: is a symbolic link to a missing file "
            f"({one_line(os.readlink(path))}); point it at a world file"
        )
    bundled = bundled_worlds()
    if str(spec) in bundled:
        return bundled[str(spec)]
    hint = suggest(str(spec), bundled) or (
        f"bundled worlds are: {', '.join(bundled)}" if bundled else "give a path to a .toml file"
    )
    raise WorldError(f"{cut_path(spec)}: no such file or bundled world; {hint}")


MAX_WORLD_BYTES = 64 * 1024 * 1024  # 64 MB: a 4000x4000 map is 16 MB


def load_world(spec: str | Path) -> World:
    """Read and validate a world file (a path, or the name of a bundled world).

    Only a regular file of at most `MAX_WORLD_BYTES` is read (a device, a FIFO or a
    folder is refused before it is opened); a UTF-8 byte-order mark is skipped.

    Args:
        spec: a world file's path, or a bundled world's name (``"key_door"``, ``"u_trap"``).

    Returns:
        The parsed, validated [`World`][apf_robot.maze.world.World].

    Raises:
        WorldError: (one line, naming the file and the fix) a file that cannot be read, is not
            a regular file or is too large, or whose contents are not a valid world.
        MapError: an ``[occupancy]`` map that cannot be read or used.
        BudgetError: a map whose lattice exceeds the memory budget (``APF_ROBOT_MEMORY_GB``).
    """
    path = resolve_world(spec)
    source = cut_path(path)
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):
            kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
            raise WorldError(f"{source}: cannot read the file ({kind}); give a .toml file")
        if st.st_size > MAX_WORLD_BYTES:
            raise WorldError(
                f"{source}: is {size(st.st_size)}; world files are at most {limit(MAX_WORLD_BYTES)}"
            )
        with open(path, "rb") as fh:
            raw = fh.read(MAX_WORLD_BYTES + 1)
        if len(raw) > MAX_WORLD_BYTES:
            raise WorldError(f"{source}: is larger than {MAX_WORLD_BYTES // 1_000_000} MB")
        text = raw.decode("utf-8")
        del raw  # the bytes are not needed again: a large world's peak memory is its text
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise WorldError(f"{source}: cannot read the file ({reason})") from None
    return parse_world(text, source=source, default_name=path.stem, folder=path.parent)


def parse_world(
    text: str,
    source: str = "<string>",
    default_name: str = "world",
    folder: str | Path | None = None,
) -> World:
    """Validate the TOML text of a world; ``source`` names it in error messages.

    ``folder`` resolves the relative paths of an ``[occupancy]`` table (see
    `apf_robot.maze.map_world`); by default the folder of ``source`` when ``source``
    names a file (as a sweep's workers pass it), else the current folder.
    """
    text = text.removeprefix("\ufeff")  # a byte-order mark, as some editors write
    try:
        data = toml_loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise WorldError(f"{source}: not valid TOML: {exc}") from None
    except ValueError as exc:  # an integer of more than 4300 digits, say
        raise WorldError(f"{source}: a value cannot be read ({exc})") from None
    except RecursionError:
        raise WorldError(
            f"{source}: arrays or tables nested too deeply; a world file "
            "needs no nesting beyond its tables"
        ) from None

    for key, value in data.items():
        if key in TABLES:
            if not isinstance(value, dict):
                raise WorldError(f"{source}: {cut(key)} must be a table, written [{key}]")
        elif key not in TOP_LEVEL_STRINGS and key not in (OCCUPANCY, ROBOTS, EVENTS, MOVERS):
            valid = list(TOP_LEVEL_STRINGS) + list(TABLES) + [OCCUPANCY, ROBOTS, EVENTS, MOVERS]
            listed = f"valid names are: {', '.join(valid)}" if len(key) <= 30 else "fix its name"
            hint = suggest(key, valid, listed)
            raise WorldError(f"{source}: unknown top-level key {cut(key, 40)}; {hint}")

    _not_together(source, data)
    if OCCUPANCY in data:
        return _with_robots(data, _occupancy_world(data, source, default_name, folder))
    if "map" not in data:
        raise WorldError(f'{source}: missing the required key \'map\'; add map = """...""" ')
    for key in TOP_LEVEL_STRINGS:
        if key in data and not isinstance(data[key], str):
            raise WorldError(
                f"{source}: {cut(key)} must be a string, not {type(data[key]).__name__}"
            )

    params = {table: _parse_table(source, table, data.get(table, {})) for table in TABLES}
    _check_robot_fits(source, params)
    _check_lidar(source, params)
    _check_knowledge(source, params)
    _check_estimator(source, params, "lidar" in data)
    # the memory estimate needs only the map's size: a world too large for the budget is
    # refused before its picture is split into rows or any array of its cells is built
    rows, cols = _map_size(source, data["map"])
    check_states(source, rows, cols, KEY in data["map"])
    cells, marks = _parse_map(source, _map_lines(source, data["map"]))
    world = World(
        name=data.get("name", default_name),
        description=data.get("description", ""),
        cells=cells,
        start=marks[START][0],
        goal=marks[GOAL][0],
        key=marks[KEY][0] if marks[KEY] else None,
        doors=tuple(marks[DOOR]),
        params=params,
        source=source,
        has_lidar="lidar" in data,
    )
    _check_reachable(world)
    return _with_movers(_with_events(_with_robots(data, world), data), data)


# entries not built to work together, with why: one of the two would be ignored (a team
# runs in lockstep on one version of the world, the phases between events and the movers
# run one robot)
NOT_TOGETHER = (
    (ROBOTS, EVENTS, "a team runs in a world that does not change"),
    (ROBOTS, MOVERS, "a team runs without moving obstacles"),
)


def _not_together(source: str, data: dict[str, Any]) -> None:
    """Refuse, before any entry is read, a file with entries that do not work together."""
    for a, b, why in NOT_TOGETHER:
        if a in data and b in data:
            raise WorldError(
                f"{source}: [[{a}]] and [[{b}]] together are not built yet ({why}); "
                "remove one of them"
            )


def _with_robots(data: dict[str, Any], world: World) -> World:
    """``world`` with the file's ``[[robots]]`` entries (none: the world itself)."""
    if ROBOTS not in data:
        if "team" in data:  # it would change nothing: say so rather than ignore it
            raise WorldError(
                f"{world.source}: [team] sets how a team runs, but the file has no "
                "[[robots]] entries; add [[robots]] (docs/teams.md) or remove [team]"
            )
        return world
    from dataclasses import replace

    from apf_robot.maze.team import parse_robots

    return replace(world, robots=parse_robots(world.source, data[ROBOTS], world))


def _occupancy_world(
    data: dict[str, Any], source: str, default_name: str, folder: str | Path | None
) -> World:
    from apf_robot.maze.map_world import load_occupancy

    if "map" in data:
        raise WorldError(f"{source}: a world has either 'map' or [occupancy], not both")
    if "cell_size" in data.get("continuous", {}):
        raise WorldError(
            f"{source}: an occupancy world's planning cell is [occupancy] cell, not "
            "[continuous] cell_size; move it there"
        )
    for key in ("name", "description"):
        if key in data and not isinstance(data[key], str):
            raise WorldError(
                f"{source}: {cut(key)} must be a string, not {type(data[key]).__name__}"
            )
    params = {table: _parse_table(source, table, data.get(table, {})) for table in TABLES}
    _check_lidar(source, params)
    _check_knowledge(source, params)
    _check_estimator(source, params, "lidar" in data)
    cont, robot = params["continuous"], params["robot"]
    half = max(
        robot["radius"], cont["hysteresis"], cont["hysteresis"] + params["controller"]["tolerance"]
    )
    if folder is None:  # a sweep's workers pass the world file's path as the source
        folder = Path(source).parent if Path(source).is_file() else Path(".")
    lat = load_occupancy(data[OCCUPANCY], source, Path(folder), robot["radius"], half)
    cont["cell_size"] = lat.occupancy.cell
    _check_robot_fits(source, params, "[occupancy] cell")
    world = World(
        name=data.get("name", default_name),
        description=data.get("description", ""),
        cells=lat.cells,
        start=lat.start,
        goal=lat.goal,
        key=lat.key,
        doors=lat.doors,
        params=params,
        source=source,
        occupancy=lat.occupancy,
        has_lidar="lidar" in data,
    )
    _check_reachable(world)
    return _with_movers(_with_events(world, data), data)


def _with_events(world: World, data: dict[str, Any]) -> World:
    """``world`` with the file's ``[[events]]`` (`apf_robot.maze.events`), validated against
    it; itself when there are none."""
    if EVENTS not in data:
        return world
    from apf_robot.maze.events import parse_events

    events = parse_events(world.source, data[EVENTS], world)
    return dataclasses.replace(world, events=events)


def _with_movers(world: World, data: dict[str, Any]) -> World:
    """``world`` with the file's ``[[movers]]`` (`apf_robot.maze.movers`), validated against
    its extent in metres; itself when there are none."""
    if MOVERS not in data:
        return world
    from apf_robot.maze.movers import parse_movers

    size = world.size_m(world.table("continuous").cell_size)
    return dataclasses.replace(world, movers=parse_movers(world.source, data[MOVERS], size))


def _check_robot_fits(
    source: str, params: dict[str, dict[str, float]], cell: str = "[continuous] cell_size"
) -> None:
    half = params["continuous"]["cell_size"] / 2
    if params["robot"]["radius"] >= half:
        raise WorldError(
            f"{source}: [robot] radius {params['robot']['radius']} m does not fit a "
            f"{2 * half} m cell; make it smaller than {half} or raise {cell}"
        )
    if params["continuous"]["hysteresis"] >= half:
        raise WorldError(
            f"{source}: [continuous] hysteresis must be below half a cell ({half} m), got "
            f"{params['continuous']['hysteresis']}"
        )
    # the controller stops within `tolerance` of a cell's centre; the state changes only
    # `hysteresis` inside the cell: if the two do not fit in half a cell, the robot can stop
    # at its waypoint before the state changes, and every trial ends stuck
    tol, hyst = params["controller"]["tolerance"], params["continuous"]["hysteresis"]
    if hyst + tol >= half:
        raise WorldError(
            f"{source}: [continuous] hysteresis ({hyst} m) plus [controller] tolerance "
            f"({tol} m) must be below half a cell ({half:g} m), or the robot stops before its "
            f"state changes; lower them or raise {cell}"
        )


def _check_lidar(source: str, params: dict[str, dict[str, float]]) -> None:
    lo, hi = params["lidar"]["range_min_m"], params["lidar"]["range_max_m"]
    if lo >= hi:
        raise WorldError(
            f"{source}: [lidar] range_min_m ({lo:g} m) must be below range_max_m ({hi:g} m); "
            "lower range_min_m or raise range_max_m"
        )


def _check_knowledge(source: str, params: dict[str, dict[str, Any]]) -> None:
    # a threshold outside the clamp is never passed (or always is): no cell could ever
    # become an obstacle, or every cell seen once would
    k = params["knowledge"]
    if not k["clamp_min"] < k["occupied_thresh"] < k["clamp_max"]:
        raise WorldError(
            f"{source}: [knowledge] occupied_thresh ({k['occupied_thresh']:g}) must lie "
            f"between clamp_min ({k['clamp_min']:g}) and clamp_max ({k['clamp_max']:g}), or "
            "no cell's occupancy can ever cross it; move it inside"
        )


def _check_estimator(source: str, params: dict[str, dict[str, Any]], has_lidar: bool) -> None:
    est = params["estimator"]
    lidar = params["lidar"]
    problem = P.estimator_problem(
        est["kind"],
        est["measurement"],
        has_lidar,
        max_beams=int(est["max_beams"]),
        beams=int(lidar["beams"]),
        dropout=float(lidar["dropout"]),
    )
    if problem:
        raise WorldError(f"{source}: {problem}")


def _parse_table(source: str, table: str, values: dict[str, Any]) -> dict[str, float]:
    out = P.defaults(table)
    for key, value in values.items():
        out[key] = _check_param(source, table, key, value)
    return out


def _check_param(source: str, table: str, key: str, value: Any) -> float:
    try:
        return P.check(table, key, value)
    except ValueError as exc:
        raise WorldError(f"{source}: {exc}") from None


def _map_lines(source: str, text: str) -> list[str]:
    """The rows of a map picture: its lines without the blank ones at either end."""
    lines = text.split("\n")
    # A multi-line TOML string usually ends with a newline and may be indented by nothing;
    # blank lines at either end are layout, blank lines inside are ragged rows.
    lo, hi = 0, len(lines)
    while lo < hi and lines[lo].strip() == "":
        lo += 1
    while hi > lo and lines[hi - 1].strip() == "":
        hi -= 1
    if lo == hi:
        raise WorldError(f"{source}: the map is empty; draw at least one row of cells")
    return lines[lo:hi]


def _map_size(source: str, text: str) -> tuple[int, int]:
    """``(rows, cols)`` of a map picture as `_map_lines` finds them (the number of rows,
    the length of the first), without splitting the picture: a walk over the blank lines at
    either end and one count of newlines."""
    lo, hi = 0, len(text)
    while lo < hi:  # blank lines at the top
        nl = text.find("\n", lo, hi)
        line_end = hi if nl < 0 else nl
        if text[lo:line_end].strip() != "":
            break
        lo = line_end + 1
    if lo >= hi:
        raise WorldError(f"{source}: the map is empty; draw at least one row of cells")
    while True:  # blank lines at the bottom (there is a row that is not blank)
        nl = text.rfind("\n", lo, hi)
        if text[max(nl + 1, lo) : hi].strip() != "":
            break
        hi = nl
    first = text.find("\n", lo, hi)
    cols = (hi if first < 0 else first) - lo
    return text.count("\n", lo, hi) + 1, cols


def _parse_map(
    source: str, lines: list[str]
) -> tuple[np.ndarray, dict[str, list[tuple[int, int]]]]:
    """The cells and the marked cells (S, G, K, D) of a map's rows (`_map_lines`)."""
    body = "\n".join(lines)
    if body.isascii():
        cells, marks = _ascii_map(source, body, len(lines), len(lines[0]))
    else:
        cells, marks = _unicode_map(source, body, lines)
    for ch, what in ((START, "start"), (GOAL, "goal")):
        n = len(marks[ch])
        if n != 1:
            where = "" if n == 0 else " (at " + _cells_text(marks[ch]) + ")"
            raise WorldError(
                f"{source}: the map needs exactly one '{ch}' ({what}), found {n}{where}"
            )
    if len(marks[KEY]) > 1:
        raise WorldError(
            f"{source}: the map may hold at most one 'K' (key), found {len(marks[KEY])} "
            f"(at {_cells_text(marks[KEY])})"
        )
    if marks[DOOR] and not marks[KEY]:
        raise WorldError(
            f"{source}: the map has door cells 'D' (first at {_cells_text(marks[DOOR][:1])}) "
            "but no key 'K'; add a key or turn the doors into walls"
        )
    return cells, marks


_KNOWN_BYTES = np.zeros(256, dtype=bool)
_KNOWN_BYTES[[ord(ch) for ch in LEGEND + "\n"]] = True


def _ascii_map(
    source: str, body: str, rows: int, width: int
) -> tuple[np.ndarray, dict[str, list[tuple[int, int]]]]:
    """The cells and marks of an ASCII picture (the usual case): one byte per cell, checked
    with a table look-up, and the cells a reshaped view once every row has the same width
    (a million-cell map parses in a few milliseconds)."""
    codes = np.frombuffer(body.encode("ascii"), dtype=np.uint8)
    known = _KNOWN_BYTES[codes]
    if not known.all():
        _unknown_cell(source, body, int(np.argmin(known)))
    newline = np.flatnonzero(codes == ord("\n"))
    lengths = np.diff(np.concatenate([[-1], newline, [codes.size]])) - 1
    ragged = np.flatnonzero(lengths != width)
    if ragged.size:
        _ragged_row(source, int(ragged[0]), int(lengths[ragged[0]]), width)
    lined = np.empty(rows * (width + 1), dtype=np.uint8)  # each row and its newline (the
    lined[:-1] = codes  # last row has none: that byte is never read)
    grid = lined.reshape(rows, width + 1)[:, :width]
    cells = grid.astype("<u4").view("<U1")
    # the few cells that are neither wall nor free, in reading order (as np.argwhere gives)
    flat = np.flatnonzero((grid != ord(WALL)) & (grid != ord(FREE)))
    r, c = np.divmod(flat, width)
    kind = grid[r, c]
    marks = {
        ch: [(int(i), int(j)) for i, j in zip(r[kind == ord(ch)], c[kind == ord(ch)], strict=True)]
        for ch in (START, GOAL, KEY, DOOR)
    }
    return cells, marks


def _unicode_map(
    source: str, body: str, lines: list[str]
) -> tuple[np.ndarray, dict[str, list[tuple[int, int]]]]:
    """The cells and marks of a picture with non-ASCII characters, one code point per cell
    as uint32 (UTF-32); such a picture holds an unknown cell, found here."""
    codes = np.frombuffer(body.encode("utf-32-le"), dtype=np.uint32)
    newline = codes == ord("\n")
    known = newline | np.isin(codes, _LEGEND_CODES)
    # unknown characters first: a stray tab also makes its row look ragged
    if not known.all():
        _unknown_cell(source, body, int(np.argmin(known)))
    width = len(lines[0])
    lengths = np.diff(np.concatenate([[-1], np.flatnonzero(newline), [codes.size]])) - 1
    ragged = np.flatnonzero(lengths != width)
    if ragged.size:
        _ragged_row(source, int(ragged[0]), int(lengths[ragged[0]]), width)
    grid = codes[~newline].reshape(len(lines), width)
    cells = grid.view("<U1")
    marks = {
        ch: [(int(r), int(c)) for r, c in np.argwhere(grid == ord(ch))]
        for ch in (START, GOAL, KEY, DOOR)
    }
    return cells, marks


def _unknown_cell(source: str, body: str, i: int) -> NoReturn:
    """Refuse the picture ``body`` for its unknown character at index ``i``."""
    r = body.count("\n", 0, i)
    c = i - (body.rfind("\n", 0, i) + 1)
    shown = {"\t": "a tab", " ": "a space"}.get(body[i], repr(body[i]))
    raise WorldError(
        f"{source}: map row {r + 1}, column {c + 1}: unknown cell {shown}; "
        f"use one of {' '.join(LEGEND)}"
    )


def _ragged_row(source: str, r: int, length: int, width: int) -> NoReturn:
    raise WorldError(
        f"{source}: map row {r + 1} has {length} cells but row 1 has {width}; "
        "all rows must have the same length"
    )


def _cells_text(cells: list[tuple[int, int]]) -> str:
    return ", ".join(f"row {r + 1} column {c + 1}" for r, c in cells[:3]) + (
        ", ..." if len(cells) > 3 else ""
    )


def check_world(world: World) -> None:
    """The checks of a parsed world, for a world built in code (from MiniGrid, say): the
    robot fits its cells, and the key and the goal can be reached. WorldError if not."""
    _check_robot_fits(world.source, world.params)
    _check_reachable(world)


def _at(world: World, cell: tuple[int, int]) -> str:
    """Where a cell is, for messages: its row and column, or on an occupancy map the map-frame
    point of its centre."""
    occ = world.occupancy
    if occ is None:
        return _cells_text([cell])
    x, y = occ.to_map((cell[1] + 0.5) * occ.cell, (cell[0] + 0.5) * occ.cell)
    return f"[{x:.2f}, {y:.2f}] (map frame, metres)"


def _check_reachable(world: World) -> None:
    src = world.source
    walls = world.walls
    closed = ~walls
    if world.doors:
        closed &= ~world.door_mask
    occ = world.occupancy
    shut, opened = (occ.cuts_closed, occ.cuts_open) if occ is not None else (None, None)
    if world.key is None:
        if not joined(closed, [(world.start, world.goal)], shut)[0]:
            raise WorldError(
                f"{src}: the goal at {_at(world, world.goal)} cannot be reached from the "
                "start; open a path through the walls"
            )
        return
    pairs = [(world.start, world.key), (world.key, world.goal)]
    if not world.doors and shut is opened:  # the key opens nothing: one labelling
        to_key, to_goal = joined(closed, pairs, shut)
    else:
        to_key = joined(closed, pairs[:1], shut)[0]
        to_goal = to_key and joined(~walls, pairs[1:], opened)[0]
    if not to_key:
        raise WorldError(
            f"{src}: the key at {_at(world, world.key)} cannot be reached from the start "
            "without passing a door; open a path to it"
        )
    if not to_goal:
        raise WorldError(
            f"{src}: the goal at {_at(world, world.goal)} cannot be reached from the key; "
            "open a path (doors count as open once the key is held)"
        )
