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
case an EKF is exact to first order in; it costs about 230 float operations per tick, one
scalar kernel (`ekf_step`) that numba compiles (about 7,500 machine instructions a tick
under valgrind, most of them numba's dispatch, against about 37,700 as plain Python, where
each operation makes a float object), where a particle filter would need hundreds of
particles to match it and would break the 1,000x real-time floor. Its covariance is what
the loop uses: a cell change counts only while the position's standard deviation is at
most ``[estimator] confidence_m``.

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

import numpy as np

from apf_robot.engine import default, numba_copy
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


# the EKF's state vector (`EKF.st`): the mean, the covariance's six distinct entries, the
# push in progress, and the constants of a run, read by the kernel `ekf_step`
X, Y, H, PXX, PXY, PXH, PYY, PYH, PHH, SLIDE_V, SLID, KK, B, BB, RXY, RH = range(16)


def ekf_step(st, v, w, dt, zx, zy, zh, correct, pressed):
    """One EKF step on the state vector ``st`` (`X` ... `RH`), in place: predict with the
    odometry ``v`` (m/s), ``w`` (rad/s) over ``dt`` (s), then, if ``correct``, correct with
    the measurement ``(zx, zy, zh)``; returns the new mean ``(x, y, heading)``.

    A plain scalar kernel (`apf_robot.engine.jit`'s kind): compiled by numba it costs a
    fraction of the ~230 float operations of plain Python (each a float object, about 140
    machine instructions), and it makes the very same IEEE operations in the same order
    (no fast-math: no fused or reordered arithmetic), so the two copies' estimates are equal
    bit for bit. Each rewrite of the textbook form keeps its operations exactly (``-r c1 +
    r c2`` is ``r c2 - r c1``; each product is computed once)."""
    h = st[H]
    # the velocity motion model's step: mean and Jacobians G (gx, gy) and V (vx., vy.)
    if w > TINY_TURN or w < -TINY_TURN:  # abs(w) > TINY_TURN
        r = v / w
        h2 = h + w * dt
        s1 = sin(h)
        c1 = cos(h)
        s2 = sin(h2)
        c2 = cos(h2)
        rs1 = r * s1
        rs2 = r * s2
        rc1 = r * c1
        rc2 = r * c2
        x = st[X] - rs1 + rs2
        y = st[Y] + rc1 - rc2
        gx = rc2 - rc1  # d(x, y)/dh
        gy = rs2 - rs1
        # d(x, y)/dv and d(x, y)/dw
        vxv = (s2 - s1) / w
        dc = c1 - c2
        vyv = dc / w
        ww = w * w
        vxw = v * (s1 - s2) / ww + rc2 * dt
        vyw = -v * dc / ww + rs2 * dt
    else:  # the straight-line limit
        c1 = cos(h)
        s1 = sin(h)
        vd = v * dt
        x = st[X] + vd * c1
        y = st[Y] + vd * s1
        h2 = h + w * dt
        gy = vd * c1
        gx = -(vd * s1)  # -v dt s1
        vxv = dt * c1
        vyv = dt * s1
        vxw = -0.5 * v * dt * dt * s1
        vyw = 0.5 * v * dt * dt * c1
    # the control noise M: the variances of (l + r) / 2 and of (r - l) / b
    kk = st[KK]
    bw = st[B] * w
    mv = kk * (0.5 * v * v + 0.125 * bw * bw)
    mw = kk * (2.0 * v * v / st[BB] + 0.5 * w * w)
    if pressed:
        mv += v * v
    # P <- G P G^T + V M V^T (+ the pushes' displacement), G = [[1,0,gx],[0,1,gy],[0,0,1]]
    pxh = st[PXH]
    pyh = st[PYH]
    phh = st[PHH]
    nxx = st[PXX] + 2.0 * gx * pxh + gx * gx * phh + (vxv * vxv * mv + vxw * vxw * mw)
    nxy = st[PXY] + gx * pyh + gy * pxh + gx * gy * phh + (vxv * vyv * mv + vxw * vyw * mw)
    nxh = pxh + gx * phh + vxw * dt * mw
    nyy = st[PYY] + 2.0 * gy * pyh + gy * gy * phh + (vyv * vyv * mv + vyw * vyw * mw)
    nyh = pyh + gy * phh + vyw * dt * mw
    nhh = phh + dt * dt * mw
    slide_v = st[SLIDE_V]
    if slide_v > 0.0:  # a push carries the robot an unknown way: D^2 / 2 per axis
        slid = st[SLID]
        d = slid + slide_v * dt
        q = 0.5 * (d * d - slid * slid)
        nxx += q
        nyy += q
        st[SLID] = d
        st[SLIDE_V] = max(0.0, slide_v - PUSH_DECEL * dt)
    h = h2
    if correct:
        # the measurement update, H = I. S = P + R (its off-diagonal entries are P's)
        s11 = nxx + st[RXY]
        s22 = nyy + st[RXY]
        s33 = nhh + st[RH]
        # S^-1 by cofactors (S symmetric positive definite)
        c11 = s22 * s33 - nyh * nyh
        c12 = nxh * nyh - nxy * s33
        c13 = nxy * nyh - nxh * s22
        c22 = s11 * s33 - nxh * nxh
        c23 = nxy * nxh - s11 * nyh
        c33 = s11 * s22 - nxy * nxy
        det = s11 * c11 + nxy * c12 + nxh * c13
        i11 = c11 / det
        i12 = c12 / det
        i13 = c13 / det
        i22 = c22 / det
        i23 = c23 / det
        i33 = c33 / det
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
        ex = zx - x
        ey = zy - y
        eh = zh - h2
        eh = atan2(sin(eh), cos(eh))  # wrap(), inlined
        x = x + k11 * ex + k12 * ey + k13 * eh
        y = y + k21 * ex + k22 * ey + k23 * eh
        h = h2 + k31 * ex + k32 * ey + k33 * eh
        h = atan2(sin(h), cos(h))
        # P <- (I - K) P (H = I), kept symmetric
        st[PXX] = nxx - (k11 * nxx + k12 * nxy + k13 * nxh)
        st[PXY] = nxy - (k11 * nxy + k12 * nyy + k13 * nyh)
        st[PXH] = nxh - (k11 * nxh + k12 * nyh + k13 * nhh)
        st[PYY] = nyy - (k21 * nxy + k22 * nyy + k23 * nyh)
        st[PYH] = nyh - (k21 * nxh + k22 * nyh + k23 * nhh)
        st[PHH] = nhh - (k31 * nxh + k32 * nyh + k33 * nhh)
    else:
        st[PXX] = nxx
        st[PXY] = nxy
        st[PXH] = nxh
        st[PYY] = nyy
        st[PYH] = nyh
        st[PHH] = nhh
    st[X] = x
    st[Y] = y
    st[H] = h
    return x, y, h


