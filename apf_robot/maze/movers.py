"""Moving obstacles (issue 26, item 2): the ``[[movers]]`` of a world file.

A mover is a disc that goes back and forth along a path at a constant speed::

    [[movers]]
    radius_m = 0.15          # the disc's radius (m)
    speed_mps = 0.2          # its speed along the path (m/s)
    path = [[1.25, 0.75], [1.25, 3.25]]  # [x, y] points in metres, the robot's frame

``path`` is in the robot's frame (`apf_robot.robot.frame`): cell ``[row, col]`` spans x
from ``col * cell_size`` to ``(col + 1) * cell_size`` and y from ``row * cell_size`` to
``(row + 1) * cell_size`` (``[continuous] cell_size``); on an occupancy map, the map's own
extent from its lower-left corner. The disc starts each trial at the path's first point,
goes to its last and back, and again (`position`). On the robot they are kinematic pymunk
bodies, seen by the lidar (`apf_robot.robot.physics.Physics.add_movers`); on the grid, the
cells they cover per step (`apf_robot.grid.movers`).

[`parse_movers`][apf_robot.maze.movers.parse_movers] validates the table (a
[`WorldError`][apf_robot.errors.WorldError] naming the file and the mover's 1-based index).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any

from apf_robot.errors import WorldError
from apf_robot.messages import cut

KEYS = ("radius_m", "speed_mps", "path")
MAX_MOVERS = 64  # per world: each is a body the physics steps and every lidar beam tests
MAX_POINTS = 1_000  # per path
MAX_SPEED = 10.0  # m/s: beyond it a disc crosses a cell within a few physics steps


@dataclass(frozen=True)
class Mover:
    """One ``[[movers]]`` entry.

    Attributes:
        index: its 1-based place in the file.
        radius_m: the disc's radius (m).
        speed_mps: its speed along the path (m/s).
        path: the ``(x, y)`` points (m, the robot's frame), at least two.
    """

    index: int
    radius_m: float
    speed_mps: float
    path: tuple[tuple[float, float], ...]

    @property
    def length_m(self) -> float:
        """The path's length (m)."""
        return sum(math.dist(a, b) for a, b in zip(self.path[:-1], self.path[1:], strict=True))

    def position(self, t: float) -> tuple[float, float]:
        """Where the disc's centre is ``t`` seconds into a trial: ``speed * t`` along the
        path, back and forth (out to the last point, back to the first, ...)."""
        total = self.length_m
        s = math.fmod(self.speed_mps * max(t, 0.0), 2.0 * total)
        if s > total:
            s = 2.0 * total - s
        for a, b in zip(self.path[:-1], self.path[1:], strict=True):
            seg = math.dist(a, b)
            if s <= seg and seg > 0:
                f = s / seg
                return a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])
            s -= seg
        return self.path[-1]


def parse_movers(source: str, entries: Any, size: tuple[float, float]) -> tuple[Mover, ...]:
    """The ``[[movers]]`` of a world file, validated.

    Args:
        source: the file, for messages.
        entries: the TOML value of ``movers``: a list of tables.
        size: ``(width, height)`` of the robot's world (m): every point lies within it.

    Returns:
        The movers in file order.

    Raises:
        WorldError: one line naming the file, the mover's 1-based index and the fix.
    """
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise WorldError(f"{source}: movers must be an array of tables, written [[movers]]")
    if len(entries) > MAX_MOVERS:
        raise WorldError(
            f"{source}: {len(entries):,} [[movers]]; a world holds at most {MAX_MOVERS}"
        )
    return tuple(_mover(f"{source}: [[movers]] {i}", e, size, i) for i, e in enumerate(entries, 1))


def recheck_movers(
    source: str, movers: tuple[Mover, ...], size: tuple[float, float], why: str
) -> None:
    """`parse_movers`' checks again, on movers already read, against a new extent ``size``
    (``(width, height)``, m): a copy of a world with another ``cell_size``
    (`apf_robot.maze.world.World.with_params`), whose paths in metres may leave the map.

    Args:
        source: the file, for messages.
        movers: the world's movers, in file order.
        size: the new extent (m).
        why: what changed the extent and the fix, appended to the message.

    Raises:
        WorldError: `parse_movers`' one line, naming the file and the mover, then ``why``.
    """
    entries = [
        {"radius_m": m.radius_m, "speed_mps": m.speed_mps, "path": [list(p) for p in m.path]}
        for m in movers
    ]
    try:
        parse_movers(source, entries, size)
    except WorldError as exc:
        raise WorldError(f"{exc}; {why}") from None


def least_cell_size(movers: tuple[Mover, ...], shape: tuple[int, int]) -> float:
    """The least cell size (m) on which every mover's path lies on a ``(rows, cols)`` grid
    and its disc fits (`parse_movers`' radius bound: at most half the shorter side)."""
    rows, cols = shape
    need = [2.0 * m.radius_m / min(rows, cols) for m in movers]
    need += [max(x / cols, y / rows) for m in movers for x, y in m.path]
    return max(need)


def _number(where: str, key: str, value: Any, low: float, high: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise WorldError(f"{where}: {key} must be a number, got {cut(repr(value), 30)}")
    v = float(value)
    if not (math.isfinite(v) and low < v <= high):
        raise WorldError(f"{where}: {key} must be above {low:g} and at most {high:g}, got {v:g}")
    return v


def _mover(where: str, entry: dict[str, Any], size: tuple[float, float], index: int) -> Mover:
    for key in entry:
        if key not in KEYS:
            from apf_robot.messages import suggest

            hint = suggest(str(key), list(KEYS), f"valid keys are: {', '.join(KEYS)}")
            raise WorldError(f"{where}: unknown key {cut(str(key), 40)}; {hint}")
    missing = [k for k in KEYS if k not in entry]
    if missing:
        raise WorldError(f"{where}: missing {', '.join(missing)} (a mover needs {', '.join(KEYS)})")
    w, h = size
    radius = _number(where, "radius_m", entry["radius_m"], 0.0, 0.5 * min(w, h))
    speed = _number(where, "speed_mps", entry["speed_mps"], 0.0, MAX_SPEED)
    path = entry["path"]
    if not isinstance(path, list) or not 2 <= len(path) <= MAX_POINTS:
        raise WorldError(
            f"{where}: path must be a list of 2 to {MAX_POINTS:,} points [x, y] (metres)"
        )
    points = []
    for i, p in enumerate(path, 1):
        ok = (
            isinstance(p, list)
            and len(p) == 2
            and all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in p)
            and all(math.isfinite(float(v)) for v in p)
        )
        if not ok:
            raise WorldError(
                f"{where}: path point {i} must be [x, y], two numbers (metres), "
                f"got {cut(repr(p), 40)}"
            )
        x, y = float(p[0]), float(p[1])
        _on_map(where, i, x, y, size)
        points.append((x, y))
    mover = Mover(index, radius, speed, tuple(points))
    if mover.length_m <= 0.0:
        raise WorldError(f"{where}: path has length 0 (its points are all the same); move one")
    return mover


def _on_map(where: str, i: int, x: float, y: float, size: tuple[float, float]) -> None:
    w, h = size
    if not (0.0 <= x <= w and 0.0 <= y <= h):
        raise WorldError(
            f"{where}: path point {i}, [{x:g}, {y:g}] m, is off the map (x in [0, {w:g}], "
            f"y in [0, {h:g}] m)"
        )
