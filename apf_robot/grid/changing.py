"""Grid runs in a world that changes between trials (issue 26, docs/changing-worlds.md).

A world's ``at_trial`` events (`apf_robot.maze.events`) cut its trials into *phases*: the
trials before the first event run in the world as drawn, the trials from an event's trial on
in the world it leaves. Each phase runs the unchanged compiled kernel
([`run_waterflow`][apf_robot.grid.runner.run_waterflow]) on its own world's model, and
hands the next phase its learned field and its streams of random numbers: decision ``k`` of
a simulation takes number ``k`` of its stream whatever the phases (the numbers a phase drew
and did not use are handed to the next, `Continued`), so an event that changes nothing gives
the run without it, bit for bit (tested), and a world without events runs as it always has,
in one call of the kernel.

**The water memory across a change, map known** ([`carry_memory`][apf_robot.grid.changing.
carry_memory]). At the event the field is recomputed for the new world (eqs. 5-7), and the
raise each state learned (its potential minus the old world's untouched field) is kept on top
of the new field:

- a state free before and after keeps its raise: ``U_new + (U_learned - U_old)``, and
  exactly ``U_learned`` where the untouched field did not change (``U_new == U_old``);
- a state that becomes a wall (or any repulsive source) is ``+inf``: its raise is dropped;
- a state that becomes free starts from the new field, unraised (a wall learned nothing);
- a potential beyond ``2^256`` (a nonzero exponent) is kept as it is: the fields are below
  ``1e6``, under ``2^-236`` of it, and float64 would round the sum back to it.

**Map unknown.** The agent is not told: its believed field and known cells go on, the truth
the kernel senses and moves in is the new world's, and every changed cell becomes unknown
again in each simulation's map, so it must be sensed again: a newly blocked cell is
discovered like any wall, a freed cell believed to be a wall is re-sensed as free
(`apf_robot.grid.belief.reveal`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from apf_robot import engine as E
from apf_robot.grid.belief import opaque_cells, unknown_run
from apf_robot.grid.runner import BatchResult, run_waterflow
from apf_robot.maze.events import Event, apply_change, changed_cells, trial_events
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import Potentials, start_potentials
from apf_robot.observer import Observer


@dataclass(frozen=True, eq=False)
class Phase:
    """Trials that run in one version of a changing world.

    Attributes:
        first_trial: its first trial, 1-based.
        trials: how many trials it holds (0 when the next event comes at the same trial
            or the run ends first).
        world: the world in this phase (the events before it applied).
        model: its RL model.
        events: the events applied just before ``first_trial`` (none for the first phase).
    """

    first_trial: int
    trials: int
    world: World
    model: TabularModel
    events: tuple[Event, ...]

    @property
    def optimal_steps(self) -> int | None:
        """The breadth-first optimum in this phase, or None when the goal cannot be
        reached."""
        return self.model.optimal_steps


def phases(world: World, trials: int, model: TabularModel | None = None) -> list[Phase]:
    """The phases of ``trials`` trials in ``world``: the first in the world as drawn, one
    more at each trial (up to ``trials``) an ``at_trial`` event comes before, all of that
    trial's events applied in file order. Events after the last trial are not applied
    (`not_applied`)."""
    first = model if model is not None else maze_model(world)
    out = [Phase(1, 0, world, first, ())]
    for at, events in trial_events(world.events).items():
        if at > trials:
            break
        w = out[-1].world
        for e in events:
            w = apply_change(w, e.change)
        out.append(Phase(at, 0, w, maze_model(w), tuple(events)))
    ends = [p.first_trial for p in out[1:]] + [trials + 1]
    return [
        Phase(p.first_trial, end - p.first_trial, p.world, p.model, p.events)
        for p, end in zip(out, ends, strict=True)
    ]


def not_applied(world: World, trials: int) -> list[Event]:
    """The ``at_trial`` events a run of ``trials`` trials does not reach."""
    return [e for e in world.events if e.trigger.kind == "at_trial" and e.trigger.value > trials]


def carry_memory(pots: Potentials, old: np.ndarray, new: np.ndarray) -> Potentials:
    """The learned potentials after a change of world, the map known (the module docstring).

    Args:
        pots: the learned potentials, ``(simulations, n)``.
        old: the untouched field of the world before, ``(n,)`` float64 (``+inf`` at sources).
        new: the untouched field of the world after, ``(n,)``.

    Returns:
        New ``(simulations, n)`` Potentials; ``pots`` is untouched.
    """
    mant = pots.mantissa.copy()
    expo = pots.exponent.copy()
    fin_old = np.broadcast_to(np.isfinite(old), mant.shape)
    fin_new = np.broadcast_to(np.isfinite(new), mant.shape)
    same = np.broadcast_to(old == new, mant.shape)  # unchanged here: kept exactly
    keep = fin_old & fin_new & (expo == 0) & np.isfinite(mant) & ~same
    moved = np.broadcast_to(new, mant.shape)
    raised = mant - np.broadcast_to(np.where(fin_old, old, 0.0), mant.shape)
    kept = Potentials.from_float(raised[keep] + moved[keep])  # canonical again (>= 2^256)
    mant[keep], expo[keep] = kept.mantissa, kept.exponent
    freed = ~fin_old & fin_new
    mant[freed], expo[freed] = moved[freed], 0
    walled = ~fin_new
    mant[walled], expo[walled] = np.inf, 0
    return Potentials(mant, expo)


class Continued:
    """A simulation's generator whose numbers go on across phases: what one phase drew and
    did not use (the tail of the last block the kernel drew; every earlier block is used
    whole) is served first to the next. It offers the one method the runner calls,
    ``random(size)`` or ``random(out=array)``."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.pending = np.empty(0)
        self.served = 0  # numbers served in this phase
        self.last = np.empty(0)  # the last block served

    def random(self, size: int | None = None, out: np.ndarray | None = None) -> np.ndarray:
        buf = out if out is not None else np.empty(int(size or 0))
        k = min(buf.size, self.pending.size)
        buf[:k] = self.pending[:k]
        self.pending = self.pending[k:]
        if buf.size > k:
            self.rng.random(out=buf[k:])
        self.served += buf.size
        self.last = buf.copy()
        return buf

    def end_phase(self, used: int) -> None:
        """The phase used ``used`` of the numbers served: keep the rest for the next."""
        unused = self.served - used
        assert 0 <= unused <= self.last.size, (unused, self.last.size)
        self.pending = np.concatenate([self.last[self.last.size - unused :], self.pending])
        self.served = 0
        self.last = np.empty(0)


