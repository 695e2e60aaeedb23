"""The noise study: what an imperfect robot does to the method, level by level.

For each noise level and each of ``simulations`` simulations (seeded as everywhere else, so
simulation ``i`` has the same planner stream on the grid and on the robot):

- **learning**: the robot learns from the untouched field for ``trials`` trials;
- **transfer**: the field learned on the grid by simulation ``i`` in ``trials`` trials (the
  same seed, as ``compare`` does) is driven by the robot for ``transfer_trials`` trials.

Each robot run is compared, decision by decision, with the grid agent doing the same thing
with the same seed (learning from scratch; driving the same grid-learned field), so the
study reports how far noise makes the robot's decisions part from the grid's.

Simulations run in parallel processes (``workers``); every task is a pure function of its
inputs, so the results do not depend on the number of workers.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.files.results import header
from apf_robot.grid.belief import is_unknown, unknown_run
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.world import World
from apf_robot.method.potentials import Potentials
from apf_robot.outcomes import OUTCOMES, REACHED
from apf_robot.robot.trial import MAXIMA, robot_counts
from apf_robot.runs import decision_agreement, knowledge_parameters, prepare, refuse_for_mode

LEVELS = tuple(P.NOISE_LEVELS)
WITHIN = 0.10  # "within 10 % of the optimum"


def _robot_task(
    world: World,
    field: Potentials | np.ndarray,
    noise: P.NoiseParams,
    trials: int,
    seed: int,
    simulation: int,
    max_steps: int,
    known: np.ndarray | None = None,
) -> list:
    """One robot simulation; the trials without their poses (kept small for the pipe).
    ``known``: on an unknown map, the cells known at the start (the grid's learned map for a
    transfer; None: the border)."""
    from apf_robot.robot.loop import run_continuous

    run = run_continuous(
        world,
        field,
        trials=trials,
        max_steps=max_steps,
        seed=seed,
        simulation=simulation,
        noise=noise,
        known=known,
    )
    return run.trials


@dataclass(frozen=True)
class _Task:
    level: str
    kind: str  # "learning" or "transfer"
    simulation: int


def _summary(
    trials_by_sim: list[list],
    grid_paths: list[list[np.ndarray]],
    space,
    optimal: int | None | np.ndarray,
) -> dict[str, Any]:
    """Per-level figures of one kind of run over its simulations; ``optimal`` is the
    breadth-first optimum, or in a world that changes each trial's ``(trials,)`` (NaN:
    the goal cut off)."""
    steps = np.array([[t.steps for t in trials] for trials in trials_by_sim])
    reached = np.array([[t.outcome == REACHED for t in trials] for trials in trials_by_sim])
    outcomes = [t.outcome for trials in trials_by_sim for t in trials]
    n_trials = steps.size
    counts = robot_counts([t for tr in trials_by_sim for t in tr])
    agree = [
        decision_agreement(grid_paths[i], trials, space) for i, trials in enumerate(trials_by_sim)
    ]
    same = sum(a["same"] for a in agree)
    total = sum(a["decisions_compared"] for a in agree)
    q1, med, q3 = np.percentile(steps, [25, 50, 75], axis=0)
    out: dict[str, Any] = {
        "success_rate": float(reached.mean()),
        "outcomes": {o: outcomes.count(o) for o in OUTCOMES if o in outcomes},
        "steps": {"median": med.tolist(), "q1": q1.tolist(), "q3": q3.tolist()},
        "counts": counts,
        "per_trial": {k: v / n_trials for k, v in counts.items() if k not in MAXIMA},
        "decisions": int(steps.sum()),
        "agreement": {
            "same": same,
            "decisions_compared": total,
            "fraction": same / total if total else 1.0,
        },
    }
    movers = [t.mover_contacts for tr in trials_by_sim for t in tr]
    if movers and movers[0] is not None:  # a world with [[movers]]: the robot's contacts
        out["mover_contacts"] = int(sum(movers))
        out["per_trial"]["mover_contacts"] = sum(movers) / n_trials
    if isinstance(optimal, np.ndarray):  # a world that changes: each trial's own optimum
        opt = np.broadcast_to(optimal, steps.shape)
        extra = (steps - opt)[reached & np.isfinite(opt)]
        out["mean_extra_steps"] = float(extra.mean()) if extra.size else None
        within = med <= (1 + WITHIN) * optimal  # False where the goal was cut off (NaN)
        out["median_within_10pct_first_trial"] = (
            int(np.argmax(within)) + 1 if within.any() else None
        )
        stays = np.flatnonzero(~within)
        out["median_within_10pct_from_trial"] = (
            None if not within[-1] else int(stays[-1]) + 2 if stays.size else 1
        )
    elif optimal is not None:
        hit = steps[reached]
        out["mean_extra_steps"] = float(hit.mean() - optimal) if hit.size else None
        within = med <= (1 + WITHIN) * optimal
        out["median_within_10pct_first_trial"] = (
            int(np.argmax(within)) + 1 if within.any() else None
        )
        stays = np.flatnonzero(~within)
        out["median_within_10pct_from_trial"] = (
            None if not within[-1] else int(stays[-1]) + 2 if stays.size else 1
        )
    return out


@dataclass(frozen=True, eq=False)
class Study:
    """The study's results; `to_dict` is ``study.json``."""

    world: World
    seed: int
    simulations: int
    trials: int
    transfer_trials: int
    max_steps: int
    optimal_steps: int | None
    levels: list[dict[str, Any]]
    grid: dict[str, Any]
    wall_time_s: float
    # a world that changes: its events as run lists them (optimal_steps is the last
    # version's, the learning figures each trial's own phase's), else None
    events: list[dict[str, Any]] | None = None

    def to_dict(self) -> dict[str, Any]:
        doc = header(
            self.world.name,
            self.world.source,
            "study",
            self.seed,
            {
                "max_steps": self.max_steps,
                **{
                    t: dict(self.world.params[t])
                    for t in (
                        "field",
                        "planner",
                        "continuous",
                        "robot",
                        "controller",
                        "recovery",
                        "estimator",
                    )
                },
                **({"lidar": dict(self.world.params["lidar"])} if self.world.has_lidar else {}),
                "knowledge": knowledge_parameters(self.world),
            },
        )
        doc.update(
            simulations=self.simulations,
            trials=self.trials,
            transfer_trials=self.transfer_trials,
            optimal_steps=self.optimal_steps,
            levels=self.levels,
            grid=self.grid,
            wall_time_s=round(self.wall_time_s, 2),
        )
        if self.events is not None:
            doc["events"] = self.events
        return doc


