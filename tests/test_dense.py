"""Loading, modelling and the field of dense worlds (issue 18 item 5), against independent
references: the plain per-source sums of eqs. 5-7, a cell-by-cell build of the model, a
breadth-first search for reachability, and a budget checked before the map is parsed.

The worlds are generated: keyed mazes (a door), keyed rooms with random pillars at several
densities, a world without a key, a world with lava, and the bundled occupancy map (cuts).
"""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import pytest
from helpers import model_by_hand, world_from

from apf_robot.errors import WorldError
from apf_robot.maze import components
from apf_robot.maze.generate import maze_world, pillars_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method import field as F
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel


def pillars(n: int, frac: float, seed: int = 3):
    return parse_world(pillars_text(n, frac, seed), source=f"<pillars {n} {frac}>")


def no_key_room():
    rng = np.random.default_rng(4)
    pic = np.where(rng.random((30, 41)) < 0.15, "#", ".")
    pic[0, :] = pic[-1, :] = pic[:, 0] = pic[:, -1] = "#"
    pic[1, 1:4] = pic[1:4, 1] = pic[-2, -4:-1] = pic[-4:-1, -2] = "."
    pic[1, 1], pic[-2, -2] = "S", "G"
    return world_from("\n".join("".join(r) for r in pic))


def with_lava(world):
    """``world`` with some interior wall cells made lava (MiniGrid's: walls in the cells,
    failure states in the model)."""
    walls = np.argwhere(world.walls)
    rows, cols = world.shape
    inner = [tuple(map(int, rc)) for rc in walls if 0 < rc[0] < rows - 1 and 0 < rc[1] < cols - 1]
    return dataclasses.replace(world, lava=tuple(inner[::7]))


WORLDS = {
    "maze": lambda: maze_world(41, 45, seed=5, loops=9),
    "pillars 8%": lambda: pillars(40, 0.08),
    "pillars 30%": lambda: pillars(36, 0.30, seed=6),
    "pillars 2%": lambda: pillars(44, 0.02),
    "no key": no_key_room,
    "lava": lambda: with_lava(pillars(30, 0.1, seed=8)),
    "occupancy": lambda: load_world("worlds/maps/office.toml"),
}


def bits(u: np.ndarray) -> np.ndarray:
    return u.view(np.uint64)


# ----------------------------------------------------------------------------- the field


@pytest.mark.parametrize("name", WORLDS)
@pytest.mark.parametrize("rho0", [1.0, 2.5, 3.0, 4.2])
def test_the_local_field_is_the_plain_sum_bit_for_bit(monkeypatch, name, rho0):
    m = maze_model(WORLDS[name]())
    assert m.coords_from_space  # the field never needs the coordinates made
    plain = potential(m, rho0, direct=True)  # eqs. 5 and 6 summed source by source
    for fraction, block in ((1.0, F.SPREAD_BLOCK), (1.0, 16), (0.0, F.SPREAD_BLOCK)):
        # the offset scatter (whole, in blocks of 16 states), the shifted adds
        monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", fraction)
        monkeypatch.setattr(F, "SPREAD_BLOCK", block)
        assert np.array_equal(bits(potential(m, rho0)), bits(plain)), (fraction, block)
    assert np.array_equal(np.isinf(plain), m.obstacle | (m.reward < 0))


def test_the_attractive_sum_over_the_box_is_the_plain_one_with_a_finite_radius():
    w = pillars(40, 0.08).with_params(field={"quadratic_radius": 5.0})
    m = maze_model(w)
    qr = w.table("field").quadratic_radius
    u, plain = potential(m, 3.0, qr), potential(m, 3.0, qr, direct=True)
    assert np.array_equal(bits(u), bits(plain))
    # both branches of eq. 5 occur, and rho = d exactly (3-4-5): 1/2 k rho^2 up to d
    rho = np.sqrt(((m.coords - m.coords[m.attractive_sources[0]]) ** 2).sum(axis=1))
    assert (rho < qr).any() and (rho == qr).any() and (rho > qr).any()


def test_mixed_gains_and_several_goals_give_the_plain_sums():
    m = maze_model(pillars(36, 0.1, seed=9))
    rng = np.random.default_rng(1)
    reward = m.reward.copy()
    rep = m.repulsive_sources
    reward[rep] = -rng.uniform(0.2, 4.0, rep.size)  # a gain per source
    free = np.flatnonzero(~m.obstacle & ~m.terminal)
    reward[rng.choice(free[free != m.start], 3, replace=False)] = [2.0, 5.5, 0.25]
    mixed = dataclasses.replace(m, reward=reward)  # coordinates given: the box is found
    assert not mixed.coords_from_space and F._lattice_box(mixed.coords) is not None
    for model in (mixed, TabularModel.on_space(m.grid_space, *astuple(mixed))):
        assert np.array_equal(bits(potential(model)), bits(potential(model, direct=True)))


def astuple(m):
    return m.next_state, m.blocked, m.reward, m.obstacle, m.terminal, m.start


