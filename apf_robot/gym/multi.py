"""A team world as a PettingZoo ``ParallelEnv`` (issue 26, docs/teams.md).

``MultiRobotEnv(world)``: one agent per robot of the world (`apf_robot.maze.team.team_of`:
the map's robot first, then its ``[[robots]]`` entries), named as the world names them.
Every step each live agent takes one action, and the actions are applied with the grid's
rules (`apf_robot.grid.team`):

- actions ``0-3`` are the maze's moves (down, up, right, left), ``4`` stays;
- the agents move one at a time in priority order (the team's order); a move into a wall,
  a door while the team has no key, or a cell another robot holds leaves the agent where it
  is and earns the obstacle reward (``[rewards] obstacle``); so no two robots share a cell
  and none swap through each other;
- the key is the team's: once an agent steps on it, the door is open for all;
- an agent that reaches its goal earns the goal reward (``[rewards] goal``), is terminated
  and leaves the world; every other step earns 0;
- after ``max_cycles`` steps (the attribute `pettingzoo.test.parallel_api_test` sets) every
  live agent is truncated.

An agent's observation is ``int64`` ``(3 + 2 n,)`` for ``n`` robots: the team's key flag,
its goal's row and column, then every robot's row and column in team order (its own
included), ``-1, -1`` for a robot that has left. This module imports pettingzoo and
gymnasium (the ``gym`` extra).
"""

from __future__ import annotations

import numbers
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from apf_robot.errors import ArgumentError
from apf_robot.maze.events import refuse_events_and_movers
from apf_robot.maze.model import ACTION_DELTAS, ACTIONS
from apf_robot.maze.team import team_of
from apf_robot.maze.world import World, load_world
from apf_robot.params import TRIAL_STEPS

STAY = len(ACTIONS)  # the extra action: stay in place


class MultiRobotEnv(ParallelEnv[str, np.ndarray, int]):  # type: ignore[misc]
    """Every robot of a world as an agent of a PettingZoo ``ParallelEnv``.

    Args:
        world: a [`World`][apf_robot.maze.world.World], a bundled world's name or a world
            file's path (``worlds/teams/room_corners.toml``).
        max_cycles: steps before every live agent is truncated, >= 1.

    Raises:
        InputError: a bad world or ``max_cycles``, a world with ``[[events]]`` (not applied
            here); in `step`, an action that is no whole number 0-4 or names no live agent.
    """

    metadata: dict[str, Any] = {"name": "apf_robot_multi_robot_v0", "render_modes": []}

    def __init__(self, world: World | str | Path, max_cycles: int = TRIAL_STEPS):
        self.world = world if isinstance(world, World) else load_world(world)
        refuse_events_and_movers(self.world, "a PettingZoo environment")  # never run unchanged
        if not _whole(max_cycles) or int(max_cycles) < 1:
            raise ArgumentError(f"max_cycles: must be a whole number >= 1, got {max_cycles!r}")
        self.max_cycles = int(max_cycles)
        self.team = team_of(self.world)
        self.possible_agents: list[str] = [r.name for r in self.team]
        self.agents: list[str] = []
        self.render_mode = None
        self._index = {name: i for i, name in enumerate(self.possible_agents)}
        rows, cols = self.world.shape
        n = len(self.team)
        self._obs_space = spaces.Box(
            low=-1, high=max(rows, cols) - 1, shape=(3 + 2 * n,), dtype=np.int64
        )
        self._act_space = spaces.Discrete(len(ACTIONS) + 1)
        self._walls = self.world.walls
        self._doors = self.world.door_mask
        self._cells: list[tuple[int, int] | None] = [r.start for r in self.team]
        self._key = False
        self._steps = 0
        self.robot_contacts = 0  # moves refused because a robot held the cell

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """Every agent's observation space: one object (the API test asks for the same)."""
        return self._obs_space

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """Every agent's action space: one object, seeded by `reset`."""
        return self._act_space

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Every robot back on its start, the door shut; ``seed`` seeds the spaces'
        sampling (the environment itself draws nothing; the agents share one action space)."""
        if seed is not None:
            self._act_space.seed(seed)
        self.agents = list(self.possible_agents)
        self._cells = [r.start for r in self.team]
        self._key = False
        self._steps = 0
        self.robot_contacts = 0
        return {a: self._observe(a) for a in self.agents}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, int]) -> tuple[
        dict[str, np.ndarray], dict[str, float], dict[str, bool], dict[str, bool],
        dict[str, dict[str, Any]],
    ]:  # fmt: skip
        """One step of every live agent (see the module docstring)."""
        live = list(self.agents)
        rewards = dict.fromkeys(live, 0.0)
        terminated = dict.fromkeys(live, False)
        goal_r = float(self.world.param("rewards", "goal"))
        hit_r = float(self.world.param("rewards", "obstacle"))
        held = {c: i for i, c in enumerate(self._cells) if c is not None}
        _check_actions(actions, live)  # all of them before any move
        for name in live:  # priority order: the team's
            i = self._index[name]
            a = int(actions.get(name, STAY))
            cell = self._cells[i]
            assert cell is not None
            if a == STAY:
                continue
            dr, dc = (int(x) for x in ACTION_DELTAS[a])
            nxt = (cell[0] + dr, cell[1] + dc)
            if not self._open(nxt):
                rewards[name] = hit_r
                continue
            if nxt in held:
                rewards[name] = hit_r
                self.robot_contacts += 1
                continue
            del held[cell]
            held[nxt] = i
            self._cells[i] = nxt
            if self.world.key is not None and nxt == self.world.key:
                self._key = True
            if nxt == self.team[i].goal and (self._key or self.world.key is None):
                rewards[name] = goal_r
                terminated[name] = True
                del held[nxt]
                self._cells[i] = None
        self._steps += 1
        out = self._steps >= self.max_cycles
        truncated = {a: out and not terminated[a] for a in live}
        obs = {a: self._observe(a) for a in live}
        self.agents = [a for a in live if not (terminated[a] or truncated[a])]
        return obs, rewards, terminated, truncated, {a: {} for a in live}

    def _open(self, cell: tuple[int, int]) -> bool:
        r, c = cell
        rows, cols = self._walls.shape
        if not (0 <= r < rows and 0 <= c < cols) or self._walls[r, c]:
            return False
        return self._key or not self._doors[r, c]

    def _observe(self, agent: str) -> np.ndarray:
        goal = self.team[self._index[agent]].goal
        out = [int(self._key), goal[0], goal[1]]
        for c in self._cells:
            out += [-1, -1] if c is None else [c[0], c[1]]
        return np.array(out, dtype=np.int64)

    def render(self) -> None:
        return None

    def close(self) -> None:
        return None


def _check_actions(actions: dict[str, Any], live: list[str]) -> None:
    """Each action a whole number 0-4 of a live agent (a float or a string was cut or raised
    a bare ValueError; an agent that has left, or a name of none, was ignored).

    Raises:
        ArgumentError: one line naming the agent.
    """
    if not isinstance(actions, dict):
        raise ArgumentError(
            f"actions: must be a dict of agent name -> action, not {type(actions).__name__}"
        )
    for name, a in actions.items():
        if name not in live:
            raise ArgumentError(
                f"actions: {str(name)[:40]!r} is no live agent; the live agents are "
                + (", ".join(map(repr, live)) or "none (reset the env)")
            )
        if not _whole(a) or not 0 <= int(a) <= STAY:
            raise ArgumentError(f"actions[{name!r}]: must be 0-{STAY}, got {str(a)[:30]}")


def _whole(v: Any) -> bool:
    """A whole number, numpy's included, not a bool."""
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)
