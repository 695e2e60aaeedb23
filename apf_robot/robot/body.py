"""The robot as it moves and senses, one control step at a time.

A `Body` is one trial's (or episode's) robot: the pymunk physics driven by the
wheel speeds its noise (`apf_robot.robot.noise`) turns the commanded ones into, the
pushes it receives, and the pose it believes (`apf_robot.robot.estimate`, fed with
the wheels' odometry and the pose measurements; the true pose when its sensing is
noiseless). The closed loop (`apf_robot.robot.loop`) and the
``Robot-v0`` environment both step the robot through it, so they cannot disagree on what
noise does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol, cast

from apf_robot.params import ContinuousParams, EstimatorParams, RobotParams
from apf_robot.robot.estimate import make_estimate
from apf_robot.robot.geometry import ContinuousWorld
from apf_robot.robot.noise import Noise
from apf_robot.robot.particle import ParticleFilter
from apf_robot.robot.physics import Physics, drive

if TYPE_CHECKING:
    from apf_robot.robot.lidar import Lidar, Scan
    from apf_robot.robot.particle import LidarMap


class Drivable(Protocol):
    """What a `Body` calls on its physics: a lone robot's `Physics`, or a team robot's disc
    in the team's space (`apf_robot.robot.team_member.TeamDisc`)."""

    @property
    def door_open(self) -> bool: ...

    @property
    def in_contact(self) -> bool: ...

    @property
    def pose(self) -> tuple[float, float, float]: ...

    def step(self, left: float, right: float, substeps: int = 1) -> tuple[float, float]: ...

    def push(self, jx: float, jy: float) -> None: ...

    def mover_discs(self) -> list[tuple[float, float, float]]: ...


class Body:
    """A robot at ``pose`` ``(x, y, heading)`` in ``cworld``; ``noise`` starts its trial here.

    After each `tick`, ``true`` is the robot's pose and ``seen`` the pose it believes,
    in metres and radians; with a ``lidar`` (`apf_robot.robot.lidar.Lidar`, one per
    simulation), ``scan`` is the `apf_robot.robot.lidar.Scan` taken from the true
    pose in that tick, or None when none was due (5 Hz: every fourth tick). The scan is taken
    before the estimate is updated, so the estimator can use it. With ``[estimator]
    measurement = "lidar"`` the estimator runs whatever the noise (``where``: the map and
    lidar it matches, `apf_robot.robot.particle.lidar_map`) and is corrected by the
    scans alone.

    ``phys`` is the physics the body drives, its own `apf_robot.robot.physics.Physics`
    space by default. A robot team (`apf_robot.robot.team_member`) hands each robot its
    disc in the team's one space, which steps once for every robot: the team calls `move`
    for each robot, steps the space, then `sense` for each (`tick` is both, for a robot
    with a space of its own).
    """

    def __init__(
        self,
        cworld: ContinuousWorld,
        robot: RobotParams,
        params: ContinuousParams,
        noise: Noise,
        pose: tuple[float, float, float],
        estimator: EstimatorParams | None = None,
        lidar: Lidar | None = None,
        where: LidarMap | None = None,
        phys: Drivable | None = None,
    ):
        # the robot loop's and Robot-v0's own uses of ``phys`` are a lone Physics' (movers,
        # events, counts); a team's robots reach their discs through the team
        self.phys: Physics = (
            Physics(cworld, robot, pose, params.physics_dt) if phys is None else cast(Physics, phys)
        )
        self.robot, self.noise, self.lidar = robot, noise, lidar
        self.substeps = params.control_substeps
        self.dt = params.physics_dt * params.control_substeps
        noise.start_trial()
        if lidar is not None:
            lidar.start_trial()
        est = estimator or EstimatorParams()
        self.scans_correct = est.measurement == "lidar"
        self.estimate = (
            make_estimate(pose, est, robot, noise.params, where)
            if noise.sensing_on or self.scans_correct
            else None
        )
        # the particle filter, when the scans correct the estimate
        self.filter = self.estimate if isinstance(self.estimate, ParticleFilter) else None
        self.scan: Scan | None = None
        self.updated = False  # the particle filter used this tick's scan
        self.true = self.seen = self.phys.pose

    def tick(self, left: float, right: float, t: float):
        """One control step with the commanded wheel rim speeds (m/s); ``t`` is the trial
        clock at its end (s), for the pushes due by then. Returns the impulses ``(jx, jy)``
        (N s) of the pushes it received."""
        return self.sense(left, right, self.move(left, right), t)

    def move(self, left: float, right: float) -> tuple[float, float]:
        """Drive the physics with the commanded wheel rim speeds (m/s) as the noisy wheels
        turn them; returns the odometry ``(v, omega)`` (m/s, rad/s) they drove."""
        return self.phys.step(*self.noise.wheels(left, right), self.substeps)

    def sense(
        self, left: float, right: float, odometry: tuple[float, float], t: float
    ) -> Sequence[tuple[float, float]]:
        """After the physics moved (`move`): the pushes due by ``t`` (trial clock, s), the
        scan, the pose measurement and the estimate's update; returns the pushes' impulses
        ``(jx, jy)`` (N s)."""
        phys, noise = self.phys, self.noise
        # next_push is infinite without pushes: one comparison a tick instead of a call
        pushes = noise.pushes(t) if t >= noise.next_push else ()
        for jx, jy in pushes:
            phys.push(jx, jy)
            if self.estimate is not None:
                self.estimate.pushed(math.hypot(jx, jy))
        x, y, heading = self.true = phys.pose
        if self.lidar is not None:
            # [[movers]] (a team robot: the other robots) are seen too
            self.scan = self.lidar.sense(t, x, y, heading, phys.door_open, phys.mover_discs)
        est, pf = self.estimate, self.filter
        if est is None:
            self.seen = self.true
        elif pf is not None:  # the particle filter: odometry, then the scan if one came
            v, omega = odometry
            self.seen = pf.update(v, omega, self.dt, None, phys.in_contact)
            self.updated = self.scan is not None and pf.scan(self.scan.ranges, phys.door_open)
            if self.updated:
                self.seen = (pf.x, pf.y, pf.heading)
        else:  # the EKF predicts from the wheels' odometry, the old filter from the command
            v, omega = odometry if est.odometry else drive(left, right, self.robot)
            z = noise.measure(x, y, heading)
            self.seen = est.update(v, omega, self.dt, z, phys.in_contact)
        return pushes

    def relocate(self, x: float, y: float) -> None:
        """Put the believed position at ``(x, y)`` (m): a localisation failure's repair.
        Without an estimator (noiseless sensing) only ``seen`` moves, until the next tick
        sets it to the true pose again: the robot loop and ``Robot-v0`` act on the put-back
        point alike."""
        if self.estimate is not None:
            self.estimate.relocate(x, y)
        self.seen = (x, y, self.seen[2])
