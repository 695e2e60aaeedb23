"""The method against its peers on one world: every learner, the same seed, trials and limits.

`run_baselines` runs the water-flow method and each baseline of
`apf_robot.grid.baselines` (plus the random walk and the breadth-first optimum as
reference rows) for ``simulations`` simulations of ``trials`` trials, each trial limited to
``max_steps`` steps, and `learner_row` sums each up as one row of the
``apf-robot baselines`` table and document.

The water-flow row is `run_waterflow` with the same arguments
``run`` and ``table1`` pass it, so for the same seed its simulations are exactly theirs.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.command_worlds import refuse_for_baselines
from apf_robot.grid.baselines import (
    QLearningParams,
    q_learning_parameters,
    run_dstar_lite,
    run_lrta_star,
    run_plain_apf,
    run_q_learning,
    run_random_walk,
)
from apf_robot.grid.belief import Unknown
from apf_robot.grid.runner import BatchResult, run_waterflow, timed
from apf_robot.maze.world import World
from apf_robot.method.model import TabularModel
from apf_robot.outcomes import FAILED, LOCAL_MINIMUM, REACHED, STEP_LIMIT, converged_trial

METHODS = (
    "waterflow",
    "q_learning",
    "lrta_star_manhattan",
    "lrta_star_zero",
    "dstar_lite",
    "plain_apf",
    "random_walk",
    "optimal",
)
STEPS_AT = (10, 45, 100)  # the trials whose median steps each row reports
GRID_OUTCOMES = (REACHED, STEP_LIMIT, LOCAL_MINIMUM, FAILED)


@dataclass(frozen=True, eq=False)
class LearnerRun:
    """One method's batch: ``steps``/``reached``/``stopped``/``failed`` are
    ``(simulations, trials)``.

    ``seconds`` is the wall time of the batch (None for the optimum, which is computed, not
    run); ``decisions`` the number of decisions it made. In a world that changes
    (``[[events]]``), ``phases`` are the run's phases (`apf_robot.grid.changing.Phase`), else
    ``()``.
    """

    method: str
    parameters: dict[str, Any]
    steps: np.ndarray
    reached: np.ndarray
    stopped: np.ndarray
    decisions: int
    seconds: float | None
    failed: np.ndarray | None = None  # entered a failure state (None: never)
    phases: tuple[Any, ...] = ()  # a world with [[events]]: the run's phases
    # a world with [[movers]] (apf_robot.grid.movers_learners), else None: per trial the
    # moves not taken into a covered cell and the contacts, (simulations, trials)
    mover_waits: np.ndarray | None = None
    mover_contacts: np.ndarray | None = None

    def with_phases(self, plan: list[Any]) -> LearnerRun:
        """This run with the phases of the world it ran across."""
        return dataclasses.replace(self, phases=tuple(plan))

    @classmethod
    def of(cls, method: str, parameters: dict, result: BatchResult, seconds: float):
        stopped = result.stopped if result.stopped is not None else np.zeros_like(result.reached)
        return cls(
            method,
            parameters,
            result.steps,
            result.reached,
            stopped,
            result.decisions,
            seconds,
            result.failed,
            mover_waits=result.mover_waits,
            mover_contacts=result.mover_contacts,
        )


@E.takes_engine
def run_baselines(
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    seed: int,
    max_steps: int,
    fill_speed: float,
    optimal: int | None,
    field_parameters: dict[str, Any] | None = None,
    q_params: QLearningParams | None = None,
    progress: Callable[[int], None] | None = None,
    engine: E.Engine = "auto",
    unknown: Unknown | None = None,
    believed: TabularModel | None = None,
    world: World | None = None,
) -> list[LearnerRun]:
    """Every method of `METHODS` on ``model``, in that order.

    ``world``, when given, is the world ``model`` was built from; a world with
    ``[[events]]`` is run across its events (`apf_robot.grid.changing_learners`: each
    learner keeps its memory, each run's ``phases`` set; ``optimal``, ``unknown`` and
    ``believed`` are then not read: the optimum row takes each phase's own, and the map's
    knowledge is the world's ``[knowledge]``).
    A world with ``[[movers]]`` runs every learner among them
    (`apf_robot.grid.movers_learners`: each decides as without movers and waits when its
    move enters a covered cell; each run's ``mover_waits`` and ``mover_contacts`` set; the
    optimum row the breadth-first optimum without movers). A world with ``[[robots]]`` is
    refused (`WorldError`): the baselines are single agents.

    In a world the agent does not know (``unknown``, `apf_robot.grid.belief.unknown_run`,
    with ``believed`` the free-space model and ``field`` its field): the method senses and
    updates its field locally; LRTA* computes its heuristic on ``believed`` (it decides from
    its neighbours, which it always senses); Q-learning and the random walk never read the
    map, so they run as in a known world; plain descent is left out (a field fixed before
    the first step is what it is, and its local minima would be those of a map it does not
    have; docs/unknown-worlds.md). D* Lite plans on the free-space model and repairs as it
    senses (`apf_robot.grid.baselines.run_dstar_lite`); with the map known it plans once.

    ``field`` ``(n_states,)`` is the untouched potential the water-flow method starts from
    and plain descent walks on; ``field_parameters`` (``rho0``, ``quadratic_radius``) are
    what it was built with, for the documents. ``progress`` is told of finished trials
    (``6 * simulations * trials`` in all, 5 in an unknown world; the optimum runs nothing).
    ``engine`` chooses the kernels' copy for every learner (`apf_robot.engine`).

    Raises:
        ArgumentError: ``simulations``, ``trials``, ``seed`` or ``max_steps`` out of
            `apf_robot.params.COUNTS`' range, or ``fill_speed`` out of ``[planner]
            fill_speed``'s, before any work (the kernels would run 0 trials, or a negative
            ``v``, silently).
        WorldError: what ``baselines`` does not run (`refuse_for_baselines`).
    """
    _check_arguments(simulations, trials, seed, max_steps, fill_speed)
    if world is not None:
        refuse_for_baselines(world)
    if world is not None and world.events:
        from apf_robot.grid.changing_learners import phase_optima, run_changing_learners

        done, plan = run_changing_learners(
            world, model, field, simulations=simulations, trials=trials, seed=seed,
            max_steps=max_steps, fill_speed=fill_speed, field_parameters=field_parameters,
            q_params=q_params, progress=progress, engine=engine,
        )  # fmt: skip
        runs = [LearnerRun.of(*d) for d in done]
        steps, reached = phase_optima(plan, simulations, trials)
        runs.append(
            LearnerRun(
                "optimal",
                {"search": "breadth-first"},
                steps,
                reached,
                np.zeros_like(reached),
                0,
                None,
            )  # fmt: skip
        )
        return [r.with_phases(plan) for r in runs]
    if world is not None and world.movers:
        from apf_robot.grid.movers_learners import run_learners_among_movers

        done_m = run_learners_among_movers(
            world, model, field, simulations=simulations, trials=trials, seed=seed,
            max_steps=max_steps, fill_speed=fill_speed, field_parameters=field_parameters,
            q_params=q_params, progress=progress, engine=engine,
        )  # fmt: skip
        runs = [LearnerRun.of(*d) for d in done_m]
        shape = (simulations, trials)
        runs.append(
            LearnerRun(
                "optimal",
                {"search": "breadth-first", "movers": "left out"},
                np.full(shape, optimal or 0, dtype=np.int64),
                np.full(shape, optimal is not None),
                np.zeros(shape, dtype=bool),
                0,
                None,
            )  # fmt: skip
        )
        return runs
    fp = dict(field_parameters or {})
    q_params = q_params or QLearningParams()
    common: dict[str, Any] = dict(
        simulations=simulations, trials=trials, max_steps=max_steps, seed=seed, engine=engine
    )
    runs = []
    res, sec = timed(
        run_waterflow, model, field, fill_speed=fill_speed, progress=progress, unknown=unknown,
        **common,
    )  # fmt: skip
    runs.append(
        LearnerRun.of(
            "waterflow", {**fp, "fill_speed": fill_speed, "max_steps": max_steps}, res, sec
        )
    )
    res, sec = timed(run_q_learning, model, params=q_params, progress=progress, **common)
    runs.append(
        LearnerRun.of(
            "q_learning", {**q_learning_parameters(q_params), "max_steps": max_steps}, res, sec
        )
    )
    for heuristic in ("manhattan", "zero"):
        res, sec = timed(
            run_lrta_star, model, heuristic=heuristic, progress=progress,
            heuristic_model=believed if unknown is not None else None, **common,
        )  # fmt: skip
        params = {"heuristic": heuristic, "cost": 1, "max_steps": max_steps}
        runs.append(LearnerRun.of(f"lrta_star_{heuristic}", params, res, sec))
    res, sec = timed(run_dstar_lite, model, unknown=unknown, progress=progress, **common)
    params = {"cost": 1, "heuristic": "manhattan", "ties": "action order", "max_steps": max_steps}
    runs.append(LearnerRun.of("dstar_lite", params, res, sec))
    if unknown is None:
        res, sec = timed(run_plain_apf, model, field, progress=progress, **common)
        runs.append(LearnerRun.of("plain_apf", {**fp, "max_steps": max_steps}, res, sec))
    # the random walk's own trials are independent; it is run for every trial all the same
    res, sec = timed(run_random_walk, model, progress=progress, **common)
    runs.append(LearnerRun.of("random_walk", {"max_steps": max_steps}, res, sec))
    # the breadth-first optimum as if a learner took it every trial (no goal: 0 steps, missed)
    shape = (simulations, trials)
    runs.append(
        LearnerRun(
            "optimal",
            {"search": "breadth-first"},
            np.full(shape, optimal or 0, dtype=np.int64),
            np.full(shape, optimal is not None),
            np.zeros(shape, dtype=bool),
            0,
            None,
        )
    )
    return runs


def _check_arguments(
    simulations: int, trials: int, seed: int, max_steps: int, fill_speed: float
) -> None:
    """`run_baselines`' numbers checked as every entry point checks them (the command
    line's words for the same mistake)."""
    from apf_robot import params as P
    from apf_robot.errors import ArgumentError

    counts = (("simulations", simulations), ("trials", trials), ("seed", seed))
    for name, value in (*counts, ("max_steps", max_steps)):
        P.count(name, value)
    try:
        P.check("planner", "fill_speed", fill_speed)
    except ValueError as e:  # params' one-line rule, as the keyword's
        raise ArgumentError(f"fill_speed={fill_speed!r}: {e}") from None


