"""MiniGrid's own MDP as a [`TabularModel`][apf_robot.method.model.TabularModel]:
``from_minigrid(env, actions="minigrid")``.

**States** are MiniGrid's: the agent's cell and direction, what it carries, where every key and
ball lies, and every door's state (open, closed, locked). Only the states reachable from the
reset state are enumerated, breadth-first over MiniGrid's transition rules, which this module
writes out as data from the grid after ``reset`` (`step`; cross-checked against stepping a real
env in tests/test_minigrid_mdp.py). The env is never stepped here: a step renders an
observation, and a deep copy per state would cost far more than the whole enumeration.

**Actions** are MiniGrid's ``left``, ``right``, ``forward``, ``pickup`` and ``toggle``, and
``drop`` where the mission is a pickup (KeyCorridor: the agent must put the key down before it
can pick up the ball). Elsewhere ``drop`` is left out: a carried object takes no cell in
MiniGrid and blocks nothing, so dropping never shortens a way to a goal square or a door
(the test's breadth-first optimum uses every MiniGrid action, ``drop`` included). ``done`` does
nothing and is left out. An action that changes nothing (``forward`` into a wall, ``pickup``
facing nothing) is *blocked*, as a move into a wall is in a maze.

**Ends.** Entering a goal square, picking up KeyCorridor's ball, opening Unlock's door: one
*terminal* state (the episode is over; nothing about it matters more). Entering lava: a
*failure* state, one per lava cell (MiniGrid ends the episode with reward 0).

**Rewards.** MiniGrid pays ``1 - 0.9 * step_count / max_steps`` at success and 0 otherwise. The
sum is largest for the fewest actions, so MiniGrid's optimum is the model's shortest path; the
model gives the terminal state the goal reward (``[rewards] goal``, an attractive source of
gain 10, eq. 5) and each failure state the obstacle reward (``[rewards] obstacle``, -1, a
repulsive source, eq. 6): the same gains as the cell model, so one field formula serves both.
MiniGrid's truncation at ``max_steps`` is not a state (it would multiply the states by it);
trials keep the run's own step limit.

**The distance of the field** (eqs. 5, 6; `TabularModel.source_distance`). To the goal (the
terminal state, the one attractive source): the fewest MiniGrid actions from ``s`` to the
mission's end in the *relaxed MDP* (`relaxed_step`): MiniGrid's walls, lava and doors, turns
counted as steps and a closed door's ``toggle`` counted, but no keys or balls (bar the
mission's ball) and every locked door opened by a ``toggle`` without a key. So the field
knows the walls and the doors, not what the key is for: the water flow (eq. 8) learns the
detour to the key by raising the local minima in front of the locked door. Below one action
come tie-breaks, because eq. 8 raises only a strict minimum: two neighbours of one potential
(a turn on one cell, a door opened and closed again, a key dropped and picked up again)
would be walked back and forth for ever (measured without them: KeyCorridorS3R3, trials of
10,000 steps). They are, each far below the one before: ``1 / (doors + 2)`` for each door
not open and for empty hands (so opening a door and picking something up lower the
potential), ``1e-4`` times the straight-line distance from the agent's cell to the mission's
cell (the paper's Euclidean distance), and ``1e-7`` times the heading (the angle to that
cell, in half turns, plus an eighth of the direction's number). To a lava cell (a
repulsive source, eq. 6, within ``rho0`` actions): the fewest ``left``, ``right`` and
``forward`` actions onto it on the grid of walls (other lava closed)."""

from __future__ import annotations

import functools
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.errors import MinigridError
from apf_robot.method.model import TabularModel

# MiniGrid's action numbers (minigrid.core.actions.Actions)
ACTION_NUMBERS = {"left": 0, "right": 1, "forward": 2, "pickup": 3, "drop": 4, "toggle": 5}
# MiniGrid's DIR_TO_VEC: direction 0 is +x, 1 is +y, 2 is -x, 3 is -y
DIR_VEC = ((1, 0), (0, 1), (-1, 0), (0, -1))
OPEN, CLOSED, LOCKED = 0, 1, 2  # MiniGrid's door state encoding
CARRIED = -1  # an item's cell while the agent holds it
# The weight of the straight-line tie-break of the distance: below the door and carrying
# tie-break's step (1 / (doors + 2)) over any grid MiniGrid makes (diagonals < 100 cells)
EUCLID_WEIGHT = 1e-4
HEADING_WEIGHT = 1e-7  # below the straight-line step between any two cells
COORD_NAMES = ("row", "col", "dir", "carrying", "doors")
# Env classes whose step() adds to MiniGridEnv's: what their mission ends with
MISSIONS = {"KeyCorridorEnv": "pickup", "UnlockEnv": "unlock"}

