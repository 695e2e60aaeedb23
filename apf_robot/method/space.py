"""The numbering of states: the one place that turns coordinates into indices and back.

A [`StateSpace`][apf_robot.method.space.StateSpace] is a grid of ``rows x cols`` cells, stacked
``planes`` times along an extra flag coordinate (``has_key`` in the key-and-door maze). State ``s``
is::

    s = plane * rows * cols + row * cols + col

so a per-state array of shape ``(n,)`` reshapes to ``(planes, rows, cols)`` with
[`StateSpace.as_planes`][apf_robot.method.space.StateSpace.as_planes]. Coordinates are ``(row,
col)``, or ``(row, col, plane)`` when there is more than one plane; they are what the field measures
distances between."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# errors.py (exception classes, text helpers: the standard library only) is the one home of
# every exception; importing it keeps method/ free of mazes, robots and any library but numpy
from apf_robot.errors import ArgumentError


@dataclass(frozen=True)
class StateSpace:
    """``rows x cols`` cells times ``planes`` values of a flag named ``plane_name``.

    Attributes:
        rows: cells per column of the grid, at least 1.
        cols: cells per row of the grid, at least 1.
        planes: values of the flag (2 for a key that is carried or not), at least 1.
        plane_name: the flag's name, the third coordinate's label when ``planes > 1``.
    """

    rows: int
    cols: int
    planes: int = 1
    plane_name: str = "has_key"

    def __post_init__(self) -> None:
        for name in ("rows", "cols", "planes"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1:
                raise ArgumentError(f"StateSpace: {name} must be a whole number >= 1, got {v!r}")

    @property
    def n(self) -> int:
        """The number of states."""
        return self.planes * self.rows * self.cols

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(planes, rows, cols)``: the shape of a per-state array seen as planes."""
        return (self.planes, self.rows, self.cols)

    @property
    def names(self) -> tuple[str, ...]:
        """The coordinate names, in the order of
        [`coords`][apf_robot.method.space.StateSpace.coords]' columns."""
        return ("row", "col", self.plane_name) if self.planes > 1 else ("row", "col")

    def index(self, row: Any, col: Any, plane: Any = 0) -> Any:
        """The state index of a cell (and plane); scalars give an ``int``, arrays an array.

        Out-of-range coordinates raise `apf_robot.errors.ArgumentError` (a ``ValueError``).
        """
        if all(isinstance(v, int | np.integer) for v in (row, col, plane)):
            if not (0 <= row < self.rows and 0 <= col < self.cols and 0 <= plane < self.planes):
                raise ArgumentError(
                    f"({row}, {col}, {plane}) is outside a {self.rows}x{self.cols} "
                    f"space with {self.planes} plane(s)"
                )
            return int((plane * self.rows + row) * self.cols + col)
        r, c, p = np.asarray(row), np.asarray(col), np.asarray(plane)
        if (
            (r < 0) | (r >= self.rows) | (c < 0) | (c >= self.cols) | (p < 0) | (p >= self.planes)
        ).any():
            raise ArgumentError(
                f"({row}, {col}, {plane}) is outside a {self.rows}x{self.cols} "
                f"space with {self.planes} plane(s)"
            )
        s = (p * self.rows + r) * self.cols + c
        return int(s) if s.ndim == 0 else s.astype(np.int64)

    def step(self, drow: int = 0, dcol: int = 0, dplane: int = 0) -> int:
        """How much the state index changes with a move of ``drow`` rows, ``dcol`` columns
        and ``dplane`` planes (the same from every cell where the move stays in the space:
        the numbering is linear)."""
        return (dplane * self.rows + drow) * self.cols + dcol

    def cell(self, state: Any) -> Any:
        """``(row, col, plane)`` of a state index, or of an array of them.

        A plain ``int`` is answered with plain integer arithmetic (this runs once per
        planner decision on the robot).
        """
        if isinstance(state, int | np.integer):
            plane, rc = divmod(int(state), self.rows * self.cols)
            r, c = divmod(rc, self.cols)
            return r, c, plane
        s = np.asarray(state)
        rcs = s % (self.rows * self.cols)
        return rcs // self.cols, rcs % self.cols, s // (self.rows * self.cols)

    def all_cells(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(row, col, plane)`` of every state, each ``(n,)`` in index order."""
        plane, r, c = (a.ravel() for a in np.indices(self.shape))
        return r, c, plane

    def coords(self) -> np.ndarray:
        """``(n, d)`` float: every state's coordinates
        ([`names`][apf_robot.method.space.StateSpace.names]), in index order."""
        out = np.empty((self.n, len(self.names)))
        # filled through a (planes, rows, cols, d) view: no (n,) integer temporaries
        view = out.reshape(self.planes, self.rows, self.cols, -1)
        view[..., 0] = np.arange(self.rows)[None, :, None]
        view[..., 1] = np.arange(self.cols)[None, None, :]
        if self.planes > 1:
            view[..., 2] = np.arange(self.planes)[:, None, None]
        return out

    def as_planes(self, values: np.ndarray) -> np.ndarray:
        """A per-state array ``(..., n)`` seen as ``(..., planes, rows, cols)``."""
        values = np.asarray(values)
        if values.shape[-1] != self.n:
            raise ArgumentError(f"expected {self.n} values per state row, got {values.shape[-1]}")
        return values.reshape(values.shape[:-1] + self.shape)


def state_at(plane: int, row: int, col: int, rows: int, cols: int) -> int:
    """[`StateSpace.index`][apf_robot.method.space.StateSpace.index] as plain scalar code,
    unchecked: for the compiled kernels, which cannot hold a `StateSpace`. With ``plane = 0`` it
    is also a cell's flat index in a C-order ``(rows, cols)`` array."""
    return (plane * rows + row) * cols + col


def cell_at(state: int, rows: int, cols: int) -> tuple[int, int, int]:
    """``(plane, row, col)`` of a state: `state_at` undone, as plain scalar code for the
    compiled kernels."""
    per_plane = rows * cols
    plane = state // per_plane
    rest = state - plane * per_plane
    row = rest // cols
    return plane, row, rest - row * cols
