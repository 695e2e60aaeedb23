"""One robot of a robot team as the lone robot is: noise, estimate, reported cell, recovery
(issue 26, docs/teams.md).

Each robot of `apf_robot.robot.team.run_team_robot` is a `Member`: the lone robot's own
`apf_robot.robot.body.Body` (its wheels' noise, its pushes, its pose measurements and the
estimator, the EKF by default), driving its disc in the team's one pymunk space
(`TeamDisc`), with the lone robot's `apf_robot.robot.discretize.Discretizer` (the reported
cell, gated by the estimator's confidence), `apf_robot.robot.discretize.Relocaliser` (an
estimate off the free space is put back into the reported cell) and
`apf_robot.robot.recovery.Recovery` (the ladder).

Robot ``i`` draws its noise from simulation ``i``'s physics sub-streams
(`apf_robot.robot.noise.Noise` with ``simulation = i``), as it draws its decisions from
simulation ``i``'s planner stream and its lidar from simulation ``i``'s lidar streams: so
each robot's noise is its own, and robot 1's is a lone robot's.

At noise ``none`` (no pose measurement) the estimate is the disc's true pose, the wheels turn
as commanded and nothing is drawn: the team drives as it did on true poses.
"""

from __future__ import annotations

import math
from typing import Any

from apf_robot.params import RobotParams
from apf_robot.robot.body import Body
from apf_robot.robot.discretize import Discretizer, FreeSpace, Relocaliser
from apf_robot.robot.estimate import confident
from apf_robot.robot.lidar import Lidar
from apf_robot.robot.noise import Noise
from apf_robot.robot.particle import LidarMap
from apf_robot.robot.physics import drive
from apf_robot.robot.recovery import Recovery


class TeamDisc:
    """Robot ``i``'s disc in the team's space (`apf_robot.robot.team._Space`), as a
    `Body`'s physics.

    `step` sets the disc's control body to the wheels' motion and returns it, but does not
    step the space: the team steps its one space once for every robot, after each robot's
    `Body.move` (`apf_robot.robot.physics.Physics.step` steps a lone robot's own space).
    """

    def __init__(self, space: Any, i: int, robot: RobotParams):
        self.space, self.i, self.robot = space, i, robot
        self.body, self.control = space.bodies[i], space.controls[i]

    def step(self, left: float, right: float, substeps: int = 1) -> tuple[float, float]:
        """Drive the disc with wheel rim speeds ``left``, ``right`` (m/s, clipped as the lone
        robot's); returns the odometry ``(v, omega)`` (m/s, rad/s)."""
        v, omega = drive(left, right, self.robot)
        self.set(v, omega)
        return v, omega

    def set(self, v: float, omega: float) -> None:
        """The control body's velocity: ``v`` (m/s) along the disc's heading, ``omega``
        (rad/s)."""
        a = self.body.angle
        self.control.velocity = (v * math.cos(a), v * math.sin(a))
        self.control.angular_velocity = omega

    def mover_discs(self) -> list[tuple[float, float, float]]:
        """The other robots still in the world, as discs ``(x, y, radius)`` (m) at their
        true positions: to this robot's lidar (a `Body`'s, with lidar localisation) they
        are moving discs, as ``[[movers]]`` are to a lone robot's (the team has none of its
        own)."""
        return self.space.others(self.i, self.robot.radius)

    def push(self, jx: float, jy: float) -> None:
        """An impulse ``(jx, jy)`` (N s) at the disc's centre."""
        self.body.apply_impulse_at_world_point((jx, jy), self.body.position)

    @property
    def pose(self) -> tuple[float, float, float]:
        p = self.body.position
        return p.x, p.y, self.body.angle

    @property
    def door_open(self) -> bool:
        return bool(self.space.door_open)

    @property
    def in_contact(self) -> bool:
        """Whether the disc touches a wall or the door now (the EKF's bumper doubt)."""
        return bool(self.space.touching_walls[self.i] > 0)

    @property
    def pressed(self) -> bool:
        """Whether the disc touches a wall, the door or another robot now."""
        return bool(self.space.touching_walls[self.i] > 0 or self.space.touching_robots[self.i] > 0)