# A state: (x, y, dir, item cells, door states); an item cell is y * width + x or CARRIED
State = tuple[int, int, int, tuple[int, ...], tuple[int, ...]]


@dataclass(frozen=True)
class Layout:
    """What does not change in a MiniGrid env after reset, and where its state starts.

    Attributes:
        name: the env id.
        width, height: MiniGrid's grid size (cells).
        wall: ``(height, width)`` bool, cells no action enters (walls).
        goal: ``(height, width)`` bool, goal squares.
        lava: ``(height, width)`` bool, lava cells.
        doors: each door's ``(x, y, color)``.
        items: each key's or ball's ``(kind, color)``.
        mission: ``"goal"`` (a goal square), ``"pickup"`` (KeyCorridor: pick up ``target``)
            or ``"unlock"`` (Unlock: open the door ``target``).
        target: the item (pickup) or door (unlock) index of the mission, else -1.
        actions: the model's action names, in its column order.
        start: the reset state.
        max_steps: MiniGrid's episode limit (its reward's denominator).
    """

    name: str
    width: int
    height: int
    wall: np.ndarray
    goal: np.ndarray
    lava: np.ndarray
    doors: tuple[tuple[int, int, str], ...]
    items: tuple[tuple[str, str], ...]
    mission: str
    target: int
    actions: tuple[str, ...]
    start: State
    max_steps: int

    @functools.cached_property
    def kinds(self) -> dict[int, str]:
        """``y * width + x`` -> ``"wall"``, ``"goal"`` or ``"lava"``: the cells `step` reads
        (a dict: numpy's scalar indexing would cost more than the rest of a step)."""
        out: dict[int, str] = {}
        for kind, mask in (("wall", self.wall), ("goal", self.goal), ("lava", self.lava)):
            for y, x in np.argwhere(mask).tolist():
                out[y * self.width + x] = kind
        return out

    @functools.cached_property
    def door_at(self) -> dict[int, int]:
        """``y * width + x`` -> the door's index."""
        return {y * self.width + x: i for i, (x, y, _) in enumerate(self.doors)}


# Outcomes of a step besides a next state (negative ints: cheap to tell from a state)
TERMINAL = -1  # the mission is done


def lava_end(cell: int) -> int:
    """The outcome of entering lava at ``cell`` (``y * width + x``)."""
    return -2 - cell


def lava_cell(end: int) -> int:
    """The cell of a lava outcome (`lava_end`'s inverse)."""
    return -2 - end


def read_layout(env: Any) -> Layout:
    """The [`Layout`][apf_robot.gym.minigrid_mdp.Layout] of a MiniGrid env at its reset state.

    Raises:
        MinigridError: (one line) not a MiniGrid env, not reset or already stepped, an env
            class whose ``step`` adds rules this module does not write out, an object other
            than walls, floor, goal squares, lava, doors, keys and balls, or no mission end.
    """
    from minigrid.minigrid_env import MiniGridEnv

    from apf_robot.gym.minigrid import FAMILIES, _env_name

    u = getattr(env, "unwrapped", env)
    name = _env_name(env)
    if not isinstance(u, MiniGridEnv):
        raise MinigridError(
            f"{name}: is not a MiniGrid environment; give a MiniGrid env such as "
            "gymnasium.make('MiniGrid-DoorKey-8x8-v0')"
        )
    if getattr(u, "grid", None) is None or getattr(u, "agent_pos", None) is None:
        raise MinigridError(f"{name}: the env has no grid yet; call env.reset(seed=...) first")
    if u.step_count != 0:
        raise MinigridError(f"{name}: the env has taken steps; call env.reset(seed=...) first")
    cls = type(u).__name__
    mission = MISSIONS.get(cls, "goal")
    if mission == "goal" and type(u).step is not MiniGridEnv.step:
        raise MinigridError(
            f"{name}: {cls} adds its own rules to MiniGrid's step, which actions='minigrid' "
            f"does not model; supported families: {', '.join(FAMILIES)}"
        )
    if u.carrying is not None:
        raise MinigridError(f"{name}: the agent carries an object at reset; not supported")
    w, h = int(u.width), int(u.height)
    wall = np.zeros((h, w), dtype=bool)
    goal = np.zeros((h, w), dtype=bool)
    lava = np.zeros((h, w), dtype=bool)
    doors: list[tuple[int, int, str]] = []
    door_states: list[int] = []
    items: list[tuple[str, str]] = []
    cells: list[int] = []
    target = -1
    obj = getattr(u, "obj", None) if mission == "pickup" else None
    door = getattr(u, "door", None) if mission == "unlock" else None
    for y in range(h):
        for x in range(w):
            o: Any = u.grid.get(x, y)
            if o is None or o.type == "floor":  # floor can be walked on, as an empty cell
                continue
            if o.type == "wall":
                wall[y, x] = True
            elif o.type == "goal":
                goal[y, x] = True
            elif o.type == "lava":
                lava[y, x] = True
            elif o.type == "door":
                if o is door:
                    target = len(doors)
                doors.append((x, y, o.color))
                door_states.append(OPEN if o.is_open else LOCKED if o.is_locked else CLOSED)
            elif o.type in ("key", "ball"):
                if o is obj:
                    target = len(items)
                items.append((o.type, o.color))
                cells.append(y * w + x)
            else:
                raise MinigridError(
                    f"{name}: a {o.type} at column {x}, row {y}; actions='minigrid' models "
                    "walls, floor, goal squares, lava, doors, keys and balls"
                )
    if mission != "goal" and target < 0:
        what = "ball to pick up" if mission == "pickup" else "door to open"
        raise MinigridError(f"{name}: no {what} found on the grid")
    if mission == "goal" and not goal.any():
        raise MinigridError(
            f"{name}: no goal square; actions='minigrid' needs a goal square, KeyCorridor's "
            "ball or Unlock's door"
        )
    ax, ay = (int(v) for v in u.agent_pos)
    if goal[ay, ax]:
        raise MinigridError(
            f"{name}: the agent starts on the goal (column {ax}, row {ay}); use a larger size"
        )
    names = ["left", "right", "forward", "pickup", "toggle"]
    if mission == "pickup":
        names.append("drop")
    start: State = (ax, ay, int(u.agent_dir), tuple(cells), tuple(door_states))
    return Layout(
        name, w, h, wall, goal, lava, tuple(doors), tuple(items), mission, target,
        tuple(names), start, int(u.max_steps),
    )  # fmt: skip


