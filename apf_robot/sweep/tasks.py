"""One sweep task, run anywhere: a pure function from a `Task` to its rows.

A task carries its world file's text, not a path, so a worker on another machine needs
only apf-robot installed. Its rows (one per simulation and trial) are the same wherever and
whenever it runs: every random stream derives from the task's seed
([`apf_robot.method.seeding`][apf_robot.method.seeding]).
"""

from __future__ import annotations

from typing import Any

from apf_robot.errors import Fault
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World, parse_world
from apf_robot.robot.trial import FIELDS, KINDS
from apf_robot.sweep.spec import Task

# The columns every sweep table has, in order, with their Arrow types; one column per swept
# parameter (float64, under its table.key name) follows, and ``noise`` (string) when swept.
# The robot's columns are its trial record's (apf_robot.robot.trial), null on grid rows.
_SHARED = ("steps", "outcome", "collisions")
ROBOT = tuple(k for k in FIELDS if k not in _SHARED)
COLUMNS = (
    ("task", "string"),
    ("world", "string"),
    ("mode", "string"),
    ("seed", "int64"),
    ("simulation", "int64"),
    ("trial", "int64"),
    ("steps", "int64"),
    ("outcome", "string"),
    ("converged_trial", "int64"),
    ("collisions", "int64"),
    *((k, KINDS[k]) for k in ROBOT),
)


def task_world(task: Task) -> World:
    """The task's world with its parameter values (and noise level) applied: the level
    replaces the ``[noise]`` table, swept ``noise.*`` keys then override single values
    ([`apf_robot.runs.with_noise`][apf_robot.runs.with_noise])."""
    from apf_robot.runs import with_noise

    world = parse_world(task.world.text, source=task.world.source)
    if world.occupancy is not None and world.occupancy.digest != task.world.map_digest:
        files = ", ".join(world.occupancy.files)
        raise Fault(
            f"{task.world.source}: the map files this worker read ({files}) differ from "
            "the ones the sweep was given; give every worker the same files"
        )
    by_table: dict[str, dict[str, float]] = {}
    for name, value in task.params:
        table, _, key = name.partition(".")
        by_table.setdefault(table, {})[key] = value
    noise_keys = by_table.pop("noise", None)
    if by_table:
        world = world.with_params(**by_table)
    world, _ = with_noise(world, task.noise, noise_keys)
    return world


def run_task(task: Task) -> list[dict[str, Any]]:
    """Run one task; its rows, one per simulation and trial (simulation and trial 1-based).

    ``converged_trial`` is the simulation's first trial from which every trial takes the
    optimal number of steps (None when it never settles), repeated on each of its rows.
    """
    from apf_robot.runs import run_grid, run_robot

    world = task_world(task)
    base = {"task": task.id, "world": task.world.name, "mode": task.mode, "seed": task.seed}
    swept: dict[str, Any] = dict(task.params)
    if task.noise is not None:
        swept["noise"] = task.noise
    rows: list[dict[str, Any]] = []

    def add(sim: int, steps, outcomes, collisions, converged, robot=None) -> None:
        for t, (n, outcome, hits) in enumerate(zip(steps, outcomes, collisions, strict=True)):
            if robot is None:
                extra = dict.fromkeys(ROBOT)
            else:
                record = robot[t].to_dict()
                extra = {k: record[k] for k in ROBOT}
            rows.append(
                {
                    **base,
                    "simulation": sim + 1,
                    "trial": t + 1,
                    "steps": int(n),
                    "outcome": outcome,
                    "converged_trial": converged,
                    "collisions": int(hits),
                    **extra,
                    **swept,
                }
            )

    if task.mode == "grid":
        run = run_grid(
            world,
            trials=task.trials,
            simulations=task.simulations,
            seed=task.seed,
            max_steps=task.max_steps,
        )
        r = run.result
        for sim in range(task.simulations):
            add(sim, r.steps[sim], r.outcomes(sim), r.collisions[sim], run.converged_trial(sim))
    else:
        model = maze_model(world)
        for sim in range(task.simulations):
            robot = run_robot(
                world,
                trials=task.trials,
                seed=task.seed,
                max_steps=task.max_steps,
                simulation=sim,
                model=model,
            )
            trials = robot.trials
            add(
                sim,
                [t.steps for t in trials],
                [t.outcome for t in trials],
                [t.collisions for t in trials],
                robot.converged_trial(),
                trials,
            )
    return rows
