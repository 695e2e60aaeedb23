"""What an agent that does not know the map believes (issue 25, docs/unknown-worlds.md), and
the local update of its field when it discovers an obstacle.

**The free-space model.** The map's extent is known: its outer ring of cells (the border) is
known as it is, and every cell inside it is believed free until it is known. The goal, the
key and their rewards are known (they make the attractive field, and the key's plane is part
of the state). Interior walls, doors and lava are discovered: a known cell is believed as it
truly is. [`believed_world`][apf_robot.grid.belief.believed_world] is the world the agent
believes in; [`believed_model`][apf_robot.grid.belief.believed_model] its RL model.

An occupancy map's *cuts* (moves that lose the robot's clearance) are believed open until both
cells of the cut are known. A cut never enters the field, and the agent always knows its own
cell and its four neighbours (``sense_radius >= 1``), so every move it decides on is judged
on the truth.

**The local update** ([`add_source`][apf_robot.grid.belief.add_source], one plain scalar
function, run by the grid's compiled water-flow kernel and by [`Belief`][apf_robot.grid.belief.
Belief] alike). A state that turns out to be a repulsive source (a wall, a door on the keyless
plane, lava) gets ``+inf``, and the FIRAS term of eq. 6 with its gain is added to every state
within ``rho0`` of it (the lattice offsets the full field uses), nothing else. So:

- raised potentials (the water memory) are kept: a raised state within ``rho0`` of a new
  obstacle keeps its raise **and** receives the new repulsion on top of it (the wall was
  there all along; its term is what the raise was computed without);
- a raised state that turns out to be an obstacle drops its raise: it is ``+inf``;
- a state at ``+inf`` stays there; a state whose potential is beyond ``2^256`` (a nonzero
  exponent in `apf_robot.method.potentials`) is left as it is, which is float64's own
  result: the term is below ``1e6 x 0.5``, under ``2^-236`` of such a value, and the sum
  rounds back to it.

On a field that was never raised the result is the full field of the believed model
(`apf_robot.method.field.potential`) up to the order of the additions: the full field adds
a state's repulsive terms in the order of the sources' states and then the attractive term,
the local one adds the new terms, in the order they are discovered, to ``attractive +
repulsive`` of what was known. Each of the ``k`` terms of a state is rounded once either
way, so the two differ by at most ``k`` units in the last place of the largest partial sum
(``k`` is at most the number of offsets within ``rho0``: 66 at ``rho0 = 3`` with a key
plane); the
test holds them to ``1e-12`` relative.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.engine import jit
from apf_robot.errors import ArgumentError
from apf_robot.grid import sensing
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import WALL, World
from apf_robot.method import field as F
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import Potentials, normalise
from apf_robot.method.space import cell_at, state_at


def border(shape: tuple[int, int]) -> np.ndarray:
    """``(rows, cols)`` bool, True on the map's outer ring of cells: what is known of a map
    before anything is sensed (its extent)."""
    known = np.zeros(shape, dtype=bool)
    known[0, :] = known[-1, :] = True
    known[:, 0] = known[:, -1] = True
    return known


def opaque_cells(world: World) -> np.ndarray:
    """``(rows, cols)`` bool: the cells that block sight, walls and doors (lava does not)."""
    opaque: np.ndarray = (world.walls & ~world.lava_mask) | world.door_mask
    return opaque


def believed_world(world: World, known: np.ndarray) -> World:
    """The world the agent believes in: ``world`` with every cell that is not ``known`` made
    free (a wall, a door or lava there is not believed in), and an occupancy map's cuts open
    unless both their cells are known.

    Args:
        world: the true world.
        known: ``(rows, cols)`` bool, the known cells (`border` before anything is sensed).

    Returns:
        A [`World`][apf_robot.maze.world.World] of the same shape, start, goal, key and
        parameters.

    Raises:
        ArgumentError: ``known`` is not a ``(rows, cols)`` bool array.
    """
    known = _check_known(world, known)
    cells = world.cells.copy()
    cells[~known & (cells == WALL)] = "."
    doors = tuple(d for d in world.doors if known[d])
    lava = tuple(c for c in world.lava if known[c])
    occ = world.occupancy
    if occ is not None:
        right = known[:, :-1] & known[:, 1:]
        down = known[:-1, :] & known[1:, :]
        occ = dataclasses.replace(
            occ,
            cuts_closed=(occ.cuts_closed[0] & right, occ.cuts_closed[1] & down),
            cuts_open=(occ.cuts_open[0] & right, occ.cuts_open[1] & down),
        )
    for d in world.doors:  # an unknown door is a free cell
        if not known[d]:
            cells[d] = "."
    return dataclasses.replace(world, cells=cells, doors=doors, lava=lava, occupancy=occ)


def believed_model(world: World, known: np.ndarray) -> TabularModel:
    """The RL model of [`believed_world`][apf_robot.grid.belief.believed_world]: what the
    agent's field is made from."""
    return maze_model(believed_world(world, known))