def step(lay: Layout, s: State, action: str) -> State | int:
    """MiniGrid's transition from state ``s`` (``MiniGridEnv.step`` and the missions'
    additions, written out): the next state, `TERMINAL` (the mission is done) or
    ``lava_end(cell)`` (the agent entered lava at ``cell = y * width + x``).

    An action that changes nothing returns ``s`` itself."""
    x, y, d, cells, doors = s
    if action == "left":
        return (x, y, (d - 1) % 4, cells, doors)
    if action == "right":
        return (x, y, (d + 1) % 4, cells, doors)
    dx, dy = DIR_VEC[d]
    fx, fy = x + dx, y + dy
    front = fy * lay.width + fx
    door = lay.door_at.get(front, -1)
    kind = lay.kinds.get(front)
    item = cells.index(front) if front in cells else -1
    carried = cells.index(CARRIED) if CARRIED in cells else -1
    if action == "forward":
        if kind == "wall" or item >= 0 or (door >= 0 and doors[door] != OPEN):
            return s
        if kind == "goal":
            return TERMINAL
        if kind == "lava":
            return lava_end(front)
        return (fx, fy, d, cells, doors)
    if action == "pickup":
        if item < 0 or carried >= 0:
            return s
        if lay.mission == "pickup" and item == lay.target:
            return TERMINAL
        return (x, y, d, cells[:item] + (CARRIED,) + cells[item + 1 :], doors)
    if action == "drop":
        # MiniGrid drops only onto a cell holding no object (goal squares and lava are objects)
        if carried < 0 or item >= 0 or door >= 0 or kind is not None:
            return s
        return (x, y, d, cells[:carried] + (front,) + cells[carried + 1 :], doors)
    if action == "toggle":
        if door < 0:
            return s  # keys and balls do nothing when toggled
        state = doors[door]
        if state == LOCKED:
            key = lay.items[carried] if carried >= 0 else None
            if key != ("key", lay.doors[door][2]):
                return s
            state = OPEN
        else:
            state = CLOSED if state == OPEN else OPEN
        if lay.mission == "unlock" and door == lay.target and state == OPEN:
            return TERMINAL
        return (x, y, d, cells, doors[:door] + (state,) + doors[door + 1 :])
    raise ValueError(f"not a MiniGrid action: {action!r}")  # internal: names come from Layout


@dataclass(frozen=True, eq=False)
class MinigridModel(TabularModel):
    """A [`TabularModel`][apf_robot.method.model.TabularModel] of MiniGrid's own MDP, with what a
    replay needs (see the module docstring).

    Attributes:
        layout: the env's [`Layout`][apf_robot.gym.minigrid_mdp.Layout].
        states: each state's MiniGrid state ``(x, y, dir, item cells, door states)``, or
            for an end the int `TERMINAL` or ``lava_end(cell)``.
    """

    layout: Layout | None = None
    states: tuple[Any, ...] = ()

    @property
    def minigrid_actions(self) -> tuple[int, ...]:
        """MiniGrid's action number of each of the model's actions (its columns)."""
        return tuple(ACTION_NUMBERS[a] for a in self.action_names)