def _slot(i: int, doc: str) -> property:
    """Entry ``i`` of an `EKF`'s state vector as an attribute (a Python float)."""

    def get(self: EKF) -> float:
        return float(self.st[i])

    def set_(self: EKF, value: float) -> None:
        self.st[i] = value

    return property(get, set_, doc=doc)


class EKF:
    """The extended Kalman filter's estimate of ``(x, y, heading)`` and its covariance.

    Its state is one vector, ``st`` (indices `X` ... `RH`), which the step `ekf_step`
    updates in place: a numpy array for numba's compiled copy (when the engine is numba,
    `apf_robot.engine.default`), a list of floats for the plain one. The attributes
    ``x``, ``y``, ``heading``, ``pxx`` ... ``phh`` read and write it.

    Args:
        x, y, heading: the start pose (m, rad), known exactly.
        robot: the robot (its wheel separation and mass).
        noise: its noise table (the measurement noise and the pushes).
        slip: relative std of each wheel's true speed against its odometry.
    """

    odometry = True  # predicts from what the wheels did (their encoders)
    __slots__ = ("st", "step", "slip", "b", "mass")

    x = _slot(X, "The estimate's x (m).")
    y = _slot(Y, "The estimate's y (m).")
    heading = _slot(H, "The estimate's heading (rad).")
    pxx = _slot(PXX, "Covariance entry (x, x) (m^2).")
    pxy = _slot(PXY, "Covariance entry (x, y) (m^2).")
    pxh = _slot(PXH, "Covariance entry (x, heading) (m rad).")
    pyy = _slot(PYY, "Covariance entry (y, y) (m^2).")
    pyh = _slot(PYH, "Covariance entry (y, heading) (m rad).")
    phh = _slot(PHH, "Covariance entry (heading, heading) (rad^2).")
    slide_v = _slot(SLIDE_V, "The speed a push gave (m/s), braked at PUSH_DECEL.")
    slid = _slot(SLID, "How far the current push has carried the robot (m).")
    rxy = _slot(RXY, "The position measurement's variance (m^2).")
    rh = _slot(RH, "The heading measurement's variance (rad^2).")

    def __init__(
        self,
        x: float,
        y: float,
        heading: float,
        robot: RobotParams,
        noise: NoiseParams,
        slip: float,
    ):
        self.slip, self.b = slip, robot.wheel_separation
        self.mass = robot.mass
        st = [0.0] * 16
        st[X], st[Y], st[H] = x, y, heading
        # the covariance, symmetric, as its six distinct entries, starts at 0; so does the
        # push (its speed and how far it carried the robot). The constants, squared once:
        st[KK], st[B], st[BB] = slip * slip, self.b, self.b * self.b
        st[RXY] = max(noise.pose**2, FLOOR)
        st[RH] = max(noise.heading**2, FLOOR)
        if default() == "numba":
            self.st: list[float] | np.ndarray = np.array(st, dtype=np.float64)
            self.step = numba_copy(ekf_step)
        else:
            self.st, self.step = st, ekf_step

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
        return self.step(self.st, v, w, dt, z[0], z[1], z[2], True, pressed)

    def predict(self, v: float, w: float, dt: float, pressed: bool = False) -> None:
        """The velocity motion model's step alone: mean and covariance moved by ``(v, w)``."""
        self.step(self.st, v, w, dt, 0.0, 0.0, 0.0, False, pressed)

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
