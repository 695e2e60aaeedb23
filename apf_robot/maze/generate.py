"""Generated mazes with a key and a door, from one numpy seed.

A perfect maze (one path between any two cells) is carved by a randomised depth-first
search on a lattice of rooms (the odd ``(row, col)`` cells); the cells between two rooms are
corridors. The start is the top-left room, the goal the bottom-right one. The door is a
corridor cell halfway along the start-goal path; the key goes in the dead end farthest from
the start among those reachable without passing the door, so fetching it is a real detour.
Then up to ``loops`` walls between two rooms are knocked out, never next to the door and
never where the opening would bypass it, so the maze has more than one way through on each
side while the door stays the only way from the start's side to the goal's.

The draws are exactly those of the original ``scripts/generate_maze.py`` (one
``rng.integers(k)`` per step of the search with ``k > 1`` open neighbours, in the order down,
up, right, left, then one shuffle of the candidate walls), so the same arguments give the
same maze: ``worlds/big_maze.toml`` is ``maze_text(31, 41, seed=7, loops=12)``. Where that
script walked the maze cell by cell, this one keeps the tree's depth from the search and
labels the two sides of the door once instead.
"""

from __future__ import annotations

import numpy as np

from apf_robot.maze.components import connected_components
from apf_robot.maze.world import DOOR, FREE, GOAL, KEY, START, WALL

MIN_SIZE = 5


def maze_cells(rows: int, cols: int, seed: int = 7, loops: int = 12) -> np.ndarray:
    """The maze as a ``(rows, cols)`` array of single-character strings (the map legend).

    ``rows`` and ``cols`` are whole numbers >= 5, ``loops`` >= 0 (``ValueError`` otherwise).
    """
    for name, v in (("rows", rows), ("cols", cols)):
        if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < MIN_SIZE:
            raise ValueError(f"{name} must be a whole number >= {MIN_SIZE}, got {v!r}")
    if isinstance(loops, bool) or not isinstance(loops, int | np.integer) or loops < 0:
        raise ValueError(f"loops must be a whole number >= 0, got {loops!r}")
    rng = np.random.default_rng(seed)
    free, depth = _carve(rows, cols, rng)
    start = (1, 1)
    goal = (rows - 2 - (rows % 2 == 0), cols - 2 - (cols % 2 == 0))

    # the door: a corridor cell (between two rooms) near the middle of the start-goal path
    path = _tree_path(depth, start, goal)
    mid = len(path) // 2
    door = next(p for p in path[mid:] if p[0] % 2 != p[1] % 2)
    closed = free.copy()
    closed[door] = False
    side = connected_components(closed)
    start_side = side == side[start]

    # the key: the start side's dead end (one open neighbour) farthest from the start; ties
    # go to the larger (row, col)
    nbrs = np.zeros(free.shape, dtype=np.int8)
    nbrs[1:] += free[:-1]
    nbrs[:-1] += free[1:]
    nbrs[:, 1:] += free[:, :-1]
    nbrs[:, :-1] += free[:, 1:]
    dead = free & start_side & (nbrs == 1)
    dead[start] = False
    if not dead.any():
        raise ValueError(f"a {rows}x{cols} maze has no dead end for the key; make it larger")
    r, c = np.nonzero(dead)
    best = np.lexsort((c, r, depth[r, c]))[-1]
    key = (int(r[best]), int(c[best]))

    cells = np.where(free, FREE, WALL).astype("<U1")
    _open_loops(cells, side, door, loops, rng)
    cells[start], cells[goal], cells[key], cells[door] = START, GOAL, KEY, DOOR
    return cells


def maze_text(rows: int, cols: int, seed: int = 7, loops: int = 12) -> str:
    """The maze of [`maze_cells`][apf_robot.maze.generate.maze_cells] as a map picture: one line per
    row, no final newline."""
    cells = maze_cells(rows, cols, seed, loops)
    return "\n".join(cells.view(f"<U{cells.shape[1]}").ravel())