@pytest.mark.parametrize("case", ["shuffled", "duplicates", "outside", "not a box"])
def test_sources_the_box_paths_cannot_take_still_give_the_plain_sum(case):
    m = maze_model(pillars(30, 0.1, seed=2))
    coords = m.coords
    rep = m.repulsive_sources
    rng = np.random.default_rng(3)
    src, gains = coords[rep], rng.uniform(0.5, 2.0, rep.size)
    if case == "shuffled":  # the plain sum adds in the sources' order, not the states'
        order = rng.permutation(rep.size)
        src, gains = src[order], gains[order]
    elif case == "duplicates":
        src, gains = np.concatenate([src, src[:40]]), np.concatenate([gains, gains[:40] * 3])
    elif case == "outside":
        src = np.concatenate([src, [[-1.0, 5.0, 0.0], [31.0, 2.0, 1.0]]])
        gains = np.concatenate([gains, [1.0, 2.0]])
    else:  # the states without the first: no longer a box
        coords = coords[1:]
    assert (F._lattice_box(coords) is None) == (case == "not a box")
    fast = F.repulsive_potential(coords, src, gains, 3.0)
    plain = F.repulsive_potential_direct(coords, src, gains, 3.0)
    assert np.array_equal(bits(fast), bits(plain))


def test_the_box_is_found_in_any_axis_order_and_only_for_a_box():
    grid = np.stack(np.meshgrid(np.arange(5), np.arange(7), np.arange(3), indexing="ij"), -1)
    for axes in [(0, 1, 2), (2, 0, 1), (1, 2, 0)]:
        coords = grid.transpose(axes + (3,)).reshape(-1, 3).astype(float) + [2, -3, 1]
        box = F._lattice_box(coords)
        assert box is not None and box.order == axes
        states = np.arange(len(coords))
        assert np.array_equal(box.points(states), coords)
        assert np.array_equal(box.index_of(coords), states)
    coords = grid.reshape(-1, 3).astype(float)
    for bad in (coords + 0.5, coords[::-1], np.delete(coords, 40, axis=0)):
        assert F._lattice_box(bad) is None
    swapped = coords.copy()
    swapped[[3, 4]] = swapped[[4, 3]]  # every cell is there, one pair out of order
    assert F._lattice_box(swapped) is None


def test_the_coordinates_of_a_space_model_are_made_once_when_read():
    import pickle

    w = pillars(20, 0.1)
    m = maze_model(w)
    assert m.__dict__["coords"] is None  # not made by the model or its field
    potential(m)
    assert m.__dict__["coords"] is None
    again = pickle.loads(pickle.dumps(m))
    c = m.coords
    assert c is m.coords and np.array_equal(c, m.grid_space.coords())
    assert np.array_equal(again.coords, c) and again.coords_from_space
    with pytest.raises(ValueError, match="only for a model with a state space"):
        TabularModel(None, *astuple(m))


# ----------------------------------------------------------------------------- the model


@pytest.mark.parametrize("name", WORLDS)
def test_the_model_tables_match_a_cell_by_cell_build(name):
    w = WORLDS[name]()
    m = maze_model(w)
    nxt, blocked = model_by_hand(w)
    assert m.next_state.dtype == np.int32 and m.next_state.flags.c_contiguous
    assert m.blocked.dtype == bool and m.blocked.flags.c_contiguous
    assert np.array_equal(m.next_state, nxt) and np.array_equal(m.blocked, blocked)
    planes = 2 if w.has_key else 1
    lava = np.zeros(w.shape, dtype=bool)
    for rc in w.lava:
        lava[rc] = True
    obstacle = np.repeat(((w.cells == "#") & ~lava)[None], planes, axis=0)
    obstacle[0] |= w.door_mask
    assert np.array_equal(m.obstacle, obstacle.ravel())
    assert np.array_equal(m.failure, np.repeat(lava[None], planes, axis=0).ravel())
    r_obstacle, r_goal = w.param("rewards", "obstacle"), w.param("rewards", "goal")
    want = np.where(m.obstacle | m.failure, r_obstacle, 0.0)
    want[m.grid_space.index(*w.goal, planes - 1)] = r_goal
    assert m.reward.dtype == np.float64 and np.array_equal(m.reward, want)
    assert m.coords.dtype == np.float64 and np.array_equal(m.coords, m.grid_space.coords())


# -------------------------------------------------------------------- load: map, reach


def bfs_reach(passable, origin):
    """Cells 4-connected to ``origin`` over ``passable``; from a wall, only the wall."""
    rows, cols = passable.shape
    seen = np.zeros(passable.shape, dtype=bool)
    seen[origin] = True
    queue = deque([origin] if passable[origin] else [])
    while queue:
        r, c = queue.popleft()
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            q = (r + dr, c + dc)
            if 0 <= q[0] < rows and 0 <= q[1] < cols and passable[q] and not seen[q]:
                seen[q] = True
                queue.append(q)
    return seen


@pytest.mark.parametrize("density", [0.4, 0.55, 0.7])
def test_joined_answers_what_a_breadth_first_search_does(density):
    rng = np.random.default_rng(int(density * 10))
    passable = rng.random((23, 31)) < density
    cells = [tuple(map(int, rc)) for rc in rng.integers(0, [23, 31], (40, 2))]
    pairs = list(zip(cells[::2], cells[1::2], strict=True)) + [(cells[0], cells[0])]
    want = [bfs_reach(passable, a)[b] for a, b in pairs]
    assert components.joined(passable, pairs) == want
    assert any(want) and not all(want)


