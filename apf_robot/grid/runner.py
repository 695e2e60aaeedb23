"""Grid experiments: simulations of any learner, each a compiled loop, spread over the cores.

A *simulation* is a sequence of *trials* that share one learned table (raised potentials, a
Q table, a heuristic) from trial to trial; simulations are independent and each starts
from the untouched table. A trial starts at the model's start state and ends at a terminal
state (outcome ``reached``), in a failure state (``failed``, the model's
`failure`), or after its step limit (outcome
``step_limit``).

Every learner is one scalar loop per simulation (`apf_robot.grid.kernels`), run on
blocks of uniform numbers drawn from the simulation's own stream
([`apf_robot.method.seeding`][apf_robot.method.seeding]): decision ``k`` of simulation ``i`` takes
number ``k`` of stream ``i``, whatever the batch, so results do not depend on the batch size, the
order or the core count. The loops run as plain Python or compiled by numba (a batch's simulations
over ``prange`` on every core), with the same decisions, bit for bit; the ``engine`` parameter of
every learner chooses, in the one vocabulary of `apf_robot.engine`.

The water-flow method's potentials are `Potentials`
(a mantissa and an integer exponent), which never overflow; a NaN met in a run, or an
exponent reaching its limit, stops it with [`PotentialFault`][apf_robot.errors.PotentialFault]
(exit 1) naming the simulation, the trial and the state.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.budget import check_budget
from apf_robot.errors import ArgumentError, PotentialFault
from apf_robot.grid import kernels as K
from apf_robot.grid.belief import Unknown, _reveal
from apf_robot.grid.sensing import found_size, sense
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import (
    FILL_SPEED,
    DecisionStream,
    decide_scaled,
    stop_cause,
)
from apf_robot.method.potentials import Potentials, start_potentials, value
from apf_robot.observer import Observer
from apf_robot.outcomes import FAILED, LOCAL_MINIMUM, REACHED, STEP_LIMIT

PY_BLOCK = 4096  # draws per round in Python, shared by the simulations (progress between)
JIT_BLOCK = 1 << 16  # and compiled, for one simulation
JIT_BATCH_BLOCK = 1 << 13  # and compiled, per simulation of a batch


@dataclass(frozen=True, eq=False)
class BatchResult:
    """Per-trial results of a batch: arrays of shape ``(simulations, trials)``.

    ``paths[i][t]`` (when recorded) is the state sequence of trial ``t`` of simulation
    ``i``, start state included, so it has ``steps + 1`` entries. ``potentials`` is the
    learned field of each simulation at the end, ``(simulations, n_states)``, as
    overflow-free `Potentials` (None for the baselines); `fields` gives it as
    float64.
    """

    steps: np.ndarray
    reached: np.ndarray
    collisions: np.ndarray
    raised: np.ndarray
    potentials: Potentials | None
    paths: list[list[np.ndarray]] | None
    decisions: int
    stopped: np.ndarray | None = None  # (simulations, trials) bool: ended at a local minimum
    failed: np.ndarray | None = None  # (simulations, trials) bool: entered a failure state
    engine: str = "python"  # the kernels' copy it ended on: "python" or "numba"
    # in a world the agent does not know (docs/unknown-worlds.md), else None: per trial the
    # cells that became known and the obstacle cells among them, (simulations, trials), and
    # each simulation's known cells at the end, (simulations, rows, cols)
    discovered: np.ndarray | None = None
    obstacles_found: np.ndarray | None = None
    known: np.ndarray | None = None
    # in a world with [[movers]] (apf_robot.grid.movers), else None: per trial the moves not
    # taken into a covered cell and the contacts, (simulations, trials)
    mover_waits: np.ndarray | None = None
    mover_contacts: np.ndarray | None = None

    @property
    def fields(self) -> np.ndarray | None:
        """The learned fields as float64 ``(simulations, n_states)``, exactly;
        [`RangeError`][apf_robot.errors.RangeError] when a potential exceeds float64
        (use `potentials` then)."""
        return None if self.potentials is None else self.potentials.to_float()

    def learned_fields(self) -> np.ndarray:
        """`fields` of a run that learns a field (the method's); ``ValueError`` for a
        baseline, which keeps no potentials."""
        return self.learned().to_float()

    def learned(self) -> Potentials:
        """`potentials` of a run that learns a field; ``ValueError`` for a baseline."""
        if self.potentials is None:
            raise ValueError("this learner keeps no potential field (a baseline's result)")
        return self.potentials

    def recorded_paths(self) -> list[list[np.ndarray]]:
        """`paths`; ``ValueError`` when the run did not record them
        (``record_paths=True`` does)."""
        if self.paths is None:
            raise ValueError("the run recorded no paths; run it with record_paths=True")
        return self.paths

    def outcomes(self, sim: int) -> list[str]:
        """Simulation ``sim``'s trial outcomes: ``reached``, ``local_minimum``, ``failed``
        (it entered a failure state) or ``step_limit``."""
        none = np.zeros_like(self.reached[sim])
        stop = self.stopped[sim] if self.stopped is not None else none
        fail = self.failed[sim] if self.failed is not None else none
        return [
            REACHED if r else LOCAL_MINIMUM if s else FAILED if f else STEP_LIMIT
            for r, s, f in zip(self.reached[sim], stop, fail, strict=True)
        ]


def _limits(trials: int, max_steps: int, test_step_limit: int | None) -> np.ndarray:
    limits = np.full(trials + (test_step_limit is not None), max_steps, dtype=np.int64)
    if test_step_limit is not None:
        limits[-1] = test_step_limit
    return limits


def timed(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> tuple[Any, float]:
    """``fn(*args, **kwargs)`` and the wall time it took (s): a learner's row in a table."""
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, time.perf_counter() - t


def step_limits(trials: int, max_steps: int, test_step_limit: int | None = None) -> np.ndarray:
    """The step limit of each trial ``(trials (+ 1),)``: ``max_steps``, and
    ``test_step_limit`` for one extra test trial when given (Table 1's protocol)."""
    return _limits(trials, max_steps, test_step_limit)


@dataclass
class Tables:
    """What a learner's kernel reads and learns: ``shared`` (the model's tables, read only)
    come before ``learned`` (one row per simulation, learned in place) in the kernel's
    arguments, then ``scalars``; ``scratch`` is the width of a per-simulation scratch row
    (0 for none)."""

    kernel: str  # one of apf_robot.grid.kernels.MANY
    before: tuple  # arguments before the per-simulation ones
    scratch: int = 0
    many: Callable[..., Any] | None = None  # a kernel of another module (``kernel`` names it)


def _compiled(tables: Tables, parallel: bool) -> Any:
    """numba's copy of ``tables``' kernel."""
    if tables.many is not None:
        return E.numba_copy(tables.many, parallel=parallel)
    return K.compiled(tables.kernel, parallel)


def run_kernel(
    model: TabularModel,
    tables: Tables,
    *,
    simulations: int,
    limits: np.ndarray,
    rngs: list[np.random.Generator],
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    engine: E.Engine = "auto",
    parallel: bool = True,
    what: str = "",
    extra: dict[str, np.ndarray] | None = None,
) -> tuple[
    np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, list | None, int,
    str,
]:  # fmt: skip
    """Run ``simulations`` of one learner's kernel to the end of their trials: the public
    seam every grid learner runs through (the method and its baselines alike).

    Each simulation draws blocks of uniform numbers from its own generator in ``rngs`` and
    its kernel uses one per decision. Both copies of the kernels make the same decisions
    (tested bit for bit); ``engine`` chooses which runs (`apf_robot.engine`:
    ``"auto"`` starts in plain Python and moves to numba's copy after
    `JIT_AFTER` decisions where numba is usable).

    ``parallel`` spreads a batch over the cores (numba's copies only). Returns ``(steps,
    reached, collisions, raised, stopped, failed, paths, decisions, engine)``, the first six
    ``(simulations, trials)`` (``stopped``: plain descent's local minima; ``failed``: trials
    that entered a failure state); ``engine`` is the copy the run ended on (``"python"`` or
    ``"numba"``). ``extra``, when given, receives ``discovered`` and ``obstacles_found``
    ``(simulations, trials)``: the cells that became known in each trial and the obstacle
    cells among them (0 for a learner in a known world).
    """
    current = E.start(engine, what or "run_kernel")
    trials = len(limits)
    limits = np.ascontiguousarray(limits, dtype=np.int64)
    st = np.zeros((simulations, K.ST_SIZE), dtype=np.int64)
    st[:, 0] = model.start
    st[:, 7] = 1 if record_paths else 0
    out = np.zeros((simulations, K.OUT_ROWS * trials), dtype=np.int64)
    scratch = np.zeros((simulations, max(tables.scratch, 1)))
    parallel = parallel and simulations > 1  # one simulation: no threads to wake
    kernel = _compiled(tables, parallel) if current == "numba" else None
    py_kernel = tables.many or getattr(K, tables.kernel)
    logs: list[list[np.ndarray]] = [[] for _ in range(simulations)]
    decisions = 0
    finished = 0
    rounds = 0
    while True:
        rows = np.flatnonzero((st[:, 1] < trials) & (st[:, 5] == 0))
        if rows.size == 0:
            break
        if kernel is None:
            block = max(16, PY_BLOCK // rows.size)
        else:  # growing blocks: a short run draws few numbers it will not use
            block = min(JIT_BLOCK if rows.size == 1 else JIT_BATCH_BLOCK, PY_BLOCK << rounds)
        rounds += 1
        us = np.empty((rows.size, block))
        for j, i in enumerate(rows):
            rngs[i].random(out=us[j])
        path = np.empty((rows.size, block if record_paths else 1), dtype=np.int64)
        used = np.zeros(rows.size, dtype=np.int64)
        args = (*tables.before, rows, us, st, out, path, used)
        if tables.scratch:
            args += (scratch,)
        if kernel is not None:
            kernel(*args)
        else:
            py_kernel(*_views(args))
        decisions += int(used.sum())
        if record_paths:
            for j, i in enumerate(rows):
                part = path[j, : used[j]]
                logs[i].append(part[part >= 0])
        bad = np.flatnonzero(st[:, 5] != 0)
        if bad.size:
            _stop(model, int(bad[0]), st[bad[0]], what)
        done = int((st[:, 1]).sum())
        if progress is not None and done > finished:
            progress(done - finished)
        finished = done
        if E.moves_to_numba(engine, current, decisions):
            kernel, current = _compiled(tables, parallel), "numba"
    res = out.reshape(simulations, K.OUT_ROWS, trials)
    steps, reached = res[:, 0].copy(), res[:, 1].astype(bool)
    collisions, raised = res[:, 2].copy(), res[:, 3].copy()
    stopped, failed = res[:, 4] == 1, res[:, 4] == 2
    if extra is not None:
        extra["discovered"], extra["obstacles_found"] = res[:, 5].copy(), res[:, 6].copy()
    paths = None
    if record_paths:
        paths = []
        for sim in range(simulations):
            seq: np.ndarray = np.concatenate(logs[sim]) if logs[sim] else np.zeros(0, np.int64)
            cuts = np.cumsum(steps[sim])[:-1]
            paths.append([np.concatenate([[model.start], p]) for p in np.split(seq, cuts)])
    return steps, reached, collisions, raised, stopped, failed, paths, decisions, current


def run_batch(
    model: TabularModel,
    tables: Tables,
    potentials: Potentials | None = None,
    *,
    stops: bool = False,
    known: np.ndarray | None = None,
    **kernel: Any,
) -> BatchResult:
    """`run_kernel`'s results as a `BatchResult`: what every learner returns.
    ``potentials`` is the learned field (the method's; None for a baseline), ``stops``
    keeps the local-minimum flags (plain descent's outcome); ``known``, the known cells
    ``(simulations, rows, cols)`` of a learner in an unknown world (learned in place by its
    kernel), puts its discoveries in the result."""
    extra: dict[str, np.ndarray] = {}
    steps, reached, collisions, raised, stopped, failed, paths, n, engine = run_kernel(
        model, tables, extra=extra, **kernel
    )
    kept = stopped if stops else None
    if known is None:
        return BatchResult(
            steps, reached, collisions, raised, potentials, paths, n, kept, failed, engine
        )
    return BatchResult(
        steps, reached, collisions, raised, potentials, paths, n, kept, failed, engine,
        extra["discovered"], extra["obstacles_found"], known,
    )  # fmt: skip


def _stop(model: TabularModel, sim: int, st: np.ndarray, what: str) -> None:
    status, trial, state = int(st[5]), int(st[1]) + 1, int(st[6])
    cause = stop_cause(status)
    raise PotentialFault(
        f"{what or model.name}: simulation {sim + 1}, trial {trial}, at {_describe(model, state)}: "
        f"{cause}; the run stops (check the starting field)"
    )


def _describe(model: TabularModel, state: int) -> str:
    coords = ", ".join(
        f"{n} {v:g}" for n, v in zip(model.coord_names, model.coords[state], strict=True)
    )
    return f"state {state} ({coords})"


@E.takes_engine
def run_waterflow(
    model: TabularModel,
    field,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    fill_speed: float = FILL_SPEED,
    test_step_limit: int | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    engine: E.Engine = "auto",
    parallel: bool = True,
    unknown: Unknown | None = None,
    known: np.ndarray | None = None,
    rngs: list[np.random.Generator] | None = None,
) -> BatchResult:
    """``simulations`` water-flow simulations of ``trials`` trials each.

    ``field`` is the initial potential ``(n_states,)`` (or ``(simulations, n_states)`` to
    start each simulation from its own learned field), float64 or
    `Potentials`. With ``test_step_limit``, one extra
    trial under that limit follows the learning trials (the paper's Table 1 test trial).
    ``observer`` (one simulation only; e.g. a `apf_robot.files.recording.Recorder`)
    is told of every decision and every trial's end; it does not change the results.

    A failure state is never entered on the field [`potential`][apf_robot.method.field.potential]
    builds (a repulsive source is ``+inf`` there, and the planner moves only to a neighbour
    of finite potential, staying put when there is none); on a field that is finite there
    the planner may enter it, and the trial ends ``failed``.

    ``engine`` chooses the kernels' copy (`apf_robot.engine`: ``"auto"``,
    ``"python"`` or ``"numba"``); ``parallel=False`` keeps numba's copy of a batch on one
    core. A run with an observer makes its decisions one by one in plain Python.

    ``unknown`` (`apf_robot.grid.belief.unknown_run`) runs in a world the agent does not
    know: it senses before each decision and updates its field locally
    (`apf_robot.grid.kernels.waterflow_unknown_block`); ``field`` is then the believed
    field (`apf_robot.grid.belief.believed_field`). Each simulation has its own known
    cells, a ``(rows, cols)`` bool map, in the memory budget: ``unknown.known`` at the start,
    or ``known``, ``(simulations, rows, cols)`` bool, one map per simulation (the maps a
    batch learned, handed on with its fields as the study's transfer does).

    ``rngs``, one generator per simulation, continues streams a previous call drew from
    (a world that changes runs its trials in blocks, `apf_robot.grid.changing`); by
    default each simulation's planner stream of ``seed``.
    """
    if observer is not None and simulations != 1:
        raise ValueError("an observer follows one simulation; run simulations=1")
    cells = 0 if unknown is None else int(unknown.known.size)
    check_budget(model.n_states, simulations, trials + (test_step_limit is not None), cells=cells)
    pots = start_potentials(field, simulations, model.n_states)
    if rngs is None:
        rngs = seeding.streams(seed, simulations, seeding.PLANNER)
    limits = _limits(trials, max_steps, test_step_limit)
    if known is not None:
        shape = (simulations, *unknown.known.shape) if unknown is not None else None
        if shape is None or np.shape(known) != shape or np.asarray(known).dtype != bool:
            raise ArgumentError(
                f"known: must be a bool array of shape {shape} (one map per simulation) "
                "with unknown given"
            )
        known = np.array(known)
    elif unknown is not None:
        known = np.array(np.broadcast_to(unknown.known, (simulations, *unknown.known.shape)))
    if observer is not None:
        steps, reached, collisions, raised, failed, paths, n, found = _observed(
            model, pots, limits, rngs[0], float(fill_speed), record_paths, progress, observer,
            unknown, known,
        )  # fmt: skip
        if unknown is None:
            return BatchResult(steps, reached, collisions, raised, pots, paths, n, None, failed)
        return BatchResult(
            steps, reached, collisions, raised, pots, paths, n, None, failed, "python",
            found[0], found[1], known,
        )  # fmt: skip
    nxt = np.ascontiguousarray(model.next_state).reshape(-1)
    blk = np.ascontiguousarray(model.blocked).reshape(-1)
    terminal = model.ends
    before: tuple = (
        nxt, blk, terminal, pots.mantissa, pots.exponent, model.n_actions, int(model.start),
        limits, float(fill_speed),
    )  # fmt: skip
    kernel = "waterflow_many"
    if unknown is not None:
        space = model.grid_space
        o = unknown.offsets
        found = np.zeros(
            (simulations, found_size(unknown.radius, unknown.known.shape)), dtype=np.int64
        )
        before += (
            np.ascontiguousarray(unknown.opaque), unknown.sources, known, space.planes,
            space.rows, space.cols, unknown.radius, o.dplane, o.drow, o.dcol, o.weight,
            float(unknown.gain), unknown.attract, found,
        )  # fmt: skip
        kernel = "waterflow_unknown_many"
    return run_batch(
        model,
        Tables(kernel, before, scratch=model.n_actions),
        pots,
        known=known,
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
        parallel=parallel,
    )


def _views(args: tuple) -> tuple:
    """The arguments with 1-D arrays as memoryviews and 2-D ones as lists of row
    memoryviews: plain Python indexes these faster than numpy arrays (no scalar boxing). The
    kernels run on them unchanged; the compiled ones take the arrays themselves."""
    out: list[object] = []
    for a in args:
        if isinstance(a, np.ndarray) and a.ndim == 1:
            out.append(a.data)  # a memoryview
        elif isinstance(a, np.ndarray) and a.ndim == 2 and a.dtype != bool:
            # (a bool map, the sensing's (rows, cols) truth, is indexed 2-D: kept an array)
            out.append([row.data for row in a])
        else:
            out.append(a)
    return tuple(out)


def _observed(
    model: TabularModel,
    pots: Potentials,
    step_limits: np.ndarray,
    rng: np.random.Generator,
    fill_speed: float,
    record_paths: bool,
    progress: Callable[[int], None] | None,
    observer: Observer,
    unknown: Unknown | None = None,
    known: np.ndarray | None = None,
) -> tuple:
    """One simulation decision by decision with the planner's scalar rule, telling
    ``observer`` of each decision and each trial's end (a recording, say). It draws the
    same numbers as the other paths (one uniform per decision from ``rng``), so it makes
    the same decisions. The observer sees the potentials themselves (the row's
    `Potentials`, raised in place), and each decision's old and new value as
    `value` gives them: a potential beyond float64 is
    shown, never an error or a silent ``inf``. With ``unknown`` it senses before each
    decision as the kernel does (``known``: ``(1, rows, cols)``, learned in place)."""
    trials = len(step_limits)
    discovered = np.zeros(trials, dtype=np.int64)
    obstacles = np.zeros(trials, dtype=np.int64)
    if unknown is not None:
        assert known is not None
        known_map = known[0]
        space = model.grid_space
        o = unknown.offsets
        found = np.zeros(found_size(unknown.radius, unknown.known.shape), dtype=np.int64)
        told = getattr(observer, "discovered", None)  # optional: what the agent believes
        if told is not None:
            told(known_map)  # what it believes at the start
    steps = np.zeros(trials, dtype=np.int64)
    reached = np.zeros(trials, dtype=bool)
    collisions = np.zeros(trials, dtype=np.int64)
    raised = np.zeros(trials, dtype=np.int64)
    failed = np.zeros(trials, dtype=bool)
    row = pots[0]  # what the observer sees: the potentials themselves
    nxt = np.ascontiguousarray(model.next_state).reshape(-1).data  # memoryviews
    blk = np.ascontiguousarray(model.blocked).reshape(-1).data
    terminal = model.ends.data
    mant, expo = row.mantissa.data, row.exponent.data
    n_actions = model.n_actions
    vals = [0.0] * n_actions  # decide_scaled's scratch row
    log: list[list[int]] = []
    us, pos, decisions = rng.random(DecisionStream.BLOCK), 0, 0
    for t in range(trials):
        state, count, hits, lifts, path = int(model.start), 0, 0, 0, []
        limit = int(step_limits[t])
        while True:
            if pos == len(us):
                us, pos = rng.random(DecisionStream.BLOCK), 0
            if unknown is not None:
                r, c, _ = space.cell(state)
                n = sense(unknown.opaque, known_map, r, c, unknown.radius, found)
                if n > 0:
                    discovered[t] += n
                    new_walls = _reveal(
                        found, n, unknown.sources, row.mantissa, row.exponent, space.planes,
                        space.rows, space.cols, o.dplane, o.drow, o.dcol, o.weight, unknown.gain,
                        unknown.attract,
                    )  # fmt: skip
                    obstacles[t] += new_walls
                    if told is not None and new_walls:
                        told(known_map)  # a recording shows the believed walls
            before = mant[state], expo[state]
            nx, action, up, status = decide_scaled(
                nxt, blk, terminal, mant, expo, n_actions, state, float(us[pos]), fill_speed, vals
            )
            if status:
                st = np.array([state, t, 0, 0, 0, status, state])
                _stop(model, 0, st, "")
            pos += 1
            old = value(*before)
            new = value(mant[state], expo[state]) if up else old
            observer.decision(state, nx, up, old, new, row)
            hits += bool(blk[state * n_actions + action])
            lifts += up
            count += 1
            if record_paths:  # the paths only when asked: memory stays bounded by the run
                path.append(nx)
            state = nx
            if terminal[state] or count >= limit:
                break
        decisions += count
        steps[t], reached[t], collisions[t], raised[t] = count, terminal[state] == 1, hits, lifts
        failed[t] = terminal[state] == 2
        outcome = REACHED if reached[t] else FAILED if failed[t] else STEP_LIMIT
        observer.trial_end(count, outcome, hits, lifts, row)
        if record_paths:
            log.append(path)
        if progress is not None:
            progress(1)
    paths = None
    if record_paths:
        paths = [[np.array([model.start, *p], dtype=np.int64) for p in log]]
    out = steps[None], reached[None], collisions[None], raised[None], failed[None]
    return (*out, paths, decisions, (discovered[None], obstacles[None]))