def enumerate_states(lay: Layout, budget: int) -> tuple[list[State | int], np.ndarray]:
    """Breadth-first from the reset state over `step`: every reachable state (state 0 is the
    reset state; the ends, `TERMINAL` and `lava_end` outcomes, are states too), and the
    ``(n, A)`` table of next states (an end's row: itself).

    Raises:
        MinigridError: more than ``budget`` states.
    """
    index: dict[State | int, int] = {lay.start: 0}
    states: list[State | int] = [lay.start]
    nxt = [[0] * len(lay.actions)]
    actions = lay.actions
    head = 0
    while head < len(states):
        s = states[head]
        if type(s) is int:  # an end: no way on
            nxt[head] = [head] * len(actions)
            head += 1
            continue
        row = nxt[head]
        for j, a in enumerate(actions):
            t = step(lay, s, a)  # type: ignore[arg-type]
            i = index.get(t)
            if i is None:
                i = index[t] = len(states)
                states.append(t)
                nxt.append([0] * len(actions))
                if i >= budget:
                    raise MinigridError(
                        f"{lay.name}: MiniGrid's own MDP has more than {budget:,} reachable "
                        "states (params.MINIGRID_STATES); use actions='cells', or a smaller env"
                    )
            row[j] = i
        head += 1
    return states, np.array(nxt, dtype=np.int64)


def wall_distance(
    open_cells: np.ndarray, targets: Sequence[tuple[int, int, int]], start: int = 0
) -> np.ndarray:
    """The fewest MiniGrid actions (``left``, ``right``, ``forward``) from every pose to the
    nearest of ``targets`` on a grid where only ``open_cells`` can be entered.

    Args:
        open_cells: ``(height, width)`` bool, the cells a ``forward`` may enter.
        targets: ``(x, y, dir)`` poses; each counts as reached at distance ``start``.
        start: the distance at the targets (1 for a ``pickup`` or ``toggle`` still to come).

    Returns:
        ``(height, width, 4)`` float distances, in actions; a pose that cannot reach a
        target gets one more than the largest distance found (finite, as eq. 5 needs).
    """
    height, width = open_cells.shape
    dist = np.full((height, width, 4), -1, dtype=np.int64)
    queue: deque[tuple[int, int, int]] = deque()
    for x, y, d in targets:
        if dist[y, x, d] < 0:
            dist[y, x, d] = start
            queue.append((x, y, d))
    while queue:
        x, y, d = queue.popleft()
        here = dist[y, x, d] + 1
        dx, dy = DIR_VEC[d]
        # the poses one action before (x, y, d): a left from d + 1, a right from d - 1, a
        # forward from the cell behind (into this one, which must be open)
        before = [(x, y, (d + 1) % 4), (x, y, (d - 1) % 4)]
        if open_cells[y, x]:
            before.append((x - dx, y - dy, d))
        for px, py, pd in before:
            if 0 <= px < width and 0 <= py < height and dist[py, px, pd] < 0:
                dist[py, px, pd] = here
                queue.append((px, py, pd))
    out = dist.astype(float)
    out[dist < 0] = dist.max() + 1
    return out


def _targets(lay: Layout, cells: np.ndarray, facing: bool) -> list[tuple[int, int, int]]:
    """Poses on the cells ``cells`` (``(m, 2)`` x, y), or facing them from a neighbour."""
    out = []
    for x, y in cells.tolist():
        for d, (dx, dy) in enumerate(DIR_VEC):
            px, py = (x - dx, y - dy) if facing else (x, y)
            if 0 <= px < lay.width and 0 <= py < lay.height:
                out.append((px, py, d))
    return out


def _mission_cell(lay: Layout) -> tuple[int, int]:
    """``(x, y)`` of KeyCorridor's ball (it never moves: picking it up ends the episode) or
    of Unlock's door."""
    if lay.mission == "pickup":
        c = lay.start[3][lay.target]
        return c % lay.width, c // lay.width
    x, y, _ = lay.doors[lay.target]
    return x, y


# A state of the relaxed MDP: (x, y, dir, each door open)
Relaxed = tuple[int, int, int, tuple[bool, ...]]


def _relax(s: Any) -> Relaxed:
    """A state's relaxed state: its pose, and which doors are open."""
    x, y, d, _, doors = s
    return (x, y, d, tuple(v == OPEN for v in doors))