def settled_trials(run: LearnerRun, optimal: int | None) -> list[int | None]:
    """Each simulation's settling trial (`converged_trial`). Among movers a trial's moves
    are scored, its waits left out (``steps - mover_waits``): a trial that took the optimal
    route is optimal, whatever time the movers cost it (a wait is no move of the route)."""
    steps = run.steps if run.mover_waits is None else run.steps - run.mover_waits
    return [converged_trial(steps[i], run.reached[i], optimal) for i in range(len(steps))]


def median_settled_trial(settled: list[int | None]) -> int | None:
    """The median simulation's settling trial: the first trial by which at least half of the
    simulations have settled (with ``never`` counted as later than any trial), or None."""
    k = math.ceil(len(settled) / 2)
    done = sorted(t for t in settled if t is not None)
    return done[k - 1] if len(done) >= k else None


def learner_row(run: LearnerRun, optimal: int | None) -> dict[str, Any]:
    """One entry of the document's ``methods`` list (see the ``baselines`` command)."""
    settled = settled_trials(run, optimal)
    trials = run.steps.shape[1]
    failed = run.failed if run.failed is not None else np.zeros_like(run.reached)
    counts = {
        REACHED: int(run.reached.sum()),
        STEP_LIMIT: int((~run.reached & ~run.stopped & ~failed).sum()),
        LOCAL_MINIMUM: int(run.stopped.sum()),
        FAILED: int(failed.sum()),
    }
    return {
        "method": run.method,
        "parameters": run.parameters,
        "first_trial_steps": float(np.median(run.steps[:, 0])),
        "settled_trial": median_settled_trial(settled),
        "settled_share": sum(t is not None for t in settled) / len(settled),
        "steps_at": {
            str(t): float(np.median(run.steps[:, t - 1])) if t <= trials else None for t in STEPS_AT
        },
        "outcomes": counts,
        "decisions_per_s": (run.decisions / run.seconds if run.seconds and run.decisions else None),
        **({"phases": phase_rows(run)} if run.phases else {}),
        **(mover_counts(run) if run.mover_contacts is not None else {}),
    }


