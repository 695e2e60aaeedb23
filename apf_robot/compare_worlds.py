"""``compare`` beyond one robot in a world that never changes (issue 26 item 4,
docs/teams.md#compare-a-team): the grid team against the robot team, and the grid's waits
among movers left out of its decisions.

A team's comparison (`compare_team`, the robot team under compare's noise level) puts side by
side, trial by trial, what both runs record of every robot (its steps, its outcome) and of
the team (all reached, the makespan, robot-robot contacts, deadlocks), and drives the grid
team's learned fields once on the robot team (the transfer,
`apf_robot.robot.team.run_team_robot` with ``learned``). It does not compare decisions:
the robot team does not record them one by one (the document says so in ``not_compared``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.errors import ArgumentError
from apf_robot.files.results import header
from apf_robot.maze.world import World

# what a team comparison leaves out, and why (the document's ``not_compared``)
NOT_COMPARED = {
    "agreement": "the robot team does not record its decisions one by one, so they are not "
    "compared with the grid team's",
}


def without_waits(path: np.ndarray) -> np.ndarray:
    """A grid path with its waits among movers left out: every state equal to the one
    before it (a move not taken into a covered cell: `apf_robot.grid.movers`; the method
    never stays otherwise, eq. 8 picking no blocked move while one is open)."""
    path = np.asarray(path)
    if path.size == 0:
        return path
    keep = np.ones(path.size, dtype=bool)
    keep[1:] = path[1:] != path[:-1]
    return path[keep]


@dataclass(frozen=True, eq=False)
class TeamComparison:
    """The grid team and the robot team with one seed, and the grid-learned fields driven
    once by the robot team.

    Attributes:
        world: the world as run.
        seed: the seed of the three runs.
        grid: the grid team's run (`apf_robot.runs.GridRun`, ``team`` set).
        robot: the robot team's learning run (`apf_robot.robot.team_run.TeamRobotRun`).
        transfer: one robot team trial from the grid team's learned fields.
        learning_trials: trials of ``grid`` and ``robot``.
    """

    world: World
    seed: int
    grid: Any
    robot: Any
    transfer: Any
    learning_trials: int

    def to_dict(self) -> dict[str, Any]:
        """The ``compare --out`` document of a team: ``grid`` and ``continuous`` (each
        run's own document, with ``robots`` and ``team``), ``transfer`` (the robot team's
        trial from the grid's fields: ``robots``, each with its one trial record, and
        ``team``) and ``not_compared``."""
        params, grid_doc, robot_doc = side_by_side(self.grid, self.robot)
        moved = self.transfer.to_dict()
        transfer = {
            "learned_on": "grid",
            "learning_trials": self.learning_trials,
            "robots": [{"name": r["name"], **r["trials"][0]} for r in moved["robots"]],
            "team": moved["team"][0],
        }
        return {
            **header(self.world.name, self.world.source, "compare", self.seed, params),
            "grid": grid_doc,
            "continuous": robot_doc,
            "transfer": transfer,
            "not_compared": dict(NOT_COMPARED),
        }


def side_by_side(grid: Any, robot: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The two runs' documents as ``compare --out`` holds them (a lone robot's comparison,
    `apf_robot.runs.Comparison`, and a team's): the grid run's parameters, and the grid's
    and the robot's own documents, each without ``load_field`` (compare starts both runs
    from one field, never a file)."""
    params = {k: v for k, v in grid.parameters.items() if k != "load_field"}
    grid_doc = grid.to_dict()
    grid_doc["parameters"] = dict(params)
    robot_doc = robot.to_dict()
    robot_doc["parameters"] = {
        k: v for k, v in robot_doc["parameters"].items() if k != "load_field"
    }
    return params, grid_doc, robot_doc


def refuse_team_arguments(given: dict[str, bool]) -> None:
    """Refuse the arguments of `apf_robot.runs.compare` a team does not take (True when
    given: an observer, a starting field, a model).

    Raises:
        ArgumentError: one line naming the argument.
    """
    for name, value in given.items():
        if value:
            raise ArgumentError(
                f"{name}: compare on a world with [[robots]] does not take it yet; leave it out"
            )


@E.takes_engine
def compare_team(
    world: World,
    grid: Any,
    robot: Any,
    *,
    trials: int,
    seed: int,
    max_steps: int,
    engine: E.Engine = "auto",
) -> TeamComparison:
    """`apf_robot.runs.compare` on a world with ``[[robots]]``: the grid team's and the
    robot team's ``trials`` trials (run by ``compare``), then one robot team trial from the
    grid team's learned fields.

    Args:
        world: the world, with ``[[robots]]`` (a known map: what
            `apf_robot.runs.refuse_for_compare` refuses is refused before).
        grid: the grid team's run (`apf_robot.runs.GridRun`, ``team`` set).
        robot: the robot team's run (`apf_robot.robot.team_run.TeamRobotRun`).
        trials: learning trials of both runs.
        seed: the seed of all three runs.
        max_steps: a trial's step limit (a robot's cell changes).
        engine: the copy of the robot's kernels (the lidars' ray march).

    Returns:
        The `TeamComparison`.
    """
    from apf_robot.robot.team import run_team_robot
    from apf_robot.robot.team_run import TeamRobotRun

    with E.using(engine, "compare"):
        began = time.perf_counter()
        # robot.world: the world the robot team ran, under compare's noise level
        moved = run_team_robot(
            robot.world, trials=1, seed=seed, learned=grid.team, max_steps=max_steps
        )
        wall = time.perf_counter() - began
    transfer = TeamRobotRun(
        robot.world, seed, robot.parameters, robot.optimal_steps, max_steps, moved, wall
    )
    return TeamComparison(world, seed, grid, robot, transfer, trials)
