"""The virtual water-flow planner (paper, section 2.4, eq. 8).

The planner knows a neighbour table and a field, nothing else: not the grid, not the robot.
Each decision, for an agent at state ``s`` with field ``U``:

1. its neighbours are the states its actions lead to; a blocked action's neighbour counts as
   ``+inf`` (so it never walks into an obstacle);
2. if ``U(s) < min U(s')`` and ``s`` is not terminal, ``s`` is a local minimum and is raised
   (eq. 8)::

       U(s) = m + (v - 1) |U(s)|   if m == 0
       U(s) = m + (v - 1) |m|      otherwise,       with m = min U(s')

   ``v > 1`` fills, ``v < 1`` releases; with ``v = 2`` and positive potentials this doubles
   the lowest neighbour;
3. it moves to the neighbour of lowest potential. **Ties** (values within a relative
   ``1e-12`` of the minimum, so that rounding does not decide between mirror-image states)
   are broken uniformly at random: the decision takes one uniform number ``u`` in [0, 1) and
   picks tie number ``floor(u * n_ties)`` in action order. The paper is silent on ties.

Raised potentials live in the ``U`` array the caller passes and keeps: they persist across
the trials of one simulation; a new simulation starts from a fresh copy of the field.

Three implementations of the one rule (and the one tie rule, :func:`tie_threshold` and
:func:`tie_pick`, and eq. 8's raise, :func:`fill`), tested equal decision for decision:

- :func:`decide_scaled`, one agent on overflow-free potentials (a float64 mantissa and an
  integer exponent, :mod:`apf_robot.method.potentials`). Wherever float64 stays finite
  it makes float64's decisions bit for bit (the proof is in that module); beyond, it goes
  on where float64 would give ``+inf``. :meth:`WaterFlowPlanner.decide_exact` calls it
  for one agent (the robot), and so does a recorded grid run. The grid's water-flow
  kernel (:func:`apf_robot.grid.kernels.waterflow_block`) writes the same steps out
  inline, for speed, and is tested against it decision by decision;
- :func:`decide_flat`, the same rule on a float64 field with plain scalar code
  (:meth:`WaterFlowPlanner.decide_one`);
- :meth:`WaterFlowPlanner.decide`, float64 and vectorised over a batch of agents, each
  with its own row of ``U``. Its float operations are the scalar rule's, one for one
  (its raise is :func:`fill` written over arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import less, normalise, scaled

TIE_RTOL = 1e-12
FILL_SPEED = P.PlannerParams().fill_speed  # the default v, from its one home


# ----------------------------------------------------------------------- the one tie rule
# Every learner breaks ties this way (the water-flow planner, plain descent, Q-learning on
# its negated values, LRTA*): the candidates within a relative TIE_RTOL of the best, then
# tie number floor(u * n_ties) in action order, u the decision's uniform number. The paper
# is silent on ties. Scalar forms (compiled by numba in the grid's kernels) and batch forms
# (numpy, (B, A)) of the same operations.


def tie_threshold(m: float) -> float:
    """The largest value that ties with the minimum ``m`` (``m`` itself when infinite is
    ``+inf``: every candidate ties)."""
    return m + TIE_RTOL * abs(m)


def fill(m: float, cur: float, fill_speed: float) -> float:
    """Eq. 8: the potential a local minimum ``cur`` is raised to, above its lowest
    neighbour ``m``: ``m + (v - 1) |m|`` (``v |m|`` for a positive ``m``, as in the paper's
    Fig. 2), or ``(v - 1) |cur|`` when ``m`` is 0, where the paper's product would not
    move. Scalar code (compiled into the grid's kernels); on overflow-free potentials both
    arguments are at the scale of the one the result is renormalised from."""
    return m + (fill_speed - 1) * abs(cur if m == 0 else m)


def tie_pick(u: float, n_ties: int) -> int:
    """Which tie (0-based, in action order) draw ``u`` in [0, 1) picks among ``n_ties``."""
    pick = int(u * n_ties)
    if pick > n_ties - 1:
        pick = n_ties - 1
    return pick


def near_min(vals: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``(B, A)`` bool: :func:`tie_threshold` for a batch (``vals`` ``(B, A)``, ``m``
    ``(B,)``)."""
    near: np.ndarray = vals <= m[:, None] + TIE_RTOL * np.abs(m[:, None])
    return near


def pick_ties(tie: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``(B,)``: :func:`tie_pick` for a batch: the column of tie number ``floor(u * n)``
    among the True entries of each row of ``tie`` (column 0 for a row without one)."""
    rank = tie.cumsum(axis=1)
    n_ties = rank[:, -1]
    pick = np.minimum((u * n_ties).astype(np.int64), n_ties - 1)
    col: np.ndarray = np.argmax(tie & (rank == pick[:, None] + 1), axis=1)
    return col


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
    fill_speed: float = FILL_SPEED

    @classmethod
    def from_model(cls, model: TabularModel, fill_speed: float = FILL_SPEED) -> WaterFlowPlanner:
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
        action = pick_ties(near_min(vals, m), u)
        stuck = ~np.isfinite(m)
        next_state = np.where(stuck, state, nbr[np.arange(len(state)), action])
        return Decisions(next_state, action, local, cur, new)

    def decide_exact(
        self, mant: Any, expo: Any, state: int, u: float
    ) -> tuple[int, int, bool, int]:
        """:meth:`decide_one` on overflow-free potentials (:mod:`apf_robot.method.potentials`):
        ``mant`` (float64) and ``expo`` (int64) are the agent's ``(n,)`` mantissas and
        exponents (memoryviews of them are fastest), raised in place. Returns
        :func:`decide_scaled`'s ``(next_state, action, raised, status)``: the decisions of
        :meth:`decide_one` wherever float64 stays finite, and correct beyond. In plain Python
        it costs about what :meth:`decide_one` costs (both about 3 us per call, measured on
        this project's 2-core machine)."""
        nxt, blk, terminal, n_actions = self._flat
        return decide_scaled(
            nxt, blk, terminal, mant, expo, n_actions, int(state), float(u), self.fill_speed
        )

    @cached_property
    def _flat(self) -> tuple[memoryview, memoryview, memoryview, int]:
        nxt = np.ascontiguousarray(self.next_state)
        blk = np.ascontiguousarray(self.blocked)
        terminal = np.ascontiguousarray(self.terminal)
        return (
            nxt.reshape(-1).data,  # memoryviews of the arrays
            blk.reshape(-1).data,
            terminal.data,
            nxt.shape[1],
        )

    def decide_one(
        self, field: np.ndarray, state: int, u: float
    ) -> tuple[int, int, bool, float, float]:
        """One decision for one agent: :meth:`decide` for a batch of one, without numpy's
        per-call cost (a few microseconds instead of about 30).

        ``field`` is the agent's own ``(n,)`` float64 row (C-contiguous), raised in place;
        ``u`` its uniform draw. Returns ``(next_state, action, raised, old_value,
        new_value)`` as Python scalars, the same values :meth:`decide` gives.
        """
        nxt, blk, terminal, n_actions = self._flat
        return decide_flat(
            nxt, blk, terminal, field.data, n_actions, int(state), float(u), self.fill_speed
        )


def decide_flat(  # memoryviews in plain Python, arrays when numba compiles it
    nxt: Any,
    blk: Any,
    terminal: Any,
    field: Any,
    n_actions: int,
    s: int,
    u: float,
    fill_speed: float,
) -> tuple[int, int, bool, float, float]:
    """One water-flow decision for one agent at state ``s``, with draw ``u``.

    ``nxt`` and ``blk`` are the neighbour table and blocked flags flattened to ``(n * A,)``
    (state ``s``'s action ``a`` at ``s * A + a``), ``terminal`` is ``(n,)``, ``field`` the
    agent's ``(n,)`` potentials, raised in place. They may be numpy arrays or memoryviews of
    them: the body is plain scalar code that also compiles with numba.

    Returns ``(next_state, action, raised, old_value, new_value)``, exactly what
    :meth:`WaterFlowPlanner.decide` gives a batch of one, NaN fields included (NaN
    neighbours make the agent stay put, as ``min`` propagates them there).
    """
    base = s * n_actions
    m = math.inf
    has_nan = False
    for k in range(base, base + n_actions):
        val = math.inf if blk[k] else field[nxt[k]]
        if val < m:
            m = val
        elif val != val:
            has_nan = True
    if has_nan:
        m = math.nan
    cur = field[s]
    # ties, read before any raise is written (as the batch rule reads all values first)
    thr = tie_threshold(m)
    n_ties = 0
    for k in range(base, base + n_actions):
        val = math.inf if blk[k] else field[nxt[k]]
        if val <= thr:
            n_ties += 1
    action = 0
    if n_ties > 0:
        pick = tie_pick(u, n_ties)
        seen = 0
        for a in range(n_actions):
            k = base + a
            val = math.inf if blk[k] else field[nxt[k]]
            if val <= thr:
                if seen == pick:
                    action = a
                    break
                seen += 1
    finite = math.isfinite(m)
    raised = finite and cur < m and not terminal[s]
    new = cur
    if raised:
        new = fill(m, cur, fill_speed)
        field[s] = new
    next_state = nxt[base + action] if finite else s
    return next_state, action, raised, cur, new


# status codes of decide_scaled
OK = 0
NAN_NEIGHBOUR = 1  # a neighbour's potential is NaN
NOT_FINITE = 2  # a raised potential came out non-finite


def stop_cause(status: int) -> str:
    """Why a decision stopped with ``status`` (:data:`NAN_NEIGHBOUR` or
    :data:`NOT_FINITE`), as a run's error message says it."""
    return (
        "a neighbour's potential is NaN"
        if status == NAN_NEIGHBOUR
        else "its raised potential is not finite"
    )


def decide_scaled(  # memoryviews in plain Python, arrays when numba compiles it
    nxt: Any,
    blk: Any,
    terminal: Any,
    mant: Any,
    expo: Any,
    n_actions: int,
    s: int,
    u: float,
    fill_speed: float,
) -> tuple[int, int, bool, int]:
    """:func:`decide_flat` on overflow-free potentials ``mant x 2^(512 expo)``
    (:mod:`apf_robot.method.potentials`): the same decisions, tie for tie and draw for
    draw, wherever float64 stays finite (the proof is in that module), and correct beyond.

    ``mant`` (float64) and ``expo`` (int64) are the agent's ``(n,)`` potentials, raised in
    place. Returns ``(next_state, action, raised, status)``: ``status`` is :data:`OK`, or
    :data:`NAN_NEIGHBOUR` / :data:`NOT_FINITE`, after which the run must stop (nothing is
    written and the agent stays).
    """
    base = s * n_actions
    fm = math.inf
    em = 0
    for k in range(base, base + n_actions):
        if not blk[k]:
            t = nxt[k]
            f = mant[t]
            if f != f:
                return s, 0, False, NAN_NEIGHBOUR
            if less(f, expo[t], fm, em):
                fm = f
                em = expo[t]
    # ties at the minimum's scale, read before any raise is written
    thr = tie_threshold(fm)
    n_ties = 0
    for k in range(base, base + n_actions):
        val = math.inf if blk[k] else scaled(mant[nxt[k]], expo[nxt[k]] - em)
        if val <= thr:
            n_ties += 1
    action = 0
    if n_ties > 0:
        pick = tie_pick(u, n_ties)
        seen = 0
        for a in range(n_actions):
            k = base + a
            val = math.inf if blk[k] else scaled(mant[nxt[k]], expo[nxt[k]] - em)
            if val <= thr:
                if seen == pick:
                    action = a
                    break
                seen += 1
    finite = math.isfinite(fm)
    fc = mant[s]
    ec = expo[s]
    raised = finite and less(fc, ec, fm, em) and not terminal[s]
    if raised:
        y, e = normalise(fill(fm, fc, fill_speed), ec if fm == 0 else em)
        if not math.isfinite(y):
            return s, action, False, NOT_FINITE
        mant[s] = y
        expo[s] = e
    next_state = nxt[base + action] if finite else s
    return next_state, action, raised, OK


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
        out: np.ndarray = self._buf[agents, self._pos[agents]]
        self._pos[agents] += 1
        for i in agents[self._pos[agents] == self._block]:
            self._buf[i] = self._gens[i].random(self._block)
            self._pos[i] = 0
        return out