def relaxed_step(lay: Layout, s: Relaxed, action: str) -> Relaxed | int:
    """`step` in the relaxed MDP: no keys, no balls but the mission's, every locked door a
    closed one (``toggle`` opens it without a key). `TERMINAL` when the mission is done."""
    x, y, d, opened = s
    if action == "left":
        return (x, y, (d - 1) % 4, opened)
    if action == "right":
        return (x, y, (d + 1) % 4, opened)
    dx, dy = DIR_VEC[d]
    fx, fy = x + dx, y + dy
    front = fy * lay.width + fx
    door = lay.door_at.get(front, -1)
    kind = lay.kinds.get(front)
    mission = lay.mission != "goal" and (fx, fy) == _mission_cell(lay)
    if action == "forward":
        if kind in ("wall", "lava") or (door >= 0 and not opened[door]) or mission:
            return s
        return TERMINAL if kind == "goal" else (fx, fy, d, opened)
    if action == "pickup":
        return TERMINAL if mission and lay.mission == "pickup" else s
    if action == "toggle" and door >= 0:
        if lay.mission == "unlock" and door == lay.target and not opened[door]:
            return TERMINAL
        return (x, y, d, opened[:door] + (not opened[door],) + opened[door + 1 :])
    return s


def relaxed_distance(lay: Layout) -> dict[Relaxed, int]:
    """The fewest actions to the mission's end from every state of the relaxed MDP
    (`relaxed_step`) reachable from the reset state: breadth-first forward to find them,
    then backward from `TERMINAL`. A state that cannot end is left out."""
    x, y, d, _, doors = lay.start
    start: Relaxed = (x, y, d, tuple(v == OPEN for v in doors))
    seen = {start}
    before: dict[Relaxed | int, list[Relaxed]] = {}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for a in ("left", "right", "forward", "pickup", "toggle"):
            t = relaxed_step(lay, s, a)
            if t == s:
                continue
            before.setdefault(t, []).append(s)
            if type(t) is not int and t not in seen:
                seen.add(t)  # type: ignore[arg-type]
                queue.append(t)  # type: ignore[arg-type]
    dist: dict[Relaxed, int] = {}
    frontier: list[Relaxed | int] = [TERMINAL]
    depth = 0
    while frontier:
        depth += 1
        found = []
        for t in frontier:
            for s in before.get(t, ()):
                if s not in dist:
                    dist[s] = depth
                    found.append(s)
        frontier = found  # type: ignore[assignment]
    return dist


