"""Potentials that cannot overflow: a float64 mantissa with an integer exponent.

Eq. 8 with ``v = 2`` doubles the lowest neighbour at every filled minimum, so on a settled
corridor the potential grows like ``2^(0.92 x path length)``; float64 ends at ``2^1024``,
which a 100x13 serpentine passes (issue 18). A `Potentials` holds each potential as

    U = mantissa x 2^(WINDOW x exponent),   WINDOW = 512,

with ``mantissa`` float64 and ``exponent`` int64, in a *canonical* form:

- ``exponent == 0`` exactly when ``|U| < 2^256`` (so every value a float64 field starts with
  is held as itself), or when ``U`` is ``+-inf`` (an obstacle, a repulsive source);
- otherwise ``2^-256 <= |mantissa| < 2^256``, so ``|U| >= 2^256`` and a larger exponent
  always means a larger magnitude.

The exponent reaches ``2^63`` only after about ``2^72`` doublings: far beyond any path.

**Why the decisions are float64's, bit for bit, wherever float64 stays finite.** One
decision at state ``s`` computes, in float64, ``m = min U(s')`` over the open neighbours,
the tie threshold ``m + 1e-12 |m|``, the tests ``U(s') <= threshold`` and ``U(s) < m``, and,
at a filled minimum, ``m + (v - 1) |m|`` (or ``(v - 1) |U(s)|`` when ``m = 0``). The
compiled rule ([`apf_robot.method.planner.decide_scaled`][apf_robot.method.planner.decide_scaled])
first finds the minimum exactly by comparing (exponent, mantissa) pairs, then does the same float64
operations on every value multiplied by ``2^(-WINDOW x e_m)``, the minimum's own scale:

1. With ``e_m = 0`` nothing is scaled (a value of exponent 1 is multiplied by ``2^512``,
   exactly, as its mantissa is below ``2^256``), so the operations *are* float64's, even
   for subnormal numbers. A value of exponent ``>= 2`` is taken as ``+-inf``: it is at least
   ``2^768`` while the threshold is below ``2^257``, so every comparison comes out the same.
2. With ``e_m >= 1`` the scaled minimum lies in ``[2^-256, 2^256)`` and every quantity the
   rule computes from it (``1e-12 |m|``, the threshold, the raised value) is a normal
   float64 of magnitude at least ``2^-296``. IEEE 754 rounds each operation's exact result
   to nearest, and multiplying every operand by a power of two multiplies the exact result
   by it; when neither the operands nor the result leave the normal range, the rounded
   result is multiplied by the same power of two. So each scaled quantity is float64's
   quantity times ``2^(-WINDOW x e_m)``, and every comparison has the same outcome.
   Neighbours two or more exponents away are ``+-inf`` or ``+-0`` after scaling, on the
   right side of every comparison (a neighbour above the minimum's exponent is at least
   ``2^512`` times larger than the threshold; one below it is smaller in magnitude than the
   threshold and only occurs when ``m`` is negative).
3. The raised value is computed at the scale of the value it comes from and renormalised by
   multiplying by ``2^+-512``, which is exact for normal numbers.

Hence the same ties, the same picks from the same draws and the same raised values (their
float64 value is ``mantissa x 2^(512 e)`` exactly) until float64 itself would have
overflowed; from there on the planner keeps going where float64 gave ``+inf``. The relative
tie window keeps its meaning: it is computed at the scale of the minimum, so it is
``1e-12`` of the minimum at any size.

The one thing this representation cannot hold is a NaN as a potential: a NaN in a field is
refused before a run (`check_start`), and a NaN met during a run stops it with
[`PotentialFault`][apf_robot.errors.PotentialFault] naming the simulation, the trial and the state;
so does an exponent that would pass `MAX_EXPONENT` (int64 would wrap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot.errors import PotentialError, RangeError

WINDOW = 512  # bits per exponent step
HI = 2.0**256  # canonical mantissas of a nonzero exponent lie in [LO, HI)
LO = 2.0**-256
# the largest exponent a potential may hold: int64 would wrap at 2^63 - 1, and one raise adds
# at most a few, so a run stops (and a field file is refused) above this, never wraps
MAX_EXPONENT = 2**62
UP = 2.0**512  # 2^WINDOW
DOWN = 2.0**-512


def normalise(y: float, e: int) -> tuple[float, int]:
    """The canonical ``(mantissa, exponent)`` of ``y x 2^(WINDOW e)`` (``y`` finite).

    Plain scalar code (compiled by numba in the grid's kernels)."""
    if not math.isfinite(y):
        return y, 0
    while abs(y) >= HI:
        y = y * DOWN
        e += 1
    while e > 0 and abs(y) < LO:
        y = y * UP
        e -= 1
    if y == 0.0:
        e = 0
    return y, e


def scaled(f: float, d: int) -> float:
    """``f x 2^(WINDOW d)`` for a canonical mantissa ``f``: exact for ``|d| <= 1``, and
    ``+-inf`` / ``+-0`` beyond, where only its order relative to the tie threshold counts."""
    if d == 0 or not math.isfinite(f):
        return f
    if d == 1:
        return f * UP
    if d == -1:
        return f * DOWN
    if d > 1:
        return f * math.inf
    return f * 0.0


def less(fa: float, ea: int, fb: float, eb: int) -> bool:
    """``a < b`` for two canonical potentials (mantissa, exponent)."""
    if ea == eb or not (math.isfinite(fa) and math.isfinite(fb)):
        return fa < fb
    if ea > eb:  # a has the larger magnitude
        return fa < 0.0
    return fb > 0.0


@dataclass(frozen=True, eq=False)
class Potentials:
    """Potentials ``mantissa x 2^(512 exponent)``, arrays of one shape (``(n,)`` for one
    field, ``(simulations, n)`` for a batch); see the module docstring for the canonical
    form and why decisions on it are float64's."""

    mantissa: np.ndarray  # float64
    exponent: np.ndarray  # int64
    source: str | None = None  # the field file they were read from, if any

    @classmethod
    def from_float(cls, values: np.ndarray) -> Potentials:
        """The exact canonical form of float64 ``values`` (any shape)."""
        f = np.array(values, dtype=np.float64, order="C")  # a broadcast copies as F order
        e = np.zeros(f.shape, dtype=np.int64)
        for _ in range(2):  # float64 holds at most two windows above 2^256
            big = np.isfinite(f) & (np.abs(f) >= HI)
            f[big] *= DOWN
            e[big] += 1
        return cls(f, e)

    def __getitem__(self, index: Any) -> Potentials:
        return Potentials(self.mantissa[index], self.exponent[index])

    @property
    def shape(self) -> tuple[int, ...]:
        return self.mantissa.shape

    def copy(self) -> Potentials:
        return Potentials(self.mantissa.copy(), self.exponent.copy())

    def fits_float(self) -> np.ndarray:
        """Where the value is a float64 (finite values below ``2^1024``, and infinities)."""
        e, f = self.exponent, np.abs(self.mantissa)
        fits: np.ndarray = (e <= 1) | ((e == 2) & (f < 1.0))
        return fits

    def to_float(self) -> np.ndarray:
        """The float64 values, exactly; [`RangeError`][apf_robot.errors.RangeError] if some exceed
        float64."""
        if not self.fits_float().all():
            raise RangeError(
                f"{int((~self.fits_float()).sum())} potential(s) exceed float64 (up to "
                f"2^{self.max_log2():.0f}); use .log2() or keep the Potentials"
            )
        out = self.mantissa.copy()
        for k in (1, 2):
            at = self.exponent >= k
            out[at] *= UP
        return out

    def log2(self) -> np.ndarray:
        """``log2 |U|`` as float64 (``-inf`` at 0, ``+inf`` at an obstacle): finite for any
        finite potential, however large."""
        with np.errstate(divide="ignore"):
            out: np.ndarray = np.log2(np.abs(self.mantissa)) + WINDOW * self.exponent
        return out

    def max_log2(self) -> float:
        """``log2`` of the largest finite potential (``-inf`` when there is none)."""
        lg = self.log2()
        finite = np.isfinite(self.mantissa)
        return float(lg[finite].max()) if finite.any() else -math.inf

    def equal(self, other: Potentials) -> bool:
        return bool(
            np.array_equal(self.mantissa, other.mantissa)
            and np.array_equal(self.exponent, other.exponent)
        )


def value(f: float, e: int) -> float | Potentials:
    """The canonical potential ``f x 2^(WINDOW e)`` as a float when float64 holds it
    (exactly), else as a one-value `Potentials`: what an observer is told of the
    potential at a state (`apf_robot.observer`). Plain scalar code, cheap enough for
    every decision."""
    if e == 0:
        return f
    if e == 1:
        return f * UP
    if e == 2 and abs(f) < 1.0:
        return f * UP * UP
    return Potentials(np.array([f], dtype=np.float64), np.array([e], dtype=np.int64))


def as_potentials(field: np.ndarray | Potentials) -> Potentials:
    """``field`` as `Potentials`: itself if it is one, else the exact canonical form
    of float64 values."""
    return field if isinstance(field, Potentials) else Potentials.from_float(field)


def start_potentials(field: np.ndarray | Potentials, simulations: int, n_states: int) -> Potentials:
    """``(simulations, n_states)`` Potentials from a starting field: float64 ``(n,)`` or
    ``(simulations, n)``, or Potentials of either shape (copied: the caller's is kept)."""
    if isinstance(field, Potentials):
        # order C: one simulation's row is contiguous (a broadcast would copy as F order)
        mant = np.array(np.broadcast_to(field.mantissa, (simulations, n_states)), float, order="C")
        expo = np.array(
            np.broadcast_to(field.exponent, (simulations, n_states)), np.int64, order="C"
        )
        check_start(mant)
        return Potentials(mant, expo)
    arr = np.asarray(field, dtype=float)
    check_start(arr)
    return Potentials.from_float(np.broadcast_to(arr, (simulations, n_states)))


def check_start(values: np.ndarray, what: str = "the starting field") -> None:
    """Refuse a starting field holding NaN or ``-inf`` (no decision could be made on it)."""
    arr = np.asarray(values)
    bad = np.isnan(arr) | (arr == -np.inf)
    if bad.any():
        at = np.argwhere(bad)[0].tolist()
        raise PotentialError(
            f"{what} holds NaN or -inf at {int(bad.sum())} place(s) (the first at index "
            f"{at}); give finite potentials (+inf only for obstacles)"
        )
