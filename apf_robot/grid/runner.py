"""Grid experiments: batches of simulations run in lockstep over numpy arrays.

A *simulation* is a sequence of *trials* that share one learned field (raised potentials
persist from trial to trial); simulations are independent and each starts from the
untouched field. A trial starts at the model's start state and ends at a terminal state
(outcome ``reached``) or after its step limit (outcome ``step_limit``).

All simulations of a batch advance one decision per loop iteration; a simulation that
finishes a trial starts its next one at once, so the batch stays full. Each simulation
draws its tie-breaking numbers from its own stream (:mod:`apf_robot.method.seeding`), so results
do not depend on the batch size.

A lone water-flow simulation (``run``, the sweep, any large world) takes another path with
the same results: :func:`_single` walks it with the planner's scalar rule
(:func:`apf_robot.method.planner.decide_flat`) in blocks of draws, in plain Python at first
and, once a run has made ``JIT_AFTER`` decisions, compiled by numba when it is installed
(the compilation, cached on disk, costs about a second the first time and a fraction of
one after: short runs never pay it).
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from apf_robot.errors import BudgetError, memory_budget, size
from apf_robot.method import planner as _planner
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import DecisionStream, WaterFlowPlanner, decide_flat
from apf_robot.observer import Observer
from apf_robot.outcomes import LOCAL_MINIMUM, REACHED, STEP_LIMIT

# A lone simulation switches from plain Python to the compiled kernel after this many
# decisions (about half a second of Python), so that only runs that repay it compile.
JIT_AFTER = 200_000
PY_BLOCK = 4096  # draws per block in Python (progress is reported between blocks)
JIT_BLOCK = 1 << 16  # and compiled


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-trial results of a batch: arrays of shape ``(simulations, trials)``.

    ``paths[i][t]`` (when recorded) is the state sequence of trial ``t`` of simulation
    ``i``, start state included, so it has ``steps + 1`` entries. ``fields`` is the learned
    field of each simulation at the end, ``(simulations, n_states)``.
    """

    steps: np.ndarray
    reached: np.ndarray
    collisions: np.ndarray
    raised: np.ndarray
    fields: np.ndarray | None
    paths: list[list[np.ndarray]] | None
    decisions: int
    stopped: np.ndarray | None = None  # (simulations, trials) bool: ended at a local minimum

    def outcomes(self, sim: int) -> list[str]:
        stop = self.stopped[sim] if self.stopped is not None else np.zeros_like(self.reached[sim])
        return [
            REACHED if r else LOCAL_MINIMUM if s else STEP_LIMIT
            for r, s in zip(self.reached[sim], stop, strict=True)
        ]


def _lockstep(
    model: TabularModel,
    simulations: int,
    step_limits: np.ndarray,
    rngs: list[np.random.Generator],
    decide: Callable[
        [np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]
    ],
    record_paths: bool,
    progress: Callable[[int], None] | None,
    on_trial_end: Callable[[int, int, int, bool, int, int], None] | None = None,
    stopped: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list | None, int]:
    """Advance every simulation one ``decide`` per iteration until all trials are done.

    ``stopped``: a ``(simulations, trials)`` bool array to fill in; when given, ``decide``
    returns a fourth array, True for an agent that ends its trial where it stands (a stop is
    a decision but not a step, and the trial has not reached the goal).
    """
    trials = len(step_limits)
    steps = np.zeros((simulations, trials), dtype=np.int64)
    reached = np.zeros((simulations, trials), dtype=bool)
    collisions = np.zeros((simulations, trials), dtype=np.int64)
    raised = np.zeros((simulations, trials), dtype=np.int64)
    state = np.full(simulations, model.start, dtype=np.int64)
    trial = np.zeros(simulations, dtype=np.int64)
    count = np.zeros(simulations, dtype=np.int64)
    hits = np.zeros(simulations, dtype=np.int64)
    lifts = np.zeros(simulations, dtype=np.int64)
    active = np.arange(simulations)
    stream = DecisionStream(rngs)
    log: list[tuple[np.ndarray, np.ndarray]] = []
    decisions = 0
    while active.size:
        u = stream.take(active)
        if stopped is None:
            nxt, collided, lifted = decide(active, state[active], u)
            moved = 1
        else:
            nxt, collided, lifted, stop = decide(active, state[active], u)
            moved = ~stop
        decisions += active.size
        if record_paths:
            log.append((active, nxt) if stopped is None else (active[moved], nxt[moved]))
        state[active] = nxt
        count[active] += moved
        hits[active] += collided
        lifts[active] += lifted
        goal = model.terminal[nxt]
        done = goal | (count[active] >= step_limits[trial[active]])
        if stopped is not None:
            done |= stop
        if done.any():
            fin = active[done]
            t = trial[fin]
            if stopped is not None:
                stopped[fin, t] = stop[done]
            steps[fin, t] = count[fin]
            reached[fin, t] = goal[done]
            collisions[fin, t] = hits[fin]
            raised[fin, t] = lifts[fin]
            if on_trial_end is not None:
                for i, ti in zip(fin.tolist(), t.tolist(), strict=True):
                    on_trial_end(
                        i,
                        ti,
                        int(steps[i, ti]),
                        bool(reached[i, ti]),
                        int(collisions[i, ti]),
                        int(raised[i, ti]),
                    )
            state[fin] = model.start
            count[fin] = hits[fin] = lifts[fin] = 0
            trial[fin] += 1
            if progress is not None:
                progress(int(fin.size))
            active = active[trial[active] < trials]
    paths = _split_paths(log, steps, model.start) if record_paths else None
    return steps, reached, collisions, raised, paths, decisions


