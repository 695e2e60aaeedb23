"""Today's grid code (commit 70ae5e6), float64 and lockstep, kept verbatim as the oracle
the new overflow-free, compiled learners are tested against: the water-flow planner's batch
rule, the lockstep engine, and the baselines' decision rules. Not part of the package."""

# ruff: noqa
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from apf_robot.grid.baselines import QLearningParams, initial_heuristic
from apf_robot.grid.runner import BatchResult as _NewBatchResult
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import Potentials
from apf_robot.outcomes import REACHED, STEP_LIMIT


@dataclass(frozen=True, eq=False)
class BatchResult:
    steps: np.ndarray
    reached: np.ndarray
    collisions: np.ndarray
    raised: np.ndarray
    fields: np.ndarray | None
    paths: list | None
    decisions: int
    stopped: np.ndarray | None = None


def _limits(trials, max_steps, test_step_limit):
    limits = np.full(trials + (test_step_limit is not None), max_steps, dtype=np.int64)
    if test_step_limit is not None:
        limits[-1] = test_step_limit
    return limits


TIE_RTOL = 1e-12


@dataclass(frozen=True)
class Decisions:
    """The outcome of one decision for each agent of a batch (all arrays ``(B,)``)."""

    next_state: np.ndarray  # int, where each agent goes
    action: np.ndarray  # int, the action taken (index into the model's actions)
    raised: np.ndarray  # bool, whether the current state was a local minimum and was raised
    old_value: np.ndarray  # float, U(s) before the decision
    new_value: np.ndarray  # float, U(s) after it (== old_value where not raised)


@dataclass(frozen=True, eq=False)
class WaterFlowPlanner:
    """The water-flow rule over a neighbour table.

    Attributes:
        next_state: ``(n, A)`` int, the neighbour reached by each action.
        blocked: ``(n, A)`` bool, actions that hit an obstacle (their neighbour is ``+inf``).
        terminal: ``(n,)`` bool, goal states (never raised).
        fill_speed: ``v`` in eq. 8.
    """

    next_state: np.ndarray
    blocked: np.ndarray
    terminal: np.ndarray
    fill_speed: float = 2.0

    @classmethod
    def from_model(cls, model, fill_speed=2.0):
        return cls(model.next_state, model.blocked, model.terminal, float(fill_speed))

    def decide(
        self, field: np.ndarray, rows: np.ndarray, state: np.ndarray, u: np.ndarray
    ) -> Decisions:
        """One decision for agents ``rows`` of ``field`` (shape ``(B_total, n)``), in place.

        ``state`` and ``u`` are ``(B,)``: each agent's current state and its uniform draw
        for tie-breaking. Raised potentials are written into ``field``.
        """
        nbr = self.next_state[state]  # (B, A)
        vals = field[rows[:, None], nbr]
        vals[self.blocked[state]] = np.inf
        m = vals.min(axis=1)
        cur = field[rows, state]

        local = (cur < m) & ~self.terminal[state] & np.isfinite(m)
        v = self.fill_speed
        raised_to = np.where(m == 0, m + (v - 1) * np.abs(cur), m + (v - 1) * np.abs(m))
        new = np.where(local, raised_to, cur)
        field[rows[local], state[local]] = new[local]

        # ties within a relative tolerance; an agent with no open move stays put
        tie = vals <= m[:, None] + TIE_RTOL * np.abs(m[:, None])
        n_ties = tie.sum(axis=1)
        pick = np.minimum((u * n_ties).astype(np.int64), n_ties - 1)
        action = np.argmax(tie & (np.cumsum(tie, axis=1) == pick[:, None] + 1), axis=1)
        stuck = ~np.isfinite(m)
        next_state = np.where(stuck, state, nbr[np.arange(len(state)), action])
        return Decisions(next_state, action, local, cur, new)


