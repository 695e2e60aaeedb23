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
from dataclasses import dataclass

import numpy as np

from apf_robot import params as P
from apf_robot.errors import ArgumentError
from apf_robot.method.model import TabularModel
from apf_robot.method.space import StateSpace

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


def firas_weights(offsets: np.ndarray, rho0: float) -> np.ndarray:
    """Eq. 6 with gain 1 at each integer offset ``(k, dims)``: ``0.5 (1/rho - 1/rho0)^2``
    for ``rho = |offset| <= rho0``, else 0; the weights the lattice sums multiply each
    source's gain by (the same expression, so the same bits)."""
    return _firas(np.sqrt((offsets**2).sum(axis=1)).astype(float), np.ones(1), rho0)


BLOCK_BYTES = 1 << 20
SCATTER_BYTES = 64 << 20  # temporaries of one chunk of the scatter
PRODUCTS_BYTES = 256 << 20  # products kept for reuse within a block of the shifted adds
# Up to this fraction of sources per state, the box is filled offset by offset from the
# sources alone (O(sources x offsets)) rather than by shifted adds of the whole grid
# (O(states x offsets)). Measured here (CPU time, rho0 = 3, a keyed 1000x1000 box): 46 ms
# against 154 ms at 8 % random sources, 72 against 127 at 30 %, 137 against 166 at 50 %,
# 207 against 168 at 70 %; a generated maze (half walls): 100 against 130 ms.
SPARSE_SHIFT_FRACTION = 0.6
# States per block of sources of the offset scatter: every offset is applied to a block
# before the next, so its targets stay in cache (2^16-2^17 measured best here, about twice
# as fast as no blocks on the 8 % world).
SPREAD_BLOCK = 1 << 17
# the most coordinates up to which sums of squared lattice offsets stay exact in float64
_EXACT = 2.0**52


@dataclass(frozen=True)
class _Box:
    """States that are exactly the integer cells of their bounding box, numbered in C order
    over some order of the coordinates (every [`StateSpace`][apf_robot.method.space.StateSpace]:
    plane, row, col).

    Attributes:
        lo: ``(d,)`` float, the coordinates of state 0 (whole numbers).
        shape: ``(d,)`` int64, the number of cells along each coordinate.
        order: the coordinates from the slowest-varying to the fastest.
        strides: ``(d,)`` int64, ``state == (coords - lo) @ strides``.
    """

    lo: np.ndarray
    shape: np.ndarray
    order: tuple[int, ...]
    strides: np.ndarray

    @property
    def dims(self) -> tuple[int, ...]:
        """The box's extents in state order (slowest first): ``(planes, rows, cols)``."""
        return tuple(int(self.shape[j]) for j in self.order)

    def axis(self, j: int) -> np.ndarray:
        """The values of coordinate ``j``, float ``(shape[j],)``, shaped to broadcast along
        its place in `dims`."""
        where = [1] * len(self.order)
        where[self.order.index(j)] = -1
        values: np.ndarray = self.lo[j] + np.arange(int(self.shape[j]), dtype=float)
        return values.reshape(where)

    @classmethod
    def of_space(cls, space: StateSpace) -> _Box:
        """The box of a state space's coordinates
        ([`StateSpace.coords`][apf_robot.method.space.StateSpace.coords]: row, col and the plane
        when there are several; planes slowest, then rows, then columns)."""
        d = len(space.names)
        shape = np.array([space.rows, space.cols, space.planes][:d], dtype=np.int64)
        steps = np.array([space.step(drow=1), space.step(dcol=1), space.step(dplane=1)][:d])
        return cls(np.zeros(d), shape, (2, 0, 1) if d == 3 else (0, 1), steps)

    def points(self, states: np.ndarray) -> np.ndarray:
        """The coordinates ``(m, d)`` float of the states ``states`` ``(m,)``."""
        cells = np.unravel_index(states, self.dims)
        out = np.empty((len(states), len(self.order)))
        for pos, j in enumerate(self.order):
            out[:, j] = self.lo[j] + cells[pos]
        return out

    def index_of(self, points: np.ndarray) -> np.ndarray | None:
        """The states ``(m,)`` int64 at ``points`` ``(m, d)``, or None when a point is not one
        of the box's cells."""
        rel = points - self.lo
        with np.errstate(invalid="ignore"):
            cells = rel.astype(np.int64)
        if not (np.array_equal(cells, rel) and (cells >= 0).all() and (cells < self.shape).all()):
            return None
        at: np.ndarray = cells[:, 0] * self.strides[0]
        for j in range(1, len(self.order)):
            at += cells[:, j] * self.strides[j]
        return at


