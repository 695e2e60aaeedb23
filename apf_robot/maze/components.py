"""Connected regions of a grid of passable cells (a vectorised union-find over row runs)."""

from __future__ import annotations

import numpy as np


def connected_components(
    passable: np.ndarray,
    cuts: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Label the 4-connected regions of ``passable`` (a ``(rows, cols)`` bool array).

    ``cuts``, optional: ``(cut_right, cut_down)``, bool ``(rows, cols - 1)`` and
    ``(rows - 1, cols)``: moves that are closed although both cells are passable
    (``cut_right[r, c]`` between ``(r, c)`` and ``(r, c + 1)``; an occupancy map's lattice).

    Returns ``(rows, cols)`` int: ``-1`` off ``passable``, else a label shared by exactly the
    cells of one region (see `run_regions`).
    """
    passable = np.asarray(passable, dtype=bool)
    run, root = run_regions(passable, cuts)
    if root.size == 0:
        return np.full(passable.shape, -1, dtype=np.int64)
    return np.where(passable, root[np.where(passable, run, 0)], -1).astype(np.int64)


def run_regions(
    passable: np.ndarray, cuts: tuple[np.ndarray, np.ndarray] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The regions of ``passable`` (see `connected_components`) as runs.

    Each row's runs of passable cells are nodes, joined where runs of neighbouring rows
    overlap; labels then shrink to the smallest run of each region by hooking and pointer
    jumping (a handful of rounds of array operations, where a breadth-first search would
    visit every cell from Python).

    Returns:
        ``(run, root)``: ``run`` ``(rows, cols)`` int32 or int64, the run of each passable
        cell (meaningless elsewhere); ``root`` ``(runs,)``, the smallest run of each run's
        region. Two passable cells are joined exactly when their runs have the same root.
    """
    passable = np.asarray(passable, dtype=bool)
    rows, cols = passable.shape
    itype = np.int32 if passable.size < 2**31 else np.int64
    left = np.zeros_like(passable)
    left[:, 1:] = passable[:, :-1]
    if cuts is not None:
        left[:, 1:] &= ~cuts[0]
    # annotated: numpy's stubs cannot tell from a chosen dtype that the labels are integers
    run: np.ndarray = np.cumsum((passable & ~left).ravel(), dtype=itype)
    np.subtract(run, 1, out=run)
    n_runs = int(run[-1]) + 1 if run.size else 0
    if n_runs == 0:
        return run.reshape(rows, cols), np.zeros(0, dtype=itype)
    # one edge per overlap of two runs in neighbouring rows: at its first column
    both = passable[:-1] & passable[1:]
    before = np.zeros_like(both)
    before[:, 1:] = both[:, :-1]
    if cuts is not None:  # runs may change inside an overlap: an edge wherever they do
        both &= ~cuts[1]
        before[:, 1:] = both[:, :-1] & ~cuts[0][:-1] & ~cuts[0][1:]
    at = np.flatnonzero(both & ~before)  # flat in (rows - 1, cols): the upper cell's index
    u, v = run[at], run[at + cols]
    label: np.ndarray = np.arange(n_runs, dtype=itype)
    while u.size:
        lu, lv = label[u], label[v]
        cross = lu != lv
        if not cross.any():
            break
        u, v, lu, lv = u[cross], v[cross], lu[cross], lv[cross]
        # hook the larger root under the smaller (any writer wins: each points lower), then
        # jump pointers until every run points at its root
        label[np.maximum(lu, lv)] = np.minimum(lu, lv)
        while True:
            nxt = label[label]
            if np.array_equal(nxt, label):
                break
            label = nxt
    return run.reshape(rows, cols), label


def joined(
    passable: np.ndarray,
    pairs: list[tuple[tuple[int, int], tuple[int, int]]],
    cuts: tuple[np.ndarray, np.ndarray] | None = None,
) -> list[bool]:
    """For each ``(origin, target)`` cell pair, whether ``target`` is in
    `reachable_cells` of ``origin``: the regions are labelled once for all pairs, and
    no ``(rows, cols)`` label array is made."""
    passable = np.asarray(passable, dtype=bool)
    run, root = run_regions(passable, cuts)
    out = []
    for origin, target in pairs:
        if not passable[origin] or not passable[target]:
            out.append(origin == target)  # a search from a wall marks only its origin
        else:
            out.append(bool(root[run[origin]] == root[run[target]]))
    return out


def reachable_cells(
    passable: np.ndarray,
    origin: tuple[int, int],
    cuts: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Cells reachable from ``origin`` by 4-connected moves over ``passable`` (bool array),
    none crossing ``cuts`` (see `connected_components`)."""
    labels = connected_components(passable, cuts)
    if labels[origin] < 0:
        out = np.zeros(labels.shape, dtype=bool)
        out[origin] = True  # the origin itself, as a search from it would mark it
        return out
    return labels == labels[origin]
