"""The robot's occupancy map: what its lidar has seen, in log-odds, on the planning cells.

The map is the occupancy grid of Probabilistic Robotics (Thrun, Burgard and Fox 2005,
ch. 9): each cell keeps the log-odds ``l = log(p / (1 - p))`` of being occupied, starting at
0 (p = 0.5); each scan adds ``logit(prob_hit)`` to the cells it finds occupied and
``logit(prob_miss)`` to those it finds free, once per cell per scan, and the sum is clamped
to ``[logit(clamp_min), logit(clamp_max)]`` (octomap's clamping: a cell seen a thousand times
can still change its mind). A planning cell is an **obstacle** once its occupied probability
exceeds ``occupied_thresh`` (the ROS map's meaning). Obstacles are reported once, as they
appear (`OccupancyGrid.update`), and stay obstacles: the field that learns from them only
ever adds walls. With octomap's numbers (0.7 a hit, threshold 0.65) one hit on a cell never
seen free makes it an obstacle, so the model below is built to keep hits off free cells.

**The pose.** A scan is put into the map at the pose the robot *believes* it has (its
estimate, `apf_robot.robot.body.Body.seen`), never the true one: a real robot has only its
estimate, and a localisation error smears its map as it would a real robot's.

**The inverse sensor model** (`OccupancyGrid.judge`) is the ray model of ch. 9 (and of
octomap and the ROS costmaps): the cell where a beam ends, when it returns, is occupied,
and the cells it crosses before are free. With ``s`` the cell size and a return at range
``z``, its noise ``sigma(z) = range_noise * max(z, 0.3 m)`` (the lidar's own model,
`apf_robot.robot.lidar`):

1. a return within the **marking range** ``z_mark = min(range_max, s / (6 range_noise))``
   (1.67 m for the LDS-01 on 0.5 m cells) ends ``delta(z) = min(max(3 sigma(z), s / 1000),
   s / 2)`` beyond ``z``: it *ends in* the cell that point lies in and *crosses* every cell it
   leaves before;
2. a farther return crosses the cells it leaves before ``z - delta(z)`` and ends in none
   (the ROS costmap's ``obstacle_range`` below its ``raytrace_range``, for the same reason);
3. a beam that returned nothing within ``range_max`` (``+inf``) crosses every cell it leaves
   before ``range_max`` (a decision: nothing was there within the lidar's reach; without it
   a large room would keep every false hit of its first scans). A dropout (``NaN``) and a
   return closer than ``range_min`` (``-inf``) say nothing.

A cell that more of the scan's beams end in than cross is **occupied** in this scan; one
crossed at least as often as ended in is **free**; the rest are not updated.

Why the push and the marking range: a wall's face lies on a cell border, so without the
push half the returns on it (those whose noise falls short) would end in the free cell in
front, and with octomap's numbers one hit there makes it an obstacle for good. Put
``3 sigma`` beyond, a return falls short of the face only with probability 0.13 %, and the
marking range keeps ``3 sigma`` within half a cell, so that the push cannot carry a hit
through a wall's corner into the cell beyond it. Measured on key_door (2,000 to 6,000 scans
from random poses in its free cells, at range_noise 0, 0.05 and 0.1): no free cell became an
obstacle, and 194 to 195 of its 207 wall and door cells did; without the push and the
marking range 15 to 35 free cells did. The cells left undiscovered are wall cells no free
cell sees within the marking range (inside the block of walls at its right).

**Map worlds** (`apf_robot.maze.map_world`): a planning cell of a map is blocked when the
disc of the clearance ``R`` (the robot's radius plus the map's inflation) at its centre
touches an obstacle, however much of the cell is free. There a return counts as ending in a
cell only when its (pushed) end lies within ``R`` of the cell's centre, and one such return
makes the cell occupied in that scan, whatever crosses the rest of it: rays through the free
part of a cell say nothing of the disc at its centre. (On key_door's cells, whose walls are
whole cells, the majority rule stands.)

**Resolution: the planning cells** (`apf_robot.robot.frame`), not finer. What the map
decides is which planning cells are obstacles; a finer grid would need a second rule (how
many of a cell's sub-cells make it an obstacle) that the book's model does not give, and with
the range noise (5 % of the range) a sub-cell band of a few centimetres beside every wall
would be hit and missed at random. The grid worlds' walls are whole planning cells, so
nothing is lost on them; a map world's cells follow its clearance rule above. The update
is one plain kernel (`_judge`, compiled through `apf_robot.engine.jit`) over the cells and
beams within range; ``scripts/bench_mapping.py`` measures its cost per scan.
"""