def believed_field(world: World, known: np.ndarray) -> np.ndarray:
    """The untouched field the agent starts from with the cells ``known`` known: the full
    field (eqs. 5-7) of [`believed_model`][apf_robot.grid.belief.believed_model], with the
    world's ``[field]`` parameters. ``(n_states,)`` float64."""
    f = world.table("field")
    return F.potential(believed_model(world, known), f.rho0, f.quadratic_radius)


def attractive_field(world: World) -> np.ndarray:
    """The attractive term (eq. 5) of every state of ``world``, ``(n,)`` float64: the full
    field of the world believed with nothing known (no repulsive source), which
    `remove_source` gives a freed state."""
    f = world.table("field")
    nothing = np.zeros(world.shape, dtype=bool)
    return F.potential(believed_model(world, nothing), f.rho0, f.quadratic_radius)


def _check_known(world: World, known: object) -> np.ndarray:
    if (
        not isinstance(known, np.ndarray)
        or known.dtype != bool
        or known.shape != tuple(world.shape)
    ):
        got = (
            f"{known.dtype} {known.shape}"
            if isinstance(known, np.ndarray)
            else type(known).__name__
        )
        raise ArgumentError(f"known: must be a bool array of shape {tuple(world.shape)}, got {got}")
    return known


@dataclass(frozen=True)
class Offsets:
    """The lattice offsets within ``rho0`` and their FIRAS weights (gain 1), as the full field
    spreads a source (`apf_robot.method.field.lattice_offsets`): offsets of weight 0 (exactly
    at ``rho0``) are left out, as the full field skips them.

    Attributes:
        dplane: ``(k,)`` int64, the plane component of each offset.
        drow: ``(k,)`` int64.
        dcol: ``(k,)`` int64.
        weight: ``(k,)`` float64, ``0.5 (1 / rho - 1 / rho0)^2``.
    """

    dplane: np.ndarray
    drow: np.ndarray
    dcol: np.ndarray
    weight: np.ndarray

    @classmethod
    def of(cls, planes: int, rows: int, cols: int, rho0: float) -> Offsets:
        """The offsets of a ``planes x rows x cols`` state space (coordinates row, col and,
        with several planes, the plane)."""
        dims = 3 if planes > 1 else 2
        extent = np.array([rows - 1, cols - 1, planes - 1][:dims])
        offs = F.lattice_offsets(dims, rho0, extent)
        weights = F.firas_weights(offs, rho0)
        keep = weights != 0
        offs, weights = offs[keep], weights[keep]
        dplane = offs[:, 2] if dims == 3 else np.zeros(len(offs), dtype=np.int64)
        return cls(
            np.ascontiguousarray(dplane, dtype=np.int64),
            np.ascontiguousarray(offs[:, 0], dtype=np.int64),
            np.ascontiguousarray(offs[:, 1], dtype=np.int64),
            np.ascontiguousarray(weights, dtype=np.float64),
        )


def add_source(
    mant: Any,
    expo: Any,
    planes: int,
    rows: int,
    cols: int,
    p: int,
    r: int,
    c: int,
    dplane: Any,
    drow: Any,
    dcol: Any,
    weight: Any,
    gain: float,
) -> None:
    """The local update for one new repulsive source, state ``(p, r, c)`` (the module
    docstring): ``+inf`` there, ``gain x weight[k]`` added at every offset ``k`` inside the
    space whose potential is finite and below ``2^256``. Plain scalar code, compiled into the
    water-flow kernel.

    Args:
        mant: ``(n,)`` float64 mantissas of the potentials (`apf_robot.method.potentials`),
            updated in place.
        expo: ``(n,)`` int64 exponents, updated in place.
        planes: planes of the state space.
        rows: its rows.
        cols: its columns.
        p: the source's plane.
        r: its row.
        c: its column.
        dplane: `Offsets.dplane`.
        drow: `Offsets.drow`.
        dcol: `Offsets.dcol`.
        weight: `Offsets.weight`.
        gain: ``|R|`` of the source (the obstacle reward's magnitude).
    """
    s = state_at(p, r, c, rows, cols)
    mant[s] = math.inf
    expo[s] = 0
    for k in range(len(weight)):
        pp = p + dplane[k]
        rr = r + drow[k]
        cc = c + dcol[k]
        if pp < 0 or pp >= planes or rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            continue
        t = state_at(pp, rr, cc, rows, cols)
        f = mant[t]
        if expo[t] != 0 or not math.isfinite(f):
            continue
        mant[t], expo[t] = normalise(f + gain * weight[k], 0)