def _merge(parts: list[BatchResult]) -> BatchResult:
    """The phases' results as one run's: per-trial arrays joined along the trials, the
    field and the maps the last phase's."""

    def cat(name: str) -> np.ndarray | None:
        arrays = [getattr(p, name) for p in parts]
        if any(a is None for a in arrays):
            return None
        return np.concatenate(arrays, axis=1)

    last = parts[-1]
    paths = None
    if all(p.paths is not None for p in parts):
        sims = len(parts[0].steps)
        paths = [[t for p in parts for t in p.recorded_paths()[i]] for i in range(sims)]
    steps, reached = cat("steps"), cat("reached")
    collisions, raised = cat("collisions"), cat("raised")
    assert steps is not None and reached is not None
    assert collisions is not None and raised is not None
    return BatchResult(
        steps, reached, collisions, raised, last.potentials, paths,
        sum(p.decisions for p in parts), cat("stopped"), cat("failed"), last.engine,
        cat("discovered"), cat("obstacles_found"), last.known,
    )  # fmt: skip


@E.takes_engine
def run_changing(
    world: World,
    model: TabularModel,
    field: np.ndarray | Potentials,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    fill_speed: float,
    unknown: bool,
    known: np.ndarray | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    engine: E.Engine = "auto",
) -> tuple[BatchResult, list[Phase]]:
    """``simulations`` water-flow simulations of ``trials`` trials in a changing world.

    Args:
        world: the world as drawn, with its ``[[events]]``.
        model: its model (`apf_robot.maze.model.maze_model`).
        field: the starting field ``(n,)`` (the world's own, a loaded one, or with ``unknown``
            the believed one).
        simulations: independent simulations.
        trials: trials per simulation.
        max_steps: each trial's step limit.
        seed: the run's seed (each simulation's planner stream, continued across phases).
        fill_speed: ``v`` of eq. 8.
        unknown: the agent does not know the map (``[knowledge] map = "unknown"``).
        known: with ``unknown``, the cells known at the start, ``(rows, cols)`` bool (the
            border by default).
        record_paths: keep each trial's states.
        progress: told of finished trials.
        observer: told of each decision (one simulation).
        engine: the kernels' copy.

    Returns:
        ``(result, phases)``: the whole run as one `BatchResult` and its `phases`.
    """
    plan = phases(world, trials, model)
    plan[0] = Phase(1, plan[0].trials, world, model, ())
    rngs = [Continued(g) for g in seeding.streams(seed, simulations, seeding.PLANNER)]
    pots = start_potentials(field, simulations, model.n_states)
    maps = None
    if unknown:
        first = unknown_run(world, model, known)
        maps = np.array(np.broadcast_to(first.known, (simulations, *first.known.shape)))
    f = world.table("field")
    untouched = potential(model, f.rho0, f.quadratic_radius) if not unknown else None
    parts: list[BatchResult] = []
    drawn = plan[0].world  # the world the last phase ran in
    for ph in plan:
        if ph.events:
            if unknown:
                assert maps is not None
                maps[:, changed_cells(drawn, ph.world)] = False  # sensed again
            else:
                new = potential(ph.model, f.rho0, f.quadratic_radius)
                assert untouched is not None
                pots = carry_memory(pots, untouched, new)
                untouched = new
        drawn = ph.world
        if ph.trials == 0:
            continue
        res = run_waterflow(
            ph.model,
            pots,
            simulations=simulations,
            trials=ph.trials,
            max_steps=max_steps,
            seed=seed,
            fill_speed=fill_speed,
            record_paths=record_paths,
            progress=progress,
            observer=observer,
            engine=engine,
            unknown=unknown_run(ph.world, ph.model) if unknown else None,
            known=maps,
            rngs=rngs,  # type: ignore[arg-type]  # Continued offers what the runner calls
        )
        for g, used in zip(rngs, res.steps.sum(axis=1), strict=True):  # one number a decision
            g.end_phase(int(used))
        parts.append(res)
        pots = res.learned()
        if unknown:
            maps = res.known
    return _merge(parts), plan


