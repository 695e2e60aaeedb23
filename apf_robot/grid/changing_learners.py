"""Every learner of the baselines table across a world's ``at_trial`` events (issue 26,
docs/changing-worlds.md#the-commands-and-changing-worlds).

`run_changing_learners` is what `apf_robot.grid.compare_learners.run_baselines` runs in a
world with ``[[events]]``: the trials are cut into the world's phases
(`apf_robot.grid.changing.phases`) and each learner moves, phase by phase, in the version of
the world its trial runs in, keeping what it learned, on its own stream of random numbers
continued across the phases (`apf_robot.grid.changing.Continued`):

- **the method** (``waterflow``): `apf_robot.grid.changing.run_changing`, its raised
  potentials carried (map known) or the changed cells sensed again (map unknown), exactly
  ``run``'s grid run;
- **Q-learning**: its Q table kept; it never reads the map, so it learns of a change by
  bumping into it (or by no longer bumping), map known or unknown alike;
- **LRTA\\***: its learned ``h`` kept (`apf_robot.grid.changing.run_changing_lrta`); it
  decides from its neighbours, which it always senses, so it moves by the new world's at
  once, map known or unknown (unknown: its initial ``h`` on the free-space model, as
  ``baselines --map unknown`` computes it);
- **D\\* Lite**: map unknown, `apf_robot.grid.changing.run_changing_dstar` (its map and
  search kept, the changed cells sensed anew); map known, it is told at the event and plans
  afresh on the new map (`dstar_known_across`): with the whole map known, the map is all
  its memory holds, and a repaired search and a new one find paths of the same length;
- **plain descent** (map known only, as without events): its fixed field is the untouched
  field of the world its trial runs in (it is told, as the method is);
- **the random walk**: on each version of the world;
- **the optimum**: each trial the breadth-first optimum of its own phase (no goal: 0 steps,
  not reached).

A learner's row then counts its settled trial against the optimum of the last version of
the world (the one the run ends in, as ``run`` does), and
`apf_robot.grid.compare_learners.phase_rows` adds what it did in each phase against that
phase's own optimum.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.grid.baselines import (
    QLearningParams,
    blocked_reward,
    dstar_arguments,
    dstar_memory,
    dstar_tables,
    plain_descent_arguments,
    q_learning_parameters,
    random_walk_arguments,
)
from apf_robot.grid.belief import believed_model, border, is_unknown
from apf_robot.grid.changing import (
    Continued,
    Phase,
    _merge,  # the phases' results joined as one run's: the one home of that rule
    phases,
    run_changing,
    run_changing_dstar,
    run_changing_lrta,
)
from apf_robot.grid.runner import BatchResult, Tables, run_batch, step_limits, timed
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel

Progress = Callable[[int], None] | None
RunPhase = Callable[[Phase, list[Continued]], BatchResult]


def across_phases(
    plan: list[Phase],
    simulations: int,
    seed: int,
    purpose: int,
    run_phase: RunPhase,
    stops: bool = False,
) -> BatchResult:
    """A learner's phases, each on the streams the phase before left: a decision takes one
    number (and plain descent's stop at a local minimum, which is no step, takes one too:
    ``stops``), so a phase hands the next exactly the numbers it did not use.

    Args:
        plan: the run's phases (`apf_robot.grid.changing.phases`).
        simulations: independent simulations.
        seed: the run's seed.
        purpose: the learner's stream (`apf_robot.method.seeding`).
        run_phase: runs one phase's batch on the continued streams.
        stops: the learner's stops use numbers too (plain descent).

    Returns:
        The whole run as one `BatchResult`.
    """
    rngs = [Continued(g) for g in seeding.streams(seed, simulations, purpose)]
    parts: list[BatchResult] = []
    for ph in plan:
        if ph.trials == 0:
            continue
        res = run_phase(ph, rngs)
        used = res.steps.sum(axis=1)
        if stops and res.stopped is not None:
            used = used + res.stopped.sum(axis=1)
        for g, k in zip(rngs, used, strict=True):
            g.end_phase(int(k))
        parts.append(res)
    return _merge(parts)


@E.takes_engine
def q_learning_across(
    plan: list[Phase],
    *,
    simulations: int,
    max_steps: int,
    seed: int,
    params: QLearningParams,
    progress: Progress = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """Q-learning (`apf_robot.grid.baselines.run_q_learning`) across the phases, its Q table
    kept: each phase moves it and rewards it by its own world's moves (a newly blocked move
    earns the obstacle reward and leaves the agent in place)."""
    first = plan[0].model
    n, n_a = first.n_states, first.n_actions
    q0 = float(max(first.reward.max(), 0.0)) if params.optimistic else 0.0
    q = np.full((simulations, n * n_a), q0)

    def run_phase(ph: Phase, rngs: list[Continued]) -> BatchResult:
        model = ph.model
        cont = np.where(model.ends != 0, 0.0, params.gamma)
        r_blocked = blocked_reward(model)
        reward_of = np.where(model.blocked, r_blocked, model.reward[model.next_state]).reshape(-1)
        limits = step_limits(ph.trials, max_steps)
        before = (
            np.ascontiguousarray(model.next_state).reshape(-1),
            np.ascontiguousarray(model.blocked).reshape(-1),
            model.ends, q, reward_of, cont, n_a, int(model.start), limits,
            float(params.alpha), float(params.epsilon), len(limits) + 1,  # no greedy trial
        )  # fmt: skip
        return run_batch(
            model, Tables("q_many", before, scratch=n_a), simulations=simulations,
            limits=limits, rngs=rngs, progress=progress, engine=engine,
        )  # fmt: skip

    return across_phases(plan, simulations, seed, seeding.Q_LEARNING, run_phase)


@E.takes_engine
def plain_apf_across(
    plan: list[Phase],
    field: np.ndarray,
    *,
    simulations: int,
    max_steps: int,
    seed: int,
    rho0: float,
    quadratic_radius: float,
    progress: Progress = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """Plain descent (`apf_robot.grid.baselines.run_plain_apf`) across the phases: ``field``
    in the first, then the untouched field (eqs. 5-7, ``rho0`` and ``quadratic_radius`` in
    cells) of each phase's world: it is told of the change, as the method with its map
    known is."""

    def run_phase(ph: Phase, rngs: list[Continued]) -> BatchResult:
        model = ph.model
        u = field if ph.first_trial == 1 else potential(model, rho0, quadratic_radius)
        limits = step_limits(ph.trials, max_steps)
        before = plain_descent_arguments(model, u, limits)
        return run_batch(
            model, Tables("plain_descent_many", before), stops=True, simulations=simulations,
            limits=limits, rngs=rngs, progress=progress, engine=engine,
        )  # fmt: skip

    return across_phases(plan, simulations, seed, seeding.PLANNER, run_phase, stops=True)


@E.takes_engine
def random_walk_across(
    plan: list[Phase],
    *,
    simulations: int,
    max_steps: int,
    seed: int,
    progress: Progress = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """The random walk (`apf_robot.grid.baselines.run_random_walk`) in each phase's world."""

    def run_phase(ph: Phase, rngs: list[Continued]) -> BatchResult:
        model = ph.model
        limits = step_limits(ph.trials, max_steps)
        before = random_walk_arguments(model, limits)
        return run_batch(
            model, Tables("random_walk_many", before), simulations=simulations, limits=limits,
            rngs=rngs, progress=progress, engine=engine,
        )  # fmt: skip

    return across_phases(plan, simulations, seed, seeding.RANDOM_WALK, run_phase)