class DecisionStream:
    """One uniform [0, 1) number per decision for each of ``B`` agents, each from its own
    :class:`numpy.random.Generator`.

    Numbers are drawn in blocks, which gives exactly the same sequence as drawing them one by
    one: agent ``i``'s ``k``-th decision uses the ``k``-th number of its generator whether it
    runs in a batch on the grid or alone on the robot.
    """

    BLOCK = 4096  # numbers drawn at a time per agent

    def __init__(self, generators: list[np.random.Generator], block: int = BLOCK):
        self._gens = generators
        self._block = block
        self._buf = np.stack([g.random(block) for g in generators])
        self._pos = np.zeros(len(generators), dtype=np.int64)

    def take(self, agents: np.ndarray) -> np.ndarray:
        """The next number for each agent in ``agents`` (indices, no repeats)."""
        out = self._buf[agents, self._pos[agents]]
        self._pos[agents] += 1
        for i in agents[self._pos[agents] == self._block]:
            self._buf[i] = self._gens[i].random(self._block)
            self._pos[i] = 0
        return out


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
    observer=None,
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
    planner = WaterFlowPlanner.from_model(model, fill_speed)
    fields = np.array(np.broadcast_to(field, (simulations, model.n_states)), dtype=float)
    rngs = seeding.streams(seed, simulations, seeding.PLANNER)
    limits = _limits(trials, max_steps, test_step_limit)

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

    rngs = seeding.streams(seed, simulations, seeding.RANDOM_WALK)
    limits = _limits(trials, max_steps, None)
    steps, reached, collisions, raised, paths, n = _lockstep(
        model, simulations, limits, rngs, decide, record_paths, progress
    )
    return BatchResult(steps, reached, collisions, raised, None, paths, n)


# the table's two rows use "manhattan" and "zero"; "manhattan_route" is the stronger variant
HEURISTICS = ("manhattan", "zero", "manhattan_route")