def _carve(rows: int, cols: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A randomised depth-first search over the rooms: ``(free, depth)``, both
    ``(rows, cols)``; ``depth`` is each free cell's distance from the start along the tree
    (its only path)."""
    R, C = len(range(1, rows - 1, 2)), len(range(1, cols - 1, 2))
    W = C + 2  # rooms padded by a ring of sentinels marked seen: no bounds checks
    seen = bytearray(b"\x01" * ((R + 2) * W))
    for i in range(R):
        seen[(i + 1) * W + 1 : (i + 1) * W + 1 + C] = bytes(C)
    steps = (W, -W, 1, -1)  # down, up, right, left: the original script's order
    integers = rng.integers
    k0 = W + 1
    seen[k0] = 1
    stack = [k0]
    par = [-1] * len(seen)
    dep = [0] * len(seen)
    while stack:
        k = stack[-1]
        opts = [k + s for s in steps if not seen[k + s]]
        if not opts:
            stack.pop()
            continue
        # integers(1) draws nothing, so the single-option case can skip the call
        nk = opts[int(integers(len(opts)))] if len(opts) > 1 else opts[0]
        seen[nk] = 1
        par[nk] = k
        dep[nk] = dep[k] + 1
        stack.append(nk)
    parent, rdepth = np.array(par, dtype=np.int64), np.array(dep, dtype=np.int64)

    free = np.zeros((rows, cols), dtype=bool)
    depth = np.full((rows, cols), -1, dtype=np.int64)
    rooms = np.arange((R + 2) * W).reshape(R + 2, W)[1 : R + 1, 1 : C + 1].ravel()
    ri, ci = rooms // W - 1, rooms % W - 1
    free[2 * ri + 1, 2 * ci + 1] = True
    depth[2 * ri + 1, 2 * ci + 1] = 2 * rdepth[rooms]
    child = rooms[parent[rooms] >= 0]
    pk = parent[child]
    cr = (child // W - 1) + (pk // W - 1) + 1  # (2 i + 1 + 2 pi + 1) / 2
    cc = (child % W - 1) + (pk % W - 1) + 1
    free[cr, cc] = True
    depth[cr, cc] = 2 * rdepth[child] - 1
    return free, depth


def _tree_path(depth: np.ndarray, start, goal) -> list[tuple[int, int]]:
    """The cells from ``start`` to ``goal`` along the tree: from the goal, always step to
    the neighbour one closer to the start."""
    path = [goal]
    r, c = goal
    d = depth[goal]
    while (r, c) != start:
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            if depth[r + dr, c + dc] == d - 1:
                r, c, d = r + dr, c + dc, d - 1
                break
        path.append((int(r), int(c)))
    path.reverse()
    return path


def _open_loops(cells: np.ndarray, side: np.ndarray, door, loops: int, rng) -> None:
    """Knock out up to ``loops`` walls between two rooms, in a shuffled order, skipping any
    within 2 cells of the door and any that would join the door's two sides.

    Every free cell but the door lies on one side (``side`` holds its component label), and
    an opening only joins cells of one side, so the labels stay valid as walls open.
    """
    rows, cols = cells.shape
    inner = np.zeros(cells.shape, dtype=bool)
    inner[1:-1, 1:-1] = True
    rr, cc = np.indices(cells.shape)
    walls = np.argwhere(inner & (cells == WALL) & (rr % 2 != cc % 2))
    walls = walls[rng.permutation(len(walls))] if len(walls) else walls
    side = side.copy()
    side[door] = -1
    opened = 0
    for r, c in walls.tolist():
        if opened >= loops:
            break
        if abs(r - door[0]) + abs(c - door[1]) <= 2:
            continue
        labels = {
            int(side[r + dr, c + dc])
            for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if cells[r + dr, c + dc] == FREE and side[r + dr, c + dc] >= 0
        }
        if len(labels) > 1:  # would bypass the door
            continue
        cells[r, c] = FREE
        side[r, c] = labels.pop()
        opened += 1


def maze_world_text(
    rows: int, cols: int, seed: int = 7, loops: int = 12, name: str = "big_maze"
) -> str:
    """A world file (TOML) holding the maze of [`maze_cells`][apf_robot.maze.generate.maze_cells],
    with its name and a description; the file's parameters are the defaults."""
    picture = maze_text(rows, cols, seed, loops)
    return (
        f'name = "{name}"\n'
        f'description = "A generated {rows}x{cols} maze with a key and a door."\n'
        f'map = """\n{picture}\n"""\n'
    )


def maze_world(rows: int, cols: int, seed: int = 7, loops: int = 12, name: str = "big_maze"):
    """The generated maze as a validated [`World`][apf_robot.maze.world.World]."""
    from apf_robot.maze.world import parse_world

    return parse_world(maze_world_text(rows, cols, seed, loops, name), source=f"<{name}>")


def serpentine_text(length: int, runs: int, name: str | None = None) -> str:
    """The world file of a 1-cell-wide serpentine corridor of ``runs`` runs of ``length``
    cells, like ``worlds/serpentine.toml``: S at the top left, G at the far end of the last
    run, so the optimum is ``runs * length - 1 + runs - 1`` steps."""
    rows = [WALL * (length + 2)]
    for r in range(runs):
        line = [WALL] + [FREE] * length + [WALL]
        if r == 0:
            line[1] = START
        if r == runs - 1:
            line[length if r % 2 == 0 else 1] = GOAL
        rows.append("".join(line))
        if r < runs - 1:
            wall = [WALL] * (length + 2)
            wall[length if r % 2 == 0 else 1] = FREE
            rows.append("".join(wall))
    rows.append(WALL * (length + 2))
    head = f'name = "{name}"\n' if name else ""
    return head + 'map = """\n' + "\n".join(rows) + '\n"""\n'


def pillars_text(n: int, frac: float, seed: int = 1, name: str | None = None) -> str:
    """The world file of a keyed ``n`` x ``n`` room with a fraction ``frac`` of random
    pillars (the dense worlds of the field's benchmark); S, K and G are kept clear."""
    rng = np.random.default_rng(seed)
    c = np.where(rng.random((n, n)) < frac, WALL, FREE)
    c[0, :] = c[-1, :] = c[:, 0] = c[:, -1] = WALL
    for (r, q), ch in (((1, 1), START), ((n // 2, n // 2), KEY), ((n - 2, n - 2), GOAL)):
        c[r - 1 : r + 2, q - 1 : q + 2] = FREE
        c[r, q] = ch
    head = f'name = "{name}"\n' if name else ""
    return head + 'map = """\n' + "\n".join("".join(row) for row in c) + '\n"""\n'
