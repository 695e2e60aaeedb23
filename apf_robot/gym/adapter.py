"""From Gymnasium to the method: a toy-text environment as a
[`TabularModel`][apf_robot.method.model.TabularModel].

[`from_gymnasium`][apf_robot.gym.adapter.from_gymnasium] reads a discrete environment's transition
table ``env.unwrapped.P[s][a] = [(probability, next_state, reward, terminated)]`` and its grid
layout (FrozenLake's ``desc``, CliffWalking's ``shape``), and builds the paper's RL model:

- **states** are the environment's own: state ``s`` is cell ``(s // cols, s % cols)``, which
  is [`StateSpace`][apf_robot.method.space.StateSpace] ``(rows, cols)``'s numbering; coordinates
  are ``(row, col)``;
- **actions** keep the environment's order and are named by the move they make (FrozenLake:
  left, down, right, up; CliffWalking: up, right, down, left). Each action's direction is
  read from ``P`` (the move most of its transitions make);
- **the step reward** ``c`` is the most common transition reward in ``P`` (0 in FrozenLake,
  -1 in CliffWalking). Every move pays it, so it favours no state and is taken out: a
  state's reward is ``R(s') = (reward for entering s') - c``. States with ``R < 0`` are
  repulsive sources, states with ``R > 0`` attractive ones (eqs. 5-6);
- **a move the environment refuses** (``P`` leaves the agent where it is: off the map) is
  *blocked*;
- **a terminal state** (entered with ``terminated=True``) is a *success*, i.e. a goal
  (``terminal=True``), if ``R > 0``, or if ``c < 0`` and ``R >= 0`` (every step costs, so
  ending is the goal; its gain is then ``|c|`` when ``R == 0``). Otherwise it is a *failure*
  (FrozenLake's holes: reward 0 with a step reward of 0): an obstacle state with reward
  ``-g``, ``g`` the largest goal gain (so a failure repels as strongly as the goal
  attracts), and every move into it is blocked, so the planner never enters it;
- **a move that lands somewhere other than its target cell** (CliffWalking's cliff sends the
  agent back to the start with -100) is attributed to the *intended* target cell: that cell
  becomes an obstacle state with ``R = reward - c`` (-99 on the cliff) and moves into it
  are blocked. A move back to the start would leave the start as its own neighbour, and
  ``U(start) < U(start)`` never holds, so the planner could not raise it and would loop.

Refused, each with one `ArgumentError` (an `InputError`): an environment without ``P`` or
without a grid layout
(Taxi, say), a stochastic ``P`` (``is_slippery=True``: the planner assumes deterministic
transitions), no single start state, and a reward (or termination, or landing elsewhere) that
depends on the move rather than only on the state entered.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np

from apf_robot.errors import ArgumentError
from apf_robot.method.model import TabularModel
from apf_robot.method.space import StateSpace

DIRECTIONS = {(1, 0): "down", (-1, 0): "up", (0, 1): "right", (0, -1): "left"}
SUPPORTED = (
    "supported are discrete toy-text environments with a transition table P and a grid "
    "layout (FrozenLake-v1 with is_slippery=False, CliffWalking-v1)"
)


def _name(env: Any) -> str:
    u = getattr(env, "unwrapped", env)
    spec = getattr(env, "spec", None) or getattr(u, "spec", None)
    return spec.id if spec is not None else type(u).__name__


def _layout(env: Any, n: int, name: str) -> StateSpace:
    """The grid of a toy-text environment, checked against its number of states."""
    u = getattr(env, "unwrapped", env)
    desc = getattr(u, "desc", None)
    shape = getattr(u, "shape", None)
    if desc is not None and np.ndim(desc) == 2:
        rows, cols = np.shape(desc)
    elif shape is not None and len(shape) == 2:
        rows, cols = (int(v) for v in shape)
    else:
        raise ArgumentError(f"{name} has no grid layout (desc or shape); {SUPPORTED}")
    space = StateSpace(int(rows), int(cols))
    if space.n != n:
        raise ArgumentError(
            f"{name}'s layout has {rows}x{cols} cells but P has {n} states, so its states "
            f"are not grid cells; {SUPPORTED}"
        )
    return space


def _transitions(
    P: Any, n: int, n_actions: int, name: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(next, reward, done)``, each ``(n, A)``, of a deterministic table; ValueError if not."""
    nxt = np.zeros((n, n_actions), dtype=np.int64)
    rew = np.zeros((n, n_actions))
    done = np.zeros((n, n_actions), dtype=bool)
    for s in range(n):
        for a in range(n_actions):
            outcomes = {(int(s2), float(r), bool(d)) for p, s2, r, d in P[s][a] if p > 0}
            if len(outcomes) != 1:
                raise ArgumentError(
                    f"{name} is stochastic: action {a} in state {s} has {len(outcomes)} "
                    "outcomes; the water-flow planner assumes deterministic transitions "
                    "(make FrozenLake with is_slippery=False)"
                )
            ((nxt[s, a], rew[s, a], done[s, a]),) = outcomes
    return nxt, rew, done


