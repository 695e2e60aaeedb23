"""The pose the robot believes: noisy pose measurements fused with its wheel odometry.

Two estimators, chosen by ``[estimator] kind``:

**``ekf``** (the default): an extended Kalman filter on ``(x, y, heading)`` with the velocity
motion model of Probabilistic Robotics (Thrun, Burgard and Fox, table 3.3). Each control
tick it *predicts* with the odometry ``(v, omega)`` over ``dt``::

    x <- x - v/w sin(h) + v/w sin(h + w dt);  y <- y + v/w cos(h) - v/w cos(h + w dt)
    h <- h + w dt                              (the straight-line limit when w ~ 0)

with Jacobian ``G`` (in the state) and ``V`` (in the control), and the control noise
``M = slip^2 diag(v^2/2 + b^2 w^2/8, 2 v^2/b^2 + w^2/2)``: the variances of ``v = (l + r)/2``
and ``w = (r - l)/b`` when each wheel's true speed differs from its odometry by a relative
error of std ``slip`` (``b`` the wheel separation). Pushes, if the noise table has them,
add their expected displacement as process noise, and while the disc is pressed against a
wall (its bumper) the odometry's forward motion is in doubt by its own size. It then
*corrects* with the measurement ``z = (x, y, heading) + N(0, diag(pose^2, pose^2,
heading^2))`` (``H = I``; the heading innovation wrapped).

Why an EKF and not a particle filter: the measurement is of the full pose and Gaussian, the
motion between two 20 Hz ticks is nearly linear, and the belief stays unimodal, which is the
case an EKF is exact to first order in; it costs about 230 float operations per tick in
plain Python (no numpy; each operation still makes a float object, about 140 machine
instructions under valgrind, and they are most of the filter's share of a tick), where a
particle filter would need hundreds of particles to
match it and would break the 1,000x real-time floor. Its covariance is what the loop uses:
a cell change counts only while the position's standard deviation is at most
``[estimator] confidence_m``.

**``constant_gain``**: the old filter (the steady state of a Kalman filter for a slowly
drifting error). It predicts by dead reckoning from the *commanded* motion, then moves
towards the measurement by ``gain``. With white measurement noise of standard deviation
``s`` its error has standard deviation ``s * sqrt(gain / (2 - gain))``. It has no
covariance, so nothing is gated on it.

Both start at the true start pose: the robot knows where it starts.

**``particle``** (with ``[estimator] measurement = "lidar"``): no pose measurement at all;
the robot localises by matching its lidar scan against the map, with AMCL's models
(`apf_robot.robot.particle`).
"""

from __future__ import annotations

import math
from math import atan2, cos, sin
from typing import TYPE_CHECKING

from apf_robot.params import EstimatorParams, NoiseParams, RobotParams
from apf_robot.robot.control import wrap

if TYPE_CHECKING:
    from apf_robot.robot.particle import LidarMap, ParticleFilter

TINY_TURN = 1e-6  # rad/s: below this the straight-line motion model is used
FLOOR = 1e-8  # m^2, rad^2: the smallest measurement variance (keeps S invertible)
PUSH_DECEL = 20.0  # m/s^2: the drive's friction-like cap (physics.py: 20 m N)


def confident(estimate: PoseEstimate | EKF | ParticleFilter | None, confidence_m: float) -> bool:
    """Whether a cell change reported from ``estimate`` counts: with no estimator (the
    ideal robot), with one that keeps no covariance (the constant-gain filter), or while
    its position standard deviation (m) is at most ``confidence_m`` (``[estimator]
    confidence_m``; the particle filter's is its cloud's spread)."""
    std = None if estimate is None else estimate.std_m
    return std is None or std <= confidence_m


class PoseEstimate:
    """The constant-gain estimate of the pose ``(x, y, heading)``, metres and radians."""

    odometry = False  # predicts from the commanded motion, not the wheels' own
    std_m: float | None = None  # no covariance: nothing is gated on it

    def __init__(self, x: float, y: float, heading: float, gain: float):
        self.x, self.y, self.heading, self.gain = x, y, heading, gain

    def update(
        self,
        v: float,
        omega: float,
        dt: float,
        z: tuple[float, float, float],
        pressed: bool = False,
    ) -> tuple[float, float, float]:
        """Predict with ``v`` (m/s), ``omega`` (rad/s) over ``dt`` (s), correct with the
        measurement ``z``; the new estimate. ``pressed`` is ignored."""
        h = self.heading
        x = self.x + v * dt * math.cos(h)
        y = self.y + v * dt * math.sin(h)
        h = h + omega * dt
        k = self.gain
        self.x = x + k * (z[0] - x)
        self.y = y + k * (z[1] - y)
        self.heading = wrap(h + k * wrap(z[2] - h))
        return self.x, self.y, self.heading

    def pushed(self, impulse: float) -> None:
        """A push: the constant-gain filter does not use it."""

    def relocate(self, x: float, y: float) -> None:
        """Move the estimate's position to ``(x, y)`` (a localisation failure's repair)."""
        self.x, self.y = x, y


