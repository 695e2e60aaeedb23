"""Which worlds each command takes beyond ``run`` (issue 26 item 4, docs/changing-worlds.md
#which-commands-take-which-worlds): the one home of the refusals of ``compare``, ``study``,
``table1`` and ``baselines`` for worlds that change (``[[events]]``), hold moving obstacles
(``[[movers]]``) or several robots (``[[robots]]``). Each refuses, in one line naming the
file and why, before any work; the commands and their Python functions call them.

- ``baselines``: events (every learner across them, `apf_robot.grid.changing_learners`);
  not movers (its learners have no mover model: a wait needs the method's own rule) nor
  teams (its learners are single agents);
- ``compare``: ``at_trial`` events (the grid learns across them, the robot drives them),
  movers (grid movers against robot movers), teams (the grid team against the robot team);
  not ``at_time_s`` events (the grid has no time within a trial, so the two runs would be of
  different worlds), and what the grid run or the robot run of such a world refuses
  (`apf_robot.runs.refuse_for_mode`);
- ``study`` and ``table1``: worlds that never change and hold one robot (`refuse_static`).
"""

from __future__ import annotations

from typing import Any

from apf_robot.errors import WorldError
from apf_robot.maze.events import AT_TIME, refuse_movers
from apf_robot.maze.team import single_robot


def refuse_for_baselines(world: Any) -> None:
    """Refuse what ``baselines`` does not run: movers and teams (events it runs).

    Raises:
        WorldError: one line naming the file and why.
    """
    refuse_movers(world, "baselines")
    single_robot(world, "baselines")


def refuse_for_compare(world: Any, noise: Any = None) -> None:
    """Refuse what ``compare`` cannot put side by side (the module docstring), before any
    work; ``noise`` is the robot's, as `apf_robot.runs.compare` takes it.

    Raises:
        WorldError: one line naming the file and why.
    """
    from apf_robot.runs import refuse_for_mode, with_noise

    timed = [e for e in world.events if e.trigger.kind == AT_TIME]
    if timed:
        raise WorldError(
            f"{world.source}: compare cannot put [[events]] {timed[0].index} (at_time_s = "
            f"{timed[0].trigger.value:g}) side by side: the robot applies it within every "
            "trial and the grid, whose trials have no time, does not; use at_trial, or run "
            "the robot alone (run --mode continuous)"
        )
    refuse_for_mode(world, "grid")
    refuse_for_mode(with_noise(world, noise)[0], "continuous")


def refuse_static(world: Any, what: str) -> None:
    """Refuse, in one line, a world ``what`` (``study`` or ``table1``) does not run: one
    that changes, holds movers or several robots (the module docstring says why per
    command).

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


# why study and table1 take only static worlds of one robot (docs/changing-worlds.md)
STATIC_WHY = {
    "study": "it drives the field the grid learned, in the world it learned it in, on the "
    "robot at each noise level, and a changed world, movers or a team have no one such field "
    "and world",
    "table1": "it is the paper's Table 1 protocol (learning trials, then one greedy test "
    "trial, in one world that never changes)",
}
STATIC_INSTEAD = {"study": "run or compare", "table1": "baselines or run"}