def _lattice_box(coords: np.ndarray) -> _Box | None:
    """The `_Box` of ``coords`` ``(n, d)`` float, or None when the states are not the
    cells of a box in the C order of some order of the axes.

    Cheap: the box is read off the first and last states, each candidate order is tried on a
    sample of states first, and the survivor is checked one coordinate at a time through a
    ``(box..., d)`` view (``n`` bools of temporaries, no ``(n, d)`` integer copy).
    """
    n, dims = coords.shape
    lo, hi = coords[0], coords[-1]
    if not (np.isfinite(lo).all() and np.isfinite(hi).all()):
        return None
    if not (np.array_equal(lo, np.floor(lo)) and np.array_equal(hi, np.floor(hi))):
        return None
    if (np.abs(lo) > _EXACT).any() or (np.abs(hi) > _EXACT).any() or (hi < lo).any():
        return None
    shape = (hi - lo).astype(np.int64) + 1
    if math.prod(int(m) for m in shape) != n:
        return None
    # the likeliest order first: the last coordinate (a plane flag) slowest
    orders = [(dims - 1, *range(dims - 1)), tuple(range(dims))]
    orders += [o for o in itertools.permutations(range(dims)) if o not in orders]
    sample = np.unique(np.linspace(0, n - 1, min(n, 1001)).astype(np.int64))
    for order in orders:
        strides = np.zeros(dims, dtype=np.int64)
        step = 1
        for axis in reversed(order):
            strides[axis] = step
            step *= int(shape[axis])
        box = _Box(lo.copy(), shape, tuple(order), strides)
        cells = np.unravel_index(sample, box.dims)
        if not all(
            np.array_equal(coords[sample, j], lo[j] + cells[pos]) for pos, j in enumerate(order)
        ):
            continue
        view = coords.reshape(*box.dims, dims)
        if all((view[..., j] == box.axis(j)).all() for j in range(dims)):
            return box
    return None


def repulsive_potential(
    coords: np.ndarray, sources: np.ndarray, gains: np.ndarray, rho0: float
) -> np.ndarray:
    """Eq. 6 at every state, by spreading each source over a fixed neighbourhood.

    On integer-lattice coordinates (every maze) the sum only visits the lattice offsets
    within ``rho0`` of each source: O(sources x offsets) instead of O(states x sources).
    Off a lattice it falls back to
    [`repulsive_potential_direct`][apf_robot.method.field.repulsive_potential_direct].

    Three equivalent ways of spreading, chosen by cost. When the states fill their bounding
    box in index order (every [`StateSpace`][apf_robot.method.space.StateSpace]) and the sources
    are distinct states in increasing order (as [`potential`][apf_robot.method.field.potential]
    passes them): each offset added from the sources alone (few sources), or one shifted add of the
    whole source grid per offset (many sources). Otherwise a scatter of every (source, offset) pair.
    All three add each state's contributions in the order of the sources, as the plain sum does, so
    they agree with it to the last bit.

    Args:
        coords: ``(n, d)`` float, the states' coordinates.
        sources: ``(m, d)`` float, the sources' coordinates.
        gains: ``(m,)`` float, each source's k_r = |R|.
        rho0: the influence distance (state-space units).

    Returns:
        ``(n,)`` float, dimensionless; ``+inf`` at a source's own state.
    """
    coords = np.asarray(coords, dtype=float)
    n, dims = coords.shape
    if len(sources) == 0:
        return np.zeros(n)
    sources = np.asarray(sources, dtype=float)
    gains = np.asarray(gains, dtype=float)
    return _repulsive(coords, sources, gains, rho0, _lattice_box(coords))


def _repulsive(
    coords: np.ndarray, sources: np.ndarray, gains: np.ndarray, rho0: float, box: _Box | None
) -> np.ndarray:
    """[`repulsive_potential`][apf_robot.method.field.repulsive_potential] with the states' box
    already found (or None)."""
    n, dims = coords.shape
    at = box.index_of(sources) if box is not None else None
    if box is not None and at is not None and bool(np.all(at[1:] > at[:-1])):
        return _repulsive_box(box, at, gains, rho0)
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
    return _scatter(icoords, isrc, gains, lo, shape, offsets, weights)


def _repulsive_box(box: _Box, at: np.ndarray, gains: np.ndarray, rho0: float) -> np.ndarray:
    """The repulsive sum over a box's states from sources at the states ``at`` (``(m,)``
    int64, strictly increasing), by the cheaper of the two ways of spreading."""
    offsets = lattice_offsets(len(box.order), rho0, box.shape - 1)
    weights = _firas(np.sqrt((offsets**2).sum(axis=1)).astype(float), np.ones(1), rho0)
    if len(at) <= SPARSE_SHIFT_FRACTION * math.prod(box.dims):
        return _offset_scatter(box, at, gains, offsets, weights)
    return _shifted(at, gains, box.shape, box.strides, offsets, weights)