def _worker_ignores_sigint() -> None:
    """Ctrl-C reaches every process of the terminal's group: the workers leave it to the
    main process, which stops them, so no worker prints a traceback. The handlers a forked
    worker inherits for SIGTERM and SIGHUP (the CLI's) are reset, so that stopping a worker
    ends it."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)


def study(
    world: World,
    *,
    levels: tuple[str, ...] = LEVELS,  # names or scaled names ("high*4")
    trials: int = 100,
    simulations: int = 10,
    transfer_trials: int = 50,
    seed: int = 0,
    max_steps: int = P.TRIAL_STEPS,
    workers: int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
) -> Study:
    """Run the study (see the module docstring). ``progress(level, done, total)`` is called
    as each robot simulation finishes (``done`` counts that level's finished tasks)."""
    from apf_robot.command_worlds import refuse_for_study

    refuse_for_study(world)  # teams, at_time_s events, movers a grid run does not take
    refuse_for_mode(world, "continuous")  # the events its robot runs do not apply
    t0 = time.perf_counter()
    model, start, optimal = prepare(world)  # on an unknown map, the believed field
    fill = world.param("planner", "fill_speed")
    # on a map the agent does not know, the grid senses as it goes, and a transfer starts
    # from the map its simulation learned with the field (the robots too)
    unknown = unknown_run(world, model) if is_unknown(world) else None
    # the grid, once for every level: learning from scratch, then transfer of its fields
    plan = None
    if world.events:  # at_trial events (known map: refuse_for_study), as run applies them
        from apf_robot.grid.changing import run_changing

        grid, plan = run_changing(
            world, model, start, simulations=simulations, trials=trials, max_steps=max_steps,
            seed=seed, fill_speed=fill, unknown=False, record_paths=True,
        )  # fmt: skip
    elif world.movers:  # the grid among the movers' covered cells, as run --mode grid
        from apf_robot.grid.movers import run_movers

        grid = run_movers(
            world, model, start, simulations=simulations, trials=trials, max_steps=max_steps,
            seed=seed, fill_speed=fill, record_paths=True,
        )  # fmt: skip
    else:
        grid = run_waterflow(
            model,
            start,
            simulations=simulations,
            trials=trials,
            max_steps=max_steps,
            seed=seed,
            fill_speed=fill,
            record_paths=True,
            unknown=unknown,
        )
    # the transfer drives the learned fields in the version of the world they ended in
    learn_optimal: Any = optimal
    moved_world, moved_model = world, model
    if plan is not None:
        learn_optimal = _trial_optima(plan, trials)
        moved_world, moved_model, optimal = plan[-1].world, plan[-1].model, plan[-1].optimal_steps
    learned_maps = grid.known  # (simulations, rows, cols) on an unknown map, else None
    if world.movers:  # the transfer among the movers too (a known map: check_grid_movers)
        from apf_robot.grid.movers import run_movers

        grid_transfer = run_movers(
            world, model, grid.learned(), simulations=simulations, trials=transfer_trials,
            max_steps=max_steps, seed=seed, fill_speed=fill, record_paths=True,
        )  # fmt: skip
    else:
        grid_transfer = run_waterflow(
            moved_model,
            grid.learned(),  # overflow-free: a field beyond float64 transfers as it is
            simulations=simulations,
            trials=transfer_trials,
            max_steps=max_steps,
            seed=seed,
            fill_speed=fill,
            record_paths=True,
            unknown=unknown,
            known=learned_maps,
        )
    tasks = [
        _Task(level, kind, i)
        for level in levels
        for kind in ("learning", "transfer")
        for i in range(simulations)
    ]
    per_level = {level: 0 for level in levels}
    results: dict[_Task, list] = {}
    workers = max(1, min(workers or os.cpu_count() or 1, len(tasks)))

    def args(task: _Task):
        noise = P.noise_level(task.level)
        if task.kind == "learning":
            return (world, start, noise, trials, seed, task.simulation, max_steps)
        return (
            moved_world,
            grid.learned()[task.simulation],
            noise,
            transfer_trials,
            seed,
            task.simulation,
            max_steps,
            None if learned_maps is None else learned_maps[task.simulation],
        )

    def done(task: _Task, trials_out: list) -> None:
        results[task] = trials_out
        per_level[task.level] += 1
        if progress is not None:
            progress(task.level, per_level[task.level], 2 * simulations)

    if workers == 1:
        for task in tasks:
            done(task, _robot_task(*args(task)))
    else:
        pool = ProcessPoolExecutor(max_workers=workers, initializer=_worker_ignores_sigint)
        try:
            futures = {pool.submit(_robot_task, *args(task)): task for task in tasks}
            for fut in as_completed(futures):
                done(futures[fut], fut.result())
        except BaseException:  # Ctrl-C, SIGTERM, a failed task: stop the workers now
            for proc in list(getattr(pool, "_processes", {}).values()):
                proc.terminate()
            # and wait for the pool's manager thread, which ends once it sees the workers
            # gone (milliseconds): left running, it closes its wake-up pipe while the
            # interpreter's exit hook writes to it, and Python prints "Exception ignored
            # ... OSError: [Errno 9] Bad file descriptor" after our one line (CI, once)
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown()

    out = []
    for level in levels:
        entry: dict[str, Any] = {"level": level, "noise": dataclasses.asdict(P.noise_level(level))}
        for kind, paths, opt in (
            ("learning", _moves(grid), learn_optimal),
            ("transfer", _moves(grid_transfer), optimal),
        ):
            by_sim = [results[_Task(level, kind, i)] for i in range(simulations)]
            entry[kind] = _summary(by_sim, paths, model.space, opt)
        out.append(entry)
    q1, med, q3 = np.percentile(grid.steps, [25, 50, 75], axis=0)
    grid_summary = {
        "learning_steps": {"median": med.tolist(), "q1": q1.tolist(), "q3": q3.tolist()},
        "success_rate": float(grid.reached.mean()),
    }
    if world.movers:  # the grid's waits and contacts among the movers (grid/movers.py)
        grid_summary["movers"] = {
            kind: _mover_counts(res.mover_waits, res.mover_contacts)
            for kind, res in (("learning", grid), ("transfer", grid_transfer))
        }
    events = None
    if plan is not None:
        from apf_robot.grid.changing import events_summary

        events = events_summary(plan)
    return Study(
        world,
        seed,
        simulations,
        trials,
        transfer_trials,
        max_steps,
        optimal,
        out,
        grid_summary,
        time.perf_counter() - t0,
        events,
    )


def _moves(grid: Any) -> list[list[np.ndarray]]:
    """A grid run's recorded paths as the robot's decisions are compared with them: among
    movers without the grid's waits (a move not taken, a decision the robot, which waits in
    its physics, does not make: `apf_robot.compare_worlds.without_waits`, as ``compare``)."""
    paths = grid.recorded_paths()
    if grid.mover_waits is None:
        return paths
    from apf_robot.compare_worlds import without_waits

    return [[without_waits(p) for p in sim] for sim in paths]


def _mover_counts(waits: np.ndarray | None, contacts: np.ndarray | None) -> dict[str, Any]:
    """The grid's ``mover_waits`` and ``mover_contacts`` ``(simulations, trials)``: totals
    and means per trial."""
    assert waits is not None and contacts is not None  # a run among movers sets both
    n = contacts.size
    return {
        "mover_waits": int(waits.sum()),
        "mover_contacts": int(contacts.sum()),
        "mover_waits_per_trial": float(waits.sum() / n),
        "mover_contacts_per_trial": float(contacts.sum() / n),
    }


def _trial_optima(plan: list[Any], trials: int) -> np.ndarray:
    """Each learning trial's breadth-first optimum in a world that changes, ``(trials,)``
    float64: its phase's, NaN where the goal cannot be reached."""
    out = np.full(trials, np.nan)
    for ph in plan:
        if ph.optimal_steps is not None:
            out[ph.first_trial - 1 : ph.first_trial - 1 + ph.trials] = ph.optimal_steps
    return out