def _directions(space: StateSpace, nxt: np.ndarray, name: str) -> np.ndarray:
    """``(A, 2)`` row and column step of each action: the move most of its transitions make."""
    r, c, _ = space.all_cells()
    r2, c2, _ = space.cell(nxt)
    deltas = []
    for a in range(nxt.shape[1]):
        moves = Counter(zip((r2[:, a] - r).tolist(), (c2[:, a] - c).tolist(), strict=True))
        moves.pop((0, 0), None)
        delta = moves.most_common(1)[0][0] if moves else None
        if delta not in DIRECTIONS:
            raise ArgumentError(
                f"{name}: action {a} is not a one-cell move on the grid; {SUPPORTED}"
            )
        deltas.append(delta)
    if len(set(deltas)) != len(deltas):
        raise ArgumentError(f"{name}: two actions make the same move; {SUPPORTED}")
    return np.array(deltas, dtype=np.int64)


def _entering(target: Any, inside: Any, values: Any, n: int, what: str, name: str) -> np.ndarray:
    """The one value of ``values`` per state entered (NaN where none); ValueError if several."""
    out = np.full(n, np.nan)
    t, v = target[inside], values[inside].astype(float)
    for s in np.unique(t):
        vs = np.unique(v[t == s])
        if vs.size > 1:
            raise ArgumentError(
                f"{name}: the moves into state {s} differ in {what} ({vs.tolist()}); the "
                f"model needs {what} to depend only on the state entered"
            )
        out[s] = vs[0]
    return out


def from_gymnasium(env: Any) -> TabularModel:
    """The [`TabularModel`][apf_robot.method.model.TabularModel] of a deterministic grid toy-text
    environment.

    See the module docstring for what is mapped to what.

    Args:
        env: a toy-text env (FrozenLake, CliffWalking, ...), made with ``gymnasium.make``
            (wrappers are looked through) or bare.

    Returns:
        The model, on a [`StateSpace`][apf_robot.method.space.StateSpace] of the env's grid.

    Raises:
        ArgumentError: an env that is not supported: no grid layout or transition table
            ``env.unwrapped.P``, a stochastic transition, an action that is not a one-cell
            move, two actions with the same move (the message names the supported envs).
    """
    name = _name(env)
    u = getattr(env, "unwrapped", env)
    P = getattr(u, "P", None)
    if not isinstance(P, dict) or not P:
        raise ArgumentError(f"{name} has no transition table env.unwrapped.P; {SUPPORTED}")
    n = len(P)
    n_actions = len(P[0])
    space = _layout(env, n, name)
    nxt, rew, done = _transitions(P, n, n_actions, name)

    start_p = getattr(u, "initial_state_distrib", None)
    if start_p is None or np.count_nonzero(start_p) != 1:
        raise ArgumentError(
            f"{name} has no single start state (initial_state_distrib); the model needs one"
        )
    start = int(np.flatnonzero(start_p)[0])

    deltas = _directions(space, nxt, name)
    r, c, _ = space.all_cells()
    tr, tc = r[:, None] + deltas[None, :, 0], c[:, None] + deltas[None, :, 1]
    inside = (tr >= 0) & (tr < space.rows) & (tc >= 0) & (tc < space.cols)
    target = space.index(np.clip(tr, 0, space.rows - 1), np.clip(tc, 0, space.cols - 1))
    own = np.arange(n)[:, None]
    # transitions out of terminal states never happen in an episode (P holds self-loops there)
    ended = np.zeros(n, dtype=bool)
    ended[nxt[done]] = True
    live = inside & ~ended[:, None]  # moves onto the map from where an episode can be
    # landed elsewhere (the cliff's trip back to the start, even from the start itself)
    diverted = live & (nxt != target)

    c_step = Counter(rew.ravel().tolist()).most_common(1)[0][0]
    entered = _entering(target, live, rew, n, "reward", name)
    finish = _entering(target, live, done, n, "termination", name) == 1
    elsewhere = _entering(target, live, diverted, n, "where they land", name) == 1
    R = np.where(np.isnan(entered), 0.0, entered - c_step)

    success = finish & ((R > 0) | ((c_step < 0) & (R >= 0)))
    failure = finish & ~success
    reward = R.copy()
    reward[success & (R == 0)] = abs(c_step)
    gain = reward[success].max() if success.any() else 1.0
    reward[failure] = -gain
    if (elsewhere & (R >= 0)).any():
        s = int(np.flatnonzero(elsewhere & (R >= 0))[0])
        raise ArgumentError(
            f"{name}: moves into state {s} land elsewhere without a penalty; only penalised "
            f"jumps (CliffWalking's cliff) are supported"
        )
    obstacle = failure | elsewhere
    terminal = success & ~obstacle

    blocked = ~inside | obstacle[target] | obstacle[:, None]
    next_state = np.where(blocked, own, target)
    names = tuple(DIRECTIONS[tuple(d)] for d in deltas.tolist())
    return TabularModel.on_space(
        space, next_state, blocked, reward, obstacle, terminal, start, names, name
    )