def phase_of(plan: tuple[Phase, ...] | list[Phase], trial: int) -> Phase:
    """The phase trial ``trial`` (1-based) runs in."""
    found = plan[0]
    for ph in plan:
        if ph.first_trial <= trial:
            found = ph
    return found


def events_summary(plan: tuple[Phase, ...] | list[Phase]) -> list[dict]:
    """What a result document records of a changing world's events: each event as written
    (`apf_robot.maze.events.Event.to_dict`), the trial it was applied before (None when
    the run ended first, or for an ``at_time_s`` event, which a grid run does not apply),
    and the breadth-first optimum after it (None: the goal cannot be reached)."""
    world = plan[0].world
    out = []
    applied = {e.index: ph for ph in plan for e in ph.events}
    for e in world.events:
        ph = applied.get(e.index)
        entry = e.to_dict()
        entry["applied_before_trial"] = ph.first_trial if ph is not None else None
        entry["optimal_steps_after"] = ph.optimal_steps if ph is not None else None
        entry["goal_reachable_after"] = None if ph is None else ph.optimal_steps is not None
        out.append(entry)
    return out


# ------------------------------------------------------------------ baselines across events


def _phase_loop(
    world: World,
    trials: int,
    simulations: int,
    seed: int,
    purpose: int,
    run_phase: Callable[[Phase, list[Continued], tuple[Event, ...]], BatchResult],
) -> tuple[BatchResult, list[Phase]]:
    """Run a baseline's phases: each phase's batch on continued streams (`Continued`)."""
    plan = phases(world, trials)
    rngs = [Continued(g) for g in seeding.streams(seed, simulations, purpose)]
    parts: list[BatchResult] = []
    for ph in plan:
        if ph.trials == 0:
            continue
        res = run_phase(ph, rngs, ph.events)
        for g, used in zip(rngs, res.steps.sum(axis=1), strict=True):
            g.end_phase(int(used))
        parts.append(res)
    return _merge(parts), plan