def remove_source(
    mant: Any,
    expo: Any,
    planes: int,
    rows: int,
    cols: int,
    p: int,
    r: int,
    c: int,
    dplane: Any,
    drow: Any,
    dcol: Any,
    weight: Any,
    gain: float,
    attract: Any,
) -> None:
    """The inverse of `add_source`, for a state believed to be a repulsive source that is
    sensed free (a wall removed in a world that changes, docs/changing-worlds.md): its own
    potential becomes its attractive term plus the FIRAS term of every state within ``rho0``
    believed a source (``+inf``), as the full field would give it, unraised (a wall learned
    nothing); its term is taken off every state within ``rho0`` that is finite and below
    ``2^256``, which keep their raises. Plain scalar code, compiled into the water-flow kernel.

    Args:
        mant: as `add_source`.
        expo: as `add_source`.
        planes: as `add_source`.
        rows: as `add_source`.
        cols: as `add_source`.
        p: the state's plane.
        r: its row.
        c: its column.
        dplane: as `add_source`.
        drow: as `add_source`.
        dcol: as `add_source`.
        weight: as `add_source`.
        gain: as `add_source` (every source's gain).
        attract: ``(n,)`` float64, the attractive term (eq. 5) of every state.
    """
    s = state_at(p, r, c, rows, cols)
    total = attract[s]
    for k in range(len(weight)):
        pp = p + dplane[k]
        rr = r + drow[k]
        cc = c + dcol[k]
        if pp < 0 or pp >= planes or rr < 0 or rr >= rows or cc < 0 or cc >= cols:
            continue
        t = state_at(pp, rr, cc, rows, cols)
        f = mant[t]
        if not math.isfinite(f):  # a believed source: its term at s (the offsets are symmetric)
            total += gain * weight[k]
        elif expo[t] == 0:
            mant[t], expo[t] = normalise(f - gain * weight[k], 0)
    mant[s], expo[s] = normalise(total, 0)


def reveal(
    cells: Any,
    count: int,
    sources: Any,
    mant: Any,
    expo: Any,
    planes: int,
    rows: int,
    cols: int,
    dplane: Any,
    drow: Any,
    dcol: Any,
    weight: Any,
    gain: float,
    attract: Any,
) -> int:
    """The local update for cells that just became known: every repulsive source among their
    states (``sources``, the truth) not yet believed one (``+inf``) is added (`add_source`),
    and every state believed a source that the truth says is free (a removed wall, in a world
    that changes) is removed (`remove_source`). In a world that never changes a newly known
    state is never ``+inf`` (unknown cells are believed free), so only sources are added.
    Plain scalar code.

    Args:
        cells: flat cell indices (C order of ``(rows, cols)``), ``cells[:count]`` the new ones.
        count: how many.
        sources: ``(n,)`` bool, the true repulsive sources (reward < 0), by state.
        mant: as `add_source`.
        expo: as `add_source`.
        planes: as `add_source`.
        rows: as `add_source`.
        cols: as `add_source`.
        dplane: as `add_source`.
        drow: as `add_source`.
        dcol: as `add_source`.
        weight: as `add_source`.
        gain: as `add_source`.
        attract: as `remove_source`.

    Returns:
        How many of the cells hold a repulsive source (the new obstacle cells).
    """
    found = 0
    for j in range(count):
        _, r, c = cell_at(cells[j], rows, cols)
        hit = False
        for p in range(planes):
            s = state_at(p, r, c, rows, cols)
            if sources[s]:
                if mant[s] != math.inf:
                    add_source(mant, expo, planes, rows, cols, p, r, c, dplane, drow, dcol,
                               weight, gain)  # fmt: skip
                hit = True
            elif mant[s] == math.inf:
                remove_source(mant, expo, planes, rows, cols, p, r, c, dplane, drow, dcol,
                              weight, gain, attract)  # fmt: skip
        if hit:
            found += 1
    return found


_reveal = jit(reveal)