def test_a_big_map_parses_as_a_cell_by_cell_reading():
    text = pillars_text(300, 0.2, seed=5)
    w = parse_world(text, source="big")
    picture = text.split('"""')[1].strip("\n").split("\n")
    by_hand = np.array([list(row) for row in picture])
    assert w.cells.dtype == np.dtype("<U1") and w.cells.flags.c_contiguous
    assert np.array_equal(w.cells, by_hand) and np.array_equal(w.walls, by_hand == "#")
    marks = {ch: [tuple(map(int, rc)) for rc in np.argwhere(by_hand == ch)] for ch in "SGK"}
    assert ([w.start], [w.goal], [w.key]) == (marks["S"], marks["G"], marks["K"])


@pytest.mark.parametrize(
    "picture, words",
    [
        ("#####\n#S.G#\n#.é.#\n#####", "map row 3, column 3: unknown cell 'é'"),
        ("#####\n#S.G#\n#..\t#\n#####", "map row 3, column 4: unknown cell a tab"),
        ("#####\n#S.G#\n#.üx#\n#####", "map row 3, column 3: unknown cell 'ü'"),
        ("#####\n#S.G#\n#.xü#\n#####", "map row 3, column 3: unknown cell 'x'"),
        ("#####\n#S.Gé\n#####\n####", "map row 2, column 5: unknown cell 'é'"),
        ("#####\n#S.G#\n####\n#####", "map row 3 has 4 cells but row 1 has 5"),
    ],
)
def test_bad_cells_are_named_by_row_and_column(picture, words):
    with pytest.raises(WorldError, match=words):
        world_from(picture)


@pytest.mark.parametrize(
    "picture, words",
    [
        ("#######\n#S.#.K#\n#..#..#\n#G.#..#\n#######", "the key at row 2 column 6 cannot"),
        ("#######\n#S.#..#\n#.K#..#\n#..#.G#\n#######", "the goal at row 4 column 6 cannot"),
        ("#######\n#S.D..#\n#.K#..#\n#..#.G#\n#######", None),  # the door opens the way
        ("#######\n#S.D.K#\n#..#..#\n#G.#..#\n#######", "the key at row 2 column 6 cannot"),
    ],
)
def test_reachability_of_a_keyed_world(picture, words):
    if words is None:
        assert world_from(picture).doors == ((1, 3),)
        return
    with pytest.raises(WorldError, match=words):
        world_from(picture)


# ------------------------------------------------------------------ the memory estimate


def test_a_world_too_large_for_the_budget_is_refused_before_its_map_is_parsed(
    tmp_path, capsys, monkeypatch
):
    """A 4000 x 4000 world file (16 MB, written in a moment) with a 10 MB budget: exit 2
    with the estimate, before the picture is split into rows or turned into cells."""
    from helpers import listing

    from apf_robot.cli import main
    from apf_robot.errors import BudgetError
    from apf_robot.maze import world as W

    def not_parsed(*a, **k):
        raise AssertionError("the map was parsed before the budget was checked")

    n = 4000
    row = "." * n
    picture = "\n".join(["SK" + row[2:]] + [row] * (n - 2) + [row[:-1] + "G"])
    path = tmp_path / "huge.toml"
    path.write_text(f'name = "huge"\nmap = """\n{picture}\n"""\n')
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    monkeypatch.setattr(W, "_map_lines", not_parsed)
    monkeypatch.setattr(W, "_parse_map", not_parsed)
    with pytest.raises(BudgetError, match="a 4000x4000 world with a key has 32,000,000"):
        W.load_world(path)
    before = listing(tmp_path)
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(path) in err[0] and "more than the 10 MB budget" in err[0]
    assert "APF_ROBOT_MEMORY_GB" in err[0] and listing(tmp_path) == before
    # a sweep naming the world refuses it as its own bad input, naming both files
    from apf_robot.errors import SpecError
    from apf_robot.sweep.spec import parse_spec

    with pytest.raises(SpecError, match=r"spec.toml: worlds\[0\]: .*huge.toml: a 4000x4000"):
        parse_spec(f'worlds = ["{path}"]\nseeds = [0]\ntrials = 1\n', tmp_path / "spec.toml")
    # within the budget, the same map size is parsed
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "100")
    with pytest.raises(AssertionError, match="parsed before"):
        W.load_world(path)


def test_the_size_estimate_counts_the_rows_the_parser_keeps():
    from apf_robot.maze.world import _map_lines, _map_size

    for text in ["\n  \nS.G\n#.#\n\t\n", "S.G", "\nS.G\n\n#.##\n \n", "x\n\ny", " \n\n"]:
        try:
            lines = _map_lines("m", text)
        except WorldError as exc:
            with pytest.raises(WorldError, match=str(exc).split(": ", 1)[1]):
                _map_size("m", text)
        else:
            assert _map_size("m", text) == (len(lines), len(lines[0]))