@E.takes_engine
def dstar_known_across(
    plan: list[Phase],
    *,
    simulations: int,
    max_steps: int,
    seed: int,
    progress: Progress = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """D* Lite with the map known (`apf_robot.grid.baselines.run_dstar_lite` without
    ``unknown``) across the phases: told at each event, it starts a new search on the new
    map (a memory of the whole map known, `apf_robot.grid.baselines.dstar_memory`)."""

    def run_phase(ph: Phase, rngs: list[Continued]) -> BatchResult:
        model = ph.model
        t = dstar_tables(model)
        memory = dstar_memory(model, t, np.ones(t.opaque.shape, dtype=bool), simulations)
        limits = step_limits(ph.trials, max_steps)
        before = dstar_arguments(model, t, t.opaque, 1, limits, memory)
        return run_batch(
            model, Tables("dstar_many", before), simulations=simulations, limits=limits,
            rngs=rngs, progress=progress, engine=engine,
        )  # fmt: skip

    return across_phases(plan, simulations, seed, seeding.DSTAR_LITE, run_phase)


@E.takes_engine
def run_changing_learners(
    world: World,
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    seed: int,
    max_steps: int,
    fill_speed: float,
    field_parameters: dict[str, Any] | None = None,
    q_params: QLearningParams | None = None,
    progress: Progress = None,
    engine: E.Engine = "auto",
) -> tuple[list[tuple[str, dict[str, Any], BatchResult, float]], list[Phase]]:
    """Every learner of `apf_robot.grid.compare_learners.METHODS` but the optimum across
    ``world``'s events (the module docstring), in that order; plain descent is left out on a
    map the agent does not know, as without events.

    Args:
        world: the world as drawn, with its ``[[events]]`` (``[knowledge] map`` applied).
        model: its model (`apf_robot.maze.model.maze_model`).
        field: the method's starting field ``(n_states,)``: the world's own, or the believed
            one on an unknown map.
        simulations: independent simulations per learner.
        trials: trials per simulation.
        seed: the run's seed.
        max_steps: each trial's step limit.
        fill_speed: ``v`` of eq. 8.
        field_parameters: ``rho0`` and ``quadratic_radius`` (cells), for the documents and
            plain descent's later fields; the world's ``[field]`` by default.
        q_params: Q-learning's parameters (`QLearningParams` by default).
        progress: told of finished trials.
        engine: the kernels' copy.

    Returns:
        ``(runs, phases)``: per learner ``(method, parameters, result, seconds)`` (the
        optimum row is `phase_optima`'s; `apf_robot.grid.compare_learners.run_baselines`
        makes the rows) and the run's phases.
    """
    f = world.table("field")
    fp = dict(field_parameters or {"rho0": f.rho0, "quadratic_radius": f.quadratic_radius})
    q_params = q_params or QLearningParams()
    unknown = is_unknown(world)
    plan = phases(world, trials, model)
    plan[0] = Phase(1, plan[0].trials, world, model, ())
    common: dict[str, Any] = dict(
        simulations=simulations, max_steps=max_steps, seed=seed, progress=progress, engine=engine
    )
    runs: list[tuple[str, dict[str, Any], BatchResult, float]] = []

    def add(method: str, parameters: dict[str, Any], res: BatchResult, sec: float) -> None:
        runs.append((method, parameters, res, sec))

    (res, _), sec = timed(
        run_changing, world, model, field, trials=trials, fill_speed=fill_speed,
        unknown=unknown, **common,
    )  # fmt: skip
    add("waterflow", {**fp, "fill_speed": fill_speed, "max_steps": max_steps}, res, sec)
    res, sec = timed(q_learning_across, plan, params=q_params, **common)
    add("q_learning", {**q_learning_parameters(q_params), "max_steps": max_steps}, res, sec)
    guess = believed_model(world, border(world.shape)) if unknown else None
    for heuristic in ("manhattan", "zero"):
        (res, _), sec = timed(
            run_changing_lrta, world, trials=trials, heuristic=heuristic,
            heuristic_model=guess, **common,
        )  # fmt: skip
        params = {"heuristic": heuristic, "cost": 1, "max_steps": max_steps}
        add(f"lrta_star_{heuristic}", params, res, sec)
    if unknown:
        (res, _), sec = timed(run_changing_dstar, world, trials=trials, **common)
    else:
        res, sec = timed(dstar_known_across, plan, **common)
    params = {"cost": 1, "heuristic": "manhattan", "ties": "action order", "max_steps": max_steps}
    add("dstar_lite", params, res, sec)
    if not unknown:
        res, sec = timed(
            plain_apf_across, plan, np.asarray(field, dtype=float), rho0=float(fp["rho0"]),
            quadratic_radius=float(fp["quadratic_radius"]), **common,
        )  # fmt: skip
        add("plain_apf", {**fp, "max_steps": max_steps}, res, sec)
    res, sec = timed(random_walk_across, plan, **common)
    add("random_walk", {"max_steps": max_steps}, res, sec)
    return runs, plan


def phase_optima(plan: list[Phase], simulations: int, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """The optimum row across the phases: ``(steps, reached)``, ``(simulations, trials)``,
    each trial the breadth-first optimum of its own phase (no goal: 0 steps, not reached),
    as if a learner took it every trial."""
    steps = np.zeros((simulations, trials), dtype=np.int64)
    reached = np.zeros((simulations, trials), dtype=bool)
    for ph in plan:
        span = slice(ph.first_trial - 1, ph.first_trial - 1 + ph.trials)
        steps[:, span] = ph.optimal_steps or 0
        reached[:, span] = ph.optimal_steps is not None
    return steps, reached
