"""Localisation from the lidar scan: a particle filter against the map (AMCL's models).

``[estimator] kind = "particle"`` with ``measurement = "lidar"``. The robot keeps a cloud of
``particles`` poses ``(x, y, heading)`` (m, rad); its estimate is the cloud's weighted mean.
The three parts are Probabilistic Robotics' (Thrun, Burgard and Fox, 2005) with Nav2 AMCL's
parameter names and defaults:

- **motion**: `sample_odometry`, the odometry motion model of table 5.6. The odometry
  is the wheels' (what the encoders measured), integrated every control tick; between two
  filter updates its pose change is split into ``rot1, trans, rot2`` and every particle
  moves by a draw of it, with variances ``alpha1 rot1^2 + alpha2 trans^2`` (the rotations)
  and ``alpha3 trans^2 + alpha4 (rot1^2 + rot2^2)`` (the translation);
- **sensor**: the likelihood field of table 6.3 (`LikelihoodField`). ``max_beams`` of
  the scan's beams are used (Nav2's choice of every ``(beams - 1) // (max_beams - 1)``-th);
  a beam with no return (at ``range_max_m``, a dropout, or under ``range_min_m``) is
  skipped, as the book skips ``z_max``. A beam's end point at distance ``d`` from the
  nearest obstacle has likelihood ``z_hit exp(-d^2 / 2 sigma_hit^2) + z_rand / range_max``,
  ``d`` capped at ``laser_likelihood_max_dist``; a particle's weight is the product over
  its beams (table 6.3; Nav2 sums the cubes instead, an ad hoc flattening that costs
  precision). ``exp`` is Nav2's, without the Gaussian's normalising constant, so each
  factor is at most 1;
- **resampling**: low-variance resampling (table 4.4, `low_variance`) after every
  update.

**When it updates** (AMCL's ``update_min_d`` and ``update_min_a``): a scan is used only once
the odometry has moved ``update_min_d`` metres or turned ``update_min_a`` radians since the
last update, or after a push the robot felt, or for the first scan of a trial. Between
updates the estimate is the last update's mean moved by the odometry since, as AMCL's
``map -> odom`` transform does: a control tick costs a dozen float operations, a scan not
used costs nothing.

**The map it matches against** is the world's geometry, the very polygons the physics
collides with (`apf_robot.robot.geometry`): walls, the frame around the map, and the
door while it is shut. ``d`` is the distance to the nearest obstacle *surface*, on both
sides of it: a beam stops at a wall's surface, so an end point 5 cm inside a wall is as
unlikely as one 5 cm in front of it. (With the book's distance to the nearest occupied
cell, 0 anywhere inside these solid walls, a pose shifted towards a wall costs nothing for
the beams that hit it: measured on ``key_door``, that skewed the estimate by about 5 cm.
An occupancy map made by SLAM marks only the surface occupied, which is what AMCL meets
in practice.) The door opens when the robot takes the key (the loop opens it the
moment the key cell is reported), so the robot knows when it opened; the filter keeps two
likelihood fields, door shut and door open, and matches each scan against the one of the
door's state at that moment.

**The start** is known with the noise level's uncertainty: the cloud starts as
``N(start, diag(pose^2, pose^2, heading^2))`` (``[noise] pose`` and ``heading``); there is
no global localisation. A push the robot felt spreads the cloud by the push's expected
slide (as the EKF's process noise does, `apf_robot.robot.estimate`), and while the
disc is pressed against a wall the odometry's forward motion is in doubt by its own size.

The confidence gate reads `ParticleFilter.std_m`, the larger axis of the cloud's
position covariance at the last update. Every draw comes from the filter's own stream
(`apf_robot.method.seeding.LOCALIZATION`), so no other stream changes.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import shapely

from apf_robot.budget import check_likelihood_field
from apf_robot.engine import jit
from apf_robot.method import seeding
from apf_robot.params import EstimatorParams, LidarParams, NoiseParams, RobotParams
from apf_robot.robot.control import wrap
from apf_robot.robot.geometry import ContinuousWorld

FIELD_RES = 0.025  # m: the likelihood field's raster (a quarter of the 5 cm error target)
FIELD_PAD = 0.5  # m: the raster reaches this far beyond the map on every side
TINY_TRANS = 0.01  # m: below this the odometry's rot1 is taken as 0 (Nav2's rule)
TINY_TURN = 1e-6  # rad/s: below this the odometry is integrated as a straight line
PUSH_DECEL = 20.0  # m/s^2: the drive's friction-like cap (physics.py: 20 m N), as estimate.py
_CACHE: OrderedDict[tuple, LikelihoodField] = OrderedDict()  # fields of recent worlds
_CACHE_SIZE = 8


# ----------------------------------------------------------------------------- the map


def distance_raster(
    obstacles: shapely.Geometry,
    x0: float,
    y0: float,
    res: float,
    rows: int,
    cols: int,
) -> np.ndarray:
    """The distance (m) from each raster cell's centre to the nearest obstacle surface.

    Args:
        obstacles: the obstacles, polygons in metres.
        x0, y0: the raster's lower corner (m); cell ``(i, j)`` is centred at
            ``(x0 + (j + 0.5) res, y0 + (i + 0.5) res)``.
        res: the cell size (m).
        rows, cols: the raster's shape.

    Returns:
        float64 ``(rows, cols)``: the distance to the polygons' boundaries, on both sides
        of them (``inf`` without obstacles).
    """
    xs = x0 + (np.arange(cols) + 0.5) * res
    ys = y0 + (np.arange(rows) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    if obstacles.is_empty:
        return np.full((rows, cols), math.inf)
    # a prepared boundary: GEOS indexes its segments, so each point costs a few of them
    boundary = obstacles.boundary
    shapely.prepare(boundary)
    out: np.ndarray = shapely.distance(shapely.points(gx.ravel(), gy.ravel()), boundary)
    return out.reshape(rows, cols)


@dataclass(frozen=True, eq=False)
class LikelihoodField:
    """The per-beam log-likelihood of a beam's end point, on a raster over the map.

    ``log_p[door_open]`` is float64 ``(rows, cols)``: ``log(z_hit exp(-d^2 / 2
    sigma_hit^2) + z_rand / range_max)`` with ``d`` the distance from the cell's centre to
    the nearest obstacle surface (inside a wall too: see the module docstring), capped at
    ``laser_likelihood_max_dist``; ``far`` is that value
    at the cap, for end points off the raster. Cell ``(i, j)`` covers ``x0 + j res`` to
    ``x0 + (j + 1) res`` and likewise in ``y``.
    """

    x0: float
    y0: float
    res: float
    rows: int
    cols: int
    log_p: tuple[np.ndarray, np.ndarray]  # door shut, door open
    far: float


def beam_log_p(d: np.ndarray, params: EstimatorParams, range_max: float) -> np.ndarray:
    """A beam's log-likelihood at distance ``d`` (m) from the nearest obstacle (table 6.3's
    factor, Nav2's unnormalised Gaussian), ``d`` capped at ``laser_likelihood_max_dist``."""
    dd = np.minimum(d, params.laser_likelihood_max_dist)
    hit = params.z_hit * np.exp(-(dd * dd) / (2.0 * params.sigma_hit**2))
    with np.errstate(divide="ignore"):
        out: np.ndarray = np.log(hit + params.z_rand / range_max)
    low = ~np.isfinite(out)
    if low.any():  # hit + z_rand / range_max underflowed to 0 (a tiny sigma_hit and z_rand):
        # the same value in logarithms, which stays finite since z_rand > 0, so no particle
        # weighs 0 and the normalisation never divides 0 by 0
        with np.errstate(divide="ignore"):
            log_hit = np.log(params.z_hit) - (dd * dd) / (2.0 * params.sigma_hit**2)
        log_rand = math.log(params.z_rand) - math.log(range_max)
        out = np.where(low, np.logaddexp(log_hit, log_rand), out)
    return out


