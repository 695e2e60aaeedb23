"""Which worlds each command takes beyond ``run`` (issue 26 item 4, docs/changing-worlds.md
#which-commands-take-which-worlds): the one home of the refusals of ``compare``, ``study``,
``table1`` and ``baselines`` for worlds that change (``[[events]]``), hold moving obstacles
(``[[movers]]``) or several robots (``[[robots]]``). Each refuses, in one line naming the
file and why, before any work; the commands and their Python functions call them.

- ``baselines``: events (every learner across them, `apf_robot.grid.changing_learners`),
  movers (every learner among them, `apf_robot.grid.movers_learners`, where a grid run takes
  them: `apf_robot.grid.movers.check_grid_movers`); not teams (its learners are single
  agents);
- ``compare``: ``at_trial`` events (the grid learns across them, the robot drives them),
  movers (grid movers against robot movers), teams (the grid team against the robot team);
  not ``at_time_s`` events (the grid has no time within a trial, so the two runs would be of
  different worlds: `refuse_timed`), and what the grid run or the robot run of such a
  world refuses (`apf_robot.runs.refuse_for_compare`);
- ``study``: ``at_trial`` events, as ``compare`` (the grid learns across them, each noise
  level's robot drives them, the transfer drives the last version: `refuse_for_study`),
  movers (the grid half among their covered cells, each robot among its kinematic discs),
  where a grid run takes them; not teams nor ``at_time_s`` events;
- ``table1``: worlds that never change and hold one robot (`refuse_static`): it is the
  paper's Table 1 protocol;
- ``apf_robot/Maze-v0`` and ``apf_robot/Robot-v0`` (`refuse_for_env`): ``at_trial`` events
  and movers, ``at_time_s`` events on ``Robot-v0``; not teams.
"""

from __future__ import annotations

from typing import Any

from apf_robot.errors import WorldError
from apf_robot.grid.belief import is_unknown
from apf_robot.maze.events import AT_TIME
from apf_robot.maze.team import single_robot


def refuse_for_baselines(world: Any) -> None:
    """Refuse what ``baselines`` does not run: teams, and movers where a grid run does not
    take them (`apf_robot.grid.movers.check_grid_movers`); events and movers it runs.

    Raises:
        WorldError: one line naming the file and why.
    """
    from apf_robot.grid.movers import check_grid_movers

    single_robot(world, "baselines")
    check_grid_movers(world)


def refuse_for_study(world: Any) -> None:
    """Refuse what ``study`` does not run (the module docstring): a team (the study's
    learning and noise sweep are one robot's; a team's study is not built), movers where a
    grid run does not take them (`apf_robot.grid.movers.check_grid_movers`: an unknown or
    occupancy map, events with movers, a mover faster than ``max_speed``), ``at_time_s``
    events (`refuse_timed`) and events on an unknown map (its robots would start from the
    true map's field, learned before the change, which a robot that does not know the map
    refuses); the events a robot run does not apply are `apf_robot.runs.refuse_for_mode`'s,
    which ``study`` calls next.

    Raises:
        WorldError: one line naming the file and why.
    """
    if world.robots:
        raise WorldError(
            f"{world.source}: study's learning and noise sweep are one robot's, and a "
            "team's study is not built yet; compare the team (compare --noise LEVEL)"
        )
    from apf_robot.grid.movers import check_grid_movers

    refuse_timed(world, "study")
    check_grid_movers(world)  # movers where a grid run takes them (its grid half runs them)
    if world.events and is_unknown(world):
        raise WorldError(
            f"{world.source}: study on an unknown map that changes ([[events]] with "
            '[knowledge] map = "unknown") is not built yet; run it (run --mode grid or '
            "continuous), or study the known map"
        )


def refuse_timed(world: Any, what: str) -> None:
    """Refuse an ``at_time_s`` event where ``what`` (``compare``, ``study``) puts a grid
    run beside a robot run.

    Raises:
        WorldError: one line naming the file, the event and why.
    """
    timed = [e for e in world.events if e.trigger.kind == AT_TIME]
    if timed:
        raise WorldError(
            f"{world.source}: {what} cannot put [[events]] {timed[0].index} (at_time_s = "
            f"{timed[0].trigger.value:g}) side by side: the robot applies it within every "
            "trial and the grid, whose trials have no time, does not; use at_trial, or run "
            "the robot alone (run --mode continuous)"
        )


def refuse_static(world: Any, what: str) -> None:
    """Refuse, in one line, a world ``what`` (``table1``) does not run: one that changes,
    holds movers or several robots (the module docstring says why).

    Raises:
        WorldError: naming the file, the command's meaning and the fix.
    """
    why = STATIC_WHY[what]
    kinds = [
        k
        for k, has in (
            ("[[events]]", bool(world.events)),
            ("[[movers]]", bool(getattr(world, "movers", ()))),
            ("[[robots]]", bool(world.robots)),
        )
        if has
    ]
    if kinds:
        raise WorldError(
            f"{world.source}: {what} runs worlds without {', '.join(kinds)}: {why}; remove "
            f"them, or run the world with {STATIC_INSTEAD[what]}"
        )


# why table1 takes only static worlds of one robot (docs/changing-worlds.md)
STATIC_WHY = {
    "table1": "it is the paper's Table 1 protocol (learning trials, then one greedy test "
    "trial, in one world that never changes)",
}
STATIC_INSTEAD = {"table1": "baselines or run"}


def refuse_for_env(world: Any, env_id: str) -> None:
    """Refuse what a single-agent Gymnasium environment does not run (`apf_robot.gym.envs`,
    docs/gymnasium.md#worlds-that-change): a team (``[[robots]]``), and on
    ``apf_robot/Maze-v0`` ``at_time_s`` events (its steps have no time), movers on an
    occupancy map and a mover faster than ``[robot] max_speed`` (as a grid run,
    `apf_robot.grid.movers.check_mover_speeds`).

    Args:
        world: the world.
        env_id: ``apf_robot/Maze-v0`` or ``apf_robot/Robot-v0``.

    Raises:
        WorldError: one line naming the file and the fix.
    """
    # a team is never run silently as its first robot alone
    single_robot(world, f"{env_id} (one agent; apf_robot.gym.MultiRobotEnv is a team's)")
    timed = [e for e in world.events if e.trigger.kind == AT_TIME]
    if timed and env_id.endswith("Maze-v0"):  # Robot-v0 applies them within an episode
        raise WorldError(
            f"{world.source}: {env_id} applies at_trial events (before an episode) only, not "
            f"[[events]] {timed[0].index} (at_time_s = {timed[0].trigger.value:g}): its steps "
            "have no time; use at_trial, or Robot-v0"
        )
    if env_id.endswith("Maze-v0") and world.movers:
        where = f"{world.source}: {env_id} with [[movers]]"
        if world.occupancy is not None:
            raise WorldError(f"{where} takes a grid of cells, not an occupancy map, yet")
        from apf_robot.grid.movers import check_mover_speeds

        check_mover_speeds(world, where)