def batch_bytes(n_states: int, simulations: int, trials: int, fields: bool = True) -> int:
    """About how many bytes a lockstep batch allocates: the learned fields, the per-trial
    result arrays and the blocks of random numbers (recorded paths come on top)."""
    per_sim = (n_states * 8 if fields else 0) + trials * 25 + DecisionStream.BLOCK * 8 + 64
    return simulations * per_sim


def check_budget(n_states: int, simulations: int, trials: int, fields: bool = True) -> None:
    """Refuse, before allocating anything, a batch larger than the memory budget."""
    need = batch_bytes(n_states, simulations, trials, fields)
    budget = memory_budget()
    if need > budget:
        per_sim = need / max(simulations, 1)
        raise BudgetError(
            f"{simulations} simulations need about {size(need)} ({size(per_sim)} each: "
            f"{'a table of ' + str(n_states) + ' values, ' if fields else ''}"
            f"{trials} trial(s) of results and a block of random numbers), more than the "
            f"{size(budget)} budget; run at most {int(budget // per_sim):,} simulations "
            "at once (or raise APF_ROBOT_MEMORY_GB)"
        )


def _split_paths(log, steps: np.ndarray, start: int) -> list[list[np.ndarray]]:
    sims = np.concatenate([a for a, _ in log]) if log else np.zeros(0, np.int64)
    states = np.concatenate([s for _, s in log]) if log else np.zeros(0, np.int64)
    order = np.argsort(sims, kind="stable")
    per_sim = np.split(states[order], np.cumsum(np.bincount(sims, minlength=len(steps)))[:-1])
    out = []
    for i, seq in enumerate(per_sim):
        cuts = np.cumsum(steps[i])[:-1]
        out.append([np.concatenate([[start], part]) for part in np.split(seq, cuts)])
    return out


def _limits(trials: int, max_steps: int, test_step_limit: int | None) -> np.ndarray:
    limits = np.full(trials + (test_step_limit is not None), max_steps, dtype=np.int64)
    if test_step_limit is not None:
        limits[-1] = test_step_limit
    return limits


def run_waterflow(
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    fill_speed: float,
    test_step_limit: int | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    single: bool | str | None = None,
) -> BatchResult:
    """``simulations`` water-flow simulations of ``trials`` trials each, in lockstep.

    ``field`` is the initial potential ``(n_states,)`` (or ``(simulations, n_states)`` to
    start each simulation from its own learned field). With ``test_step_limit``, one extra
    trial under that limit follows the learning trials (the paper's Table 1 test trial).
    ``observer`` (one simulation only; e.g. a :class:`apf_robot.files.recording.Recorder`) is told
    of every decision and every trial's end; it does not change the results.

    One simulation runs on the scalar path, the same results faster: :func:`_single`
    without an observer, :func:`_observed` (decision by decision) with one. ``single``
    chooses for benchmarks and tests: None (automatic), False (the lockstep batch path),
    ``"python"`` or ``"jit"`` (the scalar path, never or always compiled).
    """
    if observer is not None and simulations != 1:
        raise ValueError("an observer follows one simulation; run simulations=1")
    check_budget(model.n_states, simulations, trials + (test_step_limit is not None))
    planner = WaterFlowPlanner.from_model(model, fill_speed)
    fields = np.array(np.broadcast_to(field, (simulations, model.n_states)), dtype=float)
    rngs = seeding.streams(seed, simulations, seeding.PLANNER)
    limits = _limits(trials, max_steps, test_step_limit)
    if single not in (None, False, "python", "jit"):
        raise ValueError(f"single must be None, False, 'python' or 'jit', not {single!r}")
    if simulations == 1 and observer is not None and single is not False:
        steps, reached, collisions, raised, paths, n = _observed(
            model, fields[0], limits, rngs[0], planner, record_paths, progress, observer
        )
        return BatchResult(steps, reached, collisions, raised, fields, paths, n)
    if simulations == 1 and observer is None and single is not False:
        jit = {None: None, "python": False, "jit": True}[single]
        steps, reached, collisions, raised, paths, n = _single(
            model, fields[0], limits, rngs[0], float(fill_speed), record_paths, progress, jit
        )
        return BatchResult(steps, reached, collisions, raised, fields, paths, n)

    def decide(rows, state, u):
        d = planner.decide(fields, rows, state, u)
        if observer is not None:
            observer.decision(
                int(state[0]),
                int(d.next_state[0]),
                bool(d.raised[0]),
                float(d.old_value[0]),
                float(d.new_value[0]),
                fields[0],
            )
        return d.next_state, model.blocked[state, d.action], d.raised

    def trial_end(sim, trial, steps, reached, collisions, raised):
        observer.trial_end(steps, REACHED if reached else STEP_LIMIT, collisions, raised, fields[0])

    steps, reached, collisions, raised, paths, n = _lockstep(
        model,
        simulations,
        limits,
        rngs,
        decide,
        record_paths,
        progress,
        trial_end if observer is not None else None,
    )
    return BatchResult(steps, reached, collisions, raised, fields, paths, n)


