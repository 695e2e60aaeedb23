"""From the method to Gymnasium: our worlds as environments other RL code can train on.

``apf_robot/Maze-v0`` (`MazeEnv`) is the grid model of a world, exactly the one the
water-flow planner learns on (its transitions are [`maze_model`][apf_robot.maze.model.maze_model]'s
arrays). ``apf_robot/Robot-v0`` (`RobotEnv`) is the simulated differential-drive
robot of that world (pymunk), driven by wheel speeds. Both take ``world=`` (a bundled
world's name, a world file's path, or a [`World`][apf_robot.maze.world.World]) and
``render_mode="rgb_array"``; `apf_robot.gym.register` makes them known to
``gymnasium.make`` (``import apf_robot`` does that when gymnasium is installed).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from apf_robot.errors import ArgumentError
from apf_robot.gym.render import AGENT, HEADING, draw_disc, draw_segment, maze_image
from apf_robot.maze.model import ACTIONS, maze_model
from apf_robot.maze.world import World, load_world
from apf_robot.robot.body import Body
from apf_robot.robot.control import wrap
from apf_robot.robot.discretize import Discretizer, FreeSpace, Relocaliser
from apf_robot.robot.estimate import confident
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Lidar
from apf_robot.robot.noise import Noise
from apf_robot.robot.particle import lidar_map
from apf_robot.runs import with_noise

MAZE_CELL_PX = 16  # pixels per cell in Maze-v0's pictures
ROBOT_CELL_PX = 24  # pixels per cell in Robot-v0's pictures (the robot is a small disc)


def _world(world: World | str | Path) -> World:
    from apf_robot.maze.events import refuse_events_and_movers

    out = world if isinstance(world, World) else load_world(world)
    refuse_events_and_movers(out, "a Gymnasium environment")
    return out


class MazeEnv(gym.Env):
    """The grid maze of a world.

    - **observation**: ``Discrete(n_states)``, the state index of the planner's model, as
      numbered by [`StateSpace`][apf_robot.method.space.StateSpace] (``env.unwrapped.space``:
      ``space.index(row, col, has_key)`` and ``space.cell(obs)``; the key plane after the
      keyless one), row and column 0-based from the map's top left;
    - **action**: ``Discrete(4)`` in the paper's order: 0 down, 1 up, 2 right, 3 left
      (row +1, row -1, column +1, column -1);
    - **reward**: the world's ``[rewards]``: ``goal`` on reaching the goal with the key (the
      episode then *terminates*), ``obstacle`` on a blocked move (into a wall, off the map,
      into a door without the key; the agent stays), ``obstacle`` on entering a failure
      state (MiniGrid's lava; the episode then *terminates*, ``info["failed"]``), 0
      otherwise;
    - **truncation**: by ``max_episode_steps`` (``gymnasium.make``'s ``TimeLimit``; 10000 by
      default); the environment itself never truncates;
    - **start**: always the world's start cell; ``reset(seed=...)`` seeds ``np_random`` all
      the same (nothing in the maze is random);
    - **info**: ``cell`` ``(row, col)``, ``has_key``, ``blocked`` (the last move's) and
      ``failed`` (the agent entered a failure state).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, world: World | str | Path = "key_door", render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ArgumentError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.world = _world(world)
        self.model = maze_model(self.world)
        self.space = self.model.space
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(self.model.n_states)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._goal = float(self.world.param("rewards", "goal"))
        self._obstacle = float(self.world.param("rewards", "obstacle"))
        self._state = self.model.start

    @property
    def state(self) -> int:
        """The agent's state index (the observation), for wrappers that read the true state
        (`apf_robot.gym.shaping`)."""
        return int(self._state)

    def _info(self, blocked: bool) -> dict[str, Any]:
        r, c, key = self.model.grid_space.cell(self._state)
        return {"cell": (int(r), int(c)), "has_key": bool(key), "blocked": blocked}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self._state = self.model.start
        info = self._info(False)
        info["failed"] = False
        return int(self._state), info

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be in {self.action_space}, got {action!r}")
        a = int(action)
        blocked = bool(self.model.blocked[self._state, a])
        self._state = int(self.model.next_state[self._state, a])
        goal = bool(self.model.terminal[self._state])
        failure = self.model.failure
        failed = failure is not None and bool(failure[self._state])  # a punishing end (lava)
        reward = self._goal if goal else self._obstacle if blocked or failed else 0.0
        info = self._info(blocked)
        info["failed"] = failed
        return int(self._state), reward, goal or failed, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        r, c, key = self.model.grid_space.cell(self._state)
        px = MAZE_CELL_PX
        img = maze_image(self.world, px, door_open=bool(key), key_taken=bool(key))
        draw_disc(img, (c + 0.5) * px, (r + 0.5) * px, 0.35 * px, AGENT)
        return img


class RobotEnv(gym.Env):
    """The simulated differential-drive robot of a world (pymunk underneath).

    - **observation**: ``Box`` float32 ``[x, y, heading, has_key]``: the robot's centre in
      metres (x along columns, y along rows, origin at the map's top-left corner;
      `apf_robot.robot.frame`), its heading in radians in ``[-pi, pi]`` from +x towards
      +y, and 1.0 once it holds the key;
    - **action**: ``Box`` float32 ``[left, right]``, the wheel rim speeds in m/s, each in
      ``[-max_speed, max_speed]`` (the world's ``[robot]``; out-of-range values are clipped);
    - **one step** is one control step of the robot loop (`apf_robot.robot.loop`):
      ``control_substeps`` physics steps of ``physics_dt`` (3 x 1/60 s = 0.05 s);
    - **reward**: the world's ``[rewards]``: ``goal`` on reaching the goal cell with the key
      (the episode then *terminates*), ``obstacle`` for each new contact with a wall or a
      closed door, 0 otherwise. Cells, the key and the goal are reported by the loop's
      discretizer (with its hysteresis); the door opens when the key is taken;
    - **truncation**: by ``max_episode_steps`` (20000 steps = 1000 s by default); the
      world's ``time_limit_s`` and the recovery budget are not applied;
    - **start**: the start cell's centre, heading 0;
    - **noise** (``noise=``: a level name ``"low"``, ``"medium"``, ``"high"``, a
      [`NoiseParams`][apf_robot.params.NoiseParams], a dict, or None for the world's ``[noise]``
      table): as in `apf_robot.robot.noise`. The actions become the *commanded* wheel
      speeds, and under pose or heading noise the observation is the robot's *estimate* of
      its pose (`apf_robot.robot.estimate`), which the discretizer also uses, so the
      reported cell, key and goal are what the robot believes; ``info["true_pose"]`` is the
      truth. ``reset(seed=...)`` seeds the noise through ``np_random``: the same seed gives
      the same rollout. The estimator is the world's ``[estimator]`` table, as in the robot
      loop: its ``kind`` and ``gain``, its ``slip``, and ``confidence_m`` (with the EKF a cell
      change, so the key and the goal, is reported only while the estimate's position std is
      at most that); with a ``[lidar]`` table and ``measurement = "lidar"``, the particle
      filter localises from the scans, whatever the noise, and the observation is its
      estimate;
    - **localisation failures**: as in the robot loop, an estimate that leaves the free
      space (off the map, inside a wall or a closed door) is put back at the nearest point
      of the reported cell (`Relocaliser`), so the
      observation and the reported cell never lie there; each excursion counts once;
    - **lidar**: with a ``[lidar]`` table the robot scans as in the robot loop
      (`apf_robot.robot.lidar`, its noise seeded with the episode's noise); the scan of
      the last step, or None, is ``env.unwrapped.body.scan`` (the observation is unchanged,
      unless ``measurement = "lidar"`` makes it the particle filter's estimate, above);
    - **info**: ``state`` (the planner's state index), ``cell``, ``has_key``, ``collisions``
      (so far this episode), ``pushes``, ``localization_failures`` (so far this episode),
      ``sim_time_s``, ``true_pose``.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        world: World | str | Path = "key_door",
        render_mode: str | None = None,
        noise: Any = None,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ArgumentError(f"render_mode must be one of {self.metadata['render_modes']}")
        self.world, self.noise_level = with_noise(_world(world), noise)
        self.noise_params = self.world.table("noise")
        self.model = maze_model(self.world)
        self.params = self.world.table("continuous")
        self.robot = self.world.table("robot")
        self.estimator = self.world.table("estimator")  # as the robot loop: the world's own
        self.cworld = build(self.world, self.params.cell_size)
        self.render_mode = render_mode
        lim = np.float32(self.robot.max_speed)
        self.action_space = spaces.Box(-lim, lim, shape=(2,), dtype=np.float32)
        w, h = self.cworld.size
        pi = np.float32(math.pi)
        self._low = np.array([0.0, 0.0, -pi, 0.0], dtype=np.float32)
        self._high = np.array([w, h, pi, 1.0], dtype=np.float32)
        self.observation_space = spaces.Box(self._low, self._high, dtype=np.float32)
        self._free = FreeSpace(self.cworld.frame, self.world.walls, self.world.door_mask)
        self._goal = float(self.world.param("rewards", "goal"))
        self._obstacle = float(self.world.param("rewards", "obstacle"))
        self._new_episode(0)

    def _new_episode(self, noise_seed: int) -> None:
        frame = self.cworld.frame
        x0, y0 = frame.centre(*self.world.start)
        noise = Noise(self.noise_params, noise_seed, 0)
        # a world with a lidar scans; with measurement = "lidar" its particle filter uses them
        lidar_params = self.world.lidar
        lidar = where = None
        if lidar_params is not None:
            lidar = Lidar(lidar_params, self.cworld, noise_seed, 0)
            if self.estimator.measurement == "lidar":
                where = lidar_map(self.cworld, self.estimator, lidar_params, noise_seed, 0)
        self.body = Body(
            self.cworld, self.robot, self.params, noise, (x0, y0, 0.0), self.estimator, lidar, where
        )
        self.physics = self.body.phys
        self.discretizer = Discretizer(
            frame, self.model.grid_space, self.world.key, self.params.hysteresis, x0, y0
        )
        self.relocaliser = Relocaliser(self._free, self.params.hysteresis)
        self._hits = 0
        self._pushes = 0
        self._steps = 0
        self._failures = 0

    def _obs(self) -> np.ndarray:
        x, y, heading = self.body.seen
        key = float(self.discretizer.has_key)
        obs = np.array([x, y, wrap(heading), key], dtype=np.float32)
        return np.clip(obs, self._low, self._high)

    def _info(self) -> dict[str, Any]:
        d = self.discretizer
        return {
            "state": int(d.state),
            "cell": (int(d.cell[0]), int(d.cell[1])),
            "has_key": bool(d.has_key),
            "collisions": int(self.physics.collisions),
            "pushes": self._pushes,
            "localization_failures": self._failures,
            "sim_time_s": self._steps * self.params.physics_dt * self.params.control_substeps,
            "true_pose": tuple(float(v) for v in self.physics.pose),
        }

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._new_episode(int(self.np_random.integers(0, 2**63 - 1)))
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"action must be two finite wheel speeds (m/s), got {action!r}")
        phys, disc, body = self.physics, self.discretizer, self.body
        self._steps += 1
        self._pushes += len(body.tick(float(a[0]), float(a[1]), self._steps * body.dt))
        # an estimate outside the free space is put back into the reported cell (the loop's)
        fix = self.relocaliser.check(body, disc.cell, phys.door_open)
        if fix is not None and fix[2]:
            self._failures += 1
        # a cell change counts only while the estimate is confident (as in the robot's loop)
        sure = confident(body.estimate, self.estimator.confidence_m)
        if sure and disc.update(*body.seen[:2]) and disc.has_key and not phys.door_open:
            phys.open_door()
        new_hits = phys.collisions - self._hits
        self._hits = phys.collisions
        terminated = bool(self.model.terminal[disc.state])
        reward = new_hits * self._obstacle + (self._goal if terminated else 0.0)
        return self._obs(), float(reward), terminated, False, self._info()

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        px = ROBOT_CELL_PX
        scale = px / self.params.cell_size  # pixels per metre
        img = maze_image(
            self.world, px, door_open=self.physics.door_open, key_taken=self.discretizer.has_key
        )
        x, y, heading = self.physics.pose
        r = self.robot.radius * scale
        draw_disc(img, x * scale, y * scale, r, AGENT)
        tip = (x * scale + r * math.cos(heading), y * scale + r * math.sin(heading))
        draw_segment(img, (x * scale, y * scale), tip, HEADING)
        return img
