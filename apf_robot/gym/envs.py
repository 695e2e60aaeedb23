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
from apf_robot.grid.movers import cells_covered, mover_arrays, step_seconds
from apf_robot.gym.changing import EpisodeWorlds
from apf_robot.gym.render import AGENT, HEADING, MOVER, draw_disc, draw_segment, maze_image
from apf_robot.maze.events import apply_change, time_events
from apf_robot.maze.model import ACTIONS, maze_model
from apf_robot.maze.world import World, load_world
from apf_robot.robot.body import Body
from apf_robot.robot.changing import blocked_by_robot, robot_change
from apf_robot.robot.control import wrap
from apf_robot.robot.discretize import Discretizer, FreeSpace, Relocaliser
from apf_robot.robot.estimate import confident
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Lidar, caster_of
from apf_robot.robot.noise import Noise
from apf_robot.robot.particle import lidar_map, likelihood_field
from apf_robot.runs import with_noise

MAZE_CELL_PX = 16  # pixels per cell in Maze-v0's pictures
ROBOT_CELL_PX = 24  # pixels per cell in Robot-v0's pictures (the robot is a small disc)


def _world(world: World | str | Path, env_id: str) -> World:
    from apf_robot.command_worlds import refuse_for_env

    out = world if isinstance(world, World) else load_world(world)
    refuse_for_env(out, env_id)  # a team; on Maze-v0 at_time_s events, movers it cannot model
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
      ``failed`` (the agent entered a failure state);
    - **at_trial events** (docs/gymnasium.md#worlds-that-change): episode ``K`` is trial
      ``K`` and runs in the world with every event ``at_trial <= K`` applied
      (`apf_robot.gym.changing`); its transitions (``env.unwrapped.model``) and pictures are
      that world's, the observation keeps its numbering (a change never alters the state
      space). Episodes count from the first reset; ``reset(seed=...)`` begins again at
      trial 1 (the same seed, the same episodes), ``reset(options={"trial": K})`` starts
      trial ``K``. ``info["trial"]`` and ``info["events"]`` (the events applied just before
      this episode, 1-based as in the file) in such a world;
    - **movers** (`apf_robot.grid.movers`, the grid run's rules): at the episode's step
      ``k`` (steps taken so far) the movers cover `cells_covered` at ``k * dt_step``; a move
      into a covered cell is not taken (the agent stays, ``blocked``, ``obstacle`` reward,
      counted in ``info["mover_waits"]``), and after a step the agent's cell covered when
      its cell before was covered by none is a contact (``info["mover_contacts"]``, a start
      covered at reset is one; each pays ``obstacle`` too). The observation does not show
      them; ``info["mover_cells"]`` holds the cells covered now, which the next move meets.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 8}

    def __init__(self, world: World | str | Path = "key_door", render_mode: str | None = None):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ArgumentError(f"render_mode must be one of {self.metadata['render_modes']}")
        drawn = _world(world, "apf_robot/Maze-v0")
        self.versions = EpisodeWorlds(drawn, apply_change)
        self._trial = 0  # the episode's trial; 0 before the first reset
        self._applied: list[int] = []
        self.world = self.versions.world(1)
        self.model = self.versions.model(1)
        self.space = self.model.space
        self.render_mode = render_mode
        self.observation_space = spaces.Discrete(self.model.n_states)
        self.action_space = spaces.Discrete(len(ACTIONS))
        self._goal = float(self.world.param("rewards", "goal"))
        self._obstacle = float(self.world.param("rewards", "obstacle"))
        self._state = self.model.start
        self._movers = mover_arrays(drawn.movers) if drawn.movers else None
        self._dt = step_seconds(drawn) if drawn.movers else 0.0
        self._k = 0  # steps taken in the episode (the movers' clock)
        self._waits = self._contacts = 0
        self._covered: frozenset[tuple[int, int]] = frozenset()

    @property
    def state(self) -> int:
        """The agent's state index (the observation), for wrappers that read the true state
        (`apf_robot.gym.shaping`)."""
        return int(self._state)

    def _info(self, blocked: bool) -> dict[str, Any]:
        r, c, key = self.model.grid_space.cell(self._state)
        info: dict[str, Any] = {"cell": (int(r), int(c)), "has_key": bool(key), "blocked": blocked}
        if self.versions.drawn.events:
            info["trial"] = self._trial
            info["events"] = list(self._applied)
        if self._movers is not None:
            info["mover_waits"] = self._waits
            info["mover_contacts"] = self._contacts
            info["mover_cells"] = tuple(sorted(self._covered))
        return info

    def _cover(self) -> frozenset[tuple[int, int]]:
        """The cells the movers cover at the episode's step ``_k`` (none without movers)."""
        if self._movers is None:
            return frozenset()
        return cells_covered(
            self._movers, self._k, self._dt, self.world.param("continuous", "cell_size"),
            self.world.shape,
        )  # fmt: skip

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[int, dict[str, Any]]:
        super().reset(seed=seed)
        self._trial = EpisodeWorlds.trial_of(self._trial, seed, options)
        self._applied = [e.index for e in self.versions.applied_before(self._trial)]
        self.world = self.versions.world(self._trial)
        self.model = self.versions.model(self._trial)
        self._state = self.model.start
        self._k = self._waits = self._contacts = 0
        self._covered = self._cover()
        start = self.model.grid_space.cell(self._state)[:2]
        self._contacts = int(tuple(int(v) for v in start) in self._covered)  # as the grid run
        info = self._info(False)
        info["failed"] = False
        return int(self._state), info

    def step(self, action: Any) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action must be in {self.action_space}, got {action!r}")
        a = int(action)
        s = self._state
        blocked = bool(self.model.blocked[s, a])
        nxt = int(self.model.next_state[s, a])
        contact = False
        if self._movers is not None:  # the grid run's rules (apf_robot.grid.movers)
            space = self.model.grid_space
            here = tuple(int(v) for v in space.cell(s)[:2])
            there = tuple(int(v) for v in space.cell(nxt)[:2])
            was = here in self._covered
            if there != here and there in self._covered:  # not taken: a wait
                nxt, there, blocked = s, here, True
                self._waits += 1
            self._k += 1
            self._covered = self._cover()
            contact = not was and there in self._covered
            self._contacts += int(contact)
        self._state = nxt
        goal = bool(self.model.terminal[self._state])
        failure = self.model.failure
        failed = failure is not None and bool(failure[self._state])  # a punishing end (lava)
        hits = int(blocked or failed) + int(contact)
        reward = self._goal if goal else self._obstacle * hits if hits else 0.0  # not -0.0
        info = self._info(blocked)
        info["failed"] = failed
        return int(self._state), float(reward), goal or failed, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        r, c, key = self.model.grid_space.cell(self._state)
        px = MAZE_CELL_PX
        img = maze_image(self.world, px, door_open=bool(key), key_taken=bool(key))
        if self._movers is not None:  # each disc where it is at the episode's step
            scale = px / self.world.param("continuous", "cell_size")
            for m in self.world.movers:
                x, y = m.position(self._k * self._dt)
                draw_disc(img, x * scale, y * scale, m.radius_m * scale, MOVER)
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
      ``sim_time_s``, ``true_pose``;
    - **at_trial events** (docs/gymnasium.md#worlds-that-change): episode ``K`` is trial
      ``K``, run in the world with every event ``at_trial <= K`` applied as a robot run
      applies them (`apf_robot.robot.changing.robot_change`: the cells, and on an occupancy
      map the polygons): its walls in the physics, the lidar and the particle filter's map,
      its cells, key and goal in the discretizer. Episodes count from the first reset;
      ``reset(seed=...)`` begins again at trial 1, ``reset(options={"trial": K})`` starts
      trial ``K``; ``info["trial"]`` and ``info["events"]`` in such a world;
    - **at_time_s events**: applied within every episode at that simulated time, as a robot
      run applies them (`apf_robot.robot.changing`): the physics' walls rebuilt in place,
      the lidar and the particle filter on the new map; one that would make a wall of a cell
      the disc overlaps waits until it is clear, and the next episode begins in the world
      its trial's ``at_trial`` events make. ``info["time_events"]``: ``(index, time_s)`` of
      those applied so far in the episode;
    - **movers**: kinematic discs in the physics and seen by the lidar, as in a robot run
      (`apf_robot.robot.physics.Physics.add_movers`, from their paths' first points each
      episode; a mover waits short of the robot); each new robot-mover contact pays
      ``obstacle`` and counts in ``info["mover_contacts"]`` (not in ``collisions``).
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
        drawn, self.noise_level = with_noise(_world(world, "apf_robot/Robot-v0"), noise)
        self.versions = EpisodeWorlds(drawn, robot_change)
        self._trial = 0  # the episode's trial; 0 before the first reset
        self._applied: list[int] = []
        self.world = self.versions.world(1)
        self.noise_params = self.world.table("noise")
        self.model = self.versions.model(1)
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

    def _to_trial(self, trial: int) -> None:
        """Move to the world trial ``trial`` runs in: what the episode builds from it (the
        physics, lidar and particle filter from ``cworld``), the model and the free space."""
        world = self.versions.world(trial)
        self._trial = trial
        self._applied = [e.index for e in self.versions.applied_before(trial)]
        if world is self.world:
            return
        self.world = world
        self.model = self.versions.model(trial)
        self.cworld = build(world, self.params.cell_size)
        self._free = FreeSpace(self.cworld.frame, world.walls, world.door_mask)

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
        if self.world.movers:  # as the robot loop: from their paths' first points
            self.physics.add_movers(self.world.movers)
        self._mover_hits = 0
        self.discretizer = Discretizer(
            frame, self.model.grid_space, self.world.key, self.params.hysteresis, x0, y0
        )
        self.relocaliser = Relocaliser(self._free, self.params.hysteresis)
        self._where = where
        self._pending = time_events(self.versions.drawn.events)  # the episode's to apply
        self._timed: list[tuple[int, float]] = []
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
        info: dict[str, Any] = {
            "state": int(d.state),
            "cell": (int(d.cell[0]), int(d.cell[1])),
            "has_key": bool(d.has_key),
            "collisions": int(self.physics.collisions),
            "pushes": self._pushes,
            "localization_failures": self._failures,
            "sim_time_s": self._steps * self.params.physics_dt * self.params.control_substeps,
            "true_pose": tuple(float(v) for v in self.physics.pose),
        }
        if self.versions.drawn.events:
            info["trial"] = self._trial
            info["events"] = list(self._applied)
        if self._pending or self._timed:
            info["time_events"] = tuple(self._timed)
        if self.world.movers:
            info["mover_contacts"] = int(self.physics.mover_contacts)
        return info

    def _change_now(self, t: float) -> None:
        """Apply the ``at_time_s`` events due by ``t`` (s), in order, as the robot loop
        does: one that would make a wall of a cell the disc overlaps waits (and those after
        it) until the disc is clear (`blocked_by_robot`)."""
        body, phys = self.body, self.physics
        while self._pending and t >= self._pending[0].trigger.value:
            e = self._pending[0]
            x, y, _ = phys.pose
            if blocked_by_robot(e.change, self.cworld.frame, x, y, self.robot.radius, self.world):
                return
            self._pending.pop(0)
            world = robot_change(self.world, e.change)
            self.world, self.model = world, maze_model(world)
            self.cworld = build(world, self.params.cell_size)
            self._free = FreeSpace(self.cworld.frame, world.walls, world.door_mask)
            self.relocaliser.free = self._free  # its excursion state goes on
            phys.rebuild(self.cworld)
            if body.lidar is not None:
                body.lidar.caster = caster_of(self.cworld)
            if body.filter is not None and self._where is not None:  # matches the new map
                body.filter.field = likelihood_field(
                    self.cworld, self.estimator, self._where.range_max, world.source
                )
            self._timed.append((e.index, t))

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        self._to_trial(EpisodeWorlds.trial_of(self._trial, seed, options))
        self._new_episode(int(self.np_random.integers(0, 2**63 - 1)))
        return self._obs(), self._info()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (2,) or not np.isfinite(a).all():
            raise ValueError(f"action must be two finite wheel speeds (m/s), got {action!r}")
        phys, disc, body = self.physics, self.discretizer, self.body
        self._steps += 1
        self._pushes += len(body.tick(float(a[0]), float(a[1]), self._steps * body.dt))
        if self._pending:  # at_time_s events due (apf_robot.robot.changing)
            self._change_now(self._steps * body.dt)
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
        if phys.movers:  # a new contact with a mover pays as one with a wall
            new_hits += phys.mover_contacts - self._mover_hits
            self._mover_hits = phys.mover_contacts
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
        for mx, my, mr in self.physics.mover_discs():
            draw_disc(img, mx * scale, my * scale, mr * scale, MOVER)
        x, y, heading = self.physics.pose
        r = self.robot.radius * scale
        draw_disc(img, x * scale, y * scale, r, AGENT)
        tip = (x * scale + r * math.cos(heading), y * scale + r * math.sin(heading))
        draw_segment(img, (x * scale, y * scale), tip, HEADING)
        return img
