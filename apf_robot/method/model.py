"""The tabular RL model: states, actions, transitions and rewards, exposed as arrays.

[`TabularModel`][apf_robot.method.model.TabularModel] is general: nothing in it, in the field or in
the planner knows about mazes or robots. Builders turn a problem into one:
`apf_robot.maze.maze_model` for world files,
[`apf_robot.gym.from_gymnasium`][apf_robot.gym.adapter.from_gymnasium] for Gymnasium's toy-text
environments."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import NoReturn

import numpy as np

# errors.py (exception classes, text helpers: the standard library only) is the one home of
# every exception; importing it keeps method/ free of mazes, robots and any library but numpy
from apf_robot.errors import ArgumentError
from apf_robot.method.space import StateSpace


@dataclass(frozen=True, eq=False)
class TabularModel:
    """A deterministic tabular model, checked on construction
    (`apf_robot.errors.ArgumentError` otherwise).

    Shapes below: ``n`` states, ``A`` actions, ``d`` coordinates.

    Attributes:
        coords: ``(n, d)`` float, finite; each state's coordinates in state space. The field
            measures Euclidean distances between these. Given as None (see
            [`on_space`][apf_robot.method.model.TabularModel.on_space]), they are the space's
            ([`StateSpace.coords`][apf_robot.method.space.StateSpace.coords]), made only when first
            read: a million-cell keyed world's are 48 MB that its field and its runs never need.
        next_state: ``(n, A)`` integer in ``[0, n)``, the state each action leads to (the
            state itself when the action is blocked).
        blocked: ``(n, A)`` bool, True where the action runs into an obstacle.
        reward: ``(n,)`` float, finite; R(s), the reward for being in (entering) state s.
        obstacle: ``(n,)`` bool, states the agent can never occupy.
        terminal: ``(n,)`` bool, states that end a trial successfully (goals).
        start: the index of the start state (neither an obstacle, terminal nor a failure).
        action_names: ``A`` labels for the columns of ``next_state``.
        coord_names: ``d`` labels for the columns of ``coords``.
        space: the [`StateSpace`][apf_robot.method.space.StateSpace] that numbers the states,
            when they lie on a grid (every maze and Gymnasium model); None for a model with no
            grid layout.
        name: what the model is of (a world's name, a Gymnasium id), for result documents.
        failure: ``(n,)`` bool or None (all False), punishing terminal states (MiniGrid's
            lava): a trial that enters one ends there with outcome ``failed``
            (`apf_robot.outcomes.FAILED`). Moves into them are not blocked; give them a
            negative reward (the obstacle reward) and the field makes each a repulsive
            source, ``+inf`` at the state itself, so the water-flow planner never steps in
            (it moves only to a neighbour of finite potential). Q-learning can step in (the
            obstacle reward, no future); LRTA*, which knows the model, treats such a move as
            blocked; a random walk enters and fails. Disjoint from ``terminal`` and
            ``obstacle``; never the start.
        source_distance: ``(k, n)`` float or None. When given, row ``j`` holds every
            state's distance from the ``j``-th source (the states with ``reward != 0``, in
            index order), and the field (eqs. 5-6) measures these instead of Euclidean
            distances between ``coords``: for states whose distance is not a straight line
            (MiniGrid's, where a turn is a step). Finite, ``>= 0``, 0 at the source itself.
        coords_from_space: True when ``coords`` are the space's own, made from it on first
            read (given as None); set on construction, not an argument.
    """

    coords: np.ndarray
    next_state: np.ndarray
    blocked: np.ndarray
    reward: np.ndarray
    obstacle: np.ndarray
    terminal: np.ndarray
    start: int
    action_names: tuple[str, ...] = ("down", "up", "right", "left")
    coord_names: tuple[str, ...] = ("row", "col")
    space: StateSpace | None = None
    name: str = "model"
    failure: np.ndarray | None = None
    source_distance: np.ndarray | None = None
    # True when ``coords`` are the space's own, made from it (given as None)
    coords_from_space: bool = field(default=False, init=False, repr=False)

    @classmethod
    def on_space(
        cls,
        space: StateSpace,
        next_state: np.ndarray,
        blocked: np.ndarray,
        reward: np.ndarray,
        obstacle: np.ndarray,
        terminal: np.ndarray,
        start: int,
        action_names: tuple[str, ...] = ("down", "up", "right", "left"),
        name: str = "model",
        failure: np.ndarray | None = None,
    ) -> TabularModel:
        """A model whose states are ``space``'s, with its coordinates and their names; the
        coordinates are made when first read (see ``coords``)."""
        return cls(
            None,  # type: ignore[arg-type]  # the space's, made when first read
            next_state,
            blocked,
            reward,
            obstacle,
            terminal,
            start,
            action_names,
            space.names,
            space,
            name,
            failure,
        )

    def __post_init__(self) -> None:
        def fail(what: str) -> NoReturn:
            raise ArgumentError(f"TabularModel: {what}")

        for attr in ("next_state", "blocked", "reward", "obstacle", "terminal"):
            if not isinstance(getattr(self, attr), np.ndarray):
                fail(f"{attr} must be a numpy array, not {type(getattr(self, attr)).__name__}")
        coords = self.__dict__["coords"]  # not the attribute: that would make them
        if coords is None:
            if self.space is None:
                fail("coords may be left out (None) only for a model with a state space")
            object.__setattr__(self, "coords_from_space", True)
            n, d = self.space.n, len(self.space.names)
        else:
            if not isinstance(coords, np.ndarray):
                fail(f"coords must be a numpy array, not {type(coords).__name__}")
            if coords.ndim != 2 or coords.dtype.kind not in "iuf":
                fail(
                    f"coords must be a 2-D numeric array (n, d), got shape {coords.shape} "
                    f"of {coords.dtype}"
                )
            n, d = coords.shape
            if n >= 1 and not np.isfinite(coords).all():
                fail("coords must be finite")
        if n < 1:
            fail("the model needs at least one state")
        if self.next_state.ndim != 2 or self.next_state.shape[0] != n:
            fail(f"next_state must have shape (n, A) = ({n}, A), got {self.next_state.shape}")
        if self.next_state.dtype.kind not in "iu":
            fail(f"next_state must hold integers, not {self.next_state.dtype}")
        n_actions = self.next_state.shape[1]
        if n_actions < 1:
            fail("the model needs at least one action")
        if self.next_state.min() < 0 or self.next_state.max() >= n:
            fail(f"next_state holds indices outside [0, {n})")
        if self.blocked.shape != self.next_state.shape or self.blocked.dtype != bool:
            fail(
                f"blocked must be a bool array of shape {self.next_state.shape}, got "
                f"{self.blocked.dtype} {self.blocked.shape}"
            )
        if self.reward.shape != (n,) or self.reward.dtype.kind not in "iuf":
            fail(f"reward must be a numeric array of shape ({n},), got {self.reward.shape}")
        if not np.isfinite(self.reward).all():
            fail("reward must be finite")
        for attr in ("obstacle", "terminal"):
            a = getattr(self, attr)
            if a.shape != (n,) or a.dtype != bool:
                fail(f"{attr} must be a bool array of shape ({n},), got {a.dtype} {a.shape}")
        if self.failure is None:
            object.__setattr__(self, "failure", np.zeros(n, dtype=bool))
        f = self.failure
        if not isinstance(f, np.ndarray) or f.shape != (n,) or f.dtype != bool:
            got = f"{f.dtype} {f.shape}" if isinstance(f, np.ndarray) else type(f).__name__
            fail(f"failure must be a bool array of shape ({n},), got {got}")
        for attr, what in (("terminal", "terminal"), ("obstacle", "an obstacle")):
            both = np.flatnonzero(f & getattr(self, attr))
            if both.size:
                fail(f"state {int(both[0])} is both {what} and a failure state")
        if isinstance(self.start, bool) or not isinstance(self.start, int | np.integer):
            fail(f"start must be an integer state index, got {self.start!r}")
        if not 0 <= self.start < n:
            fail(f"start {self.start} is outside [0, {n})")
        if self.obstacle[self.start] or self.terminal[self.start]:
            fail(f"start {self.start} is an obstacle or a terminal state")
        if f[self.start]:
            fail(f"start {self.start} is a failure state")
        if len(self.action_names) != n_actions:
            fail(f"{len(self.action_names)} action names for {n_actions} actions")
        if len(self.coord_names) != d:
            fail(f"{len(self.coord_names)} coordinate names for {d} coordinates")
        if self.space is not None and self.space.n != n:
            fail(f"the state space numbers {self.space.n} states, the model has {n}")
        rho = self.source_distance
        if rho is not None:
            k = int(np.count_nonzero(self.reward))
            if not isinstance(rho, np.ndarray) or rho.shape != (k, n) or rho.dtype.kind != "f":
                got = f"{rho.dtype} {rho.shape}" if isinstance(rho, np.ndarray) else type(rho)
                fail(f"source_distance must be a float array of shape ({k}, {n}), got {got}")
            if not (np.isfinite(rho).all() and (rho >= 0).all()):
                fail("source_distance must be finite and >= 0")

    @property
    def grid_space(self) -> StateSpace:
        """`space`, for a model whose states lie on a grid; `ArgumentError` otherwise."""
        if self.space is None:
            raise ArgumentError(
                f"the model {self.name!r} has no state space: its states are not on a grid"
            )
        return self.space

    @property
    def n_states(self) -> int:
        return int(self.next_state.shape[0])  # as many as coords has rows (checked)

    @property
    def n_actions(self) -> int:
        return int(self.next_state.shape[1])

    @functools.cached_property
    def optimal_steps(self) -> int | None:
        """[`shortest_path_length`][apf_robot.method.model.shortest_path_length] of the model,
        computed once (the model is immutable)."""
        return shortest_path_length(self)

    @functools.cached_property
    def ends(self) -> np.ndarray:
        """``(n,)`` int8, how entering each state ends a trial, as the grid kernels read it:
        0 it goes on, 1 a terminal state (``reached``), 2 a failure state (``failed``)."""
        assert self.failure is not None
        ends = self.terminal.astype(np.int8) + 2 * self.failure.astype(np.int8)
        return np.ascontiguousarray(ends)

    @property
    def attractive_sources(self) -> np.ndarray:
        """Indices of states with positive reward (Definition 1)."""
        return np.flatnonzero(self.reward > 0)

    @property
    def repulsive_sources(self) -> np.ndarray:
        """Indices of states with negative reward (Definition 2)."""
        return np.flatnonzero(self.reward < 0)


class _Coordinates:
    """``TabularModel.coords``: stored as given, or when given as None the model's space's
    coordinates, made on first read and kept (the instance's ``__dict__`` holds either;
    pickles and copies carry it as it is)."""

    def __get__(self, model: TabularModel | None, owner: type | None = None) -> np.ndarray:
        if model is None:
            raise AttributeError("coords")  # no class-level default
        coords: np.ndarray | None = model.__dict__["coords"]
        if coords is None:
            coords = model.__dict__["coords"] = model.grid_space.coords()
        return coords

    def __set__(self, model: TabularModel, value: np.ndarray | None) -> None:
        model.__dict__["coords"] = value  # the dataclass's __init__ sets the field here


TabularModel.coords = _Coordinates()  # type: ignore[assignment]


def shortest_path_length(model: TabularModel) -> int | None:
    """Fewest actions from the start to a terminal state (breadth-first search), or None.
    Paths through failure states do not count (a trial ends in one).

    Uses only the transition table, so it is independent of the field and the planner.
    Level by level: a wide frontier (an open room) is expanded with array operations, a
    narrow one (a maze's corridors, tens of thousands of levels deep) in plain Python over
    memoryviews of the same arrays, where numpy's per-call cost would dominate.

    Args:
        model: a validated model.

    Returns:
        The number of actions of a shortest path from ``model.start`` to a terminal state, or
        None when none is reachable.

    Raises:
        ArgumentError: ``model`` is not a `TabularModel`.
    """
    if not isinstance(model, TabularModel):
        raise ArgumentError(f"model: must be a TabularModel, got {type(model).__name__}")
    n, n_actions = model.next_state.shape
    nxt = np.ascontiguousarray(model.next_state)
    blk = np.ascontiguousarray(model.blocked)
    nxt_flat, blk_flat = nxt.reshape(-1).data, blk.reshape(-1).data  # memoryviews
    terminal = np.ascontiguousarray(model.terminal).data
    seen_bytes = bytearray(n)
    seen = np.frombuffer(seen_bytes, dtype=bool)  # the same memory, as an array
    seen_bytes[model.start] = 1
    assert model.failure is not None
    seen[model.failure] = True  # a trial that enters a failure state ends there: no way on
    frontier: list[int] | np.ndarray = [int(model.start)]
    depth = 0
    while len(frontier):
        depth += 1
        if len(frontier) < NARROW:
            found: list[int] = []
            for s in frontier:
                base = int(s) * n_actions
                for k in range(base, base + n_actions):
                    if not blk_flat[k]:
                        t = nxt_flat[k]
                        if not seen_bytes[t]:
                            seen_bytes[t] = 1
                            found.append(t)
            if any(terminal[t] for t in found):
                return depth
            frontier = found
        else:
            f = np.asarray(frontier)
            cand = nxt[f][~blk[f]]
            cand = np.unique(cand[~seen[cand]])
            if model.terminal[cand].any():
                return depth
            seen[cand] = True
            frontier = cand
    return None


# Frontiers narrower than this are expanded in plain Python (see shortest_path_length).
NARROW = 64
