"""Sensing on the grid: which cells an agent at a cell comes to know (a stand-in of the
``unknown`` branch's module, same signature, until that lands)."""

from __future__ import annotations


def _visible(opaque, r0, c0, r1, c1):
    """Whether the Bresenham line from ``(r0, c0)`` to ``(r1, c1)`` crosses no opaque cell
    strictly between them (the end cell itself may be opaque: a wall is seen)."""
    dr = abs(r1 - r0)
    dc = abs(c1 - c0)
    sr = 1 if r1 > r0 else -1
    sc = 1 if c1 > c0 else -1
    err = dc - dr
    r, c = r0, c0
    while True:
        if r == r1 and c == c1:
            return True
        if (r != r0 or c != c0) and opaque[r, c]:
            return False
        e2 = 2 * err
        if e2 > -dr:
            err -= dr
            c += sc
        if e2 < dc:
            err += dc
            r += sr


def sense(opaque, known, row, col, radius, found):
    """Mark cell ``(row, col)`` and the cells in line of sight within ``radius`` cells
    (Euclidean) as known; radius 1 is the four neighbours.

    Args:
        opaque: ``(rows, cols)`` bool, cells that block the line of sight.
        known: ``(rows, cols)`` bool, what is known; updated in place.
        row: the agent's row.
        col: the agent's column.
        radius: the sensing radius in cells, at least 1.
        found: ``(rows * cols,)`` int64 scratch; receives the flat indices ``r * cols + c``
            of the cells newly known.

    Returns:
        How many cells became known (the first entries of ``found``).
    """
    rows, cols = known.shape
    m = 0
    for dr in range(-radius, radius + 1):
        r = row + dr
        if r < 0 or r >= rows:
            continue
        for dc in range(-radius, radius + 1):
            c = col + dc
            if c < 0 or c >= cols or dr * dr + dc * dc > radius * radius or known[r, c]:
                continue
            if _visible(opaque, row, col, r, c):
                known[r, c] = True
                found[m] = r * cols + c
                m += 1
    return m