class EKF:
    """The extended Kalman filter's estimate of ``(x, y, heading)`` and its covariance.

    Args:
        x, y, heading: the start pose (m, rad), known exactly.
        robot: the robot (its wheel separation and mass).
        noise: its noise table (the measurement noise and the pushes).
        slip: relative std of each wheel's true speed against its odometry.
    """

    odometry = True  # predicts from what the wheels did (their encoders)
    # slots: the filter's attributes are read and written every control tick
    __slots__ = (
        "x", "y", "heading", "pxx", "pxy", "pxh", "pyy", "pyh", "phh",
        "slip", "b", "rxy", "rh", "mass", "slide_v", "slid",
    )  # fmt: skip

    def __init__(
        self,
        x: float,
        y: float,
        heading: float,
        robot: RobotParams,
        noise: NoiseParams,
        slip: float,
    ):
        self.x, self.y, self.heading = x, y, heading
        # the covariance, symmetric, as its six distinct entries
        self.pxx = self.pxy = self.pxh = self.pyy = self.pyh = self.phh = 0.0
        self.slip, self.b = slip, robot.wheel_separation
        self.rxy = max(noise.pose**2, FLOOR)
        self.rh = max(noise.heading**2, FLOOR)
        self.mass = robot.mass
        self.slide_v = 0.0  # m/s: the speed a push gave, braked at PUSH_DECEL
        self.slid = 0.0  # m: how far the current push has carried the robot

    @property
    def std_m(self) -> float:
        """The position's standard deviation (m): the larger axis of its covariance."""
        a, b, c = self.pxx, self.pxy, self.pyy
        half = 0.5 * (a + c)
        return math.sqrt(max(half + math.sqrt(max(0.25 * (a - c) ** 2 + b * b, 0.0)), 0.0))

    def update(
        self,
        v: float,
        w: float,
        dt: float,
        z: tuple[float, float, float],
        pressed: bool = False,
    ) -> tuple[float, float, float]:
        """Predict with the odometry ``v`` (m/s), ``w`` (rad/s) over ``dt`` (s), then correct
        with the measurement ``z``; the new estimate. ``pressed``: the disc touches a wall,
        so the odometry's forward motion may not have happened."""
        self.predict(v, w, dt, pressed)
        return self.correct(z)

    def predict(self, v: float, w: float, dt: float, pressed: bool = False) -> None:
        """The velocity motion model's step: mean and covariance moved by ``(v, w)``."""
        h = self.heading
        if abs(w) > TINY_TURN:
            r = v / w
            h2 = h + w * dt
            s1, c1, s2, c2 = sin(h), cos(h), sin(h2), cos(h2)
            x = self.x - r * s1 + r * s2
            y = self.y + r * c1 - r * c2
            gx, gy = -r * c1 + r * c2, -r * s1 + r * s2  # d(x, y)/dh
            # d(x, y)/dv and d(x, y)/dw
            vxv, vyv = (-s1 + s2) / w, (c1 - c2) / w
            vxw = v * (s1 - s2) / (w * w) + r * c2 * dt
            vyw = -v * (c1 - c2) / (w * w) + r * s2 * dt
        else:
            c1, s1 = cos(h), sin(h)
            x, y, h2 = self.x + v * dt * c1, self.y + v * dt * s1, h + w * dt
            gx, gy = -v * dt * s1, v * dt * c1
            vxv, vyv = dt * c1, dt * s1
            vxw, vyw = -0.5 * v * dt * dt * s1, 0.5 * v * dt * dt * c1
        k = self.slip
        kk, bw = k * k, self.b * w
        mv = kk * (0.5 * v * v + 0.125 * bw * bw)  # var of (l + r) / 2
        mw = kk * (2.0 * v * v / (self.b * self.b) + 0.5 * w * w)  # var of (r - l) / b
        if pressed:
            mv += v * v
        # P <- G P G^T + V M V^T (+ the pushes' displacement), G = [[1,0,gx],[0,1,gy],[0,0,1]]
        pxx, pxy, pxh, pyy, pyh, phh = self.pxx, self.pxy, self.pxh, self.pyy, self.pyh, self.phh
        nxx = pxx + 2 * gx * pxh + gx * gx * phh
        nxy = pxy + gx * pyh + gy * pxh + gx * gy * phh
        nxh = pxh + gx * phh
        nyy = pyy + 2 * gy * pyh + gy * gy * phh
        nyh = pyh + gy * phh
        nxx += vxv * vxv * mv + vxw * vxw * mw
        nxy += vxv * vyv * mv + vxw * vyw * mw
        nxh += vxw * dt * mw
        nyy += vyv * vyv * mv + vyw * vyw * mw
        nyh += vyw * dt * mw
        nhh = phh + dt * dt * mw
        if self.slide_v > 0.0:  # a push carries the robot an unknown way: D^2 / 2 per axis
            d = self.slid + self.slide_v * dt
            q = 0.5 * (d * d - self.slid * self.slid)
            nxx += q
            nyy += q
            self.slid, self.slide_v = d, max(0.0, self.slide_v - PUSH_DECEL * dt)
        self.x, self.y, self.heading = x, y, h2
        self.pxx, self.pxy, self.pxh, self.pyy, self.pyh, self.phh = nxx, nxy, nxh, nyy, nyh, nhh

    def correct(self, z: tuple[float, float, float]) -> tuple[float, float, float]:
        """The measurement update with ``z = (x, y, heading)``, ``H = I``; the new estimate."""
        x, y, h2 = self.x, self.y, self.heading
        nxx, nxy, nxh, nyy, nyh, nhh = self.pxx, self.pxy, self.pxh, self.pyy, self.pyh, self.phh
        # S = P + R
        s11, s12, s13 = nxx + self.rxy, nxy, nxh
        s22, s23, s33 = nyy + self.rxy, nyh, nhh + self.rh
        # S^-1 by cofactors (S symmetric positive definite)
        c11 = s22 * s33 - s23 * s23
        c12 = s13 * s23 - s12 * s33
        c13 = s12 * s23 - s13 * s22
        c22 = s11 * s33 - s13 * s13
        c23 = s12 * s13 - s11 * s23
        c33 = s11 * s22 - s12 * s12
        det = s11 * c11 + s12 * c12 + s13 * c13
        i11, i12, i13 = c11 / det, c12 / det, c13 / det
        i22, i23, i33 = c22 / det, c23 / det, c33 / det
        # K = P S^-1 (rows of P times columns of S^-1)
        k11 = nxx * i11 + nxy * i12 + nxh * i13
        k12 = nxx * i12 + nxy * i22 + nxh * i23
        k13 = nxx * i13 + nxy * i23 + nxh * i33
        k21 = nxy * i11 + nyy * i12 + nyh * i13
        k22 = nxy * i12 + nyy * i22 + nyh * i23
        k23 = nxy * i13 + nyy * i23 + nyh * i33
        k31 = nxh * i11 + nyh * i12 + nhh * i13
        k32 = nxh * i12 + nyh * i22 + nhh * i23
        k33 = nxh * i13 + nyh * i23 + nhh * i33
        zx, zy, zh = z
        ex, ey, eh = zx - x, zy - y, zh - h2
        eh = atan2(sin(eh), cos(eh))  # wrap(), inlined: this runs every control tick
        self.x = x = x + k11 * ex + k12 * ey + k13 * eh
        self.y = y = y + k21 * ex + k22 * ey + k23 * eh
        h = h2 + k31 * ex + k32 * ey + k33 * eh
        self.heading = h = atan2(sin(h), cos(h))
        # P <- (I - K) P (H = I), kept symmetric
        self.pxx = nxx - (k11 * nxx + k12 * nxy + k13 * nxh)
        self.pxy = nxy - (k11 * nxy + k12 * nyy + k13 * nyh)
        self.pxh = nxh - (k11 * nxh + k12 * nyh + k13 * nhh)
        self.pyy = nyy - (k21 * nxy + k22 * nyy + k23 * nyh)
        self.pyh = nyh - (k21 * nxh + k22 * nyh + k23 * nhh)
        self.phh = nhh - (k31 * nxh + k32 * nyh + k33 * nhh)
        return x, y, h

    def pushed(self, impulse: float) -> None:
        """The robot felt a push of ``impulse`` N s (its direction unknown)."""
        self.slide_v = max(self.slide_v, impulse / self.mass)
        self.slid = 0.0

    def relocate(self, x: float, y: float) -> None:
        """Move the estimate's position to ``(x, y)`` (a localisation failure's repair) and
        widen its position variance to at least a measurement's: it was wrong."""
        self.x, self.y = x, y
        self.pxx = max(self.pxx, self.rxy)
        self.pyy = max(self.pyy, self.rxy)


def make_estimate(
    pose: tuple[float, float, float],
    params: EstimatorParams,
    robot: RobotParams,
    noise: NoiseParams,
    where: LidarMap | None = None,
) -> EKF | PoseEstimate | ParticleFilter:
    """The estimator ``params.kind`` names, at the start ``pose``; the particle filter
    (`apf_robot.robot.particle`) needs ``where``, the map and lidar it matches."""
    if params.kind == "particle":
        from apf_robot.robot.particle import ParticleFilter

        if where is None:
            raise ValueError('kind = "particle" needs the map and lidar it matches (where=)')
        return ParticleFilter(pose, params, robot, noise, where)
    if params.kind == "constant_gain":
        return PoseEstimate(*pose, params.gain)
    return EKF(*pose, robot, noise, params.slip)
