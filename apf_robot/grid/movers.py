"""Moving obstacles on the grid (issue 26, item 2; docs/changing-worlds.md#movers-on-the-grid).

A world's ``[[movers]]`` (`apf_robot.maze.movers`: discs going back and forth along paths in
metres) on the grid are **the cells they cover per step**:

- **Time.** Grid step ``k`` of a trial (``k`` decisions made in it, waits included) is the
  time ``k * dt_step`` since the trial began, with ``dt_step = [continuous] cell_size /
  [robot] max_speed`` (`step_seconds`): the time the robot needs to cross one cell at its
  top speed. So a grid agent and the robot meet the movers at about the same times per cell
  crossed (on ``key_door``, noise none, seed 0, the robot's first 3 trials took 2.20-2.25 s
  per cell change, 1-3 % less than ``dt_step``). Every trial starts with each mover at its
  path's first point, as on the robot.
- **Cells.** At step ``k`` a mover covers every cell its open disc meets at time
  ``k * dt_step``: the cell ``[row, col]`` spanning x ``col * cell_size`` to ``(col + 1) *
  cell_size`` and y ``row * cell_size`` to ``(row + 1) * cell_size`` (the robot's frame),
  within distance strictly below ``radius_m`` of the disc's centre (`cells_covered`; a disc
  that only touches a cell's edge does not cover it). Wall cells may be covered too; it
  changes nothing there. A mover is seen once a step, so one faster than ``[robot]
  max_speed`` (more than a cell per step) would jump over cells, the agent's among them:
  it is refused (`check_grid_movers`).
- **A wait.** The agent decides by eq. 8 on the world as it is, movers left out
  (`apf_robot.method.planner.decide_scaled`: the same call and the same draw as without
  movers). If the cell it chose is covered at this step, the move is not taken: the agent
  stays, a decision and a step of the trial that counts as a ``mover_waits`` event. The
  covered cells are obstacles of the current step only and **the field never learns from
  them**: a raise is eq. 8's, decided on the world's own neighbours (a local minimum of the
  world is raised, as always; a cell whose only way downhill is covered by a mover for a
  while is not). Were the covered cells blocked moves of the decision, a corridor cell
  whose next cell a mover crosses would be a local minimum for those steps and be raised,
  and that raise would outlive the mover: the water memory would keep, forever, a wall that
  was there for a few steps. Waiting is what the team's robots do for one another
  (`apf_robot.grid.team`, rule 2) for the same reason.
- **A contact.** After each step (the last one of a trial too), the agent's cell covered
  (by any mover) when its cell before that step was covered by none is a ``mover_contacts``
  event (one per contact, however long it lasts; a start cell covered at time 0 is one).
  The movers count together: two arriving at once are one contact, and one arriving while
  another still covers the agent (or the cell it leaves) is none. It only counts: the agent
  is not pushed, and stays or moves on as it decides.

A world with no movers never comes here (`apf_robot.runs.run_grid` runs it as before, bit for
bit). The kernel (`movers_block`) is plain scalar code, run by the engine in plain Python or
compiled by numba (`apf_robot.engine`), with the same decisions bit for bit (tested); it
keeps the trial's waits and contacts in the two counters an unknown world uses for its
discoveries (``st[8]``, ``st[9]``: a grid run with movers refuses an unknown map).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.budget import check_budget
from apf_robot.errors import WorldError
from apf_robot.grid.kernels import _after_step
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import OK, decide_scaled
from apf_robot.method.potentials import start_potentials
from apf_robot.method.space import cell_at

prange = range  # numba's prange in the compiled copy


def step_seconds(world: Any) -> float:
    """``dt_step`` (s), the time of one grid step against the movers: ``[continuous]
    cell_size / [robot] max_speed``, the robot's time to cross a cell at its top speed.

    Raises:
        WorldError: ``[robot] max_speed`` is 0 (the robot would never cross a cell).
    """
    speed = float(world.param("robot", "max_speed"))
    if speed <= 0.0:
        raise WorldError(
            f"{world.source}: [robot] max_speed is 0, and a grid run with [[movers]] times "
            "its steps by cell_size / max_speed; give max_speed > 0"
        )
    return float(world.param("continuous", "cell_size")) / speed


@dataclass(frozen=True)
class MoverArrays:
    """The movers as flat arrays for the kernel (m, m/s).

    Attributes:
        px: ``(points,)`` every path's x, mover after mover.
        py: ``(points,)`` their y.
        seg: ``(points,)`` the length of the segment from each point to the next of its path
            (0 at a path's last point).
        ptr: ``(movers + 1,)`` int64, mover ``m``'s points are ``ptr[m]:ptr[m + 1]``.
        total: ``(movers,)`` each path's length.
        speed: ``(movers,)`` each speed.
        radius: ``(movers,)`` each disc's radius.
    """

    px: np.ndarray
    py: np.ndarray
    seg: np.ndarray
    ptr: np.ndarray
    total: np.ndarray
    speed: np.ndarray
    radius: np.ndarray

    def args(self) -> tuple:
        """The arrays in the kernel's argument order."""
        return (self.px, self.py, self.seg, self.ptr, self.total, self.speed, self.radius)


def mover_arrays(movers: Any) -> MoverArrays:
    """`MoverArrays` of ``movers`` (`apf_robot.maze.movers.Mover`), lengths computed as
    `Mover.length_m` computes them (so positions are the robot's, bit for bit)."""
    px, py, seg, ptr = [], [], [], [0]
    for m in movers:
        pts = m.path
        for i, (x, y) in enumerate(pts):
            px.append(x)
            py.append(y)
            seg.append(math.dist(pts[i], pts[i + 1]) if i + 1 < len(pts) else 0.0)
        ptr.append(len(px))
    f = np.float64
    return MoverArrays(
        np.array(px, f),
        np.array(py, f),
        np.array(seg, f),
        np.array(ptr, np.int64),
        np.array([m.length_m for m in movers], f),
        np.array([m.speed_mps for m in movers], f),
        np.array([m.radius_m for m in movers], f),
    )


def position_at(px, py, seg, lo: int, hi: int, total: float, speed: float, t: float):
    """The centre ``(x, y)`` (m) of the mover with points ``lo:hi`` at ``t`` seconds into a
    trial: `apf_robot.maze.movers.Mover.position`'s arithmetic as plain scalar code (compiled
    into the kernel)."""
    s = np.fmod(speed * max(t, 0.0), 2.0 * total)  # math.fmod: numba has not got it
    if s > total:
        s = 2.0 * total - s
    for p in range(lo, hi - 1):
        length = seg[p]
        if s <= length and length > 0:
            f = s / length
            return px[p] + f * (px[p + 1] - px[p]), py[p] + f * (py[p + 1] - py[p])
        s -= length
    return px[hi - 1], py[hi - 1]


def disc_meets_cell(x: float, y: float, radius: float, row: int, col: int, cell: float) -> bool:
    """Whether the open disc of ``radius`` at ``(x, y)`` meets cell ``[row, col]`` (cells of
    ``cell`` metres): the square's distance from the centre is below the radius."""
    x0, x1 = col * cell, (col + 1) * cell
    y0, y1 = row * cell, (row + 1) * cell
    dx = x0 - x if x < x0 else (x - x1 if x > x1 else 0.0)
    dy = y0 - y if y < y0 else (y - y1 if y > y1 else 0.0)
    return dx * dx + dy * dy < radius * radius


def covered(row: int, col: int, t: float, cell: float, px, py, seg, ptr, total, speed, radius):
    """Whether some mover covers cell ``[row, col]`` at ``t`` seconds (scalar code)."""
    for m in range(len(total)):
        x, y = position_at(px, py, seg, ptr[m], ptr[m + 1], total[m], speed[m], t)
        if disc_meets_cell(x, y, radius[m], row, col, cell):
            return True
    return False


def cells_covered(
    movers: Any, k: int, dt_step: float, cell_size: float, shape: tuple[int, int]
) -> frozenset[tuple[int, int]]:
    """The cells the movers cover at grid step ``k`` of a trial: every ``[row, col]`` of a
    ``shape`` grid that some mover's disc meets at ``k * dt_step`` seconds.

    Args:
        movers: the world's movers (`apf_robot.maze.movers.Mover`), or their `MoverArrays`.
        k: the step (decisions made in the trial so far), >= 0.
        dt_step: seconds per step (`step_seconds`).
        cell_size: metres per cell.
        shape: ``(rows, cols)`` of the grid; cells outside it are left out.

    Returns:
        The covered cells as ``(row, col)``.
    """
    a = movers if isinstance(movers, MoverArrays) else mover_arrays(movers)
    t = k * dt_step
    rows, cols = shape
    out = set()
    for m in range(a.total.size):
        x, y = position_at(a.px, a.py, a.seg, a.ptr[m], a.ptr[m + 1], a.total[m], a.speed[m], t)
        r = float(a.radius[m])
        r0, r1 = math.floor((y - r) / cell_size), math.floor((y + r) / cell_size)
        c0, c1 = math.floor((x - r) / cell_size), math.floor((x + r) / cell_size)
        for row in range(max(0, r0), min(rows, r1 + 1)):  # the disc's bounding box
            for col in range(max(0, c0), min(cols, c1 + 1)):
                if disc_meets_cell(x, y, r, row, col, cell_size):
                    out.add((row, col))
    return frozenset(out)


def check_grid_movers(world: Any) -> None:
    """Refuse, in one line, what a grid run with movers does not model: an unknown map, an
    occupancy map, events with movers; a bad ``max_speed`` (`step_seconds`); a mover faster
    than ``[robot] max_speed``, which would move more than a cell per step and jump over the
    cells between (contacts and waits missed: a 1 m/s disc going up and down a one-cell
    corridor crossed the agent 5 times in the agent's 9 steps, and 1 contact was counted).

    Raises:
        WorldError: naming the file and the fix.
    """
    if not world.movers:
        return
    where = f"{world.source}: a grid run with [[movers]]"
    if world.param("knowledge", "map") != "known":
        raise WorldError(f'{where} takes a known map; use [knowledge] map = "known"')
    if world.occupancy is not None:
        raise WorldError(f"{where} takes a grid of cells, not an occupancy map, yet")
    if world.events:
        raise WorldError(f"{where} does not apply [[events]] too yet; remove one of the two")
    check_mover_speeds(world, where)


def check_mover_speeds(world: Any, where: str) -> None:
    """Refuse a bad ``max_speed`` (`step_seconds`) and a mover faster than ``[robot]
    max_speed``, which a grid that sees the movers once a step would let jump over cells
    (`check_grid_movers`; ``apf_robot/Maze-v0`` calls it too).

    Args:
        world: the world with its movers.
        where: the message's start, naming the file and what runs the movers.

    Raises:
        WorldError: naming the file and the fix.
    """
    dt = step_seconds(world)
    top = float(world.param("robot", "max_speed"))
    for m in world.movers:
        # seen once a step, a disc that moves more than a cell per step jumps over cells
        # (the agent's too): its waits and contacts would be silently too few
        if m.speed_mps > top:
            raise WorldError(
                f"{where}: mover {m.index} moves {m.speed_mps * dt:.3g} m per grid step "
                f"({dt:.3g} s = cell_size / max_speed), more than a cell "
                f"({world.param('continuous', 'cell_size'):g} m), and would jump over "
                f"cells; give it speed_mps at most [robot] max_speed ({top:g} m/s)"
            )


def movers_block(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, nrows, ncols, cell,
                 dt, px, py, seg, ptr, total, speed, radius, us, st, out, path,
                 vals):  # fmt: skip
    """The water-flow method among movers (the module's rules): the decision of
    `apf_robot.grid.kernels.waterflow_block`, then the move not taken into a covered cell
    (``st[8]`` counts the trial's waits) and the contacts after the step (``st[9]``)."""
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    k = 0
    while k < len(us) and st[1] < trials:
        t = count * dt
        _, r, c = cell_at(s, nrows, ncols)
        was = covered(r, c, t, cell, px, py, seg, ptr, total, speed, radius)
        if count == 0 and was:  # the start covered at time 0: a contact
            st[9] += 1
        nx, action, up, status = decide_scaled(
            nxt, blk, terminal, mant, expo, n_actions, s, us[k], v, vals
        )
        if status != OK:  # a fault: st[5] and st[6] say which, at which state
            st[5] = status
            st[6] = s
            break
        if blk[s * n_actions + action]:
            hits += 1
        if up:
            lifts += 1
        _, r2, c2 = cell_at(nx, nrows, ncols)
        if (r2 != r or c2 != c) and covered(r2, c2, t, cell, px, py, seg, ptr, total, speed,
                                            radius):  # fmt: skip
            nx = s  # the move is not taken: a wait
            r2, c2 = r, c
            st[8] += 1
        count += 1
        if not was and covered(r2, c2, count * dt, cell, px, py, seg, ptr, total, speed, radius):
            st[9] += 1
        if record:
            path[k] = nx
        k += 1
        s, count, hits, lifts = _after_step(st, out, terminal, limits, start, nx, count, hits,
                                            lifts)  # fmt: skip
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
    return k


def movers_many(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, nrows, ncols, cell,
                dt, px, py, seg, ptr, total, speed, radius, rows, us, st, out, path, used,
                scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = movers_block(
            nxt, blk, terminal, mant[i], expo[i], n_actions, start, limits, v, nrows, ncols,
            cell, dt, px, py, seg, ptr, total, speed, radius, us[j], st[i], out[i], path[j],
            scratch[j],
        )  # fmt: skip


def run_movers(
    world: Any,
    model: TabularModel,
    field: Any,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    seed: int,
    fill_speed: float,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    engine: E.Engine = "auto",
) -> Any:
    """``simulations`` water-flow simulations of ``trials`` trials among ``world``'s movers:
    `apf_robot.grid.runner.run_waterflow` with the module's rules, the same streams of
    ``seed`` (a mover that never covers a cell the agent chooses changes nothing).

    Returns:
        The `apf_robot.grid.runner.BatchResult`, with ``mover_waits`` and
        ``mover_contacts`` ``(simulations, trials)``.

    Raises:
        WorldError: what a grid run with movers does not model (`check_grid_movers`).
    """
    from apf_robot.grid.runner import BatchResult, Tables, run_kernel, step_limits

    check_grid_movers(world)
    check_budget(model.n_states, simulations, trials)
    space = model.grid_space
    pots = start_potentials(field, simulations, model.n_states)
    before: tuple = (
        np.ascontiguousarray(model.next_state).reshape(-1),
        np.ascontiguousarray(model.blocked).reshape(-1),
        model.ends, pots.mantissa, pots.exponent, model.n_actions, int(model.start),
        step_limits(trials, max_steps), float(fill_speed), space.rows, space.cols,
        float(world.param("continuous", "cell_size")), step_seconds(world),
        *mover_arrays(world.movers).args(),
    )  # fmt: skip
    extra: dict[str, np.ndarray] = {}
    steps, reached, collisions, raised, _, failed, paths, n, current = run_kernel(
        model,
        Tables("movers_many", before, scratch=model.n_actions, many=movers_many),
        simulations=simulations,
        limits=step_limits(trials, max_steps),
        rngs=seeding.streams(seed, simulations, seeding.PLANNER),
        record_paths=record_paths,
        progress=progress,
        engine=engine,
        what=world.name,
        extra=extra,
    )
    return BatchResult(
        steps, reached, collisions, raised, pots, paths, n, None, failed, current,
        mover_waits=extra["discovered"], mover_contacts=extra["obstacles_found"],
    )  # fmt: skip
