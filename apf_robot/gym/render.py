"""Pictures of a maze and its agent, drawn with numpy alone (no matplotlib, no pygame).

Images are ``(H, W, 3)`` uint8 RGB arrays, row 0 at the top, the way the map is written
and the way `apf_robot.robot.frame` lays out metres (y grows downward).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from apf_robot.maze.world import World

FREE = (245, 245, 245)
WALL = (60, 60, 60)
DOOR_SHUT = (150, 90, 40)
DOOR_OPEN = (225, 200, 165)
KEY = (230, 185, 0)
GOAL = (40, 170, 60)
START = (160, 195, 235)
AGENT = (215, 40, 40)
HEADING = (255, 255, 255)
MOVER = (120, 60, 200)  # a [[movers]] disc


def maze_image(world: World, cell_px: int, door_open: bool, key_taken: bool) -> np.ndarray:
    """The map, ``cell_px`` pixels per cell: ``(rows * cell_px, cols * cell_px, 3)`` uint8.

    Raises:
        BudgetError: the picture (with the colour table and the one-axis copy ``np.repeat``
            makes on the way) would pass the memory budget (`apf_robot.budget`).
    """
    from apf_robot.budget import memory_budget
    from apf_robot.errors import BudgetError
    from apf_robot.messages import size

    rows, cols = world.cells.shape
    need = 3 * world.cells.size * (1 + cell_px + cell_px * cell_px)  # bytes at the peak
    if need > memory_budget():
        raise BudgetError(
            f"render: a {rows}x{cols} world at {cell_px} pixels a cell needs about {size(need)}, "
            f"more than the {size(memory_budget())} budget; render a smaller world (or raise "
            "APF_ROBOT_MEMORY_GB)"
        )
    cells = world.cells
    colours = np.empty(cells.shape + (3,), dtype=np.uint8)
    colours[:] = FREE
    colours[cells == "#"] = WALL
    colours[cells == "D"] = DOOR_OPEN if door_open else DOOR_SHUT
    colours[cells == "S"] = START
    colours[cells == "G"] = GOAL
    if world.key is not None and not key_taken:
        colours[world.key] = KEY
    return np.repeat(np.repeat(colours, cell_px, axis=0), cell_px, axis=1)


def draw_disc(img: np.ndarray, x: float, y: float, radius: float, colour: Any) -> None:
    """Fill the pixels whose centres lie within ``radius`` of ``(x, y)`` (pixels), in place."""
    h, w = img.shape[:2]
    x0, x1 = max(int(x - radius), 0), min(int(x + radius) + 2, w)
    y0, y1 = max(int(y - radius), 0), min(int(y + radius) + 2, h)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inside = (xx + 0.5 - x) ** 2 + (yy + 0.5 - y) ** 2 <= radius * radius
    img[y0:y1, x0:x1][inside] = colour


def draw_segment(img: np.ndarray, a: Any, b: Any, colour: Any, samples: int = 32) -> None:
    """A one-pixel line from ``a`` to ``b`` (pixel ``(x, y)`` pairs), in place."""
    h, w = img.shape[:2]
    t = np.linspace(0.0, 1.0, samples)
    xs = np.floor(a[0] + t * (b[0] - a[0])).astype(int)
    ys = np.floor(a[1] + t * (b[1] - a[1])).astype(int)
    ok = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    img[ys[ok], xs[ok]] = colour
