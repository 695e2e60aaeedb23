"""A 2D lidar: rays cast against exactly what the physics collides with, and the simulated
sensor that adds the LDS-01's noise.

**Ray casting** (`lidar_scan`, the one home of it; noiseless). The rays are cast against
the very segments pymunk's walls and door are made of
(`apf_robot.robot.geometry.ContinuousWorld.wall_segments` and ``door_segments``): a
grid world's wall cells and the frame around the map, a map world's own obstacle polygons,
and the door while it is shut. The search is an exact grid march: the segments are put in
square buckets (each segment in every bucket its bounding box touches), and each ray walks
the buckets it crosses in order (Amanatides and Woo's DDA, 1987), testing the segments of
each and stopping at the first bucket that holds a hit. So the nearest hit is found exactly
(to float64 rounding), whatever the geometry: axis-aligned cells and a map's simplified,
slanted polygon edges alike. The march is one plain scalar loop, compiled by numba when it
is installed (`apf_robot.engine.jit`); the plain Python loop gives the same ranges.
``scripts/bench_lidar.py`` measures it against shapely 2's vectorised intersections.

**The sensor** (`Lidar`): with a ``[lidar]`` table (`apf_robot.params.
LidarParams`) the robot takes a scan from its *true* pose at the first control tick at or
after each multiple of ``1 / rate_hz`` s of the trial's clock (5 Hz: every fourth 20 Hz tick),
and reports it as a `Scan`, the fields of ROS's ``sensor_msgs/LaserScan``. A hit at
true range ``r`` is reported as ``r + e``, ``e ~ N(0, (range_noise * max(r, 0.3 m))^2)`` (see
`apf_robot.params.LidarParams` for why). Invalid returns follow ROS REP 117:
``+inf`` when nothing lies within ``range_max_m`` (or the noisy range passes it), ``-inf``
when the reported range is below ``range_min_m``, ``NaN`` for a dropout (with probability
``dropout`` per beam). Every finite range is in ``[range_min_m, range_max_m]``. The draws come
from the stream `apf_robot.method.seeding.LIDAR` of the run's noise seed, one
sub-stream for the range noise and one for the dropouts, so the lidar never shifts another
stream's numbers and a dropout rate never shifts the range noise.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from apf_robot import engine as E
from apf_robot import params as P
from apf_robot.engine import jit
from apf_robot.errors import InputError
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.robot.geometry import ContinuousWorld, build

KNEE_M = 0.3  # m: below this range the noise std stays at range_noise * KNEE_M (LDS-01: 15 mm)
_PAD = 1e-9  # m: a segment on a bucket's edge is put in the buckets on both sides


@dataclass(frozen=True, eq=False)
class Scan:
    """One lidar scan, as ``sensor_msgs/LaserScan`` has it.

    Attributes:
        t: the trial's clock when the scan was taken (s).
        ranges: ``(beams,)`` float64, metres: beam ``i`` points ``angle_min + i *
            angle_increment`` from the robot's heading, counter-clockwise. ``+inf``: nothing
            within ``range_max``; ``-inf``: closer than ``range_min``; ``NaN``: a dropout.
        angle_min: the first beam's angle in the robot's frame (rad), 0: along the heading.
        angle_increment: the angle between beams (rad), ``2 pi / beams``.
        range_min, range_max: the valid ranges (m); every finite range lies between them.
    """

    t: float
    ranges: np.ndarray
    angle_min: float
    angle_increment: float
    range_min: float
    range_max: float

    @property
    def angles(self) -> np.ndarray:
        """``(beams,)``: each beam's angle in the robot's frame (rad)."""
        return self.angle_min + self.angle_increment * np.arange(self.ranges.size)

    def points(self, x: float, y: float, heading: float) -> np.ndarray:
        """``(k, 2)``: the finite returns as points in the world frame (m), seen from the
        pose ``(x, y, heading)`` (the true pose the scan was taken from, for recordings)."""
        ok = np.isfinite(self.ranges)
        r, a = self.ranges[ok], heading + self.angles[ok]
        return np.stack([x + r * np.cos(a), y + r * np.sin(a)], 1)


# ------------------------------------------------------------------------- ray casting


@dataclass(frozen=True, eq=False)
class Caster:
    """The segments of a continuous world in square buckets, for `_cast`.

    ``segs`` is ``(n, 4)``: ``x0, y0, x1, y1`` of each segment (m); ``door`` marks the door's.
    Bucket ``(i, j)`` (column ``i``, row ``j``, each ``size`` m wide from ``(ox, oy)``) holds
    ``index[start[j * nx + i] : start[j * nx + i + 1]]``.
    """

    segs: np.ndarray
    door: np.ndarray
    start: np.ndarray
    index: np.ndarray
    ox: float
    oy: float
    size: float
    nx: int
    ny: int

    def scan(
        self, x: float, y: float, theta: float, beams: int, range_max: float, door_open: bool
    ) -> np.ndarray:
        """``(beams,)`` float64 noiseless ranges (m); arguments as `lidar_scan`'s."""
        out = np.empty(beams, dtype=np.float64)
        _cast(
            self.segs,
            self.door,
            door_open,
            self.start,
            self.index,
            self.ox,
            self.oy,
            self.size,
            self.nx,
            self.ny,
            x,
            y,
            theta,
            beams,
            range_max,
            out,
        )
        return out