def from_minigrid_mdp(env: Any, budget: int | None = None) -> MinigridModel:
    """MiniGrid's own MDP of ``env`` at its reset state (see the module docstring).

    Args:
        env: a MiniGrid env (wrappers looked through), reset and not stepped.
        budget: the most states to enumerate; ``params.MINIGRID_STATES`` by default.

    Returns:
        The [`MinigridModel`][apf_robot.gym.minigrid_mdp.MinigridModel]: state 0 is the reset
        state, its distances (``source_distance``) MiniGrid actions in the free plane.

    Raises:
        MinigridError: (one line) see [`read_layout`][apf_robot.gym.minigrid_mdp.read_layout],
            or more reachable states than ``budget``.
    """
    lay = read_layout(env)
    states, nxt = enumerate_states(lay, P.MINIGRID_STATES if budget is None else budget)
    n = len(states)
    own = np.arange(n)[:, None]
    blocked = nxt == own
    terminal = np.array([k == TERMINAL for k in states])
    failure = np.array([type(k) is int and k <= lava_end(0) for k in states])
    rewards = P.Rewards()
    reward = np.where(terminal, rewards.goal, np.where(failure, rewards.obstacle, 0.0))
    # the grid of walls alone: doors, keys and balls taken away, lava closed but for the
    # source's own cell (see the module docstring)
    open_cells = ~(lay.wall | lay.lava)
    if lay.mission == "goal":
        goal_targets = _targets(lay, np.argwhere(lay.goal)[:, ::-1], facing=False)
    else:
        tx, ty = _mission_cell(lay)
        goal_targets = _targets(lay, np.array([[tx, ty]]), facing=True)
    to_goal = relaxed_distance(lay)
    far = max(to_goal.values()) + 1
    # each state's pose and coordinates; an end sits on its cell (the terminal state on the
    # first pose that completes the mission)
    coords = np.zeros((n, len(COORD_NAMES)))
    codes: dict[tuple[int, ...], int] = {}
    for i, k in enumerate(states):
        if type(k) is int:
            if k == TERMINAL:
                x, y, d = goal_targets[0]
            else:
                c = lava_cell(k)
                x, y, d = c % lay.width, c // lay.width, 0
            coords[i] = (y, x, d, 0, 0)
            continue
        x, y, d, cells, doors = k  # type: ignore[misc]
        code = codes.get(doors)
        if code is None:
            code = codes[doors] = sum(v * 3**j for j, v in enumerate(doors))
        coords[i] = (y, x, d, cells.index(CARRIED) + 1 if CARRIED in cells else 0, code)
    pose = coords[:, :3].astype(np.int64)  # row, col, dir
    # the tie-break: 1/(k + 2) per door not open and for empty hands, k doors, less than one
    # action in all (see the module docstring)
    tie = np.zeros(n)
    for i, k in enumerate(states):
        if type(k) is not int:
            _, _, _, cells, doors = k  # type: ignore[misc]
            tie[i] = sum(v != OPEN for v in doors) + (CARRIED not in cells)
    tie /= len(lay.doors) + 2
    sources = np.flatnonzero(reward != 0)
    rho = np.zeros((len(sources), n))
    for j, src in enumerate(sources):
        if terminal[src]:
            rho[j] = [far if type(k) is int else to_goal.get(_relax(k), far) for k in states]
            # a second tie-break, far below the first: the straight-line distance from the
            # agent's cell to the mission's (the paper's Euclidean one), so that two states
            # as many actions away rarely have one potential
            tx, ty = goal_targets[0][:2] if lay.mission == "goal" else _mission_cell(lay)
            rho[j] += EUCLID_WEIGHT * np.hypot(pose[:, 0] - ty, pose[:, 1] - tx)
            # and below it the heading: two directions on one cell are one turn apart, and
            # would otherwise often tie (eq. 8 raises only strict minima, so a tie of two
            # neighbours is walked back and forth for ever): the angle from the heading to
            # the mission's cell, then the direction's number
            vx, vy = np.array(DIR_VEC, dtype=float)[pose[:, 2]].T
            bearing = np.arctan2(ty - pose[:, 0], tx - pose[:, 1])
            angle = np.abs(np.angle(np.exp(1j * (bearing - np.arctan2(vy, vx)))))
            rho[j] += HEADING_WEIGHT * (angle / np.pi + pose[:, 2] / 8)
            rho[j] += tie
        else:
            c = lava_cell(int(states[src]))  # type: ignore[arg-type]
            x, y = c % lay.width, c // lay.width
            here = open_cells.copy()
            here[y, x] = True
            dist = wall_distance(here, _targets(lay, np.array([[x, y]]), facing=False))
            rho[j] = dist[pose[:, 0], pose[:, 1], pose[:, 2]]
        rho[j, src] = 0.0
    return MinigridModel(
        coords,
        nxt,
        blocked,
        reward.astype(float),
        np.zeros(n, dtype=bool),
        terminal,
        0,
        lay.actions,
        COORD_NAMES,
        None,
        lay.name,
        failure,
        source_distance=rho,
        layout=lay,
        states=tuple(states),
    )


def learned_actions(model: MinigridModel, states: Sequence[int]) -> list[int]:
    """MiniGrid's action numbers of a path of the model's states (a trial's recorded path):
    for each step the action that leads there. A repeated state (a decision that stayed,
    every neighbour ``+inf``) takes no action.

    Raises:
        ArgumentError: two consecutive states that no open action joins.
    """
    from apf_robot.errors import ArgumentError

    numbers = model.minigrid_actions
    out = []
    path = [int(s) for s in states]
    for s, t in zip(path[:-1], path[1:], strict=True):
        if s == t:
            continue
        hits = np.flatnonzero((model.next_state[s] == t) & ~model.blocked[s])
        if not hits.size:
            raise ArgumentError(f"the path goes from state {s} to {t}, which no action joins")
        out.append(numbers[int(hits[0])])
    return out


def check_same_env(model: MinigridModel, env: Any) -> None:
    """A [`MinigridError`][apf_robot.errors.MinigridError] unless ``env``, at its reset state,
    is the one ``model`` was read from (same grid, objects and agent)."""
    lay, here = model.layout, read_layout(env)
    assert lay is not None
    same = (
        lay.start == here.start
        and np.array_equal(lay.wall, here.wall)
        and np.array_equal(lay.goal, here.goal)
        and np.array_equal(lay.lava, here.lava)
        and (lay.doors, lay.items, lay.mission, lay.target)
        == (here.doors, here.items, here.mission, here.target)
    )
    if not same:
        raise MinigridError(
            f"{here.name}: not the env the model was read from (another layout or agent); "
            "reset a fresh env with the model's seed"
        )