from __future__ import annotations

import math

import numpy as np

from apf_robot.engine import jit
from apf_robot.errors import InputError
from apf_robot.params import KnowledgeParams
from apf_robot.robot.frame import Frame
from apf_robot.robot.lidar import KNEE_M, Scan


def logit(p: float) -> float:
    """``log(p / (1 - p))``: a probability as log-odds."""
    return math.log(p / (1.0 - p))


SIGMAS = 3.0  # how many of a return's noise std its end is put beyond its range
_LEAST = 1e-3  # the least push, in cells: a hit on a cell border is put in the cell beyond


def push(z: float, cell: float, range_noise: float) -> float:
    """How far beyond a return's range ``z`` (m) its cell is looked for (m): ``delta(z)``
    of the module docstring."""
    sigma = range_noise * max(z, KNEE_M)
    return min(max(SIGMAS * sigma, _LEAST * cell), 0.5 * cell)


def mark_range(range_max: float, cell: float, range_noise: float) -> float:
    """The farthest return that marks its cell (m): where ``SIGMAS`` standard deviations of
    its noise reach half a cell, at most ``range_max``."""
    if range_noise <= 0.0:
        return range_max
    return min(range_max, 0.5 * cell / (SIGMAS * range_noise))


@jit
def _judge(
    ranges, angle_min, inc, rmax, zmark, x, y, heading, s, noise, clear, r0, c0, ends, passes
):
    """One scan's beams through the window of cells from ``(r0, c0)`` (``ends``' shape): per
    cell, how many beams end in it and how many cross it, added into the int arrays ``ends``
    and ``passes`` (the module docstring's rule)."""
    inf = math.inf
    nr, nc = ends.shape
    n = ranges.size
    for k in range(n):
        z = ranges[k]
        if z == inf:  # nothing within range_max: its cells are crossed, none is ended in
            length, hit = rmax, False
        elif z == z and z > 0.0 and z <= zmark:  # a return near enough to mark its cell
            length, hit = z + push(z, s, noise), True
        elif z == z and z > 0.0:  # a farther return: only the cells well before it
            length, hit = z - push(z, s, noise), False
        else:
            continue
        a = heading + angle_min + k * inc
        dx, dy = math.cos(a), math.sin(a)
        i = math.floor(y / s) - r0
        j = math.floor(x / s) - c0
        if dx > 0.0:
            sj, tx, tdx = 1, ((c0 + j + 1) * s - x) / dx, s / dx
        elif dx < 0.0:
            sj, tx, tdx = -1, ((c0 + j) * s - x) / dx, -s / dx
        else:
            sj, tx, tdx = 0, inf, inf
        if dy > 0.0:
            si, ty, tdy = 1, ((r0 + i + 1) * s - y) / dy, s / dy
        elif dy < 0.0:
            si, ty, tdy = -1, ((r0 + i) * s - y) / dy, -s / dy
        else:
            si, ty, tdy = 0, inf, inf
        # walk the cells the beam is in, up to its (pushed) end: each cell it leaves before
        # the end is crossed, the one the end lies in is ended in
        while 0 <= i < nr and 0 <= j < nc:
            leave = min(tx, ty)
            if leave >= length:
                if hit:
                    ex = x + length * dx - (c0 + j + 0.5) * s
                    ey = y + length * dy - (r0 + i + 0.5) * s
                    if clear <= 0.0 or ex * ex + ey * ey <= clear * clear:
                        ends[i, j] += 1
                break
            passes[i, j] += 1
            if tx < ty:
                tx += tdx
                j += sj
            else:
                ty += tdy
                i += si