def build_caster(cworld: ContinuousWorld, size: float | None = None) -> Caster:
    """The buckets of ``cworld``'s wall and door segments; ``size`` (m) defaults to the
    world's planning cell."""
    walls, doors = cworld.wall_segments(), cworld.door_segments()
    segs = np.array(walls + doors, dtype=np.float64).reshape(-1, 4)
    door = np.zeros(len(segs), dtype=np.bool_)
    door[len(walls) :] = True
    h = float(size if size is not None else cworld.frame.cell_size)
    if len(segs) == 0:  # nothing to hit (never for a parsed world: it has its frame)
        return Caster(segs, door, np.zeros(2, np.int64), np.zeros(0, np.int64), 0, 0, h, 1, 1)
    xs, ys = segs[:, [0, 2]], segs[:, [1, 3]]
    ox, oy = float(xs.min()) - h, float(ys.min()) - h
    nx = int(math.ceil((float(xs.max()) - ox) / h)) + 2
    ny = int(math.ceil((float(ys.max()) - oy) / h)) + 2
    i0 = np.floor((xs.min(1) - _PAD - ox) / h).astype(np.int64)
    i1 = np.floor((xs.max(1) + _PAD - ox) / h).astype(np.int64)
    j0 = np.floor((ys.min(1) - _PAD - oy) / h).astype(np.int64)
    j1 = np.floor((ys.max(1) + _PAD - oy) / h).astype(np.int64)
    owner, bucket = [], []
    for k in range(len(segs)):  # once per world: a plain loop over the bounding boxes
        ii, jj = np.meshgrid(np.arange(i0[k], i1[k] + 1), np.arange(j0[k], j1[k] + 1))
        bucket.append((jj * nx + ii).ravel())
        owner.append(np.full(ii.size, k, dtype=np.int64))
    b, o = np.concatenate(bucket), np.concatenate(owner)
    order = np.argsort(b, kind="stable")
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    np.cumsum(np.bincount(b, minlength=nx * ny), out=start[1:])
    return Caster(segs, door, start, o[order], ox, oy, h, nx, ny)


@jit
def _cast(segs, door, door_open, start, index, ox, oy, h, nx, ny, x, y, theta, beams, rmax, out):
    """Each beam's nearest hit (m), ``rmax`` where there is none, into ``out``."""
    inf = math.inf
    gx1, gy1 = ox + nx * h, oy + ny * h
    for b in range(beams):
        a = theta + 2.0 * math.pi * b / beams
        dx, dy = math.cos(a), math.sin(a)
        # where the ray is inside the buckets' box (slabs)
        t0, t1 = 0.0, rmax
        if dx != 0.0:
            ta, tb = (ox - x) / dx, (gx1 - x) / dx
            t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        elif not ox <= x <= gx1:
            t1 = -1.0
        if dy != 0.0:
            ta, tb = (oy - y) / dy, (gy1 - y) / dy
            t0, t1 = max(t0, min(ta, tb)), min(t1, max(ta, tb))
        elif not oy <= y <= gy1:
            t1 = -1.0
        best = inf
        if t0 <= t1:
            px, py = x + t0 * dx, y + t0 * dy
            i = min(max(int(math.floor((px - ox) / h)), 0), nx - 1)
            j = min(max(int(math.floor((py - oy) / h)), 0), ny - 1)
            if dx > 0.0:
                si, tmx, tdx = 1, (ox + (i + 1) * h - x) / dx, h / dx
            elif dx < 0.0:
                si, tmx, tdx = -1, (ox + i * h - x) / dx, -h / dx
            else:
                si, tmx, tdx = 0, inf, inf
            if dy > 0.0:
                sj, tmy, tdy = 1, (oy + (j + 1) * h - y) / dy, h / dy
            elif dy < 0.0:
                sj, tmy, tdy = -1, (oy + j * h - y) / dy, -h / dy
            else:
                sj, tmy, tdy = 0, inf, inf
            while True:
                c = j * nx + i
                for k in range(start[c], start[c + 1]):
                    s = index[k]
                    if door_open and door[s]:
                        continue
                    ax, ay = segs[s, 0], segs[s, 1]
                    ex, ey = segs[s, 2] - ax, segs[s, 3] - ay
                    den = dx * ey - dy * ex
                    if den == 0.0:  # parallel: a collinear one is hit at an end's neighbour
                        continue
                    wx, wy = ax - x, ay - y
                    t = (wx * ey - wy * ex) / den
                    u = (wx * dy - wy * dx) / den
                    if 0.0 <= t < best and -1e-12 <= u <= 1.0 + 1e-12:
                        best = t
                texit = min(tmx, tmy)
                if best <= texit or texit > t1:
                    break
                if tmx < tmy:
                    i += si
                    if i < 0 or i >= nx:
                        break
                    tmx += tdx
                else:
                    j += sj
                    if j < 0 or j >= ny:
                        break
                    tmy += tdy
        out[b] = best if best < rmax else rmax