def _run_block(nxt, blk, terminal, field, n_actions, start, limits, fill_speed, us, st, out, path):
    """Decisions of one simulation, one per draw in ``us``, until the draws or the trials
    run out; returns how many draws it used. Plain scalar code that also compiles with
    numba (then ``decide_flat`` is the compiled rule).

    ``st`` (int64 ``(5,)``) carries state, trial, decisions in the trial, collisions and
    raises in the trial from block to block; ``out`` (int64 ``(4, trials)``) receives each
    finished trial's steps, reached (0/1), collisions and raises; ``path`` (``(len(us),)``)
    the state after each decision.
    """
    s, trial, count, hits, lifts = st[0], st[1], st[2], st[3], st[4]
    trials = len(limits)
    k = 0
    while k < len(us) and trial < trials:
        nx, action, up, _, _ = decide_flat(
            nxt, blk, terminal, field, n_actions, s, us[k], fill_speed
        )
        path[k] = nx
        k += 1
        if blk[s * n_actions + action]:
            hits += 1
        if up:
            lifts += 1
        count += 1
        s = nx
        goal = terminal[nx]
        if goal or count >= limits[trial]:
            out[0 * trials + trial] = count
            out[1 * trials + trial] = 1 if goal else 0
            out[2 * trials + trial] = hits
            out[3 * trials + trial] = lifts
            s, count, hits, lifts = start, 0, 0, 0
            trial += 1
    st[0], st[1], st[2], st[3], st[4] = s, trial, count, hits, lifts
    return k


_KERNEL: list = []  # the compiled _run_block, once built


def _compiled_block():
    """``_run_block`` compiled by numba (None when numba is not installed).

    numba's disk cache only notices changes to the file of the function it compiles, and
    this kernel has the planner's rule compiled into it; so its cache key (its name) carries
    a hash of planner.py, and a changed rule can never run from a stale cache.
    """
    if not _KERNEL:
        try:
            import numba
        except ImportError:
            _KERNEL.append(None)
            return None
        rule = numba.njit(cache=True)(decide_flat)
        tag = hashlib.sha1(Path(_planner.__file__).read_bytes()).hexdigest()[:12]
        fn = types.FunctionType(
            _run_block.__code__, dict(_run_block.__globals__, decide_flat=rule), "_run_block"
        )
        fn.__qualname__ = f"_run_block_{tag}"
        fn.__module__ = _run_block.__module__
        _KERNEL.append(numba.njit(cache=True)(fn))
    return _KERNEL[0]


