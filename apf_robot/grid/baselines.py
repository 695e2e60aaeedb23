"""The method's peers on the grid: Q-learning, LRTA*, plain potential-field descent and the
random walk.

Each learner runs a batch of simulations through the same engine as the method
(`apf_robot.grid.runner.run_batch`: one compiled loop per simulation, spread over the
cores, from `apf_robot.grid.kernels`), with the same trials and step limits, and
returns the same `BatchResult`. A simulation is a sequence
of trials that share what the learner has learned (a Q table, a heuristic table);
simulations are independent and each starts from scratch. Every decision takes exactly one
uniform number from the simulation's own stream
([`apf_robot.method.seeding`][apf_robot.method.seeding]), so a simulation's results do not depend on
the batch it runs in.

- `run_q_learning`: tabular Q-learning (Watkins 1989), epsilon-greedy, model-free: it
  finds walls by bumping into them (the obstacle reward, the agent stays) and failure states
  (lava) by entering them (the trial ends ``failed``);
- `run_lrta_star`: Korf's (1990) Learning Real-Time A* with unit costs. It knows the
  transition table (it looks one step ahead, as LRTA* does) and learns a heuristic table;
  it treats a move into a failure state as blocked, so it never enters one;
- `run_dstar_lite`: D* Lite (Koenig and Likhachev 2002, the optimized version with the key
  modifier) with unit costs, on the known map or, with the free-space assumption, on a map
  it learns by sensing (the learned map persists across trials: its memory);
- `run_random_walk`: a uniform random walk, the reference row of the baselines table;
- `run_plain_apf`: steepest descent on the untouched field (eqs. 5-7) without water
  flow, as classical potential-field planners do; a trial ends at the first strict local
  minimum (outcome ``local_minimum``).

**Ties** are broken by the water-flow planner's one rule
([`apf_robot.method.planner`][apf_robot.method.planner]: ``tie_threshold``, ``tie_pick`` and
``tie_scan``): the candidates within a relative ``1e-12`` of the best, tie number ``floor(u *
n_ties)`` in action order, with ``u`` the decision's uniform number. D* Lite alone is
deterministic: it takes the first action in action order (down, up, right, left) on a
shortest path of what it believes, and draws its number unused."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.budget import check_budget
from apf_robot.errors import InputError
from apf_robot.grid.belief import Unknown
from apf_robot.grid.runner import BatchResult, Tables, run_batch, step_limits
from apf_robot.grid.sensing import found_size
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel

# the table's two rows use "manhattan" and "zero"; "manhattan_route" is the stronger variant
HEURISTICS = ("manhattan", "zero", "manhattan_route")


def _move_cost(model: TabularModel) -> np.ndarray:
    """``(n, A)``: 1 for an open action, ``+inf`` for a blocked one."""
    return np.where(model.blocked, np.inf, 1.0)


# ------------------------------------------------------------------------------ Q-learning


@dataclass(frozen=True)
class QLearningParams:
    """Tabular Q-learning's parameters, and why the defaults are what they are.

    The baseline should be the Q-learning a careful user would run on *these* worlds, which
    are deterministic and reward only the goal:

    - ``alpha = 1.0`` (learning rate): with deterministic transitions and rewards, one
      sample of ``r + gamma max Q(s')`` is the exact target, so averaging over samples only
      slows learning; ``alpha = 1`` is deterministic Q-learning (Mitchell, *Machine
      Learning*, 1997, section 13.3), which converges in deterministic worlds.
    - ``gamma = 0.99`` (discount): with a reward at the goal only, the greedy policy prefers
      the shorter of two paths only because of discounting, and must still tell paths apart
      at the far end of an 83-step optimum (``0.99**83 = 0.43``, so values along it stay
      well above rounding); values nearer 1 separate neighbouring path lengths less.
    - ``optimistic = True``: the table starts at the goal reward, an upper bound on every
      return (rewards other than the goal's are <= 0, and the goal's is discounted), so every
      untried action looks better than any tried one and the greedy agent explores
      systematically ("optimism in the face of uncertainty": Sutton & Barto, 2018, section
      2.6). From a zero table, a goal-only reward gives nothing to follow until the goal is
      first found by chance, so the first trial is a random walk; Koenig & Simmons (1996)
      show that this is exponential in the worst case, and optimistic initialisation
      polynomial. ``optimistic = False`` starts from zeros.
    - ``epsilon = 0.0`` (exploration rate, in ``[0, 1)``): optimism already makes the agent
      try every action it has not ruled out, and in a deterministic world random actions add
      only detours.
      With ``epsilon > 0`` no learning trial can be relied on to be optimal (at 0.05 the
      83-step path is free of random moves with probability ``0.95**83 = 1.4 %``), so the
      learning curve would never settle whatever was learned. With ``epsilon > 0`` the test
      trial of Table 1's protocol is greedy (epsilon 0).

    One uniform number per decision does both jobs: below ``epsilon`` it picks the random
    action (``floor(u / epsilon * A)``), otherwise it breaks ties between greedy actions
    (``(u - epsilon) / (1 - epsilon)`` is uniform again).
    """

    alpha: float = 1.0
    gamma: float = 0.99
    epsilon: float = 0.0
    optimistic: bool = True

    def __post_init__(self):
        for name, ok, rule in (
            ("alpha", lambda v: 0 < v <= 1, "(0, 1]"),
            ("gamma", lambda v: 0 <= v < 1, "[0, 1) (a goal-only reward needs discounting)"),
            ("epsilon", lambda v: 0 <= v < 1, "[0, 1)"),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not ok(v):
                raise ValueError(f"QLearningParams: {name} must be in {rule}, got {v!r}")


def blocked_reward(model: TabularModel) -> float:
    """The reward of a blocked move: the most negative reward of the model (a maze's obstacle
    reward, the ``[rewards] obstacle`` of its world), or 0 if it has none."""
    return float(min(model.reward.min(), 0.0))


@E.takes_engine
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
    engine: E.Engine = "auto",
) -> BatchResult:
    """Tabular Q-learning, ``simulations`` of ``trials`` trials each (plus a greedy test
    trial under ``test_step_limit`` when given).

    The reward of a move is `blocked_reward` when it is blocked (the agent stays),
    ``R(s')`` otherwise (the goal reward on entering the goal, 0 elsewhere). Update:
    ``Q(s, a) += alpha (r + gamma max_a' Q(s', a') - Q(s, a))``, with no future at the
    goal. A move into a failure state earns that state's reward (the obstacle reward, in a
    maze) and ends the trial ``failed``, with no future (terminal: no bootstrap). The Q table
    is ``(simulations, n_states, n_actions)`` and lives for a simulation.
    ``params`` defaults to `QLearningParams` ``()``.
    """
    params = params or QLearningParams()
    n, n_a = model.n_states, model.n_actions
    check_budget(n * n_a, simulations, trials + (test_step_limit is not None))  # the Q table
    q0 = float(max(model.reward.max(), 0.0)) if params.optimistic else 0.0
    q = np.full((simulations, n * n_a), q0)
    r_blocked = blocked_reward(model)
    # no future beyond the goal, nor beyond a failure state (the trial ends there too)
    cont = np.where(model.ends != 0, 0.0, params.gamma)
    # the reward of each (state, action): the blocked-move reward, or R of the state entered
    reward_of = np.where(model.blocked, r_blocked, model.reward[model.next_state]).reshape(-1)
    limits = step_limits(trials, max_steps, test_step_limit)
    # with a test trial, it (trial number `trials`) is greedy
    greedy_trial = trials if test_step_limit is not None else len(limits) + 1
    before = (
        np.ascontiguousarray(model.next_state).reshape(-1),
        np.ascontiguousarray(model.blocked).reshape(-1),
        model.ends,
        q,
        reward_of,
        cont,
        n_a,
        int(model.start),
        limits,
        float(params.alpha),
        float(params.epsilon),
        greedy_trial,
    )
    rngs = seeding.streams(seed, simulations, seeding.Q_LEARNING)
    return run_batch(
        model,
        Tables("q_many", before, scratch=n_a),
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
    )


def q_learning_parameters(params: QLearningParams) -> dict:
    """The parameters of a Q-learning run, for result documents."""
    return asdict(params)


# ----------------------------------------------------------------------------------- LRTA*


def manhattan_heuristic(model: TabularModel, route: bool = False) -> np.ndarray:
    """``(n_states,)``: each state's Manhattan distance (in cells) to its next sub-goal.

    The sub-goal of a plane below the last (no key yet) is the set of states a move enters
    when it takes the agent up a plane (the key, held); that of the last plane is the
    terminal states (the goal). The distance is to the nearest sub-goal cell, 0 where a
    plane has none. Both variants never overestimate the remaining steps and drop by at most
    one per move (they are consistent):

    - ``route=False`` (the ``manhattan`` heuristic): the distance to the next sub-goal only.
      It jumps at the key: beside it ``h = 1``, on it (key held) ``h`` is the key's distance
      to the goal, so LRTA* first shuns the key and must raise the keyless plane around it;
    - ``route=True`` (``manhattan_route``): the Manhattan length of the whole remaining
      route, to the next sub-goal and from there on (to the key, plus the key's distance to
      the goal), which has no such jump and is never below ``route=False``.

    Needs a model on a grid (``model.space``).
    """
    space = model.space
    if space is None:
        raise ValueError(f"the Manhattan heuristic needs a model on a grid; {model.name} has none")
    r, c, plane = space.all_cells()
    up = (plane[model.next_state] == plane[:, None] + 1) & ~model.blocked
    h = np.zeros(model.n_states)
    for p in reversed(range(space.planes)):  # the last plane first: a route ends there
        if p < space.planes - 1:
            goal_states = np.unique(model.next_state[(plane == p)[:, None] & up])
        else:
            goal_states = np.flatnonzero(model.terminal & (plane == p))
        if goal_states.size == 0:
            continue
        on = plane == p
        dist = np.abs(r[on, None] - r[goal_states]) + np.abs(c[on, None] - c[goal_states])
        h[on] = (dist + (h[goal_states] if route else 0.0)).min(axis=1)
    return h


def initial_heuristic(model: TabularModel, heuristic: str) -> np.ndarray:
    """The starting heuristic table ``(n_states,)`` by name (one of `HEURISTICS`):
    ``manhattan``, ``zero``, or ``manhattan_route`` (see `manhattan_heuristic`)."""
    if heuristic in ("manhattan", "manhattan_route"):
        return manhattan_heuristic(model, route=heuristic == "manhattan_route")
    if heuristic == "zero":
        return np.zeros(model.n_states)
    raise ValueError(f"unknown heuristic '{heuristic}'; choose one of {', '.join(HEURISTICS)}")


@E.takes_engine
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
    engine: E.Engine = "auto",
    heuristic_model: TabularModel | None = None,
) -> BatchResult:
    """LRTA* (Korf 1990) with unit costs, ``simulations`` of ``trials`` trials each.

    ``heuristic_model`` is the model the initial heuristic is computed on: in a world the
    agent does not know, the believed one (`apf_robot.grid.belief.believed_model`); by
    default ``model``. Its decisions read only its neighbours, which it always senses, so
    it needs no other change there.

    Each decision at ``s``: ``f(s') = 1 + h(s')`` over the successors of its open actions,
    ``h(s) <- max(h(s), min f)``, and a move to a successor of least ``f``. ``h`` starts as
    `initial_heuristic` and persists across the trials of a simulation. ``raised``
    counts the decisions that increased ``h``; blocked actions are never taken. LRTA* knows
    the model, so a move into a failure state counts as blocked (cost ``+inf``, as if ``h``
    were ``+inf`` there): it never enters one, and stays put when every move is closed.
    """
    n, n_a = model.n_states, model.n_actions
    check_budget(n, simulations, trials + (test_step_limit is not None))  # the h table
    h0 = initial_heuristic(heuristic_model or model, heuristic)
    h = np.array(np.broadcast_to(h0, (simulations, n)), order="C")
    limits = step_limits(trials, max_steps, test_step_limit)
    # LRTA* knows the model: a move into a failure state is a blocked one (cost +inf, the
    # agent stays), as if h were +inf there; so it never enters one (all False: unchanged)
    into_failure = model.ends[model.next_state] == 2
    nxt = np.where(into_failure, np.arange(n)[:, None], model.next_state)
    nxt = nxt.astype(model.next_state.dtype)
    before = (
        np.ascontiguousarray(nxt).reshape(-1),
        np.where(into_failure, np.inf, _move_cost(model)).reshape(-1),
        model.ends,
        h,
        n_a,
        int(model.start),
        limits,
    )
    rngs = seeding.streams(seed, simulations, seeding.LRTA_STAR)
    return run_batch(
        model,
        Tables("lrta_many", before, scratch=n_a),
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
    )


# --------------------------------------------------------------------------------- D* Lite

_MOVES = {"down": (1, 0), "up": (-1, 0), "right": (0, 1), "left": (0, -1)}


@dataclass(frozen=True, eq=False)
class DStarTables:
    """What D* Lite's kernel reads of a model (shared by every simulation), and the belief it
    starts from. Shapes: ``n`` states, ``A`` actions, ``m`` moves that may lead somewhere.

    Attributes:
        true_next: ``(n * A,)`` int64, where each move really leads (the state itself when
            it is blocked or enters a failure state: D* Lite never enters one).
        true_cost: ``(n * A,)`` 1.0, or ``+inf`` for a blocked move (or one into a failure).
        free_next: ``(n * A,)`` int64, where each move leads if its target cell is free (the
            free-space assumption; the map's edge is known: a move off it stays).
        free_cost: ``(n * A,)`` 1.0, ``+inf`` off the map.
        target_cell: ``(n * A,)`` int64, the cell a move enters as its plane-0 state (its
            flat index in a ``(rows, cols)`` array, `apf_robot.method.space.state_at`), -1
            off the map.
        pred_ptr: ``(n + 1,)``; ``pred_move[pred_ptr[u]:pred_ptr[u + 1]]`` are the moves
            ``s * A + a`` that lead to ``u`` believed or truly (D* Lite's Pred(u)).
        pred_move: ``(m,)`` int64.
        cell_ptr: ``(cells + 1,)``; ``cell_move[cell_ptr[c]:cell_ptr[c + 1]]`` are the
            moves into cell ``c`` (on every plane): what knowing ``c`` reveals.
        cell_move: int64.
        goals: the goal (terminal) states, int64.
        row: ``(n,)`` int64, each state's row (the heuristic's Manhattan distance).
        col: ``(n,)`` int64, each state's column.
        opaque: ``(rows, cols)`` bool, cells that block the line of sight (walls, doors:
            the keyless plane's obstacles).
    """

    true_next: np.ndarray
    true_cost: np.ndarray
    free_next: np.ndarray
    free_cost: np.ndarray
    target_cell: np.ndarray
    pred_ptr: np.ndarray
    pred_move: np.ndarray
    cell_ptr: np.ndarray
    cell_move: np.ndarray
    goals: np.ndarray
    row: np.ndarray
    col: np.ndarray
    opaque: np.ndarray


def dstar_tables(model: TabularModel) -> DStarTables:
    """`DStarTables` of a model on a grid whose actions are the four moves.

    Raises:
        InputError: the model has no grid (``model.space``) or other actions.
    """
    space = model.space
    if space is None:
        raise InputError(f"dstar_lite: {model.name} has no grid; D* Lite here needs cells to sense")
    unknown = [a for a in model.action_names if a not in _MOVES]
    if unknown:
        raise InputError(
            f"dstar_lite: {model.name}'s actions {', '.join(unknown)} are not moves on the grid; "
            "D* Lite needs down, up, right, left"
        )
    n, n_a = model.n_states, model.n_actions
    rows, cols = space.rows, space.cols
    r, c, plane = (a.astype(np.int64) for a in space.all_cells())
    own = np.arange(n, dtype=np.int64)[:, None]
    into_failure = model.ends[model.next_state] == 2
    shut = model.blocked | into_failure
    true_next = np.where(shut, own, model.next_state).astype(np.int64)
    true_cost = np.where(shut, np.inf, 1.0)
    dr = np.array([_MOVES[a][0] for a in model.action_names], dtype=np.int64)
    dc = np.array([_MOVES[a][1] for a in model.action_names], dtype=np.int64)
    tr, tc = r[:, None] + dr, c[:, None] + dc
    on_map = (tr >= 0) & (tr < rows) & (tc >= 0) & (tc < cols)
    cell = np.where(on_map, space.index(np.clip(tr, 0, rows - 1), np.clip(tc, 0, cols - 1)), -1)
    # a free cell entered from plane p: the state an open move into it gives (the key's
    # cell lifts the agent to the key plane), else the cell on plane p
    cells = space.n // space.planes
    enter_of = np.arange(space.n, dtype=np.int64).reshape(space.planes, cells)
    open_ = ~shut & on_map
    enter_of[plane[:, None].repeat(n_a, 1)[open_], cell[open_]] = true_next[open_]
    enter = np.where(on_map, enter_of[plane[:, None], np.where(on_map, cell, 0)], own)
    free_next = np.where(open_, true_next, enter).astype(np.int64)
    free_cost = np.where(on_map, 1.0, np.inf)
    moves = np.arange(n * n_a, dtype=np.int64)
    src = moves // n_a
    a_to, b_to = free_next.reshape(-1), true_next.reshape(-1)
    keep_a = a_to != src
    keep_b = (b_to != src) & (b_to != a_to)
    to = np.concatenate([a_to[keep_a], b_to[keep_b]])
    via = np.concatenate([moves[keep_a], moves[keep_b]])
    order = np.argsort(to, kind="stable")
    pred_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(to, minlength=n), out=pred_ptr[1:])
    flat_cell = cell.reshape(-1)
    into = np.flatnonzero(flat_cell >= 0)
    corder = into[np.argsort(flat_cell[into], kind="stable")]
    cell_ptr = np.zeros(cells + 1, dtype=np.int64)
    np.cumsum(np.bincount(flat_cell[into], minlength=cells), out=cell_ptr[1:])
    planes = model.obstacle.reshape(space.shape)
    goals = np.flatnonzero(model.terminal).astype(np.int64)
    return DStarTables(
        true_next.reshape(-1),
        true_cost.reshape(-1),
        free_next.reshape(-1),
        free_cost.reshape(-1),
        flat_cell,
        pred_ptr,
        via[order],
        cell_ptr,
        corder.astype(np.int64),
        goals,
        r,
        c,
        planes[0].copy(),
    )


def dstar_memory(
    model: TabularModel, t: DStarTables, start_known: np.ndarray, simulations: int
) -> tuple[np.ndarray, ...]:
    """What D* Lite learns, one row per simulation, before its first decision: the known
    cells ``(simulations, rows, cols)`` (from ``start_known``), the believed moves and their
    costs (the truth where the target cell is known, the free-space guess elsewhere), g and
    rhs (infinite) with the two key rows, the heap and each state's place in it (-1: queued
    nowhere), and the search's meta row ``[queue size, k_m, s_last, started]``."""
    rows, cols = start_known.shape
    n, n_a = model.n_states, model.n_actions
    known = np.array(np.broadcast_to(start_known, (simulations, rows, cols)), order="C")
    on_map = t.target_cell >= 0
    believed_known = ~on_map | start_known.reshape(-1)[np.where(on_map, t.target_cell, 0)]
    cnxt = np.where(believed_known, t.true_next, t.free_next)
    ccost = np.where(believed_known, t.true_cost, t.free_cost)
    values = np.zeros((simulations, 4 * n))
    values[:, : 2 * n] = np.inf
    places = np.zeros((simulations, 2 * n), dtype=np.int64)
    places[:, n:] = -1
    return (
        known,
        np.array(np.broadcast_to(cnxt, (simulations, n * n_a)), order="C"),
        np.array(np.broadcast_to(ccost, (simulations, n * n_a)), order="C"),
        values,
        places,
        np.zeros((simulations, 4), dtype=np.int64),
    )


def dstar_arguments(
    model: TabularModel,
    t: DStarTables,
    opaque: np.ndarray,
    radius: int,
    limits: np.ndarray,
    memory: tuple[np.ndarray, ...],
) -> tuple[Any, ...]:
    """The ``dstar_many`` kernel's arguments before the streams: ``model``'s tables ``t``,
    the truth the agent senses (``opaque``, within ``radius`` cells), the trials' step
    ``limits`` and D* Lite's ``memory`` (`dstar_memory`, kept across calls in place), with
    fresh scratch rows."""
    known, cnxt, ccost, values, places, meta = memory
    simulations = known.shape[0]
    return (
        t.true_next,
        t.true_cost,
        t.pred_ptr,
        t.pred_move,
        t.cell_ptr,
        t.cell_move,
        model.ends,
        t.goals,
        t.row,
        t.col,
        opaque,
        radius,
        model.n_actions,
        int(model.start),
        limits,
        values,
        places,
        cnxt,
        ccost,
        known,
        np.zeros((simulations, found_size(radius, t.opaque.shape)), dtype=np.int64),
        np.zeros((simulations, int(np.diff(t.pred_ptr).max()) + 1), dtype=np.int64),
        meta,
    )


@E.takes_engine
def run_dstar_lite(
    model: TabularModel,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    unknown: Unknown | None = None,
    test_step_limit: int | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """D* Lite (Koenig and Likhachev 2002, Fig. 4: the optimized version, with the key
    modifier k_m), unit costs, ``simulations`` of ``trials`` trials each.

    The search runs backward from the goal states over predecessors (a state's plane, the
    key held or not, is part of it), with the Manhattan distance between cells as its
    heuristic. Without ``unknown`` it knows the map, and trial 1 is a breadth-first
    optimum. With ``unknown`` (`apf_robot.grid.belief.unknown_run`) it starts from the
    free-space assumption, as the method does: every cell not in ``unknown.known`` (the
    map's border) is believed free, the key's cell lifting the agent to the key plane;
    before each move it senses (`apf_robot.grid.sensing.sense`, ``unknown.radius``
    cells), each newly known cell reveals the true moves into it (a wall, a door, lava, an
    occupancy map's cuts), and D* Lite repairs its search. What it learned (the map, g and
    rhs) persists across the trials of a simulation: it is the learner's memory.

    Each move is the first action in action order (down, up, right, left) with the least
    ``c(s, s') + g(s')``: a shortest path of the believed map, the tie rule (deterministic;
    the decision's uniform number is drawn and not used). With no route believed the agent
    stays (a step, to the step limit). A move into a failure state counts as blocked, once
    its cell is known. ``raised`` counts the states each trial's searches expanded;
    ``collisions`` moves into what was not yet sensed (none: the radius is at least 1).
    In an unknown world the result's ``discovered``, ``obstacles_found`` (the opaque cells:
    walls, doors) and ``known`` are set, as the method's are.

    Raises:
        InputError: a model without a grid of four moves, or ``unknown`` of another shape.
    """
    t = dstar_tables(model)
    rows, cols = t.opaque.shape
    if unknown is not None and unknown.known.shape != (rows, cols):
        raise InputError(
            f"dstar_lite: unknown.known is {unknown.known.shape}, the model's grid ({rows}, {cols})"
        )
    n, n_a = model.n_states, model.n_actions
    # g, rhs, the heap's four rows, the believed moves (2 A) per state; the known cells
    check_budget(
        n * (6 + 2 * n_a), simulations, trials + (test_step_limit is not None), cells=t.opaque.size
    )
    start_known = np.ones((rows, cols), dtype=bool) if unknown is None else unknown.known
    opaque = t.opaque if unknown is None else np.ascontiguousarray(unknown.opaque)
    radius = 1 if unknown is None else int(unknown.radius)
    memory = dstar_memory(model, t, start_known, simulations)
    known = memory[0]
    limits = step_limits(trials, max_steps, test_step_limit)
    before = dstar_arguments(model, t, opaque, radius, limits, memory)
    rngs = seeding.streams(seed, simulations, seeding.DSTAR_LITE)
    return run_batch(
        model,
        Tables("dstar_many", before),
        known=None if unknown is None else known,
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
    )


# ------------------------------------------------------------------------ plain descent


def plain_descent_arguments(
    model: TabularModel, u: np.ndarray, limits: np.ndarray
) -> tuple[Any, ...]:
    """The ``plain_descent_many`` kernel's arguments before the streams, for the potential
    ``u`` ``(n_states,)``: each state's neighbours' potentials (a blocked action's
    neighbour is ``+inf``, as in the planner), their least, and the strict local minima
    where a trial stops."""
    nbr_u = np.where(model.blocked, np.inf, u[model.next_state])
    low = nbr_u.min(axis=1)
    pit = ((u < low) & ~model.terminal) | ~np.isfinite(low)  # strict local minima
    return (
        np.ascontiguousarray(model.next_state).reshape(-1),
        model.ends,
        np.ascontiguousarray(nbr_u).reshape(-1),
        low,
        pit,
        model.n_actions,
        int(model.start),
        limits,
    )


def random_walk_arguments(model: TabularModel, limits: np.ndarray) -> tuple[Any, ...]:
    """The ``random_walk_many`` kernel's arguments before the streams."""
    return (
        np.ascontiguousarray(model.next_state).reshape(-1),
        np.ascontiguousarray(model.blocked).reshape(-1),
        model.ends,
        model.n_actions,
        int(model.start),
        limits,
    )


@E.takes_engine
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
    engine: E.Engine = "auto",
) -> BatchResult:
    """Steepest descent on the fixed potential ``field`` ``(n_states,)``: no water, no memory.

    Each decision moves to the neighbour of least potential (blocked actions count as
    ``+inf``; ties as the planner breaks them), unless the current state lies strictly below
    all its neighbours and is not the goal: then the trial ends there, outcome
    ``local_minimum`` (that decision is not a step). A plateau (a neighbour as low as the
    state) is walked on, and may run to the step limit. A failure state is entered only if
    ``field`` is finite there and it is the lowest neighbour (the method's field is ``+inf``
    on it); the trial then ends ``failed``. It is the water-flow planner with
    the fill replaced by a stop, and draws from the planner's stream
    (`apf_robot.method.seeding.PLANNER`): with the same seed, its first trial follows
    the method's first trial exactly up to the method's first filled minimum.
    """
    check_budget(model.n_states, simulations, trials, fields=False)
    u_field = np.asarray(field, dtype=float)
    if u_field.shape != (model.n_states,):
        raise ValueError(f"field must have shape ({model.n_states},), got {u_field.shape}")

    limits = step_limits(trials, max_steps)
    before = plain_descent_arguments(model, u_field, limits)
    rngs = seeding.streams(seed, simulations, seeding.PLANNER)
    return run_batch(
        model,
        Tables("plain_descent_many", before),
        stops=True,
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
    )


@E.takes_engine
def run_random_walk(
    model: TabularModel,
    *,
    simulations: int,
    trials: int = 1,
    max_steps: int,
    seed: int,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    engine: E.Engine = "auto",
) -> BatchResult:
    """A uniform random walk: each step one of the actions, blocked ones included (they leave
    the agent in place and count as collisions). It enters failure states, and such a trial
    ends ``failed``."""
    check_budget(model.n_states, simulations, trials, fields=False)
    rngs = seeding.streams(seed, simulations, seeding.RANDOM_WALK)
    limits = step_limits(trials, max_steps)
    before = random_walk_arguments(model, limits)
    return run_batch(
        model,
        Tables("random_walk_many", before),
        simulations=simulations,
        limits=limits,
        rngs=rngs,
        record_paths=record_paths,
        progress=progress,
        engine=engine,
    )