_CASTERS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def caster_of(world) -> Caster:
    """The (cached) `Caster` of a `apf_robot.maze.world.World` or a
    `apf_robot.robot.geometry.ContinuousWorld`."""
    found = _CASTERS.get(world)
    if found is None:
        cworld = world
        if not isinstance(world, ContinuousWorld):
            cworld = build(world, world.param("continuous", "cell_size"))
        found = _CASTERS[world] = build_caster(cworld)
    return found


def disc_ranges(
    x: float, y: float, angles: np.ndarray, discs: list[tuple[float, float, float]]
) -> np.ndarray:
    """The distance (m) along each ray from ``(x, y)`` at ``angles`` (rad) to the first
    disc ``(cx, cy, radius)`` it meets (``+inf``: none): the smaller root of
    ``|o + s u - c| = radius`` (0 when the origin is inside a disc)."""
    ux, uy = np.cos(angles), np.sin(angles)
    out = np.full(angles.shape, np.inf)
    for cx, cy, r in discs:
        dx, dy = x - cx, y - cy
        b = ux * dx + uy * dy
        c = dx * dx + dy * dy - r * r
        disc = b * b - c
        hit = disc >= 0
        s = -b - np.sqrt(np.where(hit, disc, 0.0))
        s = np.where(c <= 0, 0.0, s)  # inside the disc
        s = np.where(hit & (s >= 0), s, np.inf)
        out = np.minimum(out, s)
    return out