@dataclass(frozen=True, eq=False)
class Belief:
    """What the agent believes of ``world``: the known cells and its field, both updated in
    place by [`discover`][apf_robot.grid.belief.Belief.discover] and
    [`sense`][apf_robot.grid.belief.Belief.sense]. Make one with
    [`believe`][apf_robot.grid.belief.believe].

    Attributes:
        world: the true world.
        truth: its model (`apf_robot.maze.model.maze_model`).
        known: ``(rows, cols)`` bool, the known cells (updated in place).
        potentials: ``(n,)`` the believed field as overflow-free
            `apf_robot.method.potentials.Potentials` (updated in place: a
            planner that raises these arrays keeps its raises across discoveries).
        opaque: ``(rows, cols)`` bool, what blocks sight (`opaque_cells`).
        sources: ``(n,)`` bool, the true repulsive sources (reward < 0).
        offsets: the lattice offsets within ``rho0`` and their weights.
        gain: ``|obstacle reward|``, every source's gain.
        rho0: the field's ``rho0`` (cells).
        quadratic_radius: the field's ``d`` of eq. 5 (cells).
        attract: ``(n,)`` float64, the attractive term of every state (`attractive_field`).
    """

    world: World
    truth: TabularModel
    known: np.ndarray
    potentials: Potentials
    opaque: np.ndarray
    sources: np.ndarray
    offsets: Offsets
    gain: float
    rho0: float
    quadratic_radius: float
    attract: np.ndarray

    @property
    def field(self) -> np.ndarray:
        """The believed potentials as float64 ``(n,)`` (a copy;
        [`RangeError`][apf_robot.errors.RangeError] beyond float64)."""
        return self.potentials.to_float()

    def model(self) -> TabularModel:
        """The believed model now (`believed_model`)."""
        return believed_model(self.world, self.known)

    def discover(self, cells: np.ndarray) -> int:
        """Make ``cells`` known and update the field locally (the module docstring).

        Args:
            cells: flat cell indices ``(m,)`` (C order of ``(rows, cols)``); known ones are
                skipped, a repeated one counts once.

        Returns:
            The number of new obstacle cells (cells holding a repulsive source on some plane).

        Raises:
            ArgumentError: an index that is not a whole number below the number of cells.
        """
        new = self._cells(cells)
        new = new[~self.known.reshape(-1)[new]]
        self.known.reshape(-1)[new] = True
        return self._reveal(new, len(new))

    def _cells(self, cells: np.ndarray) -> np.ndarray:
        """``cells`` checked, as distinct int64 flat indices in increasing order."""
        flat = np.asarray(cells)
        size = self.known.size
        if flat.dtype.kind not in "iu" or (flat.size and (flat.min() < 0 or flat.max() >= size)):
            raise ArgumentError(
                f"cells: must be flat cell indices in [0, {size}) (row-major), got "
                f"{flat.dtype} {flat.ravel()[:5].tolist()}"
            )
        out: np.ndarray = np.unique(flat.ravel().astype(np.int64))
        return out

    def add_obstacles(self, cells: np.ndarray) -> int:
        """Make ``cells`` known as obstacles whatever the truth says: what a sensor that can
        be wrong reports (the robot's occupancy grid, a cell whose occupancy passed
        ``[knowledge] occupied_thresh``). Each becomes a repulsive source (the local update of
        the module docstring) on every plane, except that a door cell of the world is one on
        the keyless plane only (it opens with the key, as in the model). A state that is
        ``+inf`` already (a source, an obstacle) is left as it is, so a cell reported twice
        counts once.

        Args:
            cells: flat cell indices ``(m,)`` (row-major, as `discover`).

        Returns:
            The number of cells that held a state which became a source.

        Raises:
            ArgumentError: as `discover`.
        """
        new = self._cells(cells)
        space = self.truth.grid_space
        self.known.reshape(-1)[new] = True
        doors = self.world.door_mask.reshape(-1)
        sources = np.zeros(space.n, dtype=bool)
        mant = self.potentials.mantissa
        for p in range(space.planes):
            keyless = p == 0 or ~doors[new]
            states = space.index(*divmod(new, space.cols), p) if len(new) else new
            fresh = keyless & (mant[states] != math.inf)
            sources[states[fresh]] = True
        hits = np.zeros(len(new), dtype=bool)
        for p in range(space.planes):
            states = space.index(*divmod(new, space.cols), p) if len(new) else new
            hits |= sources[states]
        self._reveal_with(sources, new[hits], int(hits.sum()))
        return int(hits.sum())

    def sense(self, row: int, col: int, radius: int = 1) -> int:
        """Sense from cell ``(row, col)`` ([`apf_robot.grid.sensing.sense`][apf_robot.grid.
        sensing.sense]) and update the field for what was found.

        Returns:
            The number of new obstacle cells.
        """
        radius = int(P.check("knowledge", "sense_radius", radius))
        rows, cols = self.known.shape
        if not (0 <= row < rows and 0 <= col < cols):
            raise ArgumentError(f"({row}, {col}) is outside the {rows}x{cols} map")
        found = np.empty(sensing.found_size(radius, self.known.shape), dtype=np.int64)
        n = sensing.sense(self.opaque, self.known, row, col, radius, found)
        return self._reveal(found, n)

    def _reveal(self, cells: np.ndarray, count: int) -> int:
        return self._reveal_with(self.sources, cells, count)

    def _reveal_with(self, sources: np.ndarray, cells: np.ndarray, count: int) -> int:
        space = self.truth.grid_space
        o = self.offsets
        return int(
            _reveal(
                cells,
                count,
                sources,
                self.potentials.mantissa,
                self.potentials.exponent,
                space.planes,
                space.rows,
                space.cols,
                o.dplane,
                o.drow,
                o.dcol,
                o.weight,
                self.gain,
                self.attract,
            )  # fmt: skip
        )


