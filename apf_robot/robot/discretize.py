"""From the robot's pose to the planner's state, with hysteresis.

The reported cell changes only once the robot's centre lies inside the new cell by at least
``margin`` metres, so a robot on a cell border does not flicker between two states. The
key is held from the moment the reported cell is the key cell. A position off the map is
never reported.

A believed position outside the free space (off the map, inside a wall or a closed door) is
never turned into a state either: `Relocaliser` counts it as a localisation failure
(once per excursion) and puts the estimate back into the reported cell, before the
discretizer sees it. The robot loop and ``Robot-v0`` both use it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from apf_robot.method.space import StateSpace
from apf_robot.robot.frame import Frame

if TYPE_CHECKING:
    from apf_robot.robot.body import Body


class FreeSpace:
    """The cells a believed position may lie in: free cells, a door's only once it is open.

    Args:
        frame: cells <-> metres.
        walls: ``(rows, cols)`` bool, the world's walls.
        door_mask: ``(rows, cols)`` bool, the door's cells.
    """

    def __init__(self, frame: Frame, walls: np.ndarray, door_mask: np.ndarray):
        self.frame = frame
        # nested lists: indexed once or twice per control step, faster than numpy there
        self.shut = (~(walls | door_mask)).tolist()
        self.open = (~walls).tolist()
        self.rows, self.cols = walls.shape

    def contains(self, x: float, y: float, door_open: bool) -> bool:
        """Whether the point ``(x, y)`` (m) lies in a free cell (not a wall, not a shut door,
        not off the map)."""
        r, c = self.frame.cell(x, y)
        if not (0 <= r < self.rows and 0 <= c < self.cols):
            return False
        return (self.open if door_open else self.shut)[r][c]


class Relocaliser:
    """The repair of an estimate that left the free space: it is put back at the nearest
    point of the reported cell, at least ``min(margin, cell size / 4)`` inside its border
    (so the discretizer keeps that cell), and each excursion counts once.

    Args:
        free: where an estimate may lie.
        margin: the discretizer's hysteresis (m).
    """

    def __init__(self, free: FreeSpace, margin: float):
        self.free = free
        self.margin = min(margin, 0.25 * free.frame.cell_size)
        self.lost = False  # the estimate is outside the free space now

    def check(
        self, body: Body, cell: tuple[int, int], door_open: bool
    ) -> tuple[float, float, bool] | None:
        """Repair ``body``'s estimate if it lies outside the free space.

        Args:
            body: the robot, whose ``seen`` position is checked (m).
            cell: the reported cell ``(row, col)``, where the estimate is put back.
            door_open: whether the door's cells are free.

        Returns:
            None when the estimate is in free space; else the point it was put back at (m)
            and whether this starts an excursion (a localisation failure to count).
        """
        ex, ey = body.seen[0], body.seen[1]
        if self.free.contains(ex, ey, door_open):
            self.lost = False
            return None
        x0, y0, x1, y1 = self.free.frame.bounds(*cell)
        m = self.margin
        cx, cy = min(max(ex, x0 + m), x1 - m), min(max(ey, y0 + m), y1 - m)
        body.relocate(cx, cy)
        new = not self.lost
        self.lost = True
        return cx, cy, new


class Discretizer:
    """Tracks one robot's cell and key flag; ``state`` is numbered by ``space``."""

    def __init__(
        self,
        frame: Frame,
        space: StateSpace,
        key: tuple[int, int] | None,
        margin: float,
        x: float,
        y: float,
    ):
        self.frame, self.space, self.margin, self.key = frame, space, margin, key
        self.cell = frame.cell(x, y)
        self.has_key = self.cell == key

    @property
    def state(self) -> int:
        return self.space.index(*self.cell, int(self.has_key))

    def update(self, x: float, y: float) -> bool:
        """Feed a position (metres); True when the reported cell changed."""
        cell = self.frame.cell(x, y)
        if cell == self.cell or self.frame.depth_inside(x, y, *cell) < self.margin:
            return False
        if not (0 <= cell[0] < self.space.rows and 0 <= cell[1] < self.space.cols):
            return False
        self.cell = cell
        if cell == self.key:
            self.has_key = True
        return True
