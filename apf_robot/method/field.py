"""The reward-to-potential transform (paper, eqs. 5-7).

Every function takes state coordinates and rewards (arrays), nothing maze-specific:

- attractive sources are states with reward > 0, gain k_a = |R| (eq. 5):
  ``U_att(s) = sum 1/2 |R| rho^2`` where ``rho <= d``, else ``d |R| rho`` (the paper's
  conic branch, taken literally; note it is not continuous at ``rho = d``);
- repulsive sources are states with reward < 0, gain k_r = |R| (FIRAS, eq. 6):
  ``U_rep(s) = sum 1/2 |R| (1/rho - 1/rho0)^2`` over sources with ``rho <= rho0``;
- ``U = U_att + U_rep`` (eq. 7); obstacle states themselves are ``+inf``.

Distances are Euclidean in state coordinates, so with a ``has_key`` coordinate the goal
``(r, c, 1)`` also attracts the keyless plane from one unit further away.

Units: potentials are dimensionless (reward units times squared state-space distance).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from apf_robot import params as P
from apf_robot.method.model import TabularModel

# the defaults, from their one home
RHO0 = P.FieldParams().rho0
QUADRATIC_RADIUS = P.FieldParams().quadratic_radius


def attractive_potential(
    coords: np.ndarray, sources: np.ndarray, gains: np.ndarray, quadratic_radius: float = math.inf
) -> np.ndarray:
    """Eq. 5 at every state. ``coords`` ``(n, d)``, ``sources`` ``(m, d)``, ``gains`` ``(m,)``."""
    u = np.zeros(coords.shape[0])
    d = quadratic_radius
    for src, k in zip(sources, gains, strict=True):
        rho = np.sqrt(_squared_distance(coords, src))
        quadratic = 0.5 * k * rho**2
        u += quadratic if math.isinf(d) else np.where(rho <= d, quadratic, d * k * rho)
    return u


def _squared_distance(coords: np.ndarray, src: np.ndarray) -> np.ndarray:
    """``((coords - src) ** 2).sum(axis=1)``, one coordinate at a time: the same additions in
    the same order, with ``(n,)`` temporaries instead of ``(n, d)`` ones."""
    d2: np.ndarray = (coords[:, 0] - src[0]) ** 2
    for j in range(1, coords.shape[1]):
        d2 += (coords[:, j] - src[j]) ** 2
    return d2


def _firas(rho: np.ndarray, gain: np.ndarray, rho0: float) -> np.ndarray:
    with np.errstate(divide="ignore"):
        return np.where(rho <= rho0, 0.5 * gain * (1.0 / rho - 1.0 / rho0) ** 2, 0.0)


def repulsive_potential_direct(
    coords: np.ndarray, sources: np.ndarray, gains: np.ndarray, rho0: float
) -> np.ndarray:
    """Eq. 6 as the plain per-source sum over every state: O(states x sources).

    The reference implementation the fast one is tested against; also the fallback for
    coordinates off an integer lattice. A source's own state gets ``+inf``.
    """
    u = np.zeros(coords.shape[0])
    for src, k in zip(sources, gains, strict=True):
        rho = np.sqrt(_squared_distance(coords, src))
        u += _firas(rho, np.asarray(k), rho0)
    return u


def lattice_offsets(dims: int, rho0: float, extent: np.ndarray) -> np.ndarray:
    """Integer offsets ``(k, dims)`` with ``0 < |offset| <= rho0``, within ``extent`` per axis."""
    reach = np.minimum(int(math.floor(rho0)), extent)
    axes = [np.arange(-m, m + 1) for m in reach]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, dims)
    norm2 = (grid**2).sum(axis=1)
    within: np.ndarray = grid[(norm2 > 0) & (norm2 <= rho0 * rho0 * (1 + 1e-12))]
    return within


# Above this many sources per state the shifted adds beat the scatter (measured with
# scripts/bench_scale.py: the crossover is near 0.3 % sources on a 1000x1000 keyed box).
DENSE_FRACTION = 0.005
BLOCK_BYTES = 1 << 20
SCATTER_BYTES = 64 << 20  # temporaries of one chunk of the scatter
PRODUCTS_BYTES = 256 << 20  # products kept for reuse within a block of the shifted adds


def repulsive_potential(
    coords: np.ndarray, sources: np.ndarray, gains: np.ndarray, rho0: float
) -> np.ndarray:
    """Eq. 6 at every state, by spreading each source over a fixed neighbourhood.

    On integer-lattice coordinates (every maze) the sum only visits the lattice offsets
    within ``rho0`` of each source: O(sources x offsets) instead of O(states x sources).
    Off a lattice it falls back to :func:`repulsive_potential_direct`.

    Two equivalent ways of spreading, chosen by cost: a scatter of every (source, offset)
    pair (few sources), or, when the states fill their bounding box in index order (every
    :class:`~apf_robot.method.space.StateSpace`), one shifted add of the whole source grid
    per offset (many sources: O(offsets x states) with a handful of ``(n,)`` arrays, instead
    of ``(sources, offsets, d)`` temporaries). Both add each state's contributions in the
    same order (by source index), so they agree to the last bit.
    """
    coords = np.asarray(coords, dtype=float)
    n, dims = coords.shape
    if len(sources) == 0:
        return np.zeros(n)
    sources = np.asarray(sources, dtype=float)
    with np.errstate(invalid="ignore"):
        icoords = coords.astype(np.int64)
        isrc = sources.astype(np.int64)
    if not (np.array_equal(icoords, coords) and np.array_equal(isrc, sources)):
        return repulsive_potential_direct(coords, sources, gains, rho0)
    # per column: a reduction along axis 0 of an (n, d) array is several times slower
    lo = np.array([icoords[:, j].min() for j in range(dims)])
    shape = np.array([icoords[:, j].max() for j in range(dims)]) - lo + 1
    offsets = lattice_offsets(dims, rho0, shape - 1)
    weights = _firas(np.sqrt((offsets**2).sum(axis=1)).astype(float), np.ones(1), rho0)
    gains = np.asarray(gains, dtype=float)

    inside = all(
        isrc[:, j].min() >= lo[j] and isrc[:, j].max() < lo[j] + shape[j] for j in range(dims)
    )
    dense = inside and len(isrc) > DENSE_FRACTION * n
    strides = _box_strides(icoords, lo, shape) if dense else None
    if strides is None:
        return _scatter(icoords, isrc, gains, lo, shape, offsets, weights)
    if len(isrc) <= SPARSE_SHIFT_FRACTION * n:
        return _offset_scatter(isrc - lo, gains, shape, strides, offsets, weights)
    return _shifted(isrc - lo, gains, shape, strides, offsets, weights)


# Up to this fraction of sources per state, the box is filled offset by offset from the
# sources alone (O(sources x offsets)) rather than by shifted adds of the whole grid
# (O(states x offsets)): see scripts/bench_scale.py.
SPARSE_SHIFT_FRACTION = 0.25


def _offset_scatter(
    rel_src: np.ndarray,
    gains: np.ndarray,
    shape: tuple[int, ...],
    strides: np.ndarray,
    offsets: np.ndarray,
    weights: np.ndarray,
) -> np.ndarray:
    """The repulsive sum over the box, one offset at a time from the sources only.

    Offsets are taken in the order of :func:`_shifted` (decreasing offset index in state
    order, so increasing source index at every state), and within one offset every source
    reaches a different state, so a plain fancy-indexed add is exact: each state receives
    the same products ``gain x weight`` in the same order as the shifted adds and the
    plain per-source sum. Offsets of weight 0 add nothing and are skipped.
    """
    n = int(np.prod(shape))
    u = np.zeros(n)
    at = rel_src @ strides
    dims = len(shape)
    # along each axis, the sources whose coordinate + o stays inside, per distinct o
    fits: dict[tuple[int, int], np.ndarray] = {}
    order = [k for k in np.argsort(-(offsets @ strides), kind="stable") if weights[k] != 0]
    for k in order:
        off = offsets[k]
        ok = None
        for j in range(dims):
            o = int(off[j])
            if o == 0:
                continue
            key = (j, o)
            if key not in fits:
                c = rel_src[:, j]
                fits[key] = (c + o >= 0) & (c + o < shape[j])
            ok = fits[key] if ok is None else ok & fits[key]
        shift = int(off @ strides)
        if ok is None or ok.all():
            u[at + shift] += gains * weights[k]
        else:
            u[at[ok] + shift] += gains[ok] * weights[k]
    u[at] = np.inf  # a source's own state: rho = 0, so FIRAS is +inf there
    return u


def _box_strides(icoords: np.ndarray, lo: np.ndarray, shape: np.ndarray) -> np.ndarray | None:
    """The strides ``(d,)`` with ``state == (coords - lo) @ strides`` for every state, when
    the states are exactly the cells of their bounding box in C order over some order of the
    axes (a :class:`~apf_robot.method.space.StateSpace`: plane, row, col); else None."""
    n, dims = icoords.shape
    if n != int(np.prod(shape)):
        return None
    # the likeliest order first: the last coordinate (a plane flag) slowest
    orders = [(dims - 1, *range(dims - 1)), tuple(range(dims))]
    orders += [o for o in itertools.permutations(range(dims)) if o not in orders]
    index = np.arange(n)
    for order in orders:
        strides = np.zeros(dims, dtype=np.int64)
        step = 1
        for axis in reversed(order):
            strides[axis] = step
            step *= int(shape[axis])
        flat = icoords[:, 0] * strides[0]
        for j in range(1, dims):
            flat += icoords[:, j] * strides[j]
        if np.array_equal(flat - int(lo @ strides), index):
            return strides
    return None


def _shifted(
    rel_src: np.ndarray,
    gains: np.ndarray,
    shape: tuple[int, ...],
    strides: np.ndarray,
    offsets: np.ndarray,
    weights: np.ndarray,
) -> np.ndarray:
    """The repulsive sum as shifted adds over the box (state order: ``rel @ strides``).

    The box is swept in blocks along its largest slow axis, every offset applied to a block
    before the next, so a block's sums stay in cache. Within a block, ``gain x weight`` is
    computed once per distinct weight (offsets of one length share it) and each offset is a
    single shifted add; offsets of weight 0 (exactly at ``rho0``) add nothing and are
    skipped. Each state still receives the same products, added in the same order.
    """
    order = np.argsort(strides)[::-1]  # axes from slowest to fastest: the state order
    box = tuple(int(shape[a]) for a in order)
    at = rel_src @ strides
    g = np.zeros(int(np.prod(shape)))
    np.add.at(g, at, gains)
    g = g.reshape(box)
    u = np.zeros(box)
    # a state's contributions must be added in increasing source index, as the scatter
    # does: source = state - offset, so in decreasing offset index
    ks = [k for k in np.argsort(-(offsets @ strides), kind="stable") if weights[k] != 0]
    offs = offsets[:, order].tolist()
    values, which = np.unique(weights, return_inverse=True)
    ax = int(np.argmax(box[:-1])) if len(box) > 1 else 0
    halo = max((abs(offs[k][ax]) for k in ks), default=0)
    row_bytes = int(np.prod(box)) // box[ax] * 8
    step = max(1, BLOCK_BYTES // max(row_bytes, 1))
    for b0 in range(0, box[ax], step):
        b1 = min(b0 + step, box[ax])
        s0, s1 = max(b0 - halo, 0), min(b1 + halo, box[ax])
        part = g[(slice(None),) * ax + (slice(s0, s1),)]
        products: dict[object, np.ndarray] = {}
        cached = 0
        for k in ks:
            dst, src = [], []
            for i, (o, m) in enumerate(zip(offs[k], box, strict=True)):
                d0, d1 = max(o, 0), m + min(o, 0)
                if i == ax:
                    d0, d1 = max(d0, b0), min(d1, b1)
                    src.append(slice(d0 - o - s0, d1 - o - s0))
                else:
                    src.append(slice(d0 - o, d1 - o))
                dst.append(slice(d0, d1))
            if dst[ax].start >= dst[ax].stop:
                continue
            j = int(which[k])
            product = products.get(j)
            if product is None:
                product = part * values[j]
                # keep products for reuse up to a cap: a large rho0 has thousands of
                # distinct distances, and one product per block each would fill memory
                if cached + product.nbytes <= PRODUCTS_BYTES:
                    products[j] = product
                    cached += product.nbytes
            u[tuple(dst)] += product[tuple(src)]
    u = u.ravel()
    u[at] = np.inf  # a source's own state: rho = 0, so FIRAS is +inf there
    return u


def _scatter(
    icoords: np.ndarray,
    isrc: np.ndarray,
    gains: np.ndarray,
    lo: np.ndarray,
    shape: tuple[int, ...],
    offsets: np.ndarray,
    weights: np.ndarray,
) -> np.ndarray:
    """The repulsive sum as a scatter of every (source, offset) pair.

    Sources are taken in chunks of about :data:`SCATTER_BYTES` of temporaries, so a large
    ``rho0`` (many offsets) never needs more memory than that. One chunk is one
    ``bincount``; several are added with ``np.add.at``, which accumulates every state's
    contributions one by one in the same order, so the result is the same to the last bit.
    """
    n, dims = icoords.shape
    u = np.zeros(n)
    index = np.full(tuple(shape), -1, dtype=np.int64)
    index[tuple((icoords - lo).T)] = np.arange(n)
    per_source = len(offsets) * (dims * 8 * 3 + 8 * 4)  # the (k, dims) and (k,) temporaries
    chunk = max(1, SCATTER_BYTES // max(per_source, 1))
    for c0 in range(0, len(isrc), chunk):
        src = isrc[c0 : c0 + chunk]
        targets = src[:, None, :] + offsets[None, :, :] - lo  # (m, k, dims)
        valid = np.all((targets >= 0) & (targets < shape), axis=2)
        flat = index[tuple(np.where(valid[..., None], targets, 0).transpose(2, 0, 1))]
        valid &= flat >= 0
        contrib = gains[c0 : c0 + chunk, None] * weights[None, :]
        if chunk >= len(isrc):
            u += np.bincount(flat[valid], weights=contrib[valid], minlength=n)
        else:
            np.add.at(u, flat[valid], contrib[valid])
    # a source's own state: rho = 0, so FIRAS is +inf there
    rel = isrc - lo
    own = index[tuple(rel[np.all((rel >= 0) & (rel < shape), axis=1)].T)]
    u[own[own >= 0]] = np.inf
    return u


def potential(
    model: TabularModel,
    rho0: float = RHO0,
    quadratic_radius: float = QUADRATIC_RADIUS,
    direct: bool = False,
) -> np.ndarray:
    """The global potential U(s) (eq. 7) of every state of ``model``, shape ``(n_states,)``.

    Obstacle states (and every repulsive source) get ``+inf``. ``direct=True`` uses the plain
    per-source repulsive sum (slow; for checking).
    """
    att = model.attractive_sources
    rep = model.repulsive_sources
    u = attractive_potential(
        model.coords, model.coords[att], np.abs(model.reward[att]), quadratic_radius
    )
    rep_fn = repulsive_potential_direct if direct else repulsive_potential
    u += rep_fn(model.coords, model.coords[rep], np.abs(model.reward[rep]), rho0)
    u[model.obstacle] = np.inf
    u[rep] = np.inf
    return u
