"""Inflation of an obstacle array onto a planning lattice: which cells the robot fits in
and which moves between neighbours keep its clearance.

**Inflation** (configuration space, as Nav2's inflation layer): with ``R = radius +
inflation``, a lattice cell is free only if the disc of radius ``R`` at its centre touches no
obstacle pixel (the distance from the centre to every obstacle pixel's square exceeds ``R``),
and a move between two free neighbours is open only if the segment between their centres
keeps that clearance (a capsule of radius ``R``). Both are exact on the pixel squares.
"""

from __future__ import annotations

import math

import numpy as np


def _offsets(k: int, rp: float, span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel offsets ``(di, dj)`` from a cell's first pixel whose squares lie within ``rp``
    pixels of the axis-aligned segment ``x in span, y = k/2`` (pixel units)."""
    lo = int(math.floor(span[0] - rp)) - 1
    hi = int(math.ceil(span[1] + rp)) + 1
    ylo, yhi = int(math.floor(k / 2 - rp)) - 1, int(math.ceil(k / 2 + rp)) + 1
    di, dj = np.meshgrid(np.arange(ylo, yhi + 1), np.arange(lo, hi + 1), indexing="ij")
    dy = np.maximum(0.0, np.maximum(di - k / 2, k / 2 - di - 1))
    dx = np.maximum(0.0, np.maximum(dj - span[1], span[0] - dj - 1))
    near = dx * dx + dy * dy <= rp * rp
    return di[near], dj[near]


def _touched(pad: np.ndarray, p: int, k: int, shape, offs) -> np.ndarray:
    rows, cols = shape
    out = np.zeros(shape, dtype=bool)
    for di, dj in zip(*offs, strict=True):
        i0, j0 = p + int(di), p + int(dj)
        out |= pad[i0 : i0 + rows * k : k, j0 : j0 + cols * k : k][:rows, :cols]
    return out


def inflate(
    obstacle: np.ndarray, k: int, clearance_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(blocked, cut_right, cut_down)`` of the lattice of ``k``-pixel cells over
    ``obstacle`` (``(H, W)`` bool; outside the image counts as obstacle).

    ``blocked[r, c]``: the disc of ``clearance_px`` pixels at the cell's centre touches an
    obstacle pixel. ``cut_right[r, c]``: the segment from ``(r, c)``'s centre to
    ``(r, c + 1)``'s does (``cut_down`` likewise downwards); shapes ``(rows, cols - 1)`` and
    ``(rows - 1, cols)``.
    """
    h, w = obstacle.shape
    rows, cols = -(-h // k), -(-w // k)
    p = int(math.ceil(clearance_px)) + 2 * k + 2
    pad = np.ones((rows * k + 2 * p + k, cols * k + 2 * p + k), dtype=bool)
    pad[p : p + h, p : p + w] = obstacle
    half = (k / 2, k / 2)
    blocked = _touched(pad, p, k, (rows, cols), _offsets(k, clearance_px, half))
    di, dj = _offsets(k, clearance_px, (k / 2, 1.5 * k))
    cut_right = _touched(pad, p, k, (rows, cols), (di, dj))[:, :-1]
    cut_down = _touched(pad, p, k, (rows, cols), (dj, di))[:-1, :]  # the transpose
    return blocked, cut_right, cut_down
