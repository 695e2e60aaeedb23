"""Several robots in one world (issue 26, docs/teams.md): the ``[[robots]]`` entries.

A world file may list robots besides the map's own::

    [[robots]]
    name = "b"            # optional; the map's own robot is "robot 1", these "robot 2", ...
    start = [1, 26]       # [row, col], 0-based cells; on an [occupancy] map [x, y] metres
    goal = [23, 1]

The map's ``S`` and ``G`` stay the first robot's (the world's ``start`` and ``goal``); each
entry adds one, up to `MAX_ROBOTS` in all. A start or goal off the map, on a wall (or a
door), two robots on one start, a goal that cannot be reached from its start, too many
robots, an unknown key: each is a `apf_robot.errors.WorldError` (exit 2), one line.
Robots may share a goal: a robot that reaches its goal leaves the world
(`apf_robot.grid.team`), so the next one can.

**Keys and doors for a team.** The key is the team's: once any robot has stepped on the key
cell, the door is open for every robot until the trial ends. Each robot keeps the paper's
own model, ``(row, col, has_key)``, and reads ``has_key`` off the team's flag, so one
robot's errand opens the way for all (a door, once unlocked, stays open for whoever comes
next). The other rule, a key for each robot, would send every robot down the key's
corridor (on ``key_door`` a dead end two cells wide) and turn the key into a queue; it
teaches the team nothing the single robot does not already show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from apf_robot.errors import WorldError
from apf_robot.messages import cut

# The world is typed Any here: apf_robot.maze.world imports this module to read its
# [[robots]] entries, and a module imports no module that imports it (no import circle).
World = Any

MAX_ROBOTS = 16  # the bound; a robot's neighbours are checked pairwise
ROBOT_KEYS = ("name", "start", "goal")
MAX_NAME = 40


@dataclass(frozen=True)
class TeamRobot:
    """One robot of a team.

    Attributes:
        name: its name, unique within the team.
        start: its start cell ``(row, col)``, 0-based.
        goal: its goal cell ``(row, col)``, 0-based.
    """

    name: str
    start: tuple[int, int]
    goal: tuple[int, int]


def team_of(world: World) -> tuple[TeamRobot, ...]:
    """Every robot of ``world``: the map's own (``S`` and ``G``) first, then its
    ``[[robots]]`` entries. A world without entries has one robot."""
    first = TeamRobot("robot 1", world.start, world.goal)
    return (first, *world.robots)


def parse_robots(source: str, entries: Any, world: World) -> tuple[TeamRobot, ...]:
    """The ``[[robots]]`` entries of a world file, checked against its map.

    Args:
        source: the file, for messages.
        entries: the TOML value of ``robots`` (a list of tables).
        world: the world parsed from the rest of the file (its map, its S and G).

    Returns:
        The entries as `TeamRobot`, in file order (the map's own robot is not among them).

    Raises:
        WorldError: one line naming the entry and the fix.
    """
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise WorldError(
            f"{source}: robots must be an array of tables, written [[robots]] with "
            "start = [row, col] and goal = [row, col]"
        )
    if len(entries) + 1 > MAX_ROBOTS:
        raise WorldError(
            f"{source}: {len(entries) + 1} robots (the map's own and {len(entries)} "
            f"[[robots]] entries); a world holds at most {MAX_ROBOTS}: remove "
            f"{len(entries) + 1 - MAX_ROBOTS}"
        )
    out: list[TeamRobot] = []
    names = {"robot 1"}
    starts = {world.start: "robot 1"}
    for i, entry in enumerate(entries):
        where = f"{source}: [[robots]] entry {i + 1}"
        for key in entry:
            if key not in ROBOT_KEYS:
                raise WorldError(
                    f"{where}: unknown key {cut(key, 40)}; valid keys are: {', '.join(ROBOT_KEYS)}"
                )
        for key in ("start", "goal"):
            if key not in entry:
                unit = "[x, y] in metres (map frame)" if world.occupancy else "[row, col]"
                raise WorldError(f"{where}: missing '{key}'; add {key} = {unit}")
        name = entry.get("name", f"robot {i + 2}")
        if not isinstance(name, str) or not name.strip() or len(name) > MAX_NAME:
            raise WorldError(
                f"{where}: name must be a non-empty string of at most {MAX_NAME} characters, "
                f"got {cut(name, 40)}"
            )
        if name in names:
            raise WorldError(f"{where}: the name {cut(name, 40)} is taken; give another")
        names.add(name)
        start = _cell(where, "start", entry["start"], world)
        goal = _cell(where, "goal", entry["goal"], world)
        if start in starts:
            raise WorldError(
                f"{where}: start {_shown(start, world)} is {starts[start]}'s start too; "
                "give each robot its own start cell"
            )
        if start == goal:  # its model would start on its terminal state (a bare ArgumentError)
            raise WorldError(
                f"{where}: start and goal are one cell, {_shown(start, world)}; give the goal "
                "another cell"
            )
        starts[start] = name
        _check_reachable(where, start, goal, world)
        out.append(TeamRobot(name, start, goal))
    return tuple(out)


def _cell(where: str, key: str, value: Any, world: World) -> tuple[int, int]:
    """The cell of an entry's ``start`` or ``goal``: ``[row, col]`` on a picture map,
    ``[x, y]`` metres on an occupancy map; free (no wall, no door)."""
    occ = world.occupancy
    if (
        not isinstance(value, list)
        or len(value) != 2
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        or (occ is None and not all(isinstance(v, int) for v in value))
        or not all(math.isfinite(v) and abs(v) < 1e9 for v in value)
    ):
        shape = "[x, y], finite, in metres (map frame)" if occ else "[row, col], whole numbers"
        raise WorldError(f"{where}: {key} must be {shape}; got {cut(value, 60)}")
    rows, cols = world.shape
    if occ is None:
        r, c = int(value[0]), int(value[1])
    else:
        xi, yi = occ.to_internal(float(value[0]), float(value[1]))
        r, c = math.floor(yi / occ.cell), math.floor(xi / occ.cell)
    if not (0 <= r < rows and 0 <= c < cols):
        raise WorldError(
            f"{where}: {key} {cut(value, 60)} lies outside the {rows}x{cols} map; "
            + ("rows and columns count from 0" if occ is None else "give a point on the map")
        )
    if world.walls[r, c] or world.door_mask[r, c]:
        what = "a door" if world.door_mask[r, c] else "a wall"
        raise WorldError(f"{where}: {key} {cut(value, 60)} is on {what}; give a free cell")
    return (r, c)


def _shown(cell: tuple[int, int], world: World) -> str:
    if world.occupancy is None:
        return f"[{cell[0]}, {cell[1]}]"
    occ = world.occupancy
    x, y = occ.to_map((cell[1] + 0.5) * occ.cell, (cell[0] + 0.5) * occ.cell)
    return f"[{x:.2f}, {y:.2f}]"


def _check_reachable(where: str, start: tuple[int, int], goal: tuple[int, int], world) -> None:
    """The goal is reachable from the start with the door open (the team's key opens it
    for all; the map's own robot reaches the key, which the world's own check made sure)."""
    from apf_robot.maze.components import joined

    occ = world.occupancy
    free = ~world.walls
    if not world.doors:  # no door: the map's cells alone
        free = free & ~world.door_mask
    opened = occ.cuts_open if occ is not None else None
    if not joined(free, [(start, goal)], opened)[0]:
        raise WorldError(
            f"{where}: its goal {_shown(goal, world)} cannot be reached from its start "
            f"{_shown(start, world)}; move one of them"
        )


def single_robot(world: World, what: str) -> None:
    """Refuse a world with ``[[robots]]`` where only one robot runs yet (``what`` names the
    command or mode): a team is never run silently as its first robot alone.

    Raises:
        WorldError: the world has ``[[robots]]`` entries.
    """
    if world.robots:
        raise WorldError(
            f"{world.source}: {what} runs one robot, and the world has "
            f"{len(world.robots) + 1} (the map's and {len(world.robots)} [[robots]] "
            "entries); run it with 'run --mode grid', or remove the entries"
        )