class Member:
    """Robot ``i`` for one trial: its `Body` on its `TeamDisc`, its reported cell, its
    recovery, its counts.

    Args:
        i: the robot's index in the team.
        noise: the robot's `Noise` (one object across the trials, as a lone robot's).
        space: the team's space.
        cworld: the continuous world.
        world: the `apf_robot.maze.world.World` (its tables).
        grid_space: the state space the discretizer numbers cells in.
        free: where an estimate may lie.
        start: the robot's start cell ``(row, col)``.
        lidar: the robot's lidar when it localises from its scans (``[estimator]
            measurement = "lidar"``), else None: the `Body` scans each tick a scan is due,
            the other robots seen as moving discs (`TeamDisc.mover_discs`), and its particle
            filter matches the scans against ``where``.
        where: the map and lidar the particle filter matches
            (`apf_robot.robot.particle.lidar_map`, simulation ``i``'s), with ``lidar``.
    """

    def __init__(
        self,
        i: int,
        noise: Noise,
        space: Any,
        cworld: Any,
        world: Any,
        grid_space: Any,
        free: FreeSpace,
        start: tuple[int, int],
        lidar: Lidar | None = None,
        where: LidarMap | None = None,
    ):
        cont, robot = world.table("continuous"), world.table("robot")
        frame = cworld.frame
        x, y = frame.centre(*start)
        self.disc = TeamDisc(space, i, robot)
        est = world.table("estimator")
        self.body = Body(cworld, robot, cont, noise, (x, y, 0.0), est, lidar, where, self.disc)
        self.confidence = est.confidence_m
        self.report = Discretizer(frame, grid_space, world.key, cont.hysteresis, x, y)
        self.reloc = Relocaliser(free, cont.hysteresis)
        self.rec = Recovery(world.table("recovery"), robot)
        self.frame = frame
        self.pressed_since: float | None = None
        self.stuck = False
        self.pushes = self.localization_failures = self.deviations = self.replans = 0
        self.gave_up = 0
        self.err_sum = self.err_max = 0.0  # m: the estimate's distance from the truth
        self.ticks = 0
        self.wheels = (0.0, 0.0)  # this tick's commanded wheel rim speeds (m/s)
        self.odometry = (0.0, 0.0)  # what they drove (m/s, rad/s)

    @property
    def seen(self) -> tuple[float, float, float]:
        """The pose the robot acts on (m, rad): its estimate, the true pose at noise none."""
        return self.body.seen

    def command(self, left: float, right: float) -> None:
        """Drive the disc with the commanded wheel rim speeds (m/s), through the noisy
        wheels."""
        self.wheels = (left, right)
        self.odometry = self.body.move(left, right)

    def command_motion(self, v: float, omega: float) -> None:
        """Drive the disc at ``(v, omega)`` (m/s, rad/s; ORCA's command): through the noisy
        wheels when they are noisy, else as it is (the wheels would turn it exactly, and a
        round trip through wheel speeds would not be bit for bit the same)."""
        half = 0.5 * self.body.robot.wheel_separation * omega
        if self.body.noise.wheels_on:
            self.command(v - half, v + half)
            return
        self.wheels = (v - half, v + half)
        self.disc.set(v, omega)
        self.odometry = (v, omega)

    def sense(self, t: float) -> bool:
        """After the space stepped, at the trial clock ``t`` (s): pushes, the pose
        measurement and the estimate, the put-back of an estimate off the free space, the
        reported cell (only while the estimate is confident) and the press on the disc.
        Returns whether the reported cell changed."""
        body = self.body
        self.pushes += len(body.sense(*self.wheels, self.odometry, t))
        fix = self.reloc.check(body, self.report.cell, self.disc.door_open)
        if fix is not None and fix[2]:
            self.localization_failures += 1
        # what the robot acts on against the truth, after the put-back (the lone robot's)
        err = math.hypot(body.seen[0] - body.true[0], body.seen[1] - body.true[1])
        self.err_sum += err
        self.ticks += 1
        if err > self.err_max:
            self.err_max = err
        if self.disc.pressed:
            if self.pressed_since is None:
                self.pressed_since = t
        else:
            self.pressed_since = None
        ex, ey, _ = body.seen
        if self.frame.cell(ex, ey) == self.report.cell:  # the usual tick
            return False
        if not confident(body.estimate, self.confidence):
            return False
        if self.report.update(ex, ey):
            self.rec.progress(t)
            return True
        return False

    def at(self, cell: tuple[int, int], tolerance: float) -> bool:
        """Whether the robot believes it has arrived at ``cell``'s centre: its reported cell
        is ``cell`` and its estimate lies within ``tolerance`` (m) of the centre."""
        if self.report.cell != cell:
            return False
        cx, cy = self.frame.centre(*cell)
        x, y, _ = self.body.seen
        return math.hypot(x - cx, y - cy) < tolerance
