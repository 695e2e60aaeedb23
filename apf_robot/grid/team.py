"""Several robots on the grid, in lockstep (issue 26, docs/teams.md).

Every step, each robot still on its way decides once, in priority order (the order of the
team: the map's own robot first, then the ``[[robots]]`` entries in file order):

1. **The method's decision.** Eq. 8 on the robot's own field
   ([`decide_scaled`][apf_robot.method.planner.decide_scaled], the same call and the same draw
   as a robot alone): a local minimum of the world is raised, as always. When no other robot
   is within ``rho0`` of the robot or of a neighbour, that decision is the move, bit for bit
   the lone robot's.
2. **The other robots as obstacles** (the method's own way). Near other robots, each open
   neighbour's value is its potential plus FIRAS (eq. 6) from every other robot within
   ``rho0`` (gain ``|obstacle reward|``, distances in cells), and ``+inf`` on a cell a robot
   holds. The robot moves to the lowest (the one tie rule, the same draw) if that is no
   higher than staying (its own potential plus the robots' repulsion there); else it waits.
   Robots never raise the field: a robot in the way is not a trap of the world, and a raise
   would outlive it.
3. **Reservation.** A cell holds one robot. Robots move one at a time within the step: a
   robot sees the cells the robots before it moved to and the cells the robots after it
   still hold, so no two robots share a cell and no two swap through each other (a swap
   needs the other's cell free while it is still held).
4. **Deadlock.** A robot that waits on a robot (the cell eq. 8 chose is held) for
   ``[team] patience`` steps while that robot waits too is in a deadlock with it. The one
   of the two with the lower priority yields: it walks (breadth-first, around the robots) to
   the nearest cell off the other's path (its greedy descent on its field, no raises) and
   holds there until its own path and the other's share no cell, then goes on. When it can
   reach no such cell (the passing bay lies behind the other), the other yields instead;
   when neither can, the deadlock is counted unresolved and both wait.

A robot that reaches its goal leaves the world (its trial ends there, as a lone robot's
does); the team's trial ends when every robot has reached its goal or at the step limit.
The key is the team's (`apf_robot.maze.team`): once a robot steps on it, every robot is on
the key plane.

Memory (``[team] memory``): ``private``, each robot raises its own copy of its field;
``shared``, robots with one goal raise one field (one raised-potential array per goal), so a
minimum one of them filled is filled for all. Robots with different goals have different
fields, and a raise in one means nothing in another: they share nothing.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.errors import InputError, PotentialError
from apf_robot.maze.model import maze_model
from apf_robot.maze.team import TeamRobot, team_of
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import OK, decide_scaled, stop_cause, tie_scan
from apf_robot.method.potentials import Potentials, value
from apf_robot.outcomes import REACHED, STEP_LIMIT


@dataclass
class TeamTrials:
    """A team's grid run: per robot and trial, and per trial for the team.

    Attributes:
        robots: the team, in priority order.
        steps: ``(robots, trials)`` int, lockstep steps until each robot reached its goal
            (the trial's steps when it did not).
        reached: ``(robots, trials)`` bool.
        raised: ``(robots, trials)`` int, the robot's eq. 8 raises.
        waits: ``(robots, trials)`` int, steps the robot waited on another.
        makespan: ``(trials,)`` int, steps until the last robot reached (the step limit
            when one did not).
        deadlocks: ``(trials,)`` int, deadlocks detected (each resolved by a yield or not),
            a standoff counted once however long it lasts.
        unresolved: ``(trials,)`` int, deadlocks neither robot could yield in (no yield
            ended them).
        robot_contacts: ``(trials,)`` int, moves into a cell another robot held at that
            moment: the reservation allows none (counted, not assumed).
        fields: the learned fields' mantissas, one per memory array (``memory[i]`` is robot
            ``i``'s), with their ``exponents`` (`apf_robot.method.potentials`).
        memory: robot index -> index into ``fields``.
        positions: with ``record=True``, per trial ``(steps + 1, robots, 3)`` int: each
            step's ``(row, col, on the map)``; a robot that reached its goal stays in its
            goal cell with 0 (it has left the world).
    """

    robots: tuple[TeamRobot, ...]
    steps: np.ndarray
    reached: np.ndarray
    raised: np.ndarray
    waits: np.ndarray
    makespan: np.ndarray
    deadlocks: np.ndarray
    unresolved: np.ndarray
    robot_contacts: np.ndarray
    fields: list[np.ndarray] = field(repr=False)
    exponents: list[np.ndarray] = field(repr=False)
    memory: list[int] = field(repr=False)
    positions: list[np.ndarray] = field(default_factory=list, repr=False)

    def potentials(self, i: int) -> Potentials:
        """Robot ``i``'s learned field (its memory array), ``(n_states,)``."""
        f = self.memory[i]
        return Potentials(self.fields[f].copy(), self.exponents[f].copy())

    def robot_trials(self, i: int) -> list[dict[str, Any]]:
        """Robot ``i``'s trial records (the grid run's fields: ``trial``, ``steps``,
        ``outcome``, ``collisions``, ``raised``; and ``waits``)."""
        return [
            {
                "trial": t + 1,
                "steps": int(self.steps[i, t]),
                "outcome": REACHED if self.reached[i, t] else STEP_LIMIT,
                "collisions": 0,  # eq. 8 never picks a blocked move while one is open
                "raised": int(self.raised[i, t]),
                "waits": int(self.waits[i, t]),
            }
            for t in range(self.steps.shape[1])
        ]

    def team_trials(self) -> list[dict[str, Any]]:
        """Per trial: ``all_reached``, ``makespan`` (steps), ``robot_contacts``,
        ``deadlocks``, ``unresolved_deadlocks``."""
        return [
            {
                "trial": t + 1,
                "all_reached": bool(self.reached[:, t].all()),
                "makespan": int(self.makespan[t]),
                "robot_contacts": int(self.robot_contacts[t]),
                "deadlocks": int(self.deadlocks[t]),
                "unresolved_deadlocks": int(self.unresolved[t]),
            }
            for t in range(self.makespan.size)
        ]

    def to_dict(self) -> dict[str, Any]:
        """The document's ``robots`` (``name``, ``start``, ``goal``, ``trials``) and ``team``."""
        return {
            "robots": [
                {
                    "name": r.name,
                    "start": list(r.start),
                    "goal": list(r.goal),
                    "trials": self.robot_trials(i),
                }
                for i, r in enumerate(self.robots)
            ],
            "team": self.team_trials(),
        }


@dataclass
class _Robot:
    """A robot's state within a run (mutable, the runner's own)."""

    cell: tuple[int, int]
    active: bool = True
    waited: int = 0  # consecutive steps waiting on a robot
    waits_on: int = -1  # the robot it waits on
    path: list[tuple[int, int]] = field(default_factory=list)  # a yield's walk
    yields_to: int = -1  # the robot it yields to, -1 when not yielding
    held: int = 0  # steps held off the other's path
    stuck_with: int = -1  # the robot of an unresolved deadlock it is still in, -1 when none


class _Team:
    """The team's tables: one model per robot (its own goal), the memory arrays."""

    def __init__(self, world: World, robots: tuple[TeamRobot, ...], memory: str):
        self.world = world
        self.robots = robots
        field_p = world.table("field")
        self.models: list[TabularModel] = []
        self.fields: list[np.ndarray] = []
        self.memory: list[int] = []
        by_goal: dict[tuple[int, int], int] = {}
        for r in robots:
            model = maze_model(replace(world, start=r.start, goal=r.goal, robots=()))
            self.models.append(model)
            if memory == "shared" and r.goal in by_goal:
                self.memory.append(by_goal[r.goal])
                continue
            u = potential(model, field_p.rho0, field_p.quadratic_radius)
            by_goal.setdefault(r.goal, len(self.fields))
            self.memory.append(len(self.fields))
            self.fields.append(np.ascontiguousarray(u, dtype=np.float64))
        m0 = self.models[0]
        self.space = m0.grid_space
        self.n_actions = m0.n_actions
        self.flat = [
            (
                np.ascontiguousarray(m.next_state).reshape(-1).data,
                np.ascontiguousarray(m.blocked).reshape(-1).data,
                np.ascontiguousarray(m.terminal).data,
            )
            for m in self.models
        ]
        self.expo = [np.zeros(f.size, dtype=np.int64) for f in self.fields]
        self.gain = abs(world.param("rewards", "obstacle"))
        self.rho0 = field_p.rho0
        self.walls = world.walls
        self.doors = world.door_mask

    def value(self, i: int, state: int) -> float:
        """Robot ``i``'s potential at ``state`` as a float64 (``+inf`` past float64)."""
        f = self.memory[i]
        e = int(self.expo[f][state])
        m = float(self.fields[f][state])
        if e == 0:  # the usual case: the mantissa is the value
            return m
        x = value(m, e)
        return x if isinstance(x, float) else math.copysign(math.inf, m)

    def state(self, i: int, cell: tuple[int, int], plane: int) -> int:
        return int(self.space.index(cell[0], cell[1], plane))

    def cell_of(self, state: int) -> tuple[int, int]:
        rest = state % (self.space.rows * self.space.cols)
        return (rest // self.space.cols, rest % self.space.cols)


def refuse_grid_team(world: World) -> None:
    """Refuse, in one line and before any work, a team world the grid team does not run:
    an unknown map, lava (`apf_robot.runs.refuse_for_mode` calls it before ``run`` opens
    an output).

    Raises:
        InputError: naming the file and the fix.
    """
    if world.param("knowledge", "map") != "known":
        raise InputError(
            f'{world.source}: [[robots]] with [knowledge] map = "unknown" is not supported; '
            "use a known map"
        )
    if world.lava:
        raise InputError(f"{world.source}: [[robots]] on a world with lava is not supported")


def run_team_grid(
    world: World,
    *,
    trials: int,
    max_steps: int,
    seed: int,
    fill_speed: float | None = None,
    progress: Any = None,
    record: bool = False,
    partial: list[Any] | None = None,
) -> TeamTrials:
    """Every robot of ``world`` (`apf_robot.maze.team.team_of`) for ``trials`` trials in
    lockstep (the module's rule), memory kept across trials.

    Args:
        world: a world with or without ``[[robots]]`` (without: one robot, the map's).
        trials: trials, >= 1.
        max_steps: lockstep steps per trial, >= 1.
        seed: the run's seed; robot ``i`` draws from the planner stream of simulation ``i``
            (`apf_robot.method.seeding`), so robot 1 draws what a lone robot draws.
        fill_speed: ``v`` of eq. 8 (the world's ``[planner] fill_speed`` when None).
        progress: called with 1 after each trial, or None.
        record: keep every trial's positions (`TeamTrials.positions`).
        partial: a list the `TeamTrials` is appended to before the first trial, so that a
            caller keeps the trials that finished when the run fails partway (a recording
            logs them: `apf_robot.files.team_recording.record_partial_team`), or None.

    Returns:
        The `TeamTrials`.

    Raises:
        InputError: a world the team runner does not take (an unknown map, lava); a count
            or seed out of its range (an `apf_robot.errors.ArgumentError`).
        PotentialError: a raised potential past float64.
    """
    P.count("trials", trials)  # an ArgumentError naming the keyword, before any work
    P.count("max_steps", max_steps)
    P.count("seed", seed)
    refuse_grid_team(world)
    v = float(world.param("planner", "fill_speed") if fill_speed is None else fill_speed)
    v = P.argument("planner", "fill_speed", v)
    robots = team_of(world)
    team = _Team(world, robots, str(world.param("team", "memory")))
    patience = int(world.param("team", "patience"))
    n = len(robots)
    gens = seeding.streams(seed, n, seeding.PLANNER)
    shape = (n, trials)
    out = TeamTrials(
        robots,
        np.zeros(shape, np.int64),
        np.zeros(shape, bool),
        np.zeros(shape, np.int64),
        np.zeros(shape, np.int64),
        np.zeros(trials, np.int64),
        np.zeros(trials, np.int64),
        np.zeros(trials, np.int64),
        np.zeros(trials, np.int64),
        team.fields,
        team.expo,
        team.memory,
    )
    if partial is not None:
        partial.append(out)
    for t in range(trials):
        _trial(team, out, t, max_steps, v, gens, patience, record)
        if progress is not None:
            progress(1)
    return out


def _trial(
    team: _Team, out: TeamTrials, t: int, max_steps: int, v: float, gens, patience: int, record
) -> None:
    bots = [_Robot(r.start) for r in team.robots]
    plane = 0
    vals = [0.0] * team.n_actions
    trace = [[(*b.cell, 1) for b in bots]] if record else None
    step = 0
    while step < max_steps and any(b.active for b in bots):
        step += 1
        held = {b.cell: j for j, b in enumerate(bots) if b.active}
        before = [(b.cell, b.active) for b in bots]
        for i, b in enumerate(bots):
            if not b.active:
                continue
            out.steps[i, t] = step
            if decide_one(team, bots, i, plane, held, out, t, gens[i], v, vals, patience):
                plane = _arrive(team, bots, i, plane, held, out, t)
        out.robot_contacts[t] += _contacts(before, bots)
        if trace is not None:
            trace.append([(*b.cell, int(b.active)) for b in bots])
    out.makespan[t] = step
    if trace is not None:
        out.positions.append(np.array(trace, dtype=np.int64))


def decide_one(
    team: _Team,
    bots: list[_Robot],
    i: int,
    plane: int,
    held: dict[tuple[int, int], int],
    out: TeamTrials,
    t: int,
    gen: np.random.Generator,
    v: float,
    vals: list[float],
    patience: int,
) -> bool:
    """One decision of robot ``i`` (rules 1-4 of the module docstring): a move reserved in
    ``held`` and made in ``bots`` (True), or a wait (False). The caller calls `_arrive`
    once the robot is in its new cell (at once on the grid; on the robot when it gets there).
    """
    b = bots[i]
    if b.yields_to >= 0:
        return _yield_step(team, bots, i, held, plane, out, t)
    f = team.memory[i]
    mant, expo = team.fields[f], team.expo[f]
    nxt, blk, terminal = team.flat[i]
    s = team.state(i, b.cell, plane)
    u = float(gen.random())
    nx, action, up, status = decide_scaled(
        nxt, blk, terminal, mant.data, expo.data, team.n_actions, s, u, v, vals
    )
    if status != OK:
        raise PotentialError(f"robot {team.robots[i].name}: {stop_cause(status)}")
    if up:
        out.raised[i, t] += 1
    want = team.cell_of(int(nx))
    target: tuple[int, int] | None = want
    if _near(team, bots, i, b.cell):
        target = _among_robots(team, bots, i, s, plane, u, held)
    if target is None or target in held and held[target] != i:
        # wait: on the robot holding the cell eq. 8 chose, if one does
        out.waits[i, t] += 1
        j = held.get(want, -1)
        b.waits_on = j if j != i else -1
        b.waited += 1
        if b.waits_on >= 0 and b.waited >= patience and bots[b.waits_on].waited >= 1:
            _deadlock(team, bots, i, b.waits_on, plane, held, out, t)
        return False
    b.waited, b.waits_on, b.stuck_with = 0, -1, -1  # a move ends any standoff it was in
    _move(bots, i, target, held)
    return True


def _arrive(team: _Team, bots: list[_Robot], i: int, plane: int, held: dict, out, t: int) -> int:
    """After robot ``i`` moved: the key opens the door for all (the plane returned); on its
    goal with the door's plane reached, the robot leaves the world."""
    key, planes, cell = team.world.key, team.space.planes, bots[i].cell
    if key is not None and cell == key:
        plane = planes - 1
    if cell == team.robots[i].goal and plane == planes - 1:
        bots[i].active = False
        out.reached[i, t] = True
        del held[cell]
    return plane


def _contacts(before: list[tuple[tuple[int, int], bool]], bots: list[_Robot]) -> int:
    """Robot-robot contacts of one step, counted from the positions alone: two robots in one
    cell after it, or two that swapped cells in it (passed through each other)."""
    n = 0
    for i, b in enumerate(bots):
        for j in range(i + 1, len(bots)):
            c = bots[j]
            if b.active and c.active and b.cell == c.cell:
                n += 1
            elif before[i][1] and before[j][1] and (b.cell, c.cell) == (before[j][0], before[i][0]):
                n += 1 if b.cell != c.cell else 0
    return n


def _move(bots: list[_Robot], i: int, target: tuple[int, int], held: dict) -> None:
    del held[bots[i].cell]
    held[target] = i
    bots[i].cell = target


def _near(team: _Team, bots: list[_Robot], i: int, cell: tuple[int, int]) -> bool:
    """Another robot within ``rho0 + 1`` of ``cell``: it may hold or repel a neighbour."""
    reach = team.rho0 + 1
    for j, b in enumerate(bots):
        if j != i and b.active:
            if math.hypot(b.cell[0] - cell[0], b.cell[1] - cell[1]) <= reach:
                return True
    return False


def _repulsion(team: _Team, bots: list[_Robot], i: int, cell: tuple[int, int]) -> float:
    """FIRAS (eq. 6) at ``cell`` from every other robot within ``rho0``; ``+inf`` on one."""
    total = 0.0
    for j, b in enumerate(bots):
        if j == i or not b.active:
            continue
        rho = math.hypot(b.cell[0] - cell[0], b.cell[1] - cell[1])
        if rho == 0:
            return math.inf
        if rho <= team.rho0:
            total += 0.5 * team.gain * (1.0 / rho - 1.0 / team.rho0) ** 2
    return total


def _among_robots(
    team: _Team, bots: list[_Robot], i: int, s: int, plane: int, u: float, held: dict
) -> tuple[int, int] | None:
    """The cell robot ``i`` moves to among other robots (rule 2), or None: it waits."""
    nxt, blk, _ = team.flat[i]
    a_n = team.n_actions
    totals = [math.inf] * a_n
    cells: list[tuple[int, int]] = [bots[i].cell] * a_n
    for a in range(a_n):
        if blk[s * a_n + a]:
            continue
        nb = int(nxt[s * a_n + a])
        c = team.cell_of(nb)
        cells[a] = c
        if c in held and held[c] != i:
            continue
        totals[a] = team.value(i, nb) + _repulsion(team, bots, i, c)
    m = min(totals)
    if not math.isfinite(m):
        return None
    stay = team.value(i, s) + _repulsion(team, bots, i, bots[i].cell)
    if m > stay:
        return None
    return cells[tie_scan(totals, 0, a_n, m, u)]


def _free(team: _Team, cell: tuple[int, int], plane: int) -> bool:
    r, c = cell
    rows, cols = team.walls.shape
    if not (0 <= r < rows and 0 <= c < cols) or team.walls[r, c]:
        return False
    return not (team.doors[r, c] and plane == 0)


def greedy_path(team: _Team, i: int, cell: tuple[int, int], plane: int) -> list[tuple[int, int]]:
    """Robot ``i``'s path from ``cell`` by steepest descent on its field (no raises, ties
    to the first action): to its goal, a local minimum, or a cell seen before."""
    nxt, blk, terminal = team.flat[i]
    a_n = team.n_actions
    s = team.state(i, cell, plane)
    path = [cell]
    seen = {s}
    while not terminal[s]:
        best, nb = team.value(i, s), -1
        for a in range(a_n):
            if not blk[s * a_n + a]:
                x = int(nxt[s * a_n + a])
                if team.value(i, x) < best:
                    best, nb = team.value(i, x), x
        if nb < 0 or nb in seen:
            break
        seen.add(nb)
        s = nb
        path.append(team.cell_of(s))
    return path


def _deadlock(team, bots, i: int, j: int, plane: int, held: dict, out: TeamTrials, t: int):
    """Robots ``i`` and ``j`` wait on each other (rule 4): the lower priority (the higher
    index) yields if it can, else the other; else the deadlock is unresolved.

    A standoff is one deadlock however often it is tried again: an unresolved one is
    re-tried every ``patience`` waits (a bay may have cleared) but counted once, until one
    of the two moves; a yield found on a later try resolves it (``unresolved`` counts the
    standoffs no yield ended)."""
    again = bots[i].stuck_with == j and bots[j].stuck_with == i
    if not again:
        out.deadlocks[t] += 1
    low, high = max(i, j), min(i, j)
    for y, p in ((low, high), (high, low)):
        walk = _bay(team, bots, y, p, plane, held)
        if walk is not None:
            bots[y].path, bots[y].yields_to, bots[y].held = walk, p, 0
            bots[i].waited = bots[j].waited = 0
            bots[i].stuck_with = bots[j].stuck_with = -1
            if again:
                out.unresolved[t] -= 1  # counted when first tried; a yield ended it
            return
    if not again:
        out.unresolved[t] += 1
    bots[i].waited = bots[j].waited = 0
    bots[i].stuck_with, bots[j].stuck_with = j, i


def _bay(team, bots, y: int, p: int, plane: int, held: dict) -> list[tuple[int, int]] | None:
    """The breadth-first walk of robot ``y`` around the robots to the nearest cell off
    robot ``p``'s path, or None."""
    on_path = set(greedy_path(team, p, bots[p].cell, plane))
    start = bots[y].cell
    prev: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        c = queue.popleft()
        if c not in on_path:
            walk = []
            while (back := prev[c]) is not None:
                walk.append(c)
                c = back
            return walk[::-1]
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nc = (c[0] + dr, c[1] + dc)
            if nc in prev or not _free(team, nc, plane):
                continue
            if nc in held and held[nc] != y:
                continue
            prev[nc] = c
            queue.append(nc)
    return None


def _yield_step(team, bots, i: int, held: dict, plane: int, out: TeamTrials, t: int) -> bool:
    """One step of a yielding robot: along its walk, then held until its path and the
    other's share no cell (or the other has left). True when it moved."""
    b = bots[i]
    if b.path:
        nc = b.path[0]
        if nc in held and held[nc] != i:
            out.waits[i, t] += 1
            return False
        _move(bots, i, nc, held)
        b.path.pop(0)
        return True
    p = b.yields_to
    limit = team.walls.size  # a hold longer than the map has cells is not waiting for a pass
    if bots[p].active and b.held < limit:
        mine = set(greedy_path(team, i, b.cell, plane))
        theirs = set(greedy_path(team, p, bots[p].cell, plane))
        if mine & theirs:
            b.held += 1
            out.waits[i, t] += 1
            return False
    b.yields_to, b.held = -1, 0
    out.waits[i, t] += 1
    return False


def team_run(
    world: World,
    model: TabularModel,
    *,
    trials: int,
    simulations: int,
    seed: int,
    max_steps: int,
    given: dict[str, Any],
    progress: Any = None,
    record: bool = False,
    partial: list[Any] | None = None,
) -> tuple[Any, TeamTrials]:
    """A team's run as `apf_robot.runs.run_grid` returns it: the map's own robot's
    batch (its trials are the document's ``trials``) and the `TeamTrials`.

    Args:
        world: the world, overrides applied, with ``[[robots]]``.
        model: the map's own robot's model.
        trials: trials.
        simulations: must be 1 (a team is one simulation).
        seed: the run's seed.
        max_steps: lockstep steps per trial.
        given: the run's other arguments that a team does not take, by name, when given
            (a field, an observer, recorded paths, known cells).
        progress: called with 1 after each trial, or None.
        record: keep every trial's positions (`TeamTrials.positions`, for a recording).
        partial: as `run_team_grid`'s.

    Raises:
        InputError: ``simulations`` above 1, or an argument a team run does not take.
    """
    from apf_robot.grid.runner import BatchResult

    if simulations != 1:
        raise InputError(
            f"{world.source}: a world with [[robots]] runs one simulation (a team), "
            f"got simulations={simulations}; run simulations=1"
        )
    for name, value_ in given.items():
        if value_:
            raise InputError(
                f"{world.source}: a world with [[robots]] does not take {name} yet; leave it out"
            )
    team = run_team_grid(
        world, trials=trials, max_steps=max_steps, seed=seed, progress=progress, record=record,
        partial=partial,
    )  # fmt: skip
    pots = team.potentials(0)
    result = BatchResult(
        team.steps[:1].copy(),
        team.reached[:1].copy(),
        np.zeros((1, trials), np.int64),
        team.raised[:1].copy(),
        Potentials(pots.mantissa[None], pots.exponent[None]),
        None,
        int(team.steps.sum()),
    )
    return result, team
