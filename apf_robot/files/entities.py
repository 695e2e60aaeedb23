"""The entities a rerun recording holds: the one home of their paths.

`apf_robot.files.recording.Recorder` logs to these paths and to no other;
docs/recordings.md's entity table is generated from `ENTITIES` (between
``<!-- entities -->`` markers, kept equal by a test), and a test records runs and checks
that every path in the files is listed here and every one listed for such a run is there.
Regenerate the page's table with::

    python -m apf_robot.files.entities --write docs/recordings.md

Importing this module loads numpy alone (not rerun).
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

from apf_robot.robot.trial import SERIES

GRID, CONTINUOUS = "grid", "continuous"  # the kinds of run a recording comes from
BOTH = (GRID, CONTINUOUS)
TIMELINES = ("trial", "step", "sim_time")  # sim_time: continuous runs only

# when an entity is logged, beyond the kind of run: a condition's name and its wording
WHEN = {
    "": "always",
    "cells": "a world of cells (not a map)",
    "map": "a world from a map (`[occupancy]`)",
    "door": "the world has a door",
    "key": "the world has a key",
    "lidar": "a `[lidar]` table",
    "particle": '`[estimator] kind = "particle"`',
    "estimate": 'the robot acts on an estimate: pose noise, or `measurement = "lidar"`',
    "compare": "`compare`: the grid run beside the robot's",
    "unknown": '`[knowledge] map = "unknown"` (`--map unknown`)',
    "mapping": '`[knowledge] map = "unknown"` and a `[lidar]` table',
    "single": "one robot (a world without `[[robots]]`)",
    "team": "a world with `[[robots]]` (docs/teams.md)",
    "team_lidar": "a world with `[[robots]]` and a `[lidar]` table",
}


@dataclass(frozen=True)
class Entity:
    """One entity path of a recording.

    Attributes:
        path: The entity path, without the leading ``/`` rerun shows.
        archetypes: The rerun archetypes logged to it (``"Points2D"``, ...).
        timelines: The timelines its temporal data carries (`TIMELINES`); ``sim_time``
            only in continuous runs. Empty for an entity logged only as static.
        runs: The kinds of run (`GRID`, `CONTINUOUS`) whose recordings hold it.
        when: The condition (a key of `WHEN`) under which those runs log it.
        description: What it shows, as the docs say it (Markdown).
        static: Whether (some of) it is logged as static data, outside every timeline.
    """

    path: str
    archetypes: tuple[str, ...]
    timelines: tuple[str, ...]
    runs: tuple[str, ...]
    when: str
    description: str
    static: bool = False

    def __post_init__(self) -> None:
        # a slip here would put a wrong row in the docs: said at import, not in a viewer
        if self.when not in WHEN:
            raise ValueError(f"entity {self.path}: unknown condition {self.when!r}")
        if not self.runs or not set(self.runs) <= set(BOTH):
            raise ValueError(f"entity {self.path}: runs {self.runs!r} not of {BOTH}")
        if not set(self.timelines) <= set(TIMELINES) or not (self.timelines or self.static):
            raise ValueError(f"entity {self.path}: timelines {self.timelines!r}")


_EVERY = ("trial", "step", "sim_time")  # logged at "now": every timeline the run has

META = Entity(
    "meta/run",
    ("TextDocument",),
    (),
    BOTH,
    "",
    "apf-robot and rerun-sdk versions, seed, world, parameters (JSON)",
    static=True,
)
WALLS = Entity(
    "world/walls",
    ("Boxes2D", "LineStrips2D"),
    (),
    BOTH,
    "",
    "the walls: wall cells as boxes, or a map's obstacle outlines as line strips; in cells "
    "for grid runs, metres for continuous runs (as all of `world/`)",
    static=True,
)
MAP = Entity(
    "world/map",
    ("Transform3D", "Image"),
    (),
    BOTH,
    "map",
    "the map image itself, scaled to metres",
    static=True,
)
DOOR = Entity(
    "world/door",
    ("Boxes2D",),
    (),
    BOTH,
    "door",
    "the door: its cells, or the bounds of a map's door",
    static=True,
)
START = Entity("world/start", ("Boxes2D",), (), BOTH, "", "the start cell, labelled S", static=True)
KEY = Entity("world/key", ("Boxes2D",), (), BOTH, "key", "the key's cell, labelled K", static=True)
GOAL = Entity("world/goal", ("Boxes2D",), (), BOTH, "", "the goal cell, labelled G", static=True)
GRID_LINES = Entity(
    "world/grid", ("LineStrips2D",), (), BOTH, "cells", "the cells' grid lines", static=True
)
AGENT = Entity(
    "world/agent",
    ("Points2D",),
    ("step", "sim_time"),
    BOTH,
    "single",
    "the agent's cell centre (grid, on `step`) or the robot's true position (continuous, on "
    "`sim_time`, decimated to the runner's `pose_period_s`: 5 Hz by default)",
)
HEADING = Entity(
    "world/heading",
    ("Arrows2D",),
    ("sim_time",),
    (CONTINUOUS,),
    "single",
    "the robot's heading, an arrow, with each recorded pose",
)
WAYPOINT = Entity(
    "world/waypoint",
    ("Points2D",),
    _EVERY,
    (CONTINUOUS,),
    "single",
    "the state the planner chose, at the time of its decision",
)
DISCOVERED = Entity(
    "world/discovered",
    ("Boxes2D",),
    _EVERY,
    BOTH,
    "unknown",
    "the walls and doors the agent believes in (the border, then every one it has sensed; "
    "the robot's lidar: the cells its occupancy map made obstacles, false ones included), "
    "as boxes over the true map's `world/walls`, logged again whenever a sensing finds a new "
    "one; the field shown (`field/`) is the agent's believed one",
)
TRAJECTORY = Entity(
    "world/trajectory",
    ("LineStrips2D",),
    _EVERY,
    BOTH,
    "single",
    "the trial's path, one line strip logged at the trial's end",
)
ESTIMATE = Entity(
    "world/estimate",
    ("Points2D",),
    ("sim_time",),
    (CONTINUOUS,),
    "estimate",
    "the position the robot believed, with each recorded pose",
)
ESTIMATE_TRAJECTORY = Entity(
    "world/estimate_trajectory",
    ("LineStrips2D",),
    _EVERY,
    (CONTINUOUS,),
    "estimate",
    "the believed path, one line strip per trial, logged at its end",
)
SCAN = Entity(
    "world/robot/scan",
    ("Points2D",),
    ("trial", "sim_time"),
    (CONTINUOUS,),
    "lidar",
    "each kept scan's returns (`+inf`, `-inf` and `NaN` left out) as points in the world "
    "frame, metres, seen from the true pose; one scan per simulated second (of the sensor's "
    "5 by default: every scan would add about 40 MB per simulated hour, one per second adds "
    "about 8 MB, measured on `key_door`), sent with the trial's other columns; the points' "
    "look is logged once, static",
    static=True,
)
PARTICLES = Entity(
    "world/robot/particles",
    ("Points2D",),
    ("trial", "sim_time"),
    (CONTINUOUS,),
    "particle",
    "the particle filter's cloud (200 points by default), the first after each simulated "
    "second (the filter updates about once per 0.25 m driven; 200 float32 points a second "
    "come to about 6 MB per simulated hour, computed, not measured), sent with the trial's "
    "other columns; the points' look is logged once, static",
    static=True,
)
OCCUPANCY = Entity(
    "world/occupancy",
    ("Transform3D", "Image"),
    _EVERY,
    (CONTINUOUS,),
    "mapping",
    "the robot's occupancy map (`apf_robot.robot.mapping`) as a grey image, one pixel per "
    "planning cell, `255 (1 - p)`: white free, black occupied, mid-grey not yet seen; placed "
    "one cell to the right of the true map, so the two lie side by side; one image per "
    "simulated second (the first scan after each), like the scans; its placement is static",
    static=True,
)
LOCALIZATION_ERROR = Entity(
    "localization/error_m",
    ("Scalars",),
    ("sim_time",),
    (CONTINUOUS,),
    "estimate",
    "the believed position's distance from the true one (m), at each recorded pose, in its "
    "own view beside the per-trial series",
)
FIELD_PLANES = tuple(
    Entity(
        f"field/plane_{k}",
        ("Image",),
        _EVERY,
        BOTH,
        when,
        f"the potential {what} as a colour image: `log10 U` (of any size, "
        "[below](#potentials-beyond-float64)) over a range fixed per run (12 decades above "
        "the start's lowest value), obstacles (`+inf`) dark grey; logged at the start, at "
        "each trial's end and while water fills (at most once per 250 filled minima)",
    )
    for k, (when, what) in enumerate((("", "without the key"), ("key", "with the key")))
)
SURFACE = Entity(
    "field/surface",
    ("Mesh3D",),
    _EVERY,
    BOTH,
    "",
    "a height surface of `log10 U`, clipped at the top of that range so `+inf` and the "
    "repulsive spikes do not flatten it; the key plane to the right of the keyless one; "
    "logged with the images",
)
EVENTS = Entity(
    "events",
    ("TextLog",),
    _EVERY,
    BOTH,
    "",
    "local minima filled (state, old and new U; the first 20 per trial, then a count), key "
    "taken / door opened, collisions, pushes, misreports, recoveries, each trial's outcome, "
    "and why a run ended early",
)


def _per_trial(name: str, what: str, runs: tuple[str, ...] = BOTH, when: str = "single") -> Entity:
    return Entity(f"stats/{name}", ("Scalars",), _EVERY, runs, when, what)


GRID_SERIES = (
    _per_trial("steps", "the trial's steps (Fig. 3(d))"),
    _per_trial("collisions", "the trial's collisions"),
    _per_trial("raised", "local minima filled in the trial"),
    _per_trial("raised_states", "states standing above the untouched field after the trial"),
)
ROBOT_SERIES = tuple(  # derived from the trial's record: a field added there is listed here
    _per_trial(
        name,
        f"the robot trial's `{name}` ([what a trial counts](robot.md#what-a-trial-counts))",
        (CONTINUOUS,),
    )
    for name in SERIES
)
COMPARE_SERIES = tuple(
    _per_trial(f"grid/{name}", f"the grid run's {name} per trial", (CONTINUOUS,), "compare")
    for name in ("steps", "collisions")
)

# a team (docs/teams.md): one subtree per robot, ``{robot}`` its name as a rerun path part
ROBOT = "{robot}"
ROBOT_START = Entity(
    f"world/robots/{ROBOT}/start",
    ("Boxes2D",),
    (),
    BOTH,
    "team",
    "each robot's start cell, in its colour, labelled with its name (`{robot}` is the "
    "robot's name, escaped as a rerun path part: `robot\\ 2`)",
    static=True,
)
ROBOT_GOAL = Entity(
    f"world/robots/{ROBOT}/goal",
    ("Boxes2D",),
    (),
    BOTH,
    "team",
    "each robot's goal cell, an outline in its colour",
    static=True,
)
ROBOT_POSITION = Entity(
    f"world/robots/{ROBOT}/position",
    ("Points2D",),
    ("trial", "step", "sim_time"),
    BOTH,
    "team",
    "each robot's cell centre at every lockstep step (grid, on `step`: the team's steps "
    "across the run) or its true position (robot, on `sim_time`, every `pose_period_s`); "
    "its colour (one of 16 fixed ones, by the robot's place in the team), radius and name "
    "are logged once, static; after a robot has reached its goal it is shown there",
    static=True,
)
ROBOT_TRAJECTORY = Entity(
    f"world/robots/{ROBOT}/trajectory",
    ("LineStrips2D",),
    ("trial", "step", "sim_time"),
    BOTH,
    "team",
    "each robot's path in the trial, one line strip in its colour, logged at the trial's end",
    static=True,
)
ROBOT_SCAN = Entity(
    f"world/robots/{ROBOT}/scan",
    ("Points2D",),
    ("trial", "sim_time"),
    (CONTINUOUS,),
    "team_lidar",
    "each robot's kept scans (one per simulated second, as `world/robot/scan`), cast against "
    "the walls and the other robots' discs, as world-frame points in the robot's colour "
    "(its look logged once, static)",
    static=True,
)
TEAM_SERIES = tuple(
    _per_trial(f"team/{name}", what, BOTH, "team")
    for name, what in (
        ("makespan", "the team's makespan: lockstep steps (grid) or seconds (robot)"),
        ("robot_contacts", "the trial's robot-robot contacts"),
        ("deadlocks", "the trial's deadlocks"),
    )
)

ENTITIES: tuple[Entity, ...] = (
    META,
    WALLS,
    MAP,
    DOOR,
    START,
    KEY,
    GOAL,
    GRID_LINES,
    AGENT,
    HEADING,
    WAYPOINT,
    DISCOVERED,
    TRAJECTORY,
    ESTIMATE,
    ESTIMATE_TRAJECTORY,
    SCAN,
    PARTICLES,
    OCCUPANCY,
    LOCALIZATION_ERROR,
    *FIELD_PLANES,
    SURFACE,
    EVENTS,
    *GRID_SERIES,
    *ROBOT_SERIES,
    *COMPARE_SERIES,
    ROBOT_START,
    ROBOT_GOAL,
    ROBOT_POSITION,
    ROBOT_TRAJECTORY,
    ROBOT_SCAN,
    *TEAM_SERIES,
)

_STATS = {e.path.removeprefix("stats/"): e for e in ENTITIES if e.path.startswith("stats/")}


def stats_entity(name: str) -> Entity:
    """The per-trial series ``stats/NAME`` of `ENTITIES`.

    Args:
        name: The series' name below ``stats/`` (``"steps"``, ``"grid/steps"``, ...).

    Returns:
        Its entity.

    Raises:
        KeyError: ``stats/NAME`` is not listed: a recording logs no path this module does
            not list.
    """
    try:
        return _STATS[name]
    except KeyError:
        raise KeyError(f"stats/{name} is not listed in apf_robot.files.entities") from None


_ROBOT_PART = re.compile(r"^world/robots/(?:[^/\\]|\\.)+/")


def template_of(path: str) -> str:
    """The listed path (`ENTITIES`) of a logged one: a robot's subtree
    ``world/robots/NAME/...`` (NAME escaped as rerun escapes a path part) as
    ``world/robots/{robot}/...``; any other path as it is.

    Args:
        path: A logged entity path, without the leading ``/``.

    Returns:
        The path as `ENTITIES` lists it.
    """
    return _ROBOT_PART.sub(f"world/robots/{ROBOT}/", path)


def _cell(items: tuple[str, ...]) -> str:
    return ", ".join(f"`{x}`" for x in items)


def entities_table_markdown() -> str:
    """docs/recordings.md's entity table: one row per entity of `ENTITIES`.

    Returns:
        The Markdown table (no trailing newline), as the page carries it between
        ``<!-- entities -->`` and ``<!-- /entities -->``.
    """
    lines = [
        "| entity | archetypes | timelines | runs | when | what |",
        "|---|---|---|---|---|---|",
    ]
    for e in ENTITIES:
        times = _cell(e.timelines)
        if e.static:
            times = f"{times}, static" if times else "static"
        lines.append(
            f"| `{e.path}` | {_cell(e.archetypes)} | {times} | {', '.join(e.runs)} "
            f"| {WHEN[e.when]} | {e.description} |"
        )
    return "\n".join(lines)


BLOCK = re.compile(r"(<!-- entities -->\n)(.*?)(<!-- /entities -->)", re.S)


def with_table(page: str) -> str:
    """``page`` (Markdown) with its ``<!-- entities -->`` block replaced by the table.

    Args:
        page: The page's text.

    Returns:
        The text with the block's content regenerated.

    Raises:
        ValueError: The page has no such block, or more than one.
    """
    if len(BLOCK.findall(page)) != 1:
        raise ValueError("the page needs one <!-- entities --> ... <!-- /entities --> block")
    return BLOCK.sub(lambda m: f"{m[1]}{entities_table_markdown()}\n{m[3]}", page)


def main(argv: list[str] | None = None) -> int:
    """Print the entity table, or write it into a page's block (``--write PAGE``)."""
    ap = argparse.ArgumentParser(
        prog="python -m apf_robot.files.entities", description=__doc__.splitlines()[0]
    )
    ap.add_argument("--write", metavar="PAGE.md", help="replace the page's entities block")
    args = ap.parse_args(argv)
    if args.write is None:
        print(entities_table_markdown())
        return 0
    page = Path(args.write)
    try:
        page.write_text(with_table(page.read_text(encoding="utf-8")), encoding="utf-8")
    except (OSError, ValueError) as exc:
        print(f"{page}: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