def field_shape(size: tuple[float, float]) -> tuple[int, int]:
    """``(rows, cols)`` of the likelihood field's raster over a map of ``size`` ``(width,
    height)`` metres: cells of `FIELD_RES`, `FIELD_PAD` around."""
    w, h = size
    return math.ceil((h + 2 * FIELD_PAD) / FIELD_RES), math.ceil((w + 2 * FIELD_PAD) / FIELD_RES)


def likelihood_field(
    cworld: ContinuousWorld, params: EstimatorParams, range_max: float, where: str = "world"
) -> LikelihoodField:
    """The likelihood fields (door shut and open) of ``cworld`` for a lidar of range
    ``range_max`` (m). Built once per world and kept for the process's next runs on the
    same geometry (about 0.3 s for key_door, 0.7 s for the office map, on this project's
    2-core machine).

    Raises:
        BudgetError: a raster larger than the memory budget (``where`` names the world),
            before it is built.
    """
    obstacles = shapely.union_all([cworld.walls, cworld.outside])
    key = (
        shapely.to_wkb(obstacles),
        shapely.to_wkb(cworld.door),
        cworld.size,
        params.sigma_hit,
        params.z_hit,
        params.z_rand,
        params.laser_likelihood_max_dist,
        range_max,
    )
    if key in _CACHE:
        _CACHE.move_to_end(key)
        return _CACHE[key]
    res = FIELD_RES
    x0, y0 = -FIELD_PAD, -FIELD_PAD
    rows, cols = field_shape(cworld.size)
    check_likelihood_field(where, rows, cols)
    opened = distance_raster(obstacles, x0, y0, res, rows, cols)
    if cworld.door.is_empty:
        shut = opened
    else:
        door = distance_raster(cworld.door, x0, y0, res, rows, cols)
        shut = np.minimum(opened, door)
    cap = np.array(params.laser_likelihood_max_dist)
    logs = (
        beam_log_p(shut, params, range_max),
        beam_log_p(opened, params, range_max),
    )
    far = float(beam_log_p(cap, params, range_max))
    out = LikelihoodField(x0, y0, res, rows, cols, logs, far)
    _CACHE[key] = out
    if len(_CACHE) > _CACHE_SIZE:
        _CACHE.popitem(last=False)
    return out