class OccupancyGrid:
    """The log-odds map of a world's planning cells, and which of them are obstacles.

    Args:
        shape: ``(rows, cols)`` of the world's map.
        frame: its cells and metres (`apf_robot.robot.frame.Frame`).
        knowledge: the world's ``[knowledge]`` table: ``prob_hit``, ``prob_miss``,
            ``clamp_min``, ``clamp_max``, ``occupied_thresh``.
        range_noise: the lidar's relative range std (``[lidar] range_noise``).
        clearance: a map world's clearance ``R`` (m, the robot's radius plus the map's
            inflation, `apf_robot.maze.map_world`), 0 for a world of cells (see the module
            docstring's map worlds).

    Raises:
        InputError: ``occupied_thresh`` outside ``(clamp_min, clamp_max)`` (a table built
            by hand; a world file is refused as it loads), or a range noise outside [0, 1].
    """

    def __init__(
        self,
        shape: tuple[int, int],
        frame: Frame,
        knowledge: KnowledgeParams,
        range_noise: float,
        clearance: float = 0.0,
    ):
        k = knowledge
        if not k.clamp_min < k.occupied_thresh < k.clamp_max:
            raise InputError(
                f"occupancy map: occupied_thresh ({k.occupied_thresh:g}) must lie between "
                f"clamp_min ({k.clamp_min:g}) and clamp_max ({k.clamp_max:g}), or no cell's "
                "occupancy can ever cross it; move it inside"
            )
        if not 0.0 <= range_noise <= 1.0:
            raise InputError(f"occupancy map: range_noise must lie in [0, 1], got {range_noise}")
        if not 0.0 <= clearance < 0.5 * frame.cell_size:
            raise InputError(
                f"occupancy map: clearance must lie in [0, half a cell), got {clearance}"
            )
        self.shape, self.frame, self.range_noise = shape, frame, float(range_noise)
        self.clearance = float(clearance)
        self.logodds = np.zeros(shape, dtype=np.float64)
        self.obstacle = np.zeros(shape, dtype=np.bool_)  # passed the threshold (for good)
        self.hit, self.miss = logit(k.prob_hit), logit(k.prob_miss)
        self.lo, self.hi = logit(k.clamp_min), logit(k.clamp_max)
        self.threshold = logit(k.occupied_thresh)

    @property
    def probability(self) -> np.ndarray:
        """``(rows, cols)``: each cell's occupied probability."""
        return 1.0 / (1.0 + np.exp(-self.logodds))

    def judge(
        self, scan: Scan, pose: tuple[float, float, float]
    ) -> tuple[tuple[int, int], np.ndarray, np.ndarray]:
        """What one scan taken at ``pose`` ``(x, y, heading)`` (m, rad) says, without
        changing the map.

        Returns:
            The window's first cell ``(row, col)``, and its ``free`` and ``occupied``
            ``(h, w)`` bool arrays (never both); all False for a pose off the map.
        """
        x, y, heading = pose
        s = self.frame.cell_size
        rows, cols = self.shape
        reach = scan.range_max + s  # every cell a beam can enter within range_max
        r0, r1 = max(0, math.floor((y - reach) / s)), min(rows, math.ceil((y + reach) / s) + 1)
        c0, c1 = max(0, math.floor((x - reach) / s)), min(cols, math.ceil((x + reach) / s) + 1)
        ends = np.zeros((max(r1 - r0, 0), max(c1 - c0, 0)), dtype=np.int64)
        passes = np.zeros_like(ends)
        if ends.size and 0 <= y < rows * s and 0 <= x < cols * s:
            _judge(
                np.asarray(scan.ranges, dtype=np.float64),
                float(scan.angle_min),
                float(scan.angle_increment),
                float(scan.range_max),
                mark_range(float(scan.range_max), float(s), float(self.range_noise)),
                float(x),
                float(y),
                float(heading),
                float(s),
                float(self.range_noise),
                float(self.clearance),
                int(r0),
                int(c0),
                ends,
                passes,
            )
        # a map world's cell: blocked by any obstacle within the clearance of its centre
        occ = ends > 0 if self.clearance > 0 else ends > passes
        return (r0, c0), (passes > 0) & ~occ, occ

    def update(self, scan: Scan, pose: tuple[float, float, float]) -> np.ndarray:
        """Put one scan into the map, taken at ``pose`` ``(x, y, heading)`` (m, rad): the
        pose the robot believes it has. A pose off the map changes nothing.

        Returns:
            ``(k, 2)`` int64: the ``(row, col)`` of the cells that became obstacles with this
            scan, in row-major order (empty when none did).
        """
        (r0, c0), free, occ = self.judge(scan, pose)
        h, w = free.shape
        window = self.logodds[r0 : r0 + h, c0 : c0 + w]
        window[occ] += self.hit
        window[free] += self.miss
        np.clip(window, self.lo, self.hi, out=window)
        was = self.obstacle[r0 : r0 + h, c0 : c0 + w]
        new = (window > self.threshold) & ~was
        was |= new
        rr, cc = np.nonzero(new)
        return np.stack([rr + r0, cc + c0], 1).astype(np.int64)
