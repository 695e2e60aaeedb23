"""Million-cell worlds and the fast single-simulation path, against independent references.

References written here: cell-by-cell loops (map parsing, the model), a breadth-first search
(reachability, the optimum), the plain per-source sum (the field), the original maze script
(the generator), and the lockstep batch path (the single-simulation planner).
"""

import importlib.util
from collections import deque

import numpy as np
import pytest
import reference_grid
from helpers import model_by_hand, world_from

from apf_robot import engine
from apf_robot.errors import PotentialError
from apf_robot.grid import kernels, runner
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.components import connected_components
from apf_robot.maze.generate import maze_cells, maze_text, maze_world
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method import field as F
from apf_robot.method import model as M
from apf_robot.method.field import potential
from apf_robot.method.planner import WaterFlowPlanner

# ---------------------------------------------------------------- the original generator


def original_generate(rows, cols, seed, loops):
    """scripts/generate_maze.py as it was (commit 1d358b0), cell by cell: the reference."""
    from apf_robot.maze.components import reachable_cells

    rng = np.random.default_rng(seed)
    cells = np.full((rows, cols), "#", dtype="<U1")
    rooms = [(r, c) for r in range(1, rows - 1, 2) for c in range(1, cols - 1, 2)]
    seen, stack = {rooms[0]}, [rooms[0]]
    cells[rooms[0]] = "."
    while stack:
        r, c = stack[-1]
        options = [
            (r + dr, c + dc)
            for dr, dc in ((2, 0), (-2, 0), (0, 2), (0, -2))
            if 0 < r + dr < rows - 1 and 0 < c + dc < cols - 1 and (r + dr, c + dc) not in seen
        ]
        if not options:
            stack.pop()
            continue
        nr, nc = options[rng.integers(len(options))]
        cells[(r + nr) // 2, (c + nc) // 2] = "."
        cells[nr, nc] = "."
        seen.add((nr, nc))
        stack.append((nr, nc))
    start, goal = (1, 1), (rows - 2 - (rows % 2 == 0), cols - 2 - (cols % 2 == 0))
    free = cells == "."
    parent, queue = {start: None}, deque([start])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (r + dr, c + dc)
            if free[n] and n not in parent:
                parent[n] = (r, c)
                queue.append(n)
    path = [goal]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    path.reverse()
    door = next(p for p in path[len(path) // 2 :] if p[0] % 2 != p[1] % 2)
    closed = free.copy()
    closed[door] = False
    side = bfs_reach(closed, start)
    depth = {}
    for p in parent:
        d, q = 0, p
        while parent[q] is not None:
            q, d = parent[q], d + 1
        depth[p] = d
    dead_ends = [
        p
        for p in parent
        if side[p]
        and p != start
        and sum(free[p[0] + dr, p[1] + dc] for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1))) == 1
    ]
    key = max(dead_ends, key=lambda p: (depth[p], p))
    walls = [
        (r, c)
        for r in range(1, rows - 1)
        for c in range(1, cols - 1)
        if cells[r, c] == "#" and (r % 2) != (c % 2)
    ]
    rng.shuffle(walls)
    opened = 0
    for r, c in walls:
        if opened >= loops:
            break
        if abs(r - door[0]) + abs(c - door[1]) <= 2:
            continue
        trial = cells.copy()
        trial[r, c] = "."
        cut = trial == "."
        cut[door] = False
        if reachable_cells(cut, start)[goal]:
            continue
        cells = trial
        opened += 1
    cells[start], cells[goal], cells[key], cells[door] = "S", "G", "K", "D"
    return "\n".join("".join(row) for row in cells)


def bfs_reach(passable, origin):
    """Cells 4-connected to ``origin`` over ``passable``: a plain breadth-first search."""
    rows, cols = passable.shape
    seen = np.zeros(passable.shape, dtype=bool)
    seen[origin] = True
    queue = deque([origin])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if 0 <= nr < rows and 0 <= nc < cols and passable[nr, nc] and not seen[nr, nc]:
                seen[nr, nc] = True
                queue.append((nr, nc))
    return seen


@pytest.mark.parametrize(
    "rows, cols, seed, loops",
    [(31, 41, 7, 12), (21, 31, 0, 0), (30, 40, 1, 12), (15, 16, 2, 60), (61, 61, 3, 25)],
)
def test_generator_makes_the_original_scripts_maze(rows, cols, seed, loops):
    assert maze_text(rows, cols, seed, loops) == original_generate(rows, cols, seed, loops)


def test_generator_regenerates_the_bundled_big_maze():
    bundled = load_world("big_maze")
    assert np.array_equal(maze_cells(31, 41, seed=7, loops=12), bundled.cells)


def test_generated_maze_has_a_door_that_is_the_only_way():
    w = maze_world(101, 121, seed=5, loops=40)
    walls = w.walls
    no_door = ~walls & ~w.door_mask
    assert bfs_reach(no_door, w.start)[w.key]  # the key needs no door
    assert not bfs_reach(no_door, w.start)[w.goal]  # the goal does
    assert bfs_reach(~walls, w.key)[w.goal]
    assert w.start == (1, 1) and w.goal == (99, 119) and len(w.doors) == 1


@pytest.mark.parametrize("bad", [dict(rows=4), dict(cols=2.5), dict(loops=-1), dict(rows=True)])
def test_generator_refuses_bad_sizes(bad):
    kw = dict(rows=11, cols=11, seed=0, loops=0) | bad
    with pytest.raises(ValueError, match=next(iter(bad))):
        maze_cells(**kw)


# ------------------------------------------------------------ parsing and reachability


def test_map_parse_matches_a_cell_by_cell_reading():
    rng = np.random.default_rng(3)
    pic = rng.choice(list("#.#.."), size=(57, 83))
    pic[0, :] = pic[:, 82] = "."  # a corridor along the top and down the right: solvable
    pic[0, 0], pic[56, 82], pic[0, 40], pic[30, 30] = "S", "G", "K", "D"
    text = "\n".join("".join(r) for r in pic)
    w = world_from(text)
    by_hand = np.array([list(line) for line in text.split("\n")])
    assert w.cells.dtype == np.dtype("<U1")
    assert np.array_equal(w.cells, by_hand)
    assert (w.start, w.goal, w.key, w.doors) == ((0, 0), (56, 82), (0, 40), ((30, 30),))
    assert np.array_equal(w.walls, by_hand == "#")


def test_unknown_cell_and_ragged_row_positions():
    from apf_robot.errors import WorldError

    with pytest.raises(WorldError, match=r"map row 3, column 4: unknown cell 'x'"):
        world_from("#####\n#S.G#\n#..x#\n#####")
    with pytest.raises(WorldError, match="map row 4 has 6 cells but row 1 has 5"):
        world_from("#####\n#S.G#\n#...#\n######\n#####")


@pytest.mark.parametrize("density", [0.35, 0.55, 0.7, 1.0])
@pytest.mark.parametrize("shape", [(1, 40), (40, 1), (37, 53)])
def test_connected_components_match_breadth_first_search(density, shape):
    rng = np.random.default_rng(int(density * 100) + shape[0])
    passable = rng.random(shape) < density
    labels = connected_components(passable)
    assert np.array_equal(labels < 0, ~passable)
    for origin in map(tuple, np.argwhere(passable)[:: max(1, passable.sum() // 25)]):
        assert np.array_equal(labels == labels[origin], bfs_reach(passable, origin))


def test_connected_components_in_a_maze_and_when_nothing_is_passable():
    cells = maze_cells(201, 201, seed=1, loops=0)
    free = cells != "#"
    labels = connected_components(free)
    assert len(np.unique(labels[free])) == 1  # a perfect maze is one region
    assert (connected_components(np.zeros((3, 4), bool)) == -1).all()


# ----------------------------------------------------------------------------- the model


@pytest.mark.parametrize(
    "text",
    [
        "K.D.G\nS.D..",  # no border: moves off the map are blocked
        ".S.\n.#K\nDDD\nG..",  # the key on the edge
        "#######\n#S.K..#\n###D###\n#....G#\n#######",
        "SG",
    ],
)
def test_model_matches_a_cell_by_cell_build(text):
    w = world_from(text)
    m = maze_model(w)
    nxt, blocked = model_by_hand(w)
    assert np.array_equal(m.next_state, nxt) and np.array_equal(m.blocked, blocked)
    assert m.next_state.dtype == np.int32


def test_model_of_a_bundled_world_matches_a_cell_by_cell_build():
    w = load_world("key_door")
    m = maze_model(w)
    nxt, blocked = model_by_hand(w)
    assert np.array_equal(m.next_state, nxt) and np.array_equal(m.blocked, blocked)


# --------------------------------------------------------------------------- the optimum


def bfs_optimum(model):
    dist = {model.start: 0}
    queue = deque([model.start])
    while queue:
        s = queue.popleft()
        if model.terminal[s]:
            return dist[s]
        for a in range(model.n_actions):
            t = int(model.next_state[s, a])
            if not model.blocked[s, a] and t not in dist:
                dist[t] = dist[s] + 1
                queue.append(t)
    return None


@pytest.mark.parametrize("narrow", [0, 64, 10**9])
def test_shortest_path_matches_bfs(monkeypatch, narrow):
    monkeypatch.setattr(M, "NARROW", narrow)
    worlds = [load_world(n) for n in ("key_door", "u_trap", "open_room", "big_maze")]
    worlds.append(maze_world(61, 81, seed=2, loops=30))
    for w in worlds:
        m = maze_model(w)
        assert M.shortest_path_length(m) == bfs_optimum(m), w.name


@pytest.mark.parametrize("narrow", [0, 10**9])
def test_shortest_path_never_takes_a_blocked_action(monkeypatch, narrow):
    """A blocked action's table entry may point anywhere; the search must not follow it."""
    import dataclasses

    monkeypatch.setattr(M, "NARROW", narrow)
    m = maze_model(load_world("u_trap"))
    goal = int(np.flatnonzero(m.terminal)[0])
    nxt = np.where(m.blocked, goal, m.next_state)  # every blocked move "leads" to the goal
    cheat = dataclasses.replace(m, next_state=nxt)
    assert M.shortest_path_length(cheat) == bfs_optimum(m) > 1


def test_shortest_path_none_when_the_goal_is_cut_off():
    import dataclasses

    m = maze_model(load_world("u_trap"))
    cut = dataclasses.replace(m, blocked=np.ones_like(m.blocked))
    assert M.shortest_path_length(cut) is None


# ----------------------------------------------------------------------------- the field


def plain_sum_at(model, states, rho0):
    """Eqs. 5-7 at ``states``: every source summed over, for each state (the definition)."""
    att, rep = model.attractive_sources, model.repulsive_sources
    out = []
    for s in states:
        x = model.coords[s]
        d_att = np.sqrt(((model.coords[att] - x) ** 2).sum(axis=1))
        u = (0.5 * np.abs(model.reward[att]) * d_att**2).sum()
        rho = np.sqrt(((model.coords[rep] - x) ** 2).sum(axis=1))
        near = rho <= rho0
        if (rho == 0).any() or model.obstacle[s]:
            out.append(np.inf)
            continue
        u += (0.5 * np.abs(model.reward[rep][near]) * (1 / rho[near] - 1 / rho0) ** 2).sum()
        out.append(u)
    return np.array(out)


@pytest.mark.parametrize("rho0", [2.0, 3.0])
def test_field_of_a_200x200_keyed_maze_equals_the_plain_sum(rho0):
    w = maze_world(200, 200, seed=4, loops=50)
    m = maze_model(w)
    u = potential(m, rho0)
    rng = np.random.default_rng(0)
    free = np.flatnonzero(~m.obstacle)
    states = np.concatenate([rng.choice(free, 600, replace=False), [m.start], rng.choice(
        np.flatnonzero(m.obstacle), 50, replace=False)])  # fmt: skip
    ref = plain_sum_at(m, states, rho0)
    assert np.array_equal(np.isinf(u[states]), np.isinf(ref))
    fin = np.isfinite(ref)
    np.testing.assert_allclose(u[states][fin], ref[fin], rtol=1e-12, atol=0)


@pytest.mark.parametrize("world", ["key_door", "u_trap", "open_room", "big_maze", "maze"])
@pytest.mark.parametrize("rho0", [1.0, 2.5, 3.0, 4.2])
def test_shifted_adds_equal_the_scatter_to_the_last_bit(monkeypatch, world, rho0):
    w = maze_world(61, 73, seed=1) if world == "maze" else load_world(world)
    m = maze_model(w)
    rep = m.repulsive_sources
    args = (m.coords, m.coords[rep], np.abs(m.reward[rep]), rho0)
    with monkeypatch.context() as mp:
        mp.setattr(F, "_lattice_box", lambda coords: None)  # no box: the scatter
        scatter = F.repulsive_potential(*args)
    monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", 0.0)  # always shifted adds
    monkeypatch.setattr(F, "BLOCK_BYTES", 4096)  # many blocks, even on a small world
    shifted = F.repulsive_potential(*args)
    monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", 1.0)  # always the offset scatter
    monkeypatch.setattr(F, "SPREAD_BLOCK", 64)  # many blocks of sources
    spread = F.repulsive_potential(*args)
    assert np.array_equal(scatter, shifted) and np.array_equal(scatter, spread)


def test_shifted_adds_in_other_axis_orders(monkeypatch):
    """Coordinates whose state order is not (plane, row, col) still use the box, right."""
    rng = np.random.default_rng(2)
    grid = np.stack(np.meshgrid(np.arange(6), np.arange(9), np.arange(4), indexing="ij"), -1)
    coords = grid.reshape(-1, 3).astype(float)  # first coordinate slowest
    src = coords[np.sort(rng.choice(len(coords), 60, replace=False))]
    gains = rng.uniform(0.5, 3.0, 60)
    assert F._lattice_box(coords).order == (0, 1, 2)
    plain = F.repulsive_potential_direct(coords, src, gains, 2.3)
    for fraction in (0.0, 1.0):  # the shifted adds, the offset scatter
        monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", fraction)
        assert np.array_equal(F.repulsive_potential(coords, src, gains, 2.3), plain)


# ------------------------------------------------------- the single-simulation planner


def random_case(rng, n=12, a=4):
    nxt = rng.integers(0, n, (n, a))
    blocked = rng.random((n, a)) < 0.2
    terminal = rng.random(n) < 0.1
    # few distinct values, so ties (and exact zeros) are common; some infinities and NaNs
    field = rng.choice([0.0, 1.0, 2.0, 2.0 + 1e-13, 3.5, np.inf, -1.0], n)
    if rng.random() < 0.2:
        field[rng.integers(n)] = np.nan
    return nxt, blocked, terminal, field


def test_decide_one_makes_todays_float64_decisions_and_refuses_a_nan_neighbour():
    # WaterFlowPlanner on a float64 field, against the 70ae5e6 float64 batch rule
    # (tests/reference_grid.py), decision by decision: ties, zeros, infinities; a NaN
    # neighbour, where the old rule stayed put silently, is a PotentialError now
    rng = np.random.default_rng(11)
    nan_stops = 0
    for _ in range(400):
        nxt, blocked, terminal, field = random_case(rng)
        v = float(rng.choice([0.5, 2.0, 3.0]))
        p = WaterFlowPlanner(nxt, blocked, terminal, v)
        ref = reference_grid.WaterFlowPlanner(nxt, blocked, terminal, v)
        batch, one = field[None].copy(), field.copy()
        for _ in range(20):
            s = int(rng.integers(len(field)))
            u = float(rng.random())
            open_ = ~blocked[s]
            if np.isnan(one[nxt[s][open_]]).any():
                with pytest.raises(PotentialError, match=f"state {s}: a neighbour's potential"):
                    p.decide_one(one, s, u)
                nan_stops += 1
                continue
            with np.errstate(invalid="ignore"):  # inf - inf in the batch rule's where()
                d = ref.decide(batch, np.array([0]), np.array([s]), np.array([u]))
            got = p.decide_one(one, s, u)
            want = (
                int(d.next_state[0]),
                int(d.action[0]),
                bool(d.raised[0]),
                float(d.old_value[0]),
                float(d.new_value[0]),
            )
            assert got[:3] == want[:3]
            np.testing.assert_array_equal(got[3:], want[3:])  # NaN == NaN here
            np.testing.assert_array_equal(one, batch[0])
    assert nan_stops > 10


_REFERENCE: dict = {}


def run_both(world, seed, engine, **kw):
    """Today's (70ae5e6) float64 lockstep batch path's run (the reference, computed once
    per setting; tests/reference_grid.py) and the ``engine``'s."""
    m = maze_model(load_world(world))
    field = potential(m)
    kw = dict(simulations=1, trials=12, max_steps=3000, seed=seed, fill_speed=2.0) | kw
    key = (world, tuple(sorted(kw.items())))
    if key not in _REFERENCE:
        _REFERENCE[key] = reference_grid.run_waterflow(m, field, record_paths=True, **kw)
    b = run_waterflow(m, field, engine=engine, record_paths=True, **kw)
    return _REFERENCE[key], b


def assert_same_run(a, b):
    for name in ("steps", "reached", "collisions", "raised", "fields"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.decisions == b.decisions
    assert len(a.paths[0]) == len(b.paths[0])
    for pa, pb in zip(a.paths[0], b.paths[0], strict=True):
        assert np.array_equal(pa, pb)


HAVE_NUMBA = importlib.util.find_spec("numba") is not None
_NEEDS_NUMBA = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
MODES = ["python", pytest.param("numba", marks=_NEEDS_NUMBA)]


@pytest.mark.parametrize("engine", MODES)
@pytest.mark.parametrize("world", ["key_door", "u_trap", "big_maze"])
@pytest.mark.parametrize("seed", [0, 1, 5])
def test_single_simulation_makes_the_batch_paths_decisions(world, seed, engine):
    a, b = run_both(world, seed, engine)
    assert a.raised.sum() > 0  # long enough to fill some local minima
    assert_same_run(a, b)


@pytest.mark.parametrize("engine", MODES)
def test_single_simulation_with_other_fill_speeds_and_a_test_trial(engine):
    for v in (1.5, 3.0, 0.9):
        a, b = run_both(
            "key_door", 3, engine, fill_speed=v, trials=6, max_steps=1500, test_step_limit=100
        )
        assert_same_run(a, b)


def stuck_model():
    """Start walled in on every side: each decision is stuck and hits a wall."""
    from apf_robot.method.model import TabularModel

    n = 3
    nxt = np.array([[0, 0, 0, 0], [2, 1, 1, 1], [2, 2, 2, 2]])
    blocked = np.array([[True] * 4, [False, True, True, True], [True] * 4])
    return TabularModel(
        np.arange(n, dtype=float)[:, None], nxt, blocked, np.array([0.0, 0.0, 10.0]),
        np.zeros(n, bool), np.array([False, False, True]), 0, coord_names=("x",),
    )  # fmt: skip


@pytest.mark.parametrize("engine", MODES)
def test_a_stuck_agent_hits_a_wall_every_step(engine):
    m = stuck_model()
    kw = dict(simulations=1, trials=3, max_steps=7, seed=0, fill_speed=2.0)
    a = reference_grid.run_waterflow(m, potential(m), **kw)
    b = run_waterflow(m, potential(m), engine=engine, **kw)
    assert b.steps.tolist() == [[7, 7, 7]] and b.collisions.tolist() == [[7, 7, 7]]
    assert np.array_equal(a.collisions, b.collisions) and np.array_equal(a.steps, b.steps)


def test_switching_to_the_kernel_mid_run_changes_nothing(monkeypatch):
    if not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    monkeypatch.setattr(engine, "JIT_AFTER", 1000)
    monkeypatch.setattr(runner, "PY_BLOCK", 333)
    monkeypatch.setattr(runner, "JIT_BLOCK", 777)
    kernels.compiled("waterflow_many", False)  # loaded before the module's name is wrapped
    monkeypatch.setattr(engine, "numba_loaded", lambda: False)  # start in Python
    calls = []
    python_kernel = kernels.waterflow_many
    monkeypatch.setattr(kernels, "waterflow_many", lambda *a: calls.append(1) or python_kernel(*a))
    a, b = run_both("key_door", 2, "auto")
    assert_same_run(a, b)
    assert 0 < len(calls) < 20  # some rounds in Python, then the compiled kernel


def test_a_run_is_compiled_from_the_start_once_numba_is_imported(monkeypatch):
    if not HAVE_NUMBA:
        pytest.skip("numba is not installed")
    kernels.compiled("waterflow_many", True)  # numba is imported now
    assert engine.numba_loaded()

    def python_kernel(*args):
        raise AssertionError("the plain-Python kernel ran")

    monkeypatch.setattr(kernels, "waterflow_many", python_kernel)
    m = maze_model(load_world("u_trap"))
    res = run_waterflow(m, potential(m), simulations=3, trials=2, max_steps=400, seed=0)
    assert res.decisions > 0


def test_single_simulation_reports_progress_per_trial():
    m = maze_model(load_world("u_trap"))
    seen = []
    run_waterflow(
        m, potential(m), simulations=1, trials=7, max_steps=500, seed=0, fill_speed=2.0,
        progress=seen.append, engine="python",
    )  # fmt: skip
    assert sum(seen) == 7


def test_a_simulation_learns_the_same_alone_and_in_any_batch():
    # each simulation draws from its own stream and reads only its own row, so batch size
    # and the cores it runs on change nothing
    m = maze_model(load_world("u_trap"))
    kw = dict(trials=3, max_steps=400, seed=4, fill_speed=2.0, record_paths=True)
    batch = run_waterflow(m, potential(m), simulations=5, **kw)
    for i in (0, 3):
        alone = reference_grid.run_waterflow(m, potential(m), simulations=i + 1, **kw)
        assert np.array_equal(batch.steps[i], alone.steps[i])
        assert np.array_equal(batch.fields[i], alone.fields[i])


@pytest.mark.slow
def test_a_million_cell_keyed_world_loads_and_gets_its_field():
    """The bench world (scripts/bench_scale.py at 1000): it parses, models and gets a
    field whose infinities are exactly the obstacles (speed is the bench's business)."""
    world = parse_world(
        f'map = """\n{maze_text(1000, 1000, seed=7, loops=12)}\n"""\n', source="big"
    )
    m = maze_model(world)
    assert m.n_states == 2_000_000
    u = potential(m)
    assert np.array_equal(np.isinf(u), m.obstacle)


# ------------------------------------------------------------------ reading the TOML


TOML_CASES = [
    'map = """\nS.G\n"""\n',
    'name = "x"\n# a comment\nmap = """\n#####\n#S.G#\n#####\n"""\n[field]\nrho0 = 2.0\n',
    '# a """ in a comment comes first\nmap = """\nS.G\n"""\n',
    '[field]\nrho0 = 2.0\nmap = """\nS.G\n"""\n',  # map inside a table
    'map = """S.G\n"""\n',  # no newline after the quotes
    'map = """\nS.G"""\n',  # the picture's last line meets the quotes
    'map = """\nS.G\n""""\n',  # a quote inside the closing run
    'map = """\nS\\.G\n"""\n',  # an escape
    'map = """\nS\x01G\n"""\n',  # a control character
    'map = """\nS\tG\n"""\n',
    'map = """\r\nS.G\r\n#.#\r\n"""\r\n',  # CRLF
    "map = \"\"\"\nS.G\n\"\"\"\ndescription = '''\nlong\n'''\n",
    '   map   =   """\nS.G\n"""\n',
    'map = """\nS.G\n',  # unterminated
    'map = """\nS.G\n"""\n[field]\nrho0 = = 2\n',  # an error after the map: same position
    'map = """\nS.G\n""" x\n',  # junk after the closing quotes
    'map = """\nS.G""" x\n',  # junk after quotes that close the picture's last row
    'map = """\nS.G\n"""\nmap = "again"\n',
    'description = """\nmap = """\nS.G\n"""\n',
]


@pytest.mark.parametrize("text", TOML_CASES)
def test_toml_reading_is_tomllibs(text):
    import tomllib

    from apf_robot.maze.toml_cut import toml_loads

    try:
        want = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        with pytest.raises(tomllib.TOMLDecodeError) as got:
            toml_loads(text)
        assert str(got.value) == str(exc)
    else:
        assert toml_loads(text) == want


def test_toml_reading_of_the_bundled_and_a_big_world():
    import tomllib

    from apf_robot.maze.generate import maze_world_text
    from apf_robot.maze.toml_cut import _cut_map, toml_loads
    from apf_robot.maze.world import bundled_worlds

    texts = [p.read_text() for p in bundled_worlds().values()]
    texts.append(maze_world_text(301, 301, seed=3))
    for text in texts:
        assert _cut_map(text) is not None  # the fast way is taken
        assert toml_loads(text) == tomllib.loads(text)