@E.takes_engine
def run_changing_lrta(
    world: World,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    heuristic: str = "manhattan",
    engine: E.Engine = "auto",
    heuristic_model: TabularModel | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[BatchResult, list[Phase]]:
    """LRTA* (`apf_robot.grid.baselines.run_lrta_star`, the map known) in a world that
    changes: at an event it moves on the new world's model and keeps its learned heuristic
    table ``h`` (its memory), as the method keeps its raises. ``heuristic_model`` is the
    model its initial ``h`` is computed on (on a map the agent does not know, the believed
    one, as `run_lrta_star` takes it; the world's own by default); ``progress`` is told of
    finished trials.

    Returns:
        ``(result, phases)``, as `run_changing`.
    """
    from apf_robot.grid.baselines import _move_cost, initial_heuristic
    from apf_robot.grid.runner import Tables, run_batch, step_limits

    first = maze_model(world)
    h0 = initial_heuristic(heuristic_model or first, heuristic)
    h = np.array(
        np.broadcast_to(h0, (simulations, first.n_states)),
        order="C",
    )

    def run_phase(ph: Phase, rngs: list[Continued], events: tuple[Event, ...]) -> BatchResult:
        model = ph.model
        n = model.n_states
        limits = step_limits(ph.trials, max_steps)
        into_failure = model.ends[model.next_state] == 2
        nxt = np.where(into_failure, np.arange(n)[:, None], model.next_state)
        before = (
            np.ascontiguousarray(nxt.astype(model.next_state.dtype)).reshape(-1),
            np.where(into_failure, np.inf, _move_cost(model)).reshape(-1),
            model.ends,
            h,  # learned in place, kept across phases
            model.n_actions,
            int(model.start),
            limits,
        )
        return run_batch(
            model,
            Tables("lrta_many", before, scratch=model.n_actions),
            simulations=simulations,
            limits=limits,
            rngs=rngs,
            engine=engine,
            progress=progress,
        )

    return _phase_loop(world, trials, simulations, seed, seeding.LRTA_STAR, run_phase)


@E.takes_engine
def run_changing_dstar(
    world: World,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    engine: E.Engine = "auto",
    progress: Callable[[int], None] | None = None,
) -> tuple[BatchResult, list[Phase]]:
    """D* Lite (`apf_robot.grid.baselines.run_dstar_lite`) in its native setting, the map
    unknown (the free-space assumption, ``[knowledge] sense_radius``), in a world that
    changes. It is not told of a change: at an event it keeps everything it learned (its
    map, its believed moves, g, rhs, its queue and k_m) and only the truth it senses and moves
    in becomes the new world's; each changed cell and its four neighbours become unknown
    again, so that sensing them reveals every move into and out of a changed cell anew (D*
    Lite reveals the moves into a sensed cell), and its search repairs as for any discovery.
    A world without events runs as `run_dstar_lite` does, bit for bit (tested).
    ``progress`` is told of finished trials.

    Returns:
        ``(result, phases)``, as `run_changing`.
    """
    from apf_robot.grid.baselines import dstar_arguments, dstar_memory, dstar_tables
    from apf_robot.grid.runner import Tables, run_batch, step_limits

    first = maze_model(world)
    start = unknown_run(world, first)
    rows, cols = start.known.shape
    radius = int(start.radius)
    t0 = dstar_tables(first)
    # what D* Lite learns, kept across phases: the believed moves, g, rhs, keys, the queue
    memory = dstar_memory(first, t0, start.known, simulations)
    known = memory[0]

    drawn = [world]  # the world the last phase ran in

    def run_phase(ph: Phase, rngs: list[Continued], events: tuple[Event, ...]) -> BatchResult:
        model = ph.model
        for r, c in np.argwhere(changed_cells(drawn[0], ph.world)):
            for dr, dc in ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)):
                if 0 <= r + dr < rows and 0 <= c + dc < cols:
                    known[:, r + dr, c + dc] = False
        drawn[0] = ph.world
        t = dstar_tables(model) if ph.first_trial > 1 or events else t0
        limits = step_limits(ph.trials, max_steps)
        before = dstar_arguments(model, t, opaque_cells(ph.world), radius, limits, memory)
        return run_batch(
            model,
            Tables("dstar_many", before),
            known=known,
            simulations=simulations,
            limits=limits,
            rngs=rngs,
            engine=engine,
            progress=progress,
        )

    return _phase_loop(world, trials, simulations, seed, seeding.DSTAR_LITE, run_phase)