def believe(world: World, known: np.ndarray | None = None) -> Belief:
    """The free-space belief of ``world``: the `border` known (or ``known``, copied), the
    field the full field of the believed model
    ([`apf_robot.method.field.potential`][apf_robot.method.field.potential], with the world's
    ``[field]`` parameters).

    Args:
        world: the true world.
        known: ``(rows, cols)`` bool, the cells known already (a field file's memory); the
            border by default.

    Returns:
        A [`Belief`][apf_robot.grid.belief.Belief].

    Raises:
        ArgumentError: ``world`` is not a `World`, or ``known`` is not a ``(rows, cols)``
            bool array.
    """
    if not isinstance(world, World):
        raise ArgumentError(
            f"world: must be a World (load_world('key_door') reads one), got {type(world).__name__}"
        )
    known = border(world.shape) if known is None else _check_known(world, known).copy()
    rho0 = float(world.param("field", "rho0"))
    d = float(world.param("field", "quadratic_radius"))
    truth = maze_model(world)
    u = believed_field(world, known)
    space = truth.grid_space
    return Belief(
        world,
        truth,
        known,
        Potentials.from_float(u),
        opaque_cells(world),
        truth.reward < 0,
        Offsets.of(space.planes, space.rows, space.cols, rho0),
        abs(float(world.param("rewards", "obstacle"))),
        rho0,
        d,
        attractive_field(world),
    )


@dataclass(frozen=True, eq=False)
class Unknown:
    """What a grid run in a world it does not know hands the water-flow kernel
    (`apf_robot.grid.kernels.waterflow_unknown_block`); make one with
    [`unknown_run`][apf_robot.grid.belief.unknown_run].

    Attributes:
        opaque: ``(rows, cols)`` bool, what blocks sight (`opaque_cells`).
        sources: ``(n,)`` bool, the true repulsive sources.
        known: ``(rows, cols)`` bool, the cells known at the start of every simulation.
        radius: ``[knowledge] sense_radius`` (cells).
        offsets: the lattice offsets within ``rho0`` and their weights.
        gain: ``|obstacle reward|``.
        attract: ``(n,)`` float64, the attractive term of every state (`attractive_field`).
    """

    opaque: np.ndarray
    sources: np.ndarray
    known: np.ndarray
    radius: int
    offsets: Offsets
    gain: float
    attract: np.ndarray


def unknown_run(world: World, truth: TabularModel, known: np.ndarray | None = None) -> Unknown:
    """The [`Unknown`][apf_robot.grid.belief.Unknown] of a run on ``world`` (its model
    ``truth``), from the `border` or from ``known`` (a field file's memory)."""
    known = border(world.shape) if known is None else _check_known(world, known).copy()
    space = truth.grid_space
    return Unknown(
        opaque_cells(world),
        np.ascontiguousarray(truth.reward < 0),
        known,
        int(world.param("knowledge", "sense_radius")),
        Offsets.of(space.planes, space.rows, space.cols, float(world.param("field", "rho0"))),
        abs(float(world.param("rewards", "obstacle"))),
        attractive_field(world),
    )


def is_unknown(world: World) -> bool:
    """Whether the agent does not know ``world``'s map: ``[knowledge] map = "unknown"``."""
    return bool(world.table("knowledge").map == "unknown")
