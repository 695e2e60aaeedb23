"""From the robot's pose to the planner's state, with hysteresis.

The reported cell changes only once the robot's centre lies inside the new cell by at least
``margin`` metres, so a robot on a cell border does not flicker between two states. The
key is held from the moment the reported cell is the key cell.
"""

from __future__ import annotations

from apf_robot.frame import Frame


class Discretizer:
    """Tracks one robot's cell and key flag; ``state`` is in the maze model's numbering."""

    def __init__(self, frame: Frame, shape: tuple[int, int], key: tuple[int, int] | None,
                 margin: float, x: float, y: float):
        self.frame, self.margin, self.key = frame, margin, key
        self.rows, self.cols = shape
        self.cell = frame.cell(x, y)
        self.has_key = self.cell == key

    @property
    def state(self) -> int:
        r, c = self.cell
        return int(self.has_key) * self.rows * self.cols + r * self.cols + c

    def update(self, x: float, y: float) -> bool:
        """Feed a position (metres); True when the reported cell changed."""
        cell = self.frame.cell(x, y)
        if cell == self.cell or self.frame.depth_inside(x, y, *cell) < self.margin:
            return False
        self.cell = cell
        if cell == self.key:
            self.has_key = True
        return True