def _offset_scatter(
    box: _Box, at: np.ndarray, gains: np.ndarray, offsets: np.ndarray, weights: np.ndarray
) -> np.ndarray:
    """The repulsive sum over the box, one offset at a time from the sources only.

    ``at``: the sources' states, ``(m,)`` int64, strictly increasing. Offsets are taken in
    decreasing order of their shift in state order (so at every state in increasing source
    index, the plain sum's order), and within one offset every source reaches a different
    state; ``np.add.at`` adds them one by one, so each state receives the same products
    ``gain x weight`` in the same order as the plain per-source sum. Offsets of weight 0
    add nothing and are skipped.

    The box is padded by the reach of the offsets along every axis but the slowest, so a
    source near an edge needs no mask: what lands in the padding is dropped at the end.
    Along the slowest axis the sources that stay inside are a contiguous run of ``at``.
    """
    dims = box.dims
    order = box.order
    offs = offsets[:, order]  # in state order
    halo = [0] + [int(np.abs(offs[:, i]).max(initial=0)) for i in range(1, len(dims))]
    padded = (dims[0],) + tuple(m + 2 * h for m, h in zip(dims[1:], halo[1:], strict=True))
    pstrides = np.ones(len(dims), dtype=np.int64)
    for i in range(len(dims) - 2, -1, -1):
        pstrides[i] = pstrides[i + 1] * padded[i + 1]
    cells = np.unravel_index(at, dims)
    at_pad: np.ndarray = cells[0] * pstrides[0]
    for i in range(1, len(dims)):
        at_pad += (cells[i] + halo[i]) * pstrides[i]
    del cells
    u = np.zeros(math.prod(padded))
    g0 = gains[0]
    same_gain = bool((gains == g0).all())  # every maze: one product per offset
    ks = [int(k) for k in np.argsort(-(offsets @ box.strides), kind="stable") if weights[k] != 0]
    # the offsets come grouped by their slowest component (it dominates the shift); a
    # group's sources are those that stay inside along the slowest axis: at[i0:i1]
    slow = math.prod(dims[1:])  # states per step of the slowest axis
    groups: list[tuple[int, int, int, list[tuple[int, int]]]] = []
    for k in ks:
        o0 = int(offs[k, 0])
        shift = o0 * int(pstrides[0]) + int(offs[k, 1:] @ pstrides[1:])  # in the padding
        if not groups or groups[-1][0] != o0:
            i0, i1 = np.searchsorted(at, [max(-o0, 0) * slow, min(dims[0], dims[0] - o0) * slow])
            groups.append((o0, int(i0), int(i1), []))
        groups[-1][3].append((k, shift))
    # the sources in blocks of consecutive states, every offset applied to a block before
    # the next; a state still receives its contributions in increasing source index, as
    # earlier blocks hold lower sources
    edges = np.searchsorted(at, np.arange(0, math.prod(dims) + SPREAD_BLOCK, SPREAD_BLOCK))
    for s0, s1 in zip(edges[:-1].tolist(), edges[1:].tolist(), strict=True):
        for _, i0, i1, members in groups:
            a0, a1 = max(s0, i0), min(s1, i1)
            if a1 <= a0:
                continue
            base = min(shift for _, shift in members)
            idx = at_pad[a0:a1] + base  # the targets of the group's lowest shift: >= 0
            for k, shift in members:
                view = u[shift - base :]  # so that view[idx] are the targets of shift
                if same_gain:
                    np.add.at(view, idx, g0 * weights[k])
                else:
                    np.add.at(view, idx, gains[a0:a1] * weights[k])
    u[at_pad] = np.inf  # a source's own state: rho = 0, so FIRAS is +inf there
    inner = (slice(None),) + tuple(slice(h, h + m) for h, m in zip(halo[1:], dims[1:], strict=True))
    return u.reshape(padded)[inner].reshape(-1)