@dataclass(frozen=True)
class MinigridLearning:
    """The method on MiniGrid's own MDP: what it cost in MiniGrid actions
    ([`minigrid_actions_to_optimum`][apf_robot.gym.minigrid_mdp.minigrid_actions_to_optimum]).

    Every decision of a trial is one MiniGrid action (the method never takes a blocked one),
    and every trial is an episode from the reset state.

    Attributes:
        env_id, seed: the env and the seed of its reset (and of the run).
        states: the model's states.
        optimal_actions: the breadth-first optimum over the model (fewest MiniGrid actions).
        trials: trials learned.
        first_optimal_trial: the first trial (1-based) that took ``optimal_actions``, or None.
        actions_to_first_optimal: MiniGrid actions of trials 1 to ``first_optimal_trial``,
            or None.
        settled_trial: the first trial from which every trial took ``optimal_actions``, or
            None.
        actions_to_settle: MiniGrid actions of trials 1 to ``settled_trial``, or None.
        learning_actions: MiniGrid actions of all the trials.
        replay: the last trial played in a fresh ``gymnasium.make(env_id)`` env reset with
            ``seed``.
    """

    env_id: str
    seed: int
    states: int
    optimal_actions: int | None
    trials: int
    first_optimal_trial: int | None
    actions_to_first_optimal: int | None
    settled_trial: int | None
    actions_to_settle: int | None
    learning_actions: int
    replay: Any


def minigrid_actions_to_optimum(
    env_id: str,
    seed: int,
    *,
    trials: int = 100,
    max_steps: int = P.TRIAL_STEPS,
    engine: str = "auto",
) -> MinigridLearning:
    """The method on ``from_minigrid(env, actions="minigrid")`` of ``env_id`` reset with
    ``seed``: ``trials`` trials of one simulation (run seed ``seed``), counted in MiniGrid
    actions, its last trial replayed in a fresh env.

    Args:
        env_id: a MiniGrid env id of a supported family.
        seed: the reset seed (the layout) and the run's seed.
        trials: trials to learn.
        max_steps: a trial's step limit (decisions, each one MiniGrid action).
        engine: the kernels' copy (`apf_robot.engine`).

    Returns:
        The [`MinigridLearning`][apf_robot.gym.minigrid_mdp.MinigridLearning].

    Raises:
        MinigridError: an id of an unsupported family, or a layout the model cannot express
            or above ``params.MINIGRID_STATES`` states.
        InputError: a bad count, seed or engine.
    """
    import gymnasium

    from apf_robot.gym.minigrid import check_env_id, minigrid_replay
    from apf_robot.outcomes import converged_trial
    from apf_robot.runs import run_grid

    check_env_id(env_id)
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    model = from_minigrid_mdp(env)
    run = run_grid(
        model, trials=trials, seed=seed, max_steps=max_steps, record_paths=True,
        engine=engine,  # type: ignore[arg-type]
    )  # fmt: skip
    steps = np.asarray(run.result.steps[0])
    reached = np.asarray(run.result.reached[0], dtype=bool)
    optimal = model.optimal_steps
    good = np.flatnonzero(reached & (steps == optimal))
    first = int(good[0]) + 1 if good.size else None
    settled = converged_trial(steps, reached, optimal)
    fresh = gymnasium.make(env_id)
    fresh.reset(seed=seed)
    return MinigridLearning(
        env_id,
        int(seed),
        model.n_states,
        optimal,
        trials,
        first,
        int(steps[:first].sum()) if first is not None else None,
        settled,
        int(steps[:settled].sum()) if settled is not None else None,
        int(steps.sum()),
        minigrid_replay(fresh, run),
    )


def replay_states(env: Any, model: MinigridModel, states: Sequence[int]) -> Any:
    """A path of the model's states played in ``env`` (at its reset state, the env the model
    was read from) as the MiniGrid actions that lead along it
    ([`learned_actions`][apf_robot.gym.minigrid_mdp.learned_actions]).

    Returns:
        The [`MinigridReplay`][apf_robot.gym.minigrid.MinigridReplay].
    """
    from apf_robot.gym.minigrid import play

    check_same_env(model, env)
    assert model.layout is not None
    lava = {(int(y), int(x)) for y, x in np.argwhere(model.layout.lava)}
    return play(env, learned_actions(model, states), lava)


# the learners of the MiniGrid-actions table: LRTA* (Manhattan) needs cells on a grid
ACTION_LEARNERS = ("waterflow", "q_learning")


