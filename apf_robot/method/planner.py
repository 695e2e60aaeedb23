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

The rule is written once, [`decide_scaled`][apf_robot.method.planner.decide_scaled], on
overflow-free potentials (a float64 mantissa and an integer exponent,
`apf_robot.method.potentials`): wherever float64 stays finite it makes float64's decisions bit for
bit (the proof is in that module), and beyond it goes on where float64 would give ``+inf``. Its
pieces are one helper each: the tie rule ([`tie_threshold`][apf_robot.method.planner.tie_threshold],
[`tie_pick`][apf_robot.method.planner.tie_pick] and the scan
[`tie_scan`][apf_robot.method.planner.tie_scan], which every learner's ties go through) and eq. 8's
raise ([`fill`][apf_robot.method.planner.fill]). The grid's water-flow kernel
(`apf_robot.grid.kernels.waterflow_block`) calls it for every decision, in plain Python or compiled
by numba (tested bit for bit against the plain function);
[`WaterFlowPlanner`][apf_robot.method.planner.WaterFlowPlanner] calls it for one agent (the robot)
or a batch of them on a float64 field."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.errors import ArgumentError, PotentialError
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import MAX_EXPONENT, less, normalise, scaled, value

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
    """Which tie (0-based, in action order) draw ``u`` in [0, 1) picks among ``n_ties``.

    No clamp is needed: for ``u < 1`` and ``n_ties < 2^53``, ``u * n_ties`` rounds below
    ``n_ties`` (tested with the largest double below 1)."""
    return int(u * n_ties)


def tie_scan(vals: Any, base: int, n_actions: int, m: float, u: float) -> int:
    """The tie rule's scan, for every learner: the action draw ``u`` picks among the
    candidates ``vals[base:base + n_actions]`` (lower is better) that tie with their minimum
    ``m`` ([`tie_threshold`][apf_robot.method.planner.tie_threshold]); 0 when none does (``m`` NaN).
    Plain scalar code (compiled into the grid's kernels)."""
    thr = tie_threshold(m)
    n_ties = 0
    for a in range(n_actions):
        if vals[base + a] <= thr:
            n_ties += 1
    if n_ties == 0:
        return 0
    pick = tie_pick(u, n_ties)
    seen = 0
    for a in range(n_actions):
        if vals[base + a] <= thr:
            if seen == pick:
                return a
            seen += 1
    return 0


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

    def __post_init__(self) -> None:
        n = np.shape(self.next_state)[0] if np.ndim(self.next_state) == 2 else -1
        if n < 0 or np.shape(self.blocked) != np.shape(self.next_state):
            raise ArgumentError(
                "WaterFlowPlanner: next_state and blocked must be (n, A) arrays of one shape, "
                f"got {np.shape(self.next_state)} and {np.shape(self.blocked)}"
            )
        if np.shape(self.terminal) != (n,):
            raise ArgumentError(
                f"WaterFlowPlanner: terminal must have shape ({n},), got {np.shape(self.terminal)}"
            )
        object.__setattr__(self, "fill_speed", P.argument("planner", "fill_speed", self.fill_speed))

    @classmethod
    def from_model(cls, model: TabularModel, fill_speed: float = FILL_SPEED) -> WaterFlowPlanner:
        return cls(model.next_state, model.blocked, model.terminal, float(fill_speed))

    def decide(
        self, field: np.ndarray, rows: np.ndarray, state: np.ndarray, u: np.ndarray
    ) -> Decisions:
        """One decision for agents ``rows`` of a float64 ``field`` (``(B_total, n)``), in
        place: [`decide_one`][apf_robot.method.planner.WaterFlowPlanner.decide_one] for each agent
        in turn.

        Args:
            field: the potentials, float64, C-contiguous; raised potentials are written in.
            rows: ``(B,)`` the agents' rows of ``field`` (no repeats).
            state: ``(B,)`` each agent's current state.
            u: ``(B,)`` each agent's uniform draw in [0, 1), for the tie rule.

        Returns:
            The [`Decisions`][apf_robot.method.planner.Decisions], each array ``(B,)``.

        Raises:
            PotentialError: as [`decide_one`][apf_robot.method.planner.WaterFlowPlanner.decide_one].
        """
        out = [
            self.decide_one(field[r], int(s), float(x))
            for r, s, x in zip(rows, state, u, strict=True)
        ]
        cols = list(zip(*out, strict=True)) if out else [()] * 5
        return Decisions(
            np.array(cols[0], dtype=np.int64),
            np.array(cols[1], dtype=np.int64),
            np.array(cols[2], dtype=bool),
            np.array(cols[3], dtype=np.float64),
            np.array(cols[4], dtype=np.float64),
        )

    def decide_one(
        self, field: np.ndarray, state: int, u: float
    ) -> tuple[int, int, bool, float, float]:
        """One decision for one agent on a float64 field:
        [`decide_scaled`][apf_robot.method.planner.decide_scaled] on it.

        A float64 field is held with every exponent 0 (a mantissa may then be up to
        float64's largest: the comparisons and eq. 8's raise are float64's own, exactly).

        Args:
            field: the agent's ``(n,)`` float64 potentials (C-contiguous), raised in place.
            state: its current state.
            u: its uniform draw in [0, 1).

        Returns:
            ``(next_state, action, raised, old_value, new_value)`` as Python scalars.

        Raises:
            PotentialError: a neighbour's potential is NaN, or the raised potential
                exceeds float64
                ([`decide_exact`][apf_robot.method.planner.WaterFlowPlanner.decide_exact] on
                `Potentials` goes on there).
        """
        nxt, blk, terminal, n_actions = self._flat
        expo = np.zeros(len(field), dtype=np.int64)  # calloc'd: cheap for any n
        mant = field.data
        old = float(field[state])
        nx, action, raised, status = decide_scaled(
            nxt, blk, terminal, mant, expo.data, n_actions, int(state), float(u),
            self.fill_speed, [0.0] * n_actions,
        )  # fmt: skip
        if status != OK:
            raise PotentialError(f"state {int(state)}: {stop_cause(status)} in float64")
        if raised:  # the raised mantissa and exponent back to the float64 value, exactly
            field[state] = value(float(field[state]), int(expo[state]))
        return int(nx), int(action), bool(raised), old, float(field[state])

    def decide_exact(
        self, mant: Any, expo: Any, state: int, u: float
    ) -> tuple[int, int, bool, int]:
        """[`decide_scaled`][apf_robot.method.planner.decide_scaled] for one agent on overflow-free
        potentials (`apf_robot.method.potentials`).

        Args:
            mant: the agent's ``(n,)`` float64 mantissas (memoryviews of arrays are
                fastest), raised in place.
            expo: its ``(n,)`` int64 exponents, raised in place.
            state: its current state.
            u: its uniform draw in [0, 1).

        Returns:
            [`decide_scaled`][apf_robot.method.planner.decide_scaled]'s ``(next_state, action,
            raised, status)``.
        """
        nxt, blk, terminal, n_actions = self._flat
        return decide_scaled(
            nxt, blk, terminal, mant, expo, n_actions, int(state), float(u), self.fill_speed,
            [0.0] * n_actions,
        )  # fmt: skip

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


# status codes of decide_scaled
OK = 0
NAN_NEIGHBOUR = 1  # a neighbour's potential is NaN
NOT_FINITE = 2  # a raised potential came out non-finite
EXPONENT_LIMIT = 3  # a raised potential's exponent passed MAX_EXPONENT


def stop_cause(status: int) -> str:
    """Why a decision stopped with ``status`` (`NAN_NEIGHBOUR`, `NOT_FINITE` or
    `EXPONENT_LIMIT`), as a run's error message says it."""
    if status == EXPONENT_LIMIT:
        top = MAX_EXPONENT.bit_length() - 1
        return f"its raised potential passes the exponent's limit (2^{top})"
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
    vals: Any,
) -> tuple[int, int, bool, int]:
    """Eq. 8, the one statement of the rule: one water-flow decision for one agent at
    state ``s`` with draw ``u``, on overflow-free potentials ``mant x 2^(512 expo)``
    (`apf_robot.method.potentials`).

    Plain scalar code: in plain Python on memoryviews or lists, and compiled by numba into
    the grid's kernels.

    Args:
        nxt: ``(n * A,)`` the neighbour table flattened (state ``s``'s action ``a`` at
            ``s * A + a``).
        blk: ``(n * A,)`` the blocked flags, flattened the same way.
        terminal: ``(n,)`` nonzero at goal states (never raised).
        mant: the agent's ``(n,)`` float64 mantissas, raised in place.
        expo: its ``(n,)`` int64 exponents, raised in place.
        n_actions: ``A``.
        s: the current state.
        u: the uniform draw in [0, 1) for the tie rule.
        fill_speed: ``v`` in eq. 8.
        vals: an ``(A,)`` float64 scratch row (overwritten): the neighbours' potentials at
            the scale of the lowest, ``+inf`` where blocked.

    Returns:
        ``(next_state, action, raised, status)``: ``status`` is `OK`, or
        `NAN_NEIGHBOUR` / `NOT_FINITE` / `EXPONENT_LIMIT`, after which the run must stop (nothing
        is written and the agent stays).
    """
    base = s * n_actions
    # the lowest open neighbour, compared exactly as (exponent, mantissa)
    fm = math.inf
    em = 0
    wide = False  # some open neighbour has a nonzero exponent
    for a in range(n_actions):
        if blk[base + a]:
            vals[a] = math.inf
            continue
        nb = nxt[base + a]
        f = mant[nb]
        if f != f:
            return s, 0, False, NAN_NEIGHBOUR
        e = expo[nb]
        vals[a] = f
        if e != 0:
            wide = True
        if less(f, e, fm, em):
            fm = f
            em = e
    if wide:  # every open neighbour at the scale of the lowest
        for a in range(n_actions):
            if not blk[base + a]:
                nb = nxt[base + a]
                vals[a] = scaled(mant[nb], expo[nb] - em)
    # ties among the neighbours, read before any raise is written
    action = tie_scan(vals, 0, n_actions, fm, u)
    finite = math.isfinite(fm)
    fc = mant[s]
    ec = expo[s]
    raised = finite and not terminal[s] and less(fc, ec, fm, em)
    if raised:
        y, e = normalise(fill(fm, fc, fill_speed), ec if fm == 0 else em)
        if not math.isfinite(y):
            return s, action, False, NOT_FINITE
        if e > MAX_EXPONENT:  # int64 wraps at 2^63: stop, never store a wrapped exponent
            return s, action, False, EXPONENT_LIMIT
        mant[s] = y
        expo[s] = e
    next_state = nxt[base + action] if finite else s
    return next_state, action, raised, OK


class DecisionStream:
    """One uniform [0, 1) number per decision for each of ``B`` agents, each from its own
    `numpy.random.Generator`.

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
