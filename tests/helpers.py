"""Small helpers shared by the tests."""

import os
import stat
import textwrap
from collections import deque
from pathlib import Path

import numpy as np

from apf_robot.maze.model import ACTION_DELTAS
from apf_robot.maze.world import parse_world


def world_from(picture: str, extra: str = ""):
    body = textwrap.dedent(picture).strip("\n")
    return parse_world(f'map = """\n{body}\n"""\n{textwrap.dedent(extra)}', source="test")


# the smallest valid world file (S beside G), for tests that need any world
OK = '''map = """
#####
#S.G#
#####
"""
'''


def listing(folder: Path) -> dict:
    """Every entry under ``folder`` with its kind, size and modification time: compared
    before and after a refused command, it shows nothing was written or touched."""
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(folder))] = (stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns)
    return out


def model_by_hand(world):
    """The maze model, one cell and action at a time, from the rules of
    :mod:`apf_robot.maze.model`'s docstring: lava is no obstacle, a move across a cut of
    an occupancy lattice is blocked (the door's cuts shut on the keyless plane)."""
    rows, cols = world.shape
    planes = 2 if world.has_key else 1
    n = planes * rows * cols
    lava = set(world.lava)
    occ = world.occupancy

    def index(r, c, p):
        return (p * rows + r) * cols + c

    def obstacle(r, c, p):
        wall = world.cells[r, c] == "#" and (r, c) not in lava
        return wall or ((r, c) in world.doors and p == 0)

    def cut(r, c, p, dr, dc):
        if occ is None:
            return False
        right, down = occ.cuts_open if p == planes - 1 and world.has_key else occ.cuts_closed
        if dc:
            return bool(right[r, min(c, c + dc)])
        return bool(down[min(r, r + dr), c])

    nxt = np.zeros((n, 4), dtype=np.int64)
    blocked = np.zeros((n, 4), dtype=bool)
    for p in range(planes):
        for r in range(rows):
            for c in range(cols):
                s = index(r, c, p)
                for a, (dr, dc) in enumerate(ACTION_DELTAS.tolist()):
                    tr, tc = r + dr, c + dc
                    tp = planes - 1 if world.key is not None and (tr, tc) == world.key else p
                    ok = 0 <= tr < rows and 0 <= tc < cols and not obstacle(r, c, p)
                    ok = ok and not obstacle(tr, tc, tp) and not cut(r, c, p, dr, dc)
                    nxt[s, a] = index(tr, tc, tp) if ok else s
                    blocked[s, a] = not ok
    return nxt, blocked


def bfs(cells: np.ndarray) -> int:
    """A breadth-first search written here, independent of the package: the fewest moves
    from S to G over (row, col, has_key): doors open only with the key, and
    in a world with a key the goal counts only with it."""
    start = tuple(np.argwhere(cells == "S")[0])
    keyed = bool((cells == "K").any())
    queue = deque([(start[0], start[1], 0, 0)])
    seen = {(start[0], start[1], 0)}
    while queue:
        r, c, k, d = queue.popleft()
        if cells[r, c] == "G" and (k or not keyed):
            return d
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if not (0 <= nr < cells.shape[0] and 0 <= nc < cells.shape[1]):
                continue
            ch = cells[nr, nc]
            if ch == "#" or (ch == "D" and not k):
                continue
            nk = 1 if ch == "K" else k
            if (nr, nc, nk) not in seen:
                seen.add((nr, nc, nk))
                queue.append((nr, nc, nk, d + 1))
    raise AssertionError("no path")


# two robots in a two-row room with a lidar (no range noise): robot 2 steps one cell and
# arrives within seconds, robot 1 drives on past it (test_team_lidar.py, test_team_recording.py)
TEAM_ROOM = """name = "room"
map = \"\"\"
###########
#S.......G#
#.........#
###########
\"\"\"

[[robots]]
start = [2, 3]
goal = [2, 4]

[lidar]
range_noise = 0.0
"""