def _single(
    model: TabularModel,
    field: np.ndarray,
    step_limits: np.ndarray,
    rng: np.random.Generator,
    fill_speed: float,
    record_paths: bool,
    progress: Callable[[int], None] | None,
    jit: bool | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list | None, int]:
    """One water-flow simulation, the results of ``_lockstep`` for a batch of one.

    ``field`` (``(n,)`` float64, C-contiguous) is learned in place. ``jit``: None switches
    to the compiled kernel after ``JIT_AFTER`` decisions if numba is installed; True
    compiles from the first decision (numba required), False never.
    """
    trials = len(step_limits)
    nxt = np.ascontiguousarray(model.next_state).reshape(-1)
    blk = np.ascontiguousarray(model.blocked).reshape(-1)
    terminal = np.ascontiguousarray(model.terminal)
    n_actions = model.n_actions
    limits = np.ascontiguousarray(step_limits, dtype=np.int64)
    st = np.array([model.start, 0, 0, 0, 0], dtype=np.int64)
    out = np.zeros(4 * trials, dtype=np.int64)
    kernel = None
    if jit:
        kernel = _compiled_block()
        if kernel is None:
            raise RuntimeError("jit=True needs numba (pip install numba)")
    views = tuple(memoryview(a) for a in (nxt, blk, terminal, field, limits, st, out))
    log: list[np.ndarray] = []
    decisions = 0
    while st[1] < trials:
        block = JIT_BLOCK if kernel is not None else PY_BLOCK
        us = rng.random(block)
        path = np.empty(block, dtype=np.int64)
        done_before = int(st[1])
        if kernel is not None:
            k = kernel(
                nxt, blk, terminal, field, n_actions, model.start, limits, fill_speed,
                us, st, out, path,
            )  # fmt: skip
        else:
            v_nxt, v_blk, v_term, v_field, v_limits, v_st, v_out = views
            k = _run_block(
                v_nxt, v_blk, v_term, v_field, n_actions, int(model.start), v_limits,
                fill_speed, memoryview(us), v_st, v_out, memoryview(path),
            )  # fmt: skip
        decisions += k
        if record_paths:
            log.append(path[:k].copy())
        if progress is not None and st[1] > done_before:
            progress(int(st[1]) - done_before)
        if kernel is None and jit is None and decisions >= JIT_AFTER:
            kernel = _compiled_block()
    res = out.reshape(4, trials)
    steps, reached = res[0].copy(), res[1].astype(bool)
    collisions, raised = res[2].copy(), res[3].copy()
    paths = None
    if record_paths:
        seq = np.concatenate(log) if log else np.zeros(0, np.int64)
        cuts = np.cumsum(steps)[:-1]
        paths = [[np.concatenate([[model.start], part]) for part in np.split(seq, cuts)]]
    return (
        steps[None],
        reached[None],
        collisions[None],
        raised[None],
        paths,
        decisions,
    )


def _observed(model, field, step_limits, rng, planner, record_paths, progress, observer: Observer):
    """One simulation decision by decision with the planner's scalar rule, telling
    ``observer`` of each decision and each trial's end (a recording, say). It draws the
    same numbers as the other paths (one uniform per decision from ``rng``), so it makes
    the same decisions."""
    trials = len(step_limits)
    steps = np.zeros(trials, dtype=np.int64)
    reached = np.zeros(trials, dtype=bool)
    collisions = np.zeros(trials, dtype=np.int64)
    raised = np.zeros(trials, dtype=np.int64)
    blocked, terminal = model.blocked, model.terminal
    log: list[list[int]] = []
    us, pos, decisions = rng.random(DecisionStream.BLOCK), 0, 0
    for t in range(trials):
        state, count, hits, lifts, path = model.start, 0, 0, 0, []
        limit = int(step_limits[t])
        while True:
            if pos == len(us):
                us, pos = rng.random(DecisionStream.BLOCK), 0
            nxt, action, up, old, new = planner.decide_one(field, state, us[pos])
            pos += 1
            observer.decision(state, nxt, up, old, new, field)
            hits += bool(blocked[state, action])
            lifts += up
            count += 1
            path.append(nxt)
            state = nxt
            if terminal[state] or count >= limit:
                break
        decisions += count
        steps[t], reached[t], collisions[t], raised[t] = count, terminal[state], hits, lifts
        observer.trial_end(count, REACHED if reached[t] else STEP_LIMIT, hits, lifts, field)
        log.append(path)
        if progress is not None:
            progress(1)
    paths = None
    if record_paths:
        paths = [[np.array([model.start, *p], dtype=np.int64) for p in log]]
    return steps[None], reached[None], collisions[None], raised[None], paths, decisions


def run_random_walk(
    model: TabularModel,
    *,
    simulations: int,
    trials: int = 1,
    max_steps: int,
    seed: int,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """A uniform random walk: each step one of the actions, blocked ones included (they leave
    the agent in place and count as collisions)."""

    def decide(rows, state, u):
        action = np.minimum((u * model.n_actions).astype(np.int64), model.n_actions - 1)
        return (
            model.next_state[state, action],
            model.blocked[state, action],
            np.zeros(len(state), dtype=bool),
        )

    check_budget(model.n_states, simulations, trials, fields=False)
    rngs = seeding.streams(seed, simulations, seeding.RANDOM_WALK)
    limits = _limits(trials, max_steps, None)
    steps, reached, collisions, raised, paths, n = _lockstep(
        model, simulations, limits, rngs, decide, record_paths, progress
    )
    return BatchResult(steps, reached, collisions, raised, None, paths, n)