@dataclass(frozen=True, eq=False)
class LidarMap:
    """What a simulation's particle filters share across its trials: the world's likelihood
    field, the lidar's beams and limits, and the filter's own random stream (one per
    simulation, so that each trial draws new numbers)."""

    field: LikelihoodField
    beams: int
    range_min: float
    range_max: float
    rng: np.random.Generator


def lidar_map(
    cworld: ContinuousWorld,
    params: EstimatorParams,
    lidar: LidarParams,
    seed: int,
    simulation: int,
    where: str = "world",
) -> LidarMap:
    """The `LidarMap` of simulation ``simulation`` of the run whose noise seed is
    ``seed``: its stream is `apf_robot.method.seeding.LOCALIZATION`. ``where`` names the
    world in a `likelihood_field`'s budget error."""
    field = likelihood_field(cworld, params, lidar.range_max_m, where)
    rng = seeding.stream(seed, simulation, seeding.LOCALIZATION)
    return LidarMap(field, lidar.beams, lidar.range_min_m, lidar.range_max_m, rng)


# --------------------------------------------------------------------- the three steps


def odometry_delta(
    before: tuple[float, float, float], after: tuple[float, float, float]
) -> tuple[float, float, float]:
    """``(rot1, trans, rot2)`` (rad, m, rad) of the odometry's move from ``before`` to
    ``after`` (table 5.6's first three lines). Below `TINY_TRANS` metres ``rot1`` is
    0 (the direction of a tiny move is noise: Nav2's rule)."""
    dx, dy = after[0] - before[0], after[1] - before[1]
    trans = math.hypot(dx, dy)
    rot1 = wrap(math.atan2(dy, dx) - before[2]) if trans >= TINY_TRANS else 0.0
    rot2 = wrap(after[2] - before[2] - rot1)
    return rot1, trans, rot2