def mover_counts(run: LearnerRun) -> dict[str, Any]:
    """A row's counts among movers (`apf_robot.grid.movers_learners`): ``mover_contacts``
    and ``mover_waits``, each ``{"total", "per_trial"}`` with ``per_trial`` the counts of
    every trial, one list per simulation."""
    assert run.mover_contacts is not None and run.mover_waits is not None
    return {
        name: {"total": int(a.sum()), "per_trial": a.astype(int).tolist()}
        for name, a in (("mover_contacts", run.mover_contacts), ("mover_waits", run.mover_waits))
    }


def phase_rows(run: LearnerRun) -> list[dict[str, Any]]:
    """What ``run`` did in each phase that holds trials, against that phase's own optimum:
    its ``first_trial`` and ``trials``, its breadth-first ``optimal_steps`` (None: the goal
    cannot be reached then), the median ``first_trial_steps`` of the phase's first trial,
    its ``outcomes`` and the median simulation's ``settled_trial`` (the run's trial number
    from which every trial of the phase takes the phase's optimum; None when fewer than half
    do, or the goal cannot be reached)."""
    failed = run.failed if run.failed is not None else np.zeros_like(run.reached)
    out = []
    for ph in run.phases:
        if ph.trials == 0:
            continue
        span = slice(ph.first_trial - 1, ph.first_trial - 1 + ph.trials)
        steps, reached = run.steps[:, span], run.reached[:, span]
        stopped, fail = run.stopped[:, span], failed[:, span]
        settled = []
        for i in range(len(steps)):
            t = converged_trial(steps[i], reached[i], ph.optimal_steps)
            settled.append(None if t is None else t + ph.first_trial - 1)
        counts = {
            REACHED: int(reached.sum()),
            STEP_LIMIT: int((~reached & ~stopped & ~fail).sum()),
            LOCAL_MINIMUM: int(stopped.sum()),
            FAILED: int(fail.sum()),
        }
        assert tuple(counts) == GRID_OUTCOMES
        out.append(
            {
                "first_trial": ph.first_trial,
                "trials": ph.trials,
                "optimal_steps": ph.optimal_steps,
                "first_trial_steps": float(np.median(steps[:, 0])),
                "settled_trial": median_settled_trial(settled),
                "outcomes": counts,
            }
        )
    return out


def baselines_document(
    world: str,
    seed: int,
    simulations: int,
    trials: int,
    optimal: int | None,
    rows: list[dict],
    knowledge: dict[str, Any] | None = None,
    events: list[dict[str, Any]] | None = None,
) -> dict[str, Any]:
    """The ``apf-robot baselines --out`` document; ``knowledge`` is the run's
    ``[knowledge]`` (``{"map": "known"}`` when not given); ``events``, in a world that
    changes, its events as ``run`` lists them (`apf_robot.grid.changing.events_summary`:
    ``optimal_steps`` is then the last version's)."""
    from apf_robot._version import __version__

    return {
        "world": world,
        "seed": seed,
        "apf_robot_version": __version__,
        "simulations": simulations,
        "trials": trials,
        "optimal_steps": optimal,
        "knowledge": knowledge or {"map": "known"},
        "methods": rows,
        **({"events": events} if events is not None else {}),
    }
