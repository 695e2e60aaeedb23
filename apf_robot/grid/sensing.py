"""What an agent on the grid senses of a map it does not know (issue 25, docs/unknown-worlds.md).

[`sense`][apf_robot.grid.sensing.sense] is one plain scalar function, compiled by numba like the
grid's kernels (`apf_robot.engine.jit`) and called from inside them: from a cell it marks as known
the cells the agent can see, and says which were new.

**What is seen.** The agent's own cell, and every cell ``(r, c)`` with Euclidean distance
``sqrt((r - row)^2 + (c - col)^2) <= radius`` whose line of sight is clear: no *opaque* cell (a
wall or a door: the truth, not the belief) lies on the line strictly between the agent's cell and
the target. The target itself may be opaque: that is how a wall is seen. With ``radius = 1``
this is exactly the four neighbours (the paper's "exact states of its neighbours"): they are
the only cells within distance 1, and their lines have no cell in between.

**The line** is Bresenham's, traced from the agent's cell to the target with the integer error
term (``e = dx - dy`` for ``dx = |dc|``, ``dy = |dr|``; step the column when ``2e >= -dy``, the
row when ``2e <= dx``, both in one step when both hold). Along the major axis it visits one cell
per step, and the minor coordinate at major step ``i`` is ``i * d_minor / d_major`` rounded to
the nearest whole number, **a tie (the ideal line passing exactly between two cells) rounded
away from the agent**, towards the target (tested against that formula, written with exact
fractions in the test). When ``|dr| == |dc|`` the line is the diagonal. The line is traced from
the agent, so it need not be the line traced back from the target: visibility is not
symmetric at ties.
"""

from __future__ import annotations

import numpy as np

from apf_robot.engine import jit
from apf_robot.method.space import state_at


def found_size(radius: int, shape: tuple[int, int] | None = None) -> int:
    """The length a ``found`` buffer of [`sense`][apf_robot.grid.sensing.sense] needs at
    ``radius`` (cells) on a ``(rows, cols)`` map: every cell of the box around the agent that
    the map can hold, ``min(2 radius + 1, rows) x min(2 radius + 1, cols)``
    (``(2 radius + 1)^2`` without ``shape``). Bounded by the map so that a large radius on a
    small map allocates no more than the map's cells (``sense_radius`` 1000 would otherwise
    be 32 MB a simulation)."""
    side = 2 * int(radius) + 1
    if shape is None:
        return side * side
    return min(side, int(shape[0])) * min(side, int(shape[1]))


@jit
def sense(
    opaque: np.ndarray, known: np.ndarray, row: int, col: int, radius: int, found: np.ndarray
) -> int:
    """Mark as known what the agent at ``(row, col)`` sees (see the module docstring).

    Args:
        opaque: ``(rows, cols)`` bool, the truth: True at a wall or a door cell.
        known: ``(rows, cols)`` bool, the cells known so far; updated in place.
        row: the agent's row (inside the grid).
        col: the agent's column.
        radius: the sensing radius in cells, a whole number >= 1.
        found: int64 buffer of at least [`found_size(radius, opaque.shape)`][apf_robot.grid.
            sensing.found_size] entries; receives the flat indices (C order; the plane-0 states of
            `apf_robot.method.space.state_at`) of the newly known cells, in
            row-major order of the box around the agent, the agent's own cell first.

    Returns:
        How many cells became known (their indices are ``found[:count]``); ``-1``, with
        nothing changed, when ``found`` is shorter than ``found_size(radius, opaque.shape)``.
    """
    rows, cols = opaque.shape
    if len(found) < min(2 * radius + 1, rows) * min(2 * radius + 1, cols):
        return -1
    count = 0
    if not known[row, col]:
        known[row, col] = True
        found[count] = state_at(0, row, col, rows, cols)
        count += 1
    r0 = max(row - radius, 0)
    r1 = min(row + radius, rows - 1)
    c0 = max(col - radius, 0)
    c1 = min(col + radius, cols - 1)
    lim = radius * radius
    for r in range(r0, r1 + 1):
        for c in range(c0, c1 + 1):
            if known[r, c]:
                continue
            dr = r - row
            dc = c - col
            if dr * dr + dc * dc > lim:
                continue
            if _clear(opaque, row, col, r, c):
                known[r, c] = True
                found[count] = state_at(0, r, c, rows, cols)
                count += 1
    return count


def _clear(opaque, row, col, r, c):
    """Whether the Bresenham line from ``(row, col)`` to ``(r, c)`` crosses no opaque cell
    strictly between them (the module docstring's tie rule)."""
    dx = abs(c - col)
    dy = abs(r - row)
    sx = 1 if c > col else -1
    sy = 1 if r > row else -1
    err = dx - dy
    x = col
    y = row
    while True:
        e2 = 2 * err
        if e2 >= -dy:
            err -= dy
            x += sx
        if e2 <= dx:
            err += dx
            y += sy
        if x == c and y == r:
            return True
        if opaque[y, x]:
            return False