def _finite(name: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
        raise InputError(f"lidar_scan: {name} must be a number, not {type(v).__name__}")
    if not math.isfinite(float(v)):
        raise InputError(f"lidar_scan: {name} must be finite, got {v!r}")
    return float(v)


def lidar_scan(
    world: World | ContinuousWorld,
    x: float,
    y: float,
    theta: float,
    *,
    beams: int = 360,
    range_max_m: float = 3.5,
    door_open: bool = False,
    engine: E.Engine = "auto",
) -> np.ndarray:
    """A noiseless lidar scan of ``world`` from ``(x, y)`` with heading ``theta``.

    Rays are cast against what the robot's physics collides with: the walls, the frame
    around the map, a map world's own obstacle polygons, and the door unless ``door_open``.
    They are cast against those obstacles' edges, so from a point inside an obstacle
    (where the robot's disc never is) the beams end at its edges as seen from inside.

    Args:
        world: a `apf_robot.maze.world.World` (``apf_robot.load_world``) or its
            `apf_robot.robot.geometry.ContinuousWorld`; its geometry is built once and
            kept while the world lives.
        x: the sensor's position along the world's x axis (m): the robot's frame of the
            world (`apf_robot.robot.frame`: x along columns, y down the rows).
        y: its position along y (m).
        theta: the heading (rad); beam 0 points along it.
        beams: beams over a full turn, a whole number in ``[1, 3600]``; beam ``i`` points
            at ``theta + 2 pi i / beams`` (counter-clockwise).
        range_max_m: the longest range (m), in ``(0, 100]``.
        door_open: cast through the door (once the key is held).
        engine: the ray march's copy, ``"auto"`` (the process's), ``"python"`` or
            ``"numba"`` ([`apf_robot.engine`][apf_robot.engine]); the ranges are the same.

    Returns:
        ``(beams,)`` float64: the distance (m) to the nearest hit along each beam,
        ``range_max_m`` where nothing is hit within it.

    Raises:
        InputError: one line, for a world of another type, a bad number, a bad ``engine``,
            or a pose outside the world's walls (where nothing could be hit).
    """
    if not isinstance(world, World | ContinuousWorld):
        raise InputError(
            f"lidar_scan: world must be a World (apf_robot.load_world) or a ContinuousWorld, "
            f"not {type(world).__name__}"
        )
    x, y, theta = _finite("x", x), _finite("y", y), _finite("theta", theta)
    for name, key, v in (("beams", "beams", beams), ("range_max_m", "range_max_m", range_max_m)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise InputError(f"lidar_scan: {name} must be a number, not {type(v).__name__}")
        try:
            P.check("lidar", key, float(v))
        except ValueError as exc:
            raise InputError(f"lidar_scan: {exc}") from None
    if not isinstance(door_open, bool | np.bool_):
        raise InputError(f"lidar_scan: door_open must be True or False, not {door_open!r}")
    E.check(engine, "lidar_scan")  # before the caster is built: no work for a bad engine
    caster = caster_of(world)
    # beyond the walls' extent nothing is there to hit: every beam would read range_max_m,
    # a silent wrong scan, so such a pose is refused
    x1, y1 = caster.ox + caster.nx * caster.size, caster.oy + caster.ny * caster.size
    if not (caster.ox <= x <= x1 and caster.oy <= y <= y1):
        raise InputError(
            f"lidar_scan: ({x:g}, {y:g}) m is outside the world's walls (x in "
            f"[{caster.ox:g}, {x1:g}], y in [{caster.oy:g}, {y1:g}] m)"
        )
    with E.using(engine, "lidar_scan"):
        return caster.scan(x, y, theta, int(beams), float(range_max_m), bool(door_open))


# ------------------------------------------------------------------------------ sensing


class Lidar:
    """The simulated lidar of one simulation: its geometry, its noise streams and its clock.

    ``seed`` is the run's noise seed; the streams are simulation ``simulation``'s
    `apf_robot.method.seeding.LIDAR` (part 0: range noise, part 1: dropouts), drawn
    only while their key is above 0.
    """

    def __init__(self, params: P.LidarParams, cworld: ContinuousWorld, seed: int, simulation: int):
        self.params = params
        self.caster = caster_of(cworld)
        self.noise = seeding.substream(seed, simulation, seeding.LIDAR, 0)
        self.drops = seeding.substream(seed, simulation, seeding.LIDAR, 1)
        self.increment = 2.0 * math.pi / params.beams
        self.taken = 0
        self._e: np.ndarray | None = None  # the draws' buffers, one scan long
        self._u: np.ndarray | None = None

    def start_trial(self) -> None:
        """A new trial: its clock starts at 0 (the streams go on)."""
        self.taken = 0

    def sense(
        self,
        t: float,
        x: float,
        y: float,
        heading: float,
        door_open: bool,
        discs: Callable[[], list[tuple[float, float, float]]] | None = None,
    ) -> Scan | None:
        """A scan from the true pose ``(x, y, heading)`` if one is due at the trial's clock
        ``t`` (s), else None. ``discs`` returns the moving discs now (``(x, y, radius)``, m:
        movers, other robots), seen as the walls are (`disc_ranges`); it is asked only when
        a scan is due (one control tick in four at 5 Hz), not every tick."""
        p = self.params
        due = math.floor(t * p.rate_hz + 1e-6)  # scans due by now; 1e-6 absorbs the clock's
        if due <= self.taken:  # rounding (each scan is at least one 0.05 s tick apart)
            return None
        self.taken = due
        true = self.caster.scan(x, y, heading, p.beams, p.range_max_m, door_open)
        seen = discs() if discs is not None else None
        if seen:
            angles = heading + self.increment * np.arange(p.beams)
            true = np.minimum(true, disc_ranges(x, y, angles, seen))
        return Scan(t, self.measure(true), 0.0, self.increment, p.range_min_m, p.range_max_m)

    def measure(self, true: np.ndarray) -> np.ndarray:
        """Noisy ranges of the noiseless ``true`` ones (`lidar_scan`'s, ``(beams,)``):
        the noise, then REP 117's marks (see the module docstring)."""
        p = self.params
        e, u = self._e, self._u
        if e is None or e.size != true.size:
            e, u = self._e, self._u = np.zeros(true.size), np.ones(true.size)
        if p.range_noise > 0:  # drawn into buffers: the numbers of standard_normal(size)
            self.noise.standard_normal(out=e)
        if p.dropout > 0:
            self.drops.random(out=u)
        out = np.empty(true.size, dtype=np.float64)
        _mark(true, e, u, p.range_noise, p.dropout, p.range_min_m, p.range_max_m, out)
        return out


@jit
def _mark(true, e, u, noise, dropout, rmin, rmax, out):
    """``out[i]``: ``true[i]`` with its noise ``e[i]`` (standard normal) and dropout draw
    ``u[i]`` (uniform), marked as REP 117 marks invalid returns."""
    for i in range(true.size):
        r = true[i]
        if r >= rmax:
            v = math.inf  # nothing within range_max
        else:
            v = r + noise * max(r, KNEE_M) * e[i]
            if v > rmax:
                v = math.inf
            elif v < rmin:
                v = -math.inf
        if u[i] < dropout:
            v = math.nan
        out[i] = v