def sample_odometry(
    px: np.ndarray,
    py: np.ndarray,
    ph: np.ndarray,
    delta: tuple[float, float, float],
    alphas: tuple[float, float, float, float],
    normals: np.ndarray,
    extra_trans: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Move every particle by a draw of the odometry motion ``delta`` (table 5.6).

    Args:
        px, py, ph: the particles' poses (m, m, rad), each float64 ``(n,)``; not changed.
        delta: ``(rot1, trans, rot2)`` from `odometry_delta`.
        alphas: ``alpha1..alpha4``, the noise of rotation from rotation, rotation from
            translation, translation from translation, translation from rotation.
        normals: float64 ``(3, n)`` standard normal draws.
        extra_trans: a further std (m) of the translation (the odometry was in doubt).

    Returns:
        The moved poses ``(x, y, heading)``, each ``(n,)``, headings wrapped to (-pi, pi].

    A backward move has ``rot1`` near pi; its rotation noise is computed from the smaller of
    ``|rot1|`` and ``|pi - rot1|``, as Nav2 does, so backing up is not taken as a half turn.
    """
    x, y, h = px.copy(), py.copy(), ph.copy()
    _motion(x, y, h, normals, *delta, *_motion_stds(delta, alphas, extra_trans))
    return x, y, h


def _motion_stds(
    delta: tuple[float, float, float],
    alphas: tuple[float, float, float, float],
    extra_trans: float,
) -> tuple[float, float, float]:
    """The standard deviations of table 5.6's three draws (rot1, trans, rot2)."""
    rot1, trans, rot2 = delta
    a1, a2, a3, a4 = alphas
    n1 = min(abs(rot1), abs(wrap(rot1 - math.pi)))
    n2 = min(abs(rot2), abs(wrap(rot2 - math.pi)))
    s1 = math.sqrt(a1 * n1 * n1 + a2 * trans * trans)
    st = math.sqrt(a3 * trans * trans + a4 * (n1 * n1 + n2 * n2) + extra_trans * extra_trans)
    s2 = math.sqrt(a1 * n2 * n2 + a2 * trans * trans)
    return s1, st, s2


@jit
def _motion(px, py, ph, g, rot1, trans, rot2, s1, st, s2):
    """Table 5.6's last lines for every particle, in place (``g``: ``(3, n)`` normals)."""
    for i in range(px.size):
        r1 = rot1 - s1 * g[0, i]
        tr = trans - st * g[1, i]
        r2 = rot2 - s2 * g[2, i]
        a = ph[i] + r1
        px[i] += tr * math.cos(a)
        py[i] += tr * math.sin(a)
        h = a + r2
        ph[i] = math.atan2(math.sin(h), math.cos(h))


def scan_log_weights(
    px: np.ndarray,
    py: np.ndarray,
    ph: np.ndarray,
    ranges: np.ndarray,
    bearings: np.ndarray,
    field: LikelihoodField,
    door_open: bool,
) -> np.ndarray:
    """The log-likelihood of a scan for every particle (table 6.3, in logarithms).

    Args:
        px, py, ph: the particles' poses (m, m, rad), each float64 ``(n,)``.
        ranges: ``(k,)`` the used beams' ranges (m), every one a return.
        bearings: ``(k,)`` their angles (rad) from the robot's heading.
        field: the likelihood field.
        door_open: which of its two fields to use.

    Returns:
        float64 ``(n,)``: the sum over the beams of ``log p`` at each beam's end point (the
        field's ``far`` for an end point off its raster).
    """
    out = np.empty(px.size)
    bx, by = ranges * np.cos(bearings), ranges * np.sin(bearings)
    f = field
    lp = f.log_p[int(door_open)]
    _log_weights(px, py, ph, bx, by, lp, f.x0, f.y0, 1.0 / f.res, f.rows, f.cols, f.far, out)
    return out


@jit
def _log_weights(px, py, ph, bx, by, lp, x0, y0, inv, rows, cols, far, out):
    """Each particle's summed log p over the beams whose offsets in the robot's frame are
    ``(bx, by)``; into ``out``."""
    for i in range(px.size):
        c, s = math.cos(ph[i]), math.sin(ph[i])
        x, y = px[i], py[i]
        acc = 0.0
        for b in range(bx.size):
            # the end point: the beam's offset rotated by the heading
            j = math.floor((x + c * bx[b] - s * by[b] - x0) * inv)
            k = math.floor((y + s * bx[b] + c * by[b] - y0) * inv)
            if 0 <= j < cols and 0 <= k < rows:
                acc += lp[int(k), int(j)]
            else:
                acc += far
        out[i] = acc


@jit
def _moments(px, py, ph, w, out):
    """The weighted mean ``x, y``, the circular mean heading and the larger axis of the
    position covariance (m) of a cloud, into ``out[0:4]``."""
    mx = my = sh = ch = 0.0
    for i in range(px.size):
        mx += w[i] * px[i]
        my += w[i] * py[i]
        sh += w[i] * math.sin(ph[i])
        ch += w[i] * math.cos(ph[i])
    a = b = c = 0.0
    for i in range(px.size):
        dx, dy = px[i] - mx, py[i] - my
        a += w[i] * dx * dx
        b += w[i] * dx * dy
        c += w[i] * dy * dy
    half = 0.5 * (a + c)
    out[0], out[1], out[2] = mx, my, math.atan2(sh, ch)
    out[3] = math.sqrt(max(half + math.sqrt(max(0.25 * (a - c) ** 2 + b * b, 0.0)), 0.0))


def low_variance(weights: np.ndarray, r: float) -> np.ndarray:
    """The indices low-variance resampling draws (table 4.4).

    Args:
        weights: ``(n,)`` normalised weights (they sum to 1).
        r: the one uniform draw, in ``[0, 1 / n)``.

    Returns:
        int ``(n,)``: particle ``m`` of the new cloud is old particle ``out[m]``, the first
        ``i`` whose cumulative weight reaches ``r + m / n``. Each particle is drawn
        ``floor(n w)`` or ``ceil(n w)`` times.
    """
    n = weights.size
    u = r + np.arange(n) / n
    c = np.cumsum(weights)
    idx: np.ndarray = np.minimum(np.searchsorted(c, u, side="left"), n - 1)
    return idx


def beam_choice(beams: int, max_beams: int) -> np.ndarray:
    """The indices of the beams the filter uses: every ``(beams - 1) // (max_beams - 1)``-th
    from beam 0 (Nav2's choice; all of them when ``max_beams >= beams``, beam 0 alone when
    ``max_beams`` is 1)."""
    if max_beams >= beams:
        step = 1
    elif max_beams == 1:
        step = beams
    else:
        step = max(1, (beams - 1) // (max_beams - 1))
    return np.arange(0, beams, step)[:max_beams]


# ---------------------------------------------------------------------------- the filter


class ParticleFilter:
    """The particle filter's estimate of ``(x, y, heading)``.

    Args:
        pose: the true start pose (m, m, rad).
        params: the ``[estimator]`` table (the filter's keys).
        robot: the robot (its mass, for the pushes).
        noise: the noise table (its ``pose`` and ``heading``: the start's uncertainty).
        where: the world's likelihood field, the lidar (a scan has ``beams`` beams, beam
            ``i`` at ``2 pi i / beams`` from the heading; readings outside ``[range_min,
            range_max)`` are not returns) and the filter's stream (`lidar_map`).
    """

    odometry = True  # predicts from what the wheels did (their encoders)

    def __init__(
        self,
        pose: tuple[float, float, float],
        params: EstimatorParams,
        robot: RobotParams,
        noise: NoiseParams,
        where: LidarMap,
    ):
        n, rng, beams = params.particles, where.rng, where.beams
        self.n, self.field, self.rng = n, where.field, rng
        self.alphas = (params.alpha1, params.alpha2, params.alpha3, params.alpha4)
        self.min_d, self.min_a = params.update_min_d, params.update_min_a
        self.range_min, self.range_max = where.range_min, where.range_max
        self.use = beam_choice(beams, params.max_beams)
        self.bearings = 2.0 * math.pi * self.use / beams
        self.mass = robot.mass
        self.floor = noise.pose  # the put-back widens the cloud to at least the start's
        x, y, h = pose
        g = rng.standard_normal((3, n))
        self.px = x + noise.pose * g[0]
        self.py = y + noise.pose * g[1]
        self.ph = np.arctan2(np.sin(h + noise.heading * g[2]), np.cos(h + noise.heading * g[2]))
        # the odometry's pose (integrated each tick), and at the last update
        self.ox, self.oy, self.oh = x, y, h
        self.ref = (x, y, h)
        # the estimate at the last update; the current one is it moved by the odometry since
        self.mx, self.my, self.mh = x, y, h
        self.x, self.y, self.heading = x, y, h
        self._m = np.zeros(4)  # the cloud's moments (mean x, y, heading; spread)
        _moments(self.px, self.py, self.ph, np.full(n, 1.0 / n), self._m)
        self.std_m = float(self._m[3])
        self.fresh = True  # the first scan is used whatever the motion
        self.slide_var = 0.0  # m^2 per axis: pushes since the last update
        self.doubt = 0.0  # m: odometry travelled while pressed since the last update
        self.updates = 0  # scans used (the tests read it: the estimate is the scans')

    def update(
        self,
        v: float,
        w: float,
        dt: float,
        z: object = None,
        pressed: bool = False,
    ) -> tuple[float, float, float]:
        """Integrate the odometry ``v`` (m/s), ``w`` (rad/s) over ``dt`` (s); the estimate:
        the last update's mean moved by the odometry since. ``z`` is unused (the scans come
        through `scan`); ``pressed``: the disc touches a wall, so the odometry's
        forward motion may not have happened."""
        h = self.oh
        if abs(w) > TINY_TURN:
            r = v / w
            h2 = h + w * dt
            self.ox += r * (math.sin(h2) - math.sin(h))
            self.oy += r * (math.cos(h) - math.cos(h2))
        else:
            h2 = h + w * dt
            self.ox += v * dt * math.cos(h)
            self.oy += v * dt * math.sin(h)
        self.oh = h2
        if pressed:
            self.doubt += abs(v) * dt
        # the estimate: the mean at the last update composed with the odometry's move since
        rx, ry, rh = self.ref
        c, s = math.cos(rh), math.sin(rh)
        dx, dy = self.ox - rx, self.oy - ry
        lx, ly = c * dx + s * dy, -s * dx + c * dy  # the move in the reference's frame
        cm, sm = math.cos(self.mh), math.sin(self.mh)
        self.x = self.mx + cm * lx - sm * ly
        self.y = self.my + sm * lx + cm * ly
        self.heading = wrap(self.mh + h2 - rh)
        return self.x, self.y, self.heading

    def due(self) -> bool:
        """Whether the next scan would be used (enough motion, a push, or the first)."""
        if self.fresh:
            return True
        rx, ry, rh = self.ref
        return (
            math.hypot(self.ox - rx, self.oy - ry) >= self.min_d
            or abs(wrap(self.oh - rh)) >= self.min_a
        )

    def scan(self, ranges: np.ndarray, door_open: bool) -> bool:
        """Offer a scan (``(beams,)`` ranges, m); it is used if `due`. Returns whether
        the filter updated. ``door_open``: which map to match it against."""
        if not self.due():
            return False
        z = ranges[self.use]
        ok = (z >= self.range_min) & (z < self.range_max)  # NaN fails both: not a return
        delta = odometry_delta(self.ref, (self.ox, self.oy, self.oh))
        rng = self.rng
        g = rng.standard_normal((3, self.n))
        _motion(self.px, self.py, self.ph, g, *delta, *_motion_stds(delta, self.alphas, self.doubt))
        if self.slide_var > 0.0:
            s = math.sqrt(self.slide_var)
            g = rng.standard_normal((2, self.n))
            self.px += s * g[0]
            self.py += s * g[1]
        if ok.any():
            logw = scan_log_weights(
                self.px, self.py, self.ph, z[ok], self.bearings[ok], self.field, door_open
            )
            wgt = np.exp(logw - logw.max())
            wgt /= wgt.sum()
        else:  # nothing in range: the motion alone
            wgt = np.full(self.n, 1.0 / self.n)
        m = self._m
        _moments(self.px, self.py, self.ph, wgt, m)
        self.mx, self.my, self.mh, self.std_m = float(m[0]), float(m[1]), float(m[2]), float(m[3])
        idx = low_variance(wgt, float(rng.random()) / self.n)
        self.px, self.py, self.ph = self.px[idx], self.py[idx], self.ph[idx]
        self.ref = (self.ox, self.oy, self.oh)
        self.x, self.y, self.heading = self.mx, self.my, self.mh
        self.fresh = False
        self.slide_var = self.doubt = 0.0
        self.updates += 1
        return True

    @property
    def cloud(self) -> np.ndarray:
        """The particles' positions at the last update, float64 ``(n, 2)`` (m)."""
        return np.stack([self.px, self.py], 1)

    def pushed(self, impulse: float) -> None:
        """The robot felt a push of ``impulse`` N s (its direction unknown): the cloud
        spreads by its expected slide at the next scan, which is used whatever the motion."""
        v = impulse / self.mass
        d = v * v / (2.0 * PUSH_DECEL)  # how far the braked push carries the robot
        self.slide_var += 0.5 * d * d  # D^2 / 2 per axis, as the EKF
        self.fresh = True

    def relocate(self, x: float, y: float) -> None:
        """Move the estimate's position to ``(x, y)`` (a localisation failure's repair): the
        cloud moves with it and widens to at least the start's uncertainty; the next scan
        is used whatever the motion."""
        sx, sy = x - self.x, y - self.y
        self.px += sx
        self.py += sy
        self.mx += sx
        self.my += sy
        self.x, self.y = x, y
        if self.std_m < self.floor:
            s = math.sqrt(self.floor**2 - self.std_m**2)
            g = self.rng.standard_normal((2, self.n))
            self.px += s * g[0]
            self.py += s * g[1]
            self.std_m = self.floor
        self.fresh = True