def minigrid_actions_table(
    env_id: str,
    seeds: Sequence[int],
    *,
    trials: int = 100,
    max_steps: int = P.TRIAL_STEPS,
    engine: Any = "auto",
) -> dict[str, Any]:
    """``minigrid_table(..., actions="minigrid")``: for each seed, the method and Q-learning
    learn ``trials`` trials on MiniGrid's own MDP of ``env_id`` reset with that seed, and
    each one's last trial is played in a fresh env reset with the same seed.

    Rows as [`minigrid_table`][apf_robot.gym.minigrid.minigrid_table]'s, where a step is one
    MiniGrid action: ``learning_env_steps`` counts every action of every trial (a bump
    into a wall too, which Q-learning takes and the method never does), ``optimal_moves`` is
    the optimum in MiniGrid actions. A seed whose layout is above ``params.MINIGRID_STATES``
    states gives one row with ``refused`` (the message) and no learner.
    """
    import gymnasium

    from apf_robot.grid.baselines import run_q_learning
    from apf_robot.gym.minigrid import check_env_id
    from apf_robot.outcomes import converged_trial
    from apf_robot.runs import run_grid

    check_env_id(env_id)
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        env = gymnasium.make(env_id)
        env.reset(seed=seed)
        try:
            model = from_minigrid_mdp(env)
        except MinigridError as err:
            if "reachable states" not in str(err):
                raise
            rows.append({"env": env_id, "seed": int(seed), "refused": str(err)})
            continue
        optimal = model.optimal_steps
        common = dict(trials=trials, max_steps=max_steps, seed=seed, record_paths=True)
        results = {
            "waterflow": run_grid(model, engine=engine, **common).result,  # type: ignore[arg-type]
            "q_learning": run_q_learning(model, simulations=1, engine=engine, **common),  # type: ignore[arg-type]
        }
        for learner, res in results.items():
            assert res.paths is not None
            fresh = gymnasium.make(env_id)
            fresh.reset(seed=seed)
            rep = replay_states(fresh, model, np.asarray(res.paths[0][-1]).tolist())
            rows.append(
                {
                    "env": env_id,
                    "seed": int(seed),
                    "learner": learner,
                    "success": rep.success,
                    "reward": round(rep.reward, 4),
                    "env_steps": rep.env_steps,
                    "outcome": rep.outcome,
                    "trials_to_settle": converged_trial(res.steps[0], res.reached[0], optimal),
                    "learning_env_steps": int(np.asarray(res.steps[0]).sum()),
                    "failed_trials": int(res.failed[0].sum()) if res.failed is not None else 0,
                    "optimal_moves": optimal,
                    "states": model.n_states,
                }
            )
    return {
        "env": env_id, "seeds": [int(s) for s in seeds], "trials": trials, "rows": rows,
        "actions": "minigrid",
    }  # fmt: skip


def comparison_markdown(cells: Sequence[dict[str, Any]], minigrid: Sequence[dict[str, Any]]) -> str:
    """The method with cell moves beside the method with MiniGrid's actions, one row per env
    (medians over the seeds; a refused seed is left out and counted): the replay's MiniGrid
    actions, the optimum in MiniGrid actions, the seeds whose replay took it, the trial the
    method settled at, and the MiniGrid actions spent learning."""
    lines = [
        "| env | optimum (MiniGrid actions) | cells: replay actions | minigrid: replay actions "
        "| replays at the optimum, cells / minigrid | cells: settled at trial | minigrid: settled "
        "at trial | cells: actions learning | minigrid: actions learning |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def med(values: list[Any]) -> str:
        vals = [v for v in values if v is not None]
        return f"{np.median(vals):,.4g}" if vals else "n/a"

    by_env = {d["env"]: d for d in minigrid}
    for doc in cells:
        mg = by_env.get(doc["env"])
        if mg is None:
            continue
        c = [r for r in doc["rows"] if r["learner"] == "waterflow"]
        m = [r for r in mg["rows"] if r.get("learner") == "waterflow"]
        refused = sum("refused" in r for r in mg["rows"])
        if not m:
            lines.append(f"| {doc['env']} | refused: above the state budget on {refused} seeds |")
            continue
        best = {r["seed"]: r["optimal_moves"] for r in m}
        at_c = sum(r["env_steps"] == best[r["seed"]] for r in c if r["seed"] in best)
        at_m = sum(r["env_steps"] == r["optimal_moves"] for r in m)
        settled_c = [r["trials_to_settle"] for r in c]
        settled_m = [r["trials_to_settle"] for r in m]
        note = f" ({refused} seeds refused)" if refused else ""
        lines.append(
            f"| {doc['env']}{note} | {med(list(best.values()))} "
            f"| {med([r['env_steps'] for r in c])} | {med([r['env_steps'] for r in m])} "
            f"| {at_c}/{len(m)} / {at_m}/{len(m)} "
            f"| {med(settled_c)} ({sum(v is not None for v in settled_c)}/{len(c)}) "
            f"| {med(settled_m)} ({sum(v is not None for v in settled_m)}/{len(m)}) "
            f"| {med([r['learning_env_steps'] for r in c])} "
            f"| {med([r['learning_env_steps'] for r in m])} |"
        )
    return "\n".join(lines)