def _shifted(
    at: np.ndarray,
    gains: np.ndarray,
    shape: np.ndarray,
    strides: np.ndarray,
    offsets: np.ndarray,
    weights: np.ndarray,
) -> np.ndarray:
    """The repulsive sum as shifted adds over the box (``at``: the sources' states, distinct;
    state order: ``(coords - lo) @ strides``).

    The box is swept in blocks along its largest slow axis, every offset applied to a block
    before the next, so a block's sums stay in cache. Within a block, ``gain x weight`` is
    computed once per distinct weight (offsets of one length share it) and each offset is a
    single shifted add; offsets of weight 0 (exactly at ``rho0``) add nothing and are
    skipped. Each state still receives the same products, added in the same order.
    """
    order = np.argsort(strides)[::-1]  # axes from slowest to fastest: the state order
    box = tuple(int(shape[a]) for a in order)
    g = np.zeros(int(np.prod(shape)))
    g[at] = gains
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

    Sources are taken in chunks of about `SCATTER_BYTES` of temporaries, so a large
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
    per-source sums (slow; for checking). When the states are the cells of a box (every
    maze) both sums are taken over the box's axes: the same operations on the same numbers,
    so the same bits.

    Args:
        model: the tabular model; its positive rewards are attractive sources, its negative
            ones repulsive, each weighted by ``|R(s)|``.
        rho0: the repulsive sources' influence distance (eq. 6), in the units of
            ``model.coords`` (cells for a maze); > 0.
        quadratic_radius: ``d`` of eq. 5, where the attractive term turns from quadratic to
            conical (same units); > 0, ``inf`` as in the paper.
        direct: use the plain per-source sums instead of the separable ones.

    Returns:
        ``(n_states,)`` float64: U(s), ``+inf`` at obstacles and repulsive sources.

    Raises:
        ArgumentError: ``model`` is not a `TabularModel`, or ``rho0`` or
            ``quadratic_radius`` is outside its ``[field]`` range (`apf_robot.params`).
    """
    if not isinstance(model, TabularModel):
        raise ArgumentError(
            f"model: must be a TabularModel (maze_model(world), from_gymnasium(env)), got "
            f"{type(model).__name__}"
        )
    rho0 = P.argument("field", "rho0", rho0)
    quadratic_radius = P.argument("field", "quadratic_radius", quadratic_radius)
    if model.source_distance is not None:
        return distance_potential(model, rho0, quadratic_radius)
    att = model.attractive_sources
    rep = model.repulsive_sources
    gains_att = np.abs(model.reward[att]).astype(float)
    gains_rep = np.abs(model.reward[rep]).astype(float)
    box = None
    if model.coords_from_space and not direct:  # the coordinates need not even be made
        box = _Box.of_space(model.grid_space)
    elif not direct:
        box = _lattice_box(np.asarray(model.coords, dtype=float))
    if box is None:
        coords = np.asarray(model.coords, dtype=float)
        u = attractive_potential(coords, coords[att], gains_att, quadratic_radius)
        rep_fn = repulsive_potential_direct if direct else repulsive_potential
        u += rep_fn(coords, coords[rep], gains_rep, rho0)
    else:
        u = _attractive_box(box, box.points(att), gains_att, quadratic_radius)
        if len(rep):  # adding zeros would change nothing
            # the sources are states, and a box's states are its cells in index order:
            # their indices are where they sit in the box
            u += _repulsive_box(box, rep.astype(np.int64), gains_rep, rho0)
    u[model.obstacle] = np.inf
    u[rep] = np.inf
    return u


def _attractive_box(
    box: _Box, sources: np.ndarray, gains: np.ndarray, quadratic_radius: float
) -> np.ndarray:
    """[`attractive_potential`][apf_robot.method.field.attractive_potential] over a box's states:
    the squared distance is summed from one ``(shape[j],)`` array per coordinate, broadcast, in the
    same order as `_squared_distance` (so each state gets the same additions of the same numbers),
    and the rest is the same expression, in place."""
    d = quadratic_radius
    u = np.zeros(box.dims)
    for src, k in zip(sources, gains, strict=True):
        d2 = (box.axis(0) - src[0]) ** 2
        for j in range(1, len(box.order)):
            d2 = d2 + (box.axis(j) - src[j]) ** 2
        rho = np.sqrt(np.broadcast_to(d2, box.dims))
        if math.isinf(d):
            quadratic = np.square(rho, out=rho)
            u += np.multiply(0.5 * k, quadratic, out=quadratic)
        else:
            quadratic = 0.5 * k * rho**2
            u += np.where(rho <= d, quadratic, d * k * rho)
    return u.reshape(-1)


def distance_potential(model: TabularModel, rho0: float, quadratic_radius: float) -> np.ndarray:
    """Eqs. 5-7 with the distances the model gives (``model.source_distance``, one row per
    source in index order) in place of Euclidean ones: the same expressions of ``rho``, each
    source's term added in index order, obstacles and repulsive sources ``+inf``.

    Args:
        model: a model with ``source_distance``.
        rho0: eq. 6's influence distance, in the model's distance unit.
        quadratic_radius: eq. 5's ``d``, in the same unit.

    Returns:
        ``(n_states,)`` float64: U(s).
    """
    assert model.source_distance is not None
    u = np.zeros(model.n_states)
    d = quadratic_radius
    for rho, s in zip(model.source_distance, np.flatnonzero(model.reward != 0), strict=True):
        k = abs(float(model.reward[s]))
        if model.reward[s] > 0:
            quadratic = 0.5 * k * rho**2
            u += quadratic if math.isinf(d) else np.where(rho <= d, quadratic, d * k * rho)
        else:
            u += _firas(rho, np.asarray(k), rho0)
    u[model.obstacle] = np.inf
    u[model.repulsive_sources] = np.inf
    return u
