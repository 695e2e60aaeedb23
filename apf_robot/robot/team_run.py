"""A robot team's run as ``run --mode continuous`` returns and writes it (issue 26 item 4,
docs/teams.md): `apf_robot.runs.run_robot` hands a world with ``[[robots]]`` here.

The document keeps a robot run's fields, which describe the map's own robot (``trials``,
``converged_trial``), and adds ``robots`` (one entry per robot: ``name``, ``start``,
``goal``, ``trials``) and ``team`` (per trial), as the grid team's document does
(`apf_robot.grid.team.TeamTrials.to_dict`).

What the robot team does not model is refused before any work (`refuse_robot_team`):
localisation from the lidar (the particle filter), an unknown map, lava.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from apf_robot.errors import WorldError
from apf_robot.files.results import header
from apf_robot.maze.world import World
from apf_robot.method.potentials import Potentials
from apf_robot.outcomes import REACHED, STEP_LIMIT, STUCK, TIME_LIMIT, converged_trial
from apf_robot.robot.team import TeamRobotTrials, refuse_robot_team


@dataclass(frozen=True, eq=False)
class TeamRobotRun:
    """A robot team's run (``run --mode continuous`` on a world with ``[[robots]]``).

    Attributes:
        world: the world as run.
        seed: the run's seed.
        parameters: what the document records (as `apf_robot.runs.RobotRun`'s).
        optimal_steps: the map's own robot's breadth-first optimum, or None.
        max_steps: the cell changes of one robot after which a trial ends.
        team: the `apf_robot.robot.team.TeamRobotTrials`.
        wall_time_s: the run's wall-clock seconds.
    """

    world: World
    seed: int
    parameters: dict[str, Any]
    optimal_steps: int | None
    max_steps: int
    team: TeamRobotTrials
    wall_time_s: float

    @property
    def potentials(self) -> Potentials:
        """The map's own robot's learned field (its memory array), ``(n_states,)``."""
        return self.team.counts.potentials(0)

    def _outcome(self, i: int, t: int) -> str:
        c = self.team.counts
        if c.reached[i, t]:
            return REACHED
        if self.team.stuck.size and self.team.stuck[i, t]:
            return STUCK
        return STEP_LIMIT if self.team.moves[:, t].max() >= self.max_steps else TIME_LIMIT

    def robot_trials(self, i: int) -> list[dict[str, Any]]:
        """Robot ``i``'s trial records: ``trial``, ``steps`` (its cell changes, as a lone
        robot's steps are), ``decisions`` (these and every decision to wait: a waiting robot
        decides again each control tick), ``outcome``, ``sim_time_s`` (until it reached
        its goal, else the trial's), ``collisions`` (new contacts with a wall or the door),
        ``raised``, ``waits``, ``recoveries`` (the recovery ladder's phases it ran),
        ``pushes``, ``localization_failures``, ``deviations`` (reported cells it was not
        sent to), ``localization_error_mean_m`` and ``localization_error_max_m`` (the
        position it acted on against its true one, m, as a lone robot's). ``outcome`` is
        ``stuck`` when its recovery budget was spent."""
        c, r = self.team.counts, self.team
        return [
            {
                "trial": t + 1,
                "steps": int(r.moves[i, t]),
                "decisions": int(c.steps[i, t]),
                "outcome": self._outcome(i, t),
                "sim_time_s": round(float(r.time_s[i, t]), 4),
                "collisions": int(r.wall_contacts[i, t]),
                "raised": int(c.raised[i, t]),
                "waits": int(c.waits[i, t]),
                "recoveries": int(r.recoveries[i, t]),
                "pushes": int(r.pushes[i, t]),
                "localization_failures": int(r.localization_failures[i, t]),
                "deviations": int(r.deviations[i, t]),
                "localization_error_mean_m": round(float(r.localization_error_mean_m[i, t]), 6),
                "localization_error_max_m": round(float(r.localization_error_max_m[i, t]), 6),
            }
            for t in range(r.makespan_s.size)
        ]

    def to_dict(self) -> dict[str, Any]:
        """The ``run --mode continuous --out`` document of a team."""
        c, r = self.team.counts, self.team
        doc = header(self.world.name, self.world.source, "continuous", self.seed, self.parameters)
        doc["optimal_steps"] = self.optimal_steps
        doc["trials"] = self.robot_trials(0)
        doc["converged_trial"] = converged_trial(r.moves[0], c.reached[0], self.optimal_steps)
        doc["decisions"] = int(c.steps.sum())
        doc["wall_time_s"] = round(self.wall_time_s, 4)
        simulated = float(r.makespan_s.sum())
        doc["real_time_factor"] = round(simulated / max(self.wall_time_s, 1e-9), 1)
        doc["robots"] = [
            {"name": b.name, "start": list(b.start), "goal": list(b.goal),
             "trials": self.robot_trials(i)}
            for i, b in enumerate(c.robots)
        ]  # fmt: skip
        doc["team"] = [
            {
                "trial": t + 1,
                "all_reached": bool(c.reached[:, t].all()),
                "makespan_s": round(float(r.makespan_s[t]), 4),
                "robot_contacts": int(r.robot_contacts[t]),
                "wall_contacts": int(r.wall_contacts[:, t].sum()),
                "deadlocks": int(c.deadlocks[t]),
                "unresolved_deadlocks": int(c.unresolved[t]),
                "orca_changes": int(r.orca_changes[t]),
                "recoveries": int(r.recoveries[:, t].sum()),
                "speed_clips": int(r.speed_clips[t]),
            }
            for t in range(r.makespan_s.size)
        ]
        return doc


def run_robot_team(
    world: World,
    *,
    trials: int,
    seed: int,
    max_steps: int,
    parameters: dict[str, Any],
    optimal_steps: int | None,
    given: dict[str, bool],
    record_poses: bool = False,
    progress: Callable[[int], None] | None = None,
    partial: list[Any] | None = None,
) -> TeamRobotRun:
    """The robot team's run of `apf_robot.runs.run_robot`.

    Args:
        world: the world, overrides applied, with ``[[robots]]``.
        trials: trials.
        seed: the run's seed.
        max_steps: a trial ends once one robot has changed cells this many times.
        parameters: the document's parameters.
        optimal_steps: the map's own robot's optimum.
        given: the arguments of `apf_robot.runs.run_robot` a team does not take, by name,
            True when given.
        record_poses: keep every robot's poses (for a recording).
        progress: called with 1 after each trial.
        partial: as `apf_robot.robot.team.run_team_robot`'s.

    Raises:
        WorldError: what `refuse_robot_team` refuses, or an argument a team does not take.
    """
    from apf_robot.robot.team import run_team_robot

    refuse_robot_team(world)
    for name, value in given.items():
        if value:
            raise WorldError(
                f"{world.source}: a world with [[robots]] on the robot does not take {name} "
                "yet; leave it out"
            )
    began = time.perf_counter()
    team = run_team_robot(
        world, trials=trials, seed=seed, max_steps=max_steps, record_poses=record_poses,
        progress=progress, partial=partial,
    )  # fmt: skip
    wall = time.perf_counter() - began
    return TeamRobotRun(world, seed, parameters, optimal_steps, max_steps, team, wall)
