"""The tabular RL model: states, actions, transitions and rewards, exposed as arrays.

:class:`TabularModel` is general: nothing in it, in the field or in the planner knows about
mazes. :func:`maze_model` builds one from a :class:`~apf_robot.world.World`, following the
paper's key-and-door model (section 3.2.1):

- states are ``(row, col)`` cells, or ``(row, col, has_key)`` in a world with a key; the
  state index is ``has_key * rows * cols + row * cols + col``, so a field of shape
  ``(n_states,)`` reshapes to ``(planes, rows, cols)`` (see :func:`as_planes`);
- actions in the paper's order: down, up, right, left (row +1, row -1, col +1, col -1);
- moving into a wall, off the map, or into a door without the key leaves the agent where it
  is (the action is *blocked*) and earns the obstacle reward;
- entering the key cell sets ``has_key``; the goal counts only with the key;
- rewards per state: the goal reward on goal states, the obstacle reward on wall states
  (and on door states without the key), 0 elsewhere.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from apf_robot.world import World

ACTIONS = ("down", "up", "right", "left")
ACTION_DELTAS = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class TabularModel:
    """A deterministic tabular model.

    Attributes (``n`` states, ``A`` actions, ``d`` coordinates):
        coords: ``(n, d)`` float, each state's coordinates in state space; the field
            measures Euclidean distances between these.
        next_state: ``(n, A)`` int, the state each action leads to (the state itself when
            the action is blocked).
        blocked: ``(n, A)`` bool, True where the action runs into an obstacle.
        reward: ``(n,)`` float, R(s).
        obstacle: ``(n,)`` bool, states the agent can never occupy.
        terminal: ``(n,)`` bool, states that end a trial successfully.
        start: the index of the start state.
        action_names, coord_names: labels for the columns of ``next_state`` and ``coords``.
    """

    coords: np.ndarray
    next_state: np.ndarray
    blocked: np.ndarray
    reward: np.ndarray
    obstacle: np.ndarray
    terminal: np.ndarray
    start: int
    action_names: tuple[str, ...] = ACTIONS
    coord_names: tuple[str, ...] = ("row", "col")

    @property
    def n_states(self) -> int:
        return self.coords.shape[0]

    @property
    def n_actions(self) -> int:
        return self.next_state.shape[1]

    @property
    def attractive_sources(self) -> np.ndarray:
        """Indices of states with positive reward (Definition 1)."""
        return np.flatnonzero(self.reward > 0)

    @property
    def repulsive_sources(self) -> np.ndarray:
        """Indices of states with negative reward (Definition 2)."""
        return np.flatnonzero(self.reward < 0)


def maze_model(world: World) -> TabularModel:
    """The paper's RL model of a maze world (see the module docstring)."""
    rows, cols = world.shape
    planes = 2 if world.has_key else 1
    plane, r, c = (a.ravel() for a in np.indices((planes, rows, cols)))
    n = planes * rows * cols

    walls = world.walls
    doors = world.door_mask
    obstacle = walls[r, c] | (doors[r, c] & (plane == 0))

    tr = r[:, None] + ACTION_DELTAS[None, :, 0]
    tc = c[:, None] + ACTION_DELTAS[None, :, 1]
    inside = (tr >= 0) & (tr < rows) & (tc >= 0) & (tc < cols)
    trc, tcc = np.clip(tr, 0, rows - 1), np.clip(tc, 0, cols - 1)
    tplane = np.broadcast_to(plane[:, None], tr.shape).copy()
    if world.key is not None:
        tplane[(trc == world.key[0]) & (tcc == world.key[1])] = 1
    target = tplane * rows * cols + trc * cols + tcc
    blocked = ~inside | obstacle[target] | obstacle[:, None]
    own = np.arange(n)[:, None]
    next_state = np.where(blocked, own, target)

    goal_plane = planes - 1
    terminal = (r == world.goal[0]) & (c == world.goal[1]) & (plane == goal_plane)
    reward = np.zeros(n)
    reward[obstacle] = world.param("rewards", "obstacle")
    reward[terminal] = world.param("rewards", "goal")

    coords = np.stack([r, c] + ([plane] if planes == 2 else []), axis=1).astype(float)
    start = world.start[0] * cols + world.start[1]
    names = ("row", "col", "has_key") if planes == 2 else ("row", "col")
    return TabularModel(coords, next_state, blocked, reward, obstacle, terminal, start,
                        ACTIONS, names)


def state_index(world: World, row: int, col: int, has_key: int = 0) -> int:
    """The state index of a cell (and key flag) in :func:`maze_model`'s numbering."""
    rows, cols = world.shape
    return has_key * rows * cols + row * cols + col


def state_cell(world: World, state) -> tuple:
    """``(row, col, has_key)`` of state index(es) in :func:`maze_model`'s numbering."""
    rows, cols = world.shape
    state = np.asarray(state)
    return (state % (rows * cols)) // cols, state % cols, state // (rows * cols)


def as_planes(world: World, values: np.ndarray) -> np.ndarray:
    """Reshape a per-state array ``(..., n_states)`` to ``(..., planes, rows, cols)``."""
    rows, cols = world.shape
    return values.reshape(values.shape[:-1] + (-1, rows, cols))


def shortest_path_length(model: TabularModel) -> int | None:
    """Fewest actions from the start to a terminal state (breadth-first search), or None.

    Uses only the transition table, so it is independent of the field and the planner.
    """
    dist = np.full(model.n_states, -1)
    dist[model.start] = 0
    queue = deque([model.start])
    while queue:
        s = queue.popleft()
        if model.terminal[s]:
            return int(dist[s])
        for s2 in model.next_state[s][~model.blocked[s]]:
            if dist[s2] < 0:
                dist[s2] = dist[s] + 1
                queue.append(int(s2))
    return None
