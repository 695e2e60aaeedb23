"""From the robot's pose to the planner's state, with hysteresis.

The reported cell changes only once the robot's centre lies inside the new cell by at least
``margin`` metres, so a robot on a cell border does not flicker between two states. The
key is held from the moment the reported cell is the key cell. A position off the map is
never reported (the loop counts it as a localisation failure before it gets here).
"""

from __future__ import annotations

from apf_robot.method.space import StateSpace
from apf_robot.robot.frame import Frame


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
