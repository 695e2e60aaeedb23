"""The robot as it moves and senses, one control step at a time.

A :class:`Body` is one trial's (or episode's) robot: the pymunk physics driven by the
wheel speeds its noise (:mod:`apf_robot.robot.noise`) turns the commanded ones into, the
pushes it receives, and the pose it believes (:mod:`apf_robot.robot.estimate`, fed with
the wheels' odometry and the pose measurements; the true pose when its sensing is
noiseless). The closed loop (:mod:`apf_robot.robot.loop`) and the
``Robot-v0`` environment both step the robot through it, so they cannot disagree on what
noise does.
"""

from __future__ import annotations

import math

from apf_robot.params import ContinuousParams, EstimatorParams, RobotParams
from apf_robot.robot.estimate import make_estimate
from apf_robot.robot.geometry import ContinuousWorld
from apf_robot.robot.lidar import Lidar, Scan
from apf_robot.robot.noise import Noise
from apf_robot.robot.physics import Physics, drive


class Body:
    """A robot at ``pose`` ``(x, y, heading)`` in ``cworld``; ``noise`` starts its trial here.

    After each :meth:`tick`, ``true`` is the robot's pose and ``seen`` the pose it believes,
    in metres and radians; with a ``lidar`` (:class:`~apf_robot.robot.lidar.Lidar`, one per
    simulation), ``scan`` is the :class:`~apf_robot.robot.lidar.Scan` taken from the true
    pose in that tick, or None when none was due (5 Hz: every fourth tick). The scan is taken
    before the estimate is updated, so the estimator can use it.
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
    ):
        self.phys = Physics(cworld, robot, pose, params.physics_dt)
        self.lidar = lidar
        self.scan: Scan | None = None
        if lidar is not None:
            lidar.start_trial()
        self.robot, self.noise = robot, noise
        self.substeps = params.control_substeps
        self.dt = params.physics_dt * params.control_substeps
        noise.start_trial()
        self.estimate = (
            make_estimate(pose, estimator or EstimatorParams(), robot, noise.params)
            if noise.sensing_on
            else None
        )
        self.true = self.seen = self.phys.pose

    def tick(self, left: float, right: float, t: float):
        """One control step with the commanded wheel rim speeds (m/s); ``t`` is the trial
        clock at its end (s), for the pushes due by then. Returns the impulses ``(jx, jy)``
        (N s) of the pushes it received."""
        phys, noise = self.phys, self.noise
        wheels = noise.wheels(left, right)
        odometry = phys.step(*wheels, self.substeps)
        # next_push is infinite without pushes: one comparison a tick instead of a call
        pushes = noise.pushes(t) if t >= noise.next_push else ()
        for jx, jy in pushes:
            phys.push(jx, jy)
            if self.estimate is not None:
                self.estimate.pushed(math.hypot(jx, jy))
        x, y, heading = self.true = phys.pose
        if self.lidar is not None:
            self.scan = self.lidar.sense(t, x, y, heading, phys.door_open)
        est = self.estimate
        if est is not None:  # the EKF predicts from the wheels' odometry, the old filter
            # from the command
            v, omega = odometry if est.odometry else drive(left, right, self.robot)
            z = noise.measure(x, y, heading)
            self.seen = est.update(v, omega, self.dt, z, phys.in_contact)
        else:
            self.seen = self.true
        return pushes

    def relocate(self, x: float, y: float) -> None:
        """Put the believed position at ``(x, y)`` (m): a localisation failure's repair.
        Without an estimator (noiseless sensing) only ``seen`` moves, until the next tick
        sets it to the true pose again: the robot loop and ``Robot-v0`` act on the put-back
        point alike."""
        if self.estimate is not None:
            self.estimate.relocate(x, y)
        self.seen = (x, y, self.seen[2])