def _pick(best: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Column of tie number ``floor(u * n_ties)`` (0-based, in column order) among the True
    entries of each row of ``best`` ``(B, A)``; every row needs one True entry."""
    rank = best.cumsum(axis=1)  # the first column whose rank exceeds the pick is a tie
    n_ties = rank[:, -1]
    pick = np.minimum((u * n_ties).astype(np.int64), n_ties - 1)
    return (rank > pick[:, None]).argmax(axis=1)


def _near_min(vals: np.ndarray, m: np.ndarray) -> np.ndarray:
    return vals <= m[:, None] + TIE_RTOL * np.abs(m[:, None])


def _move_cost(model: TabularModel) -> np.ndarray:
    """``(n, A)``: 1 for an open action, ``+inf`` for a blocked one."""
    return np.where(model.blocked, np.inf, 1.0)


# ------------------------------------------------------------------------------ Q-learning


def blocked_reward(model: TabularModel) -> float:
    """The reward of a blocked move: the most negative reward of the model (a maze's obstacle
    reward, the ``[rewards] obstacle`` of its world), or 0 if it has none."""
    return float(min(model.reward.min(), 0.0))


def run_q_learning(
    model: TabularModel,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    params: QLearningParams | None = None,
    test_step_limit: int | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Tabular Q-learning, ``simulations`` of ``trials`` trials each (plus a greedy test
    trial under ``test_step_limit`` when given).

    The reward of a move is :func:`blocked_reward` when it is blocked (the agent stays),
    ``R(s')`` otherwise (the goal reward on entering the goal, 0 elsewhere). Update:
    ``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))``, with no future at the
    goal. The Q table is ``(simulations, n_states, n_actions)`` and lives for a simulation.
    ``params`` defaults to :class:`QLearningParams` ``()``.
    """
    params = params or QLearningParams()
    n, n_a = model.n_states, model.n_actions
    q0 = float(max(model.reward.max(), 0.0)) if params.optimistic else 0.0
    q = np.full((simulations, n, n_a), q0)
    flat = q.reshape(-1)
    r_blocked = blocked_reward(model)
    cont = np.where(model.terminal, 0.0, params.gamma)  # no future beyond the goal
    eps, alpha = params.epsilon, params.alpha
    acts = np.arange(n_a)
    trial_of = np.zeros(simulations, dtype=np.int64)

    succ = model.next_state.reshape(-1)
    hit_of = model.blocked.reshape(-1)
    # the reward of each (state, action): the blocked-move reward, or R of the state entered
    reward_of = np.where(model.blocked, r_blocked, model.reward[model.next_state]).reshape(-1)
    no = np.zeros(simulations, dtype=bool)

    def decide(rows, state, u):
        base = (rows * n + state) * n_a
        vals = flat[base[:, None] + acts]  # (B, A)
        m = vals.max(axis=1)
        best = vals >= m[:, None] - TIE_RTOL * np.abs(m[:, None])
        if eps > 0:
            e = eps if test_step_limit is None else np.where(trial_of[rows] == trials, 0.0, eps)
            explore = u < e
            rand = np.minimum((u / np.where(explore, e, 1.0) * n_a).astype(np.int64), n_a - 1)
            action = np.where(explore, rand, _pick(best, (u - e) / (1 - e)))
        else:
            action = _pick(best, u)
        sa = state * n_a + action
        nxt = succ[sa]
        future = flat[((rows * n + nxt) * n_a)[:, None] + acts].max(axis=1)
        i = base + action
        flat[i] += alpha * (reward_of[sa] + cont[nxt] * future - flat[i])
        return nxt, hit_of[sa], no[: len(state)]

    def trial_end(sim, *_):
        trial_of[sim] += 1

    rngs = seeding.streams(seed, simulations, seeding.Q_LEARNING)
    limits = _limits(trials, max_steps, test_step_limit)
    steps, reached, collisions, raised, paths, d = _lockstep(
        model,
        simulations,
        limits,
        rngs,
        decide,
        record_paths,
        progress,
        trial_end if (test_step_limit is not None and eps > 0) else None,
    )
    return BatchResult(steps, reached, collisions, raised, None, paths, d)


def q_learning_parameters(params: QLearningParams) -> dict:
    """The parameters of a Q-learning run, for result documents."""
    return asdict(params)


# ----------------------------------------------------------------------------------- LRTA*


def run_lrta_star(
    model: TabularModel,
    *,
    heuristic: str,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    test_step_limit: int | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """LRTA* (Korf 1990) with unit costs, ``simulations`` of ``trials`` trials each.

    Each decision at ``s``: ``f(s') = 1 + h(s')`` over the successors of its open actions,
    ``h(s) <- max(h(s), min f)``, and a move to a successor of least ``f``. ``h`` starts as
    :func:`initial_heuristic` and persists across the trials of a simulation. ``raised``
    counts the decisions that increased ``h``; blocked actions are never taken.
    """
    n, n_a = model.n_states, model.n_actions
    h = np.array(np.broadcast_to(initial_heuristic(model, heuristic), (simulations, n)))
    flat = h.reshape(-1)
    cost = _move_cost(model)
    succ = model.next_state.reshape(-1)
    no = np.zeros(simulations, dtype=bool)

    def decide(rows, state, u):
        f = flat[(rows * n)[:, None] + model.next_state[state]] + cost[state]  # (B, A)
        m = f.min(axis=1)
        at = rows * n + state
        cur = flat[at]
        lift = (m > cur) & np.isfinite(m)
        flat[at] = np.where(lift, m, cur)
        # h and f are whole numbers: exact ties are the planner's ties. With every action
        # blocked all of them tie and a blocked action's successor is the state itself.
        action = _pick(f == m[:, None], u)
        return succ[state * n_a + action], no[: len(state)], lift

    rngs = seeding.streams(seed, simulations, seeding.LRTA_STAR)
    limits = _limits(trials, max_steps, test_step_limit)
    steps, reached, collisions, raised, paths, d = _lockstep(
        model, simulations, limits, rngs, decide, record_paths, progress
    )
    return BatchResult(steps, reached, collisions, raised, None, paths, d)


# ------------------------------------------------------------------------ plain descent


def run_plain_apf(
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
) -> BatchResult:
    """Steepest descent on the fixed potential ``field`` ``(n_states,)``: no water, no memory.

    Each decision moves to the neighbour of least potential (blocked actions count as
    ``+inf``; ties as the planner breaks them), unless the current state lies strictly below
    all its neighbours and is not the goal: then the trial ends there, outcome
    ``local_minimum`` (that decision is not a step). A plateau (a neighbour as low as the
    state) is walked on, and may run to the step limit. It is the water-flow planner with
    the fill replaced by a stop, and draws from the planner's stream
    (:data:`apf_robot.method.seeding.PLANNER`): with the same seed, its first trial follows
    the method's first trial exactly up to the method's first filled minimum.
    """
    u_field = np.asarray(field, dtype=float)
    if u_field.shape != (model.n_states,):
        raise ValueError(f"field must have shape ({model.n_states},), got {u_field.shape}")
    stopped = np.zeros((simulations, trials), dtype=bool)

    # a blocked action's neighbour is +inf (as in the planner); precomputed per state
    nbr_u = np.where(model.blocked, np.inf, u_field[model.next_state])
    low = nbr_u.min(axis=1)
    pit = ((u_field < low) & ~model.terminal) | ~np.isfinite(low)  # strict local minima
    succ = model.next_state.reshape(-1)
    n_a = model.n_actions
    no = np.zeros(simulations, dtype=bool)

    def decide(rows, state, u):
        vals = nbr_u[state]
        action = _pick(_near_min(vals, low[state]), u)
        stop = pit[state]
        return (
            np.where(stop, state, succ[state * n_a + action]),
            no[: len(state)],
            no[: len(state)],
            stop,
        )

    rngs = seeding.streams(seed, simulations, seeding.PLANNER)
    limits = _limits(trials, max_steps, None)
    steps, reached, collisions, raised, paths, d = _lockstep(
        model, simulations, limits, rngs, decide, record_paths, progress, stopped=stopped
    )
    return BatchResult(steps, reached, collisions, raised, None, paths, d, stopped)
