"""D* Lite (`run_dstar_lite`) against a replanning breadth-first search written here.

The reference knows nothing of D* Lite: at each step it senses (the own cell and the four
neighbours), runs a breadth-first search backward from the goal on the map it believes
(a cell it has not sensed is free; a sensed one is what the world holds; the key lifts the
agent to the key plane), and steps to the first neighbour in action order on a shortest
path. What it sensed stays known in the next trials. Other action orders give the range of
lengths such a search takes over tie-breaks."""

import dataclasses
import importlib.util
import itertools

import numpy as np
import pytest
from helpers import world_from

from apf_robot.errors import InputError
from apf_robot.grid.baselines import run_dstar_lite
from apf_robot.grid.belief import is_unknown, unknown_run
from apf_robot.maze.generate import maze_world
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.overrides import override

MOVES = {"down": (1, 0), "up": (-1, 0), "right": (0, 1), "left": (0, -1)}

# the only route to the goal is found late: the wall's gap is at the end the goal is not
LATE = """
###########
#....S....#
#.........#
#.#########
#........G#
###########
"""
KEY_ROOM = """
############
#S...#....G#
#....#.....#
#....D.....#
#K...#.....#
############
"""
# a winding corridor: the free-space plan runs into every wall
WINDING = """
###########
#S........#
#########.#
#G......#.#
#.#####.#.#
#.......#.#
#######.#.#
#.........#
###########
"""
LAVA = """
#########
#S......#
#.#####.#
#...#...#
#.#G#...#
#########
"""
BORDER_ONLY = """
#########
#S......#
#.......#
#.......#
#......G#
#########
"""
HAND_MADE = {"late": LATE, "key_room": KEY_ROOM, "winding": WINDING, "lava": LAVA}


def world_of(name):
    """A hand-made world; in ``lava`` the five cells of row 2 between the columns are
    MiniGrid lava (wall cells that end a trial ``failed``), as `from_minigrid` makes them."""
    world = world_from(HAND_MADE[name])
    if name == "lava":
        world = dataclasses.replace(world, lava=tuple((2, c) for c in range(2, 7)))
    return world


class Reference:
    """The replanning breadth-first search on one world, with the model's true moves."""

    def __init__(self, world, order=(0, 1, 2, 3)):
        self.world = world
        self.m = m = maze_model(world)
        space = m.space
        self.order = order
        rows, cols = self.shape = world.shape
        n, n_a = m.n_states, m.n_actions
        self.known = np.zeros(world.shape, dtype=bool)  # the map's extent: its border
        self.known[[0, -1], :] = self.known[:, [0, -1]] = True
        self.goal = m.terminal
        # each move's cell, where it leads if that cell is free (the key lifts the agent to
        # the key plane), and where it truly leads (nowhere: blocked or into lava)
        r, c, p = space.all_cells()
        own = np.arange(n)[:, None]
        dr = np.array([MOVES[a][0] for a in m.action_names])
        dc = np.array([MOVES[a][1] for a in m.action_names])
        r2, c2 = r[:, None] + dr, c[:, None] + dc
        inside = (r2 >= 0) & (r2 < rows) & (c2 >= 0) & (c2 < cols)
        self.cell = np.where(inside, r2 * cols + c2, -1)
        p2 = np.broadcast_to(p[:, None], (n, n_a)).copy()
        if world.key is not None:
            p2[(r2 == world.key[0]) & (c2 == world.key[1])] = space.planes - 1
        free = (p2 * rows + np.clip(r2, 0, rows - 1)) * cols + np.clip(c2, 0, cols - 1)
        self.free = np.where(inside, free, own)
        shut = m.blocked | (m.ends[m.next_state] == 2)
        self.true = np.where(shut, own, m.next_state)
        self.src = np.repeat(np.arange(n), n_a)

    def believed(self):
        """``(n, A)``: where each move leads on the believed map (the state itself: shut)."""
        known = np.where(self.cell >= 0, self.known.reshape(-1)[np.maximum(self.cell, 0)], True)
        return np.where(known, self.true, self.free)

    def distances(self, nxt, s):
        """Moves to the nearest goal on the believed map ``nxt``, level by level backward
        from the goal until state ``s`` is reached (-1: not reached)."""
        to = nxt.reshape(-1)
        moving = to != self.src
        dist = np.full(len(self.goal), -1)
        frontier = self.goal.copy()
        dist[frontier] = 0
        d = 0
        while frontier.any() and dist[s] < 0:
            pred = np.unique(self.src[moving & frontier[to]])
            pred = pred[dist[pred] < 0]
            d += 1
            dist[pred] = d
            frontier = np.zeros_like(frontier)
            frontier[pred] = True
        return dist

    def sense(self, s):
        r, c, _ = self.m.space.cell(int(s))
        new = 0
        for dr, dc in [(0, 0), *MOVES.values()]:
            r2, c2 = r + dr, c + dc
            if 0 <= r2 < self.shape[0] and 0 <= c2 < self.shape[1] and not self.known[r2, c2]:
                self.known[r2, c2] = True
                new += 1
        return new

    def trial(self, limit=10_000):
        """One trial from the start: the path (states, start included) and cells sensed."""
        s = int(self.m.start)
        path, seen = [s], 0
        while not self.goal[s] and len(path) <= limit:
            seen += self.sense(s)
            nxt = self.believed()
            dist = self.distances(nxt, s)
            if dist[s] > 0:
                for a in self.order:
                    t = int(nxt[s, a])
                    if t != s and dist[t] == dist[s] - 1:
                        s = t
                        break
            path.append(s)
        return path, seen


def dstar(world, trials=1, knowledge="unknown", engine="python", simulations=1, **kw):
    """D* Lite on ``world``, one simulation, the paths recorded."""
    world = override(world, map=knowledge, **kw)
    m = maze_model(world)
    unknown = unknown_run(world, m) if is_unknown(world) else None
    return run_dstar_lite(
        m, simulations=simulations, trials=trials, max_steps=10_000, seed=0, unknown=unknown,
        record_paths=True, engine=engine,
    )  # fmt: skip


def optimum(world):
    """The breadth-first optimum from the start with the whole map known."""
    ref = Reference(world)
    ref.known[:] = True
    start = int(ref.m.start)
    return int(ref.distances(ref.believed(), start)[start])


@pytest.mark.parametrize("name", sorted(HAND_MADE))
def test_every_trial_on_hand_made_worlds_is_the_replanning_bfs(name):
    world = world_of(name)
    res = dstar(world, trials=4)
    ref = Reference(world)
    for t in range(4):
        path, seen = ref.trial()
        assert res.paths[0][t].tolist() == path, (name, t)
        assert res.discovered[0, t] == seen, (name, t)  # the cells it made known
    assert res.reached.all() and res.collisions.sum() == 0


def test_the_hand_made_worlds_show_what_the_map_costs():
    # trial 1 pays for what the free-space belief got wrong; the map learned repays it
    late = dstar(world_from(LATE), trials=3)
    assert late.steps[0, 0] > optimum(world_from(LATE)) == late.steps[0, 1] == late.steps[0, 2]
    winding = dstar(world_from(WINDING), trials=2)
    assert winding.steps[0].tolist() == [optimum(world_from(WINDING))] * 2  # the only route
    lava_world = world_of("lava")
    assert maze_model(lava_world).failure.sum() == 5
    lava = dstar(lava_world, trials=2)
    assert not lava.failed.any() and lava.reached.all()


def test_a_world_whose_only_walls_are_its_border_runs_as_the_known_map():
    world = world_from(BORDER_ONLY)
    unknown, known = dstar(world, trials=3), dstar(world, trials=3, knowledge="known")
    assert unknown.steps.tolist() == known.steps.tolist() == [[optimum(world)] * 3]


def worlds_not_drawn():
    out = {f"maze {r}x{c} seed {s} loops {n}": maze_world(r, c, seed=s, loops=n) for r, c, s, n in
           ((15, 21, 1, 12), (21, 25, 2, 12), (25, 31, 3, 12), (21, 21, 3, 0))}  # fmt: skip
    for name in ("key_door", "u_trap", "serpentine", "open_room", "big_maze"):
        out[name] = load_world(name)
    out["office"] = load_world("worlds/maps/office.toml")
    return out


NOT_DRAWN = worlds_not_drawn()
ORDERS = list(itertools.permutations(range(4)))


@pytest.mark.parametrize("name", sorted(NOT_DRAWN))
def test_trial_one_on_worlds_not_drawn_lies_in_the_bfs_range_over_tie_breaks(name):
    world = NOT_DRAWN[name]
    res = dstar(world, trials=1, engine="auto")
    orders = ORDERS[::6]  # four of the 24 action orders, the tie rule's first
    lengths = []
    for order in orders:
        path, _ = Reference(world, order).trial()
        lengths.append(len(path) - 1)
        if order == (0, 1, 2, 3):  # the same tie rule: the same path
            assert res.paths[0][0].tolist() == path, name
    assert min(lengths) <= res.steps[0, 0] <= max(lengths), (name, lengths)
    assert res.steps[0, 0] >= optimum(world)


@pytest.mark.parametrize("name", sorted(NOT_DRAWN))
def test_known_map_trial_one_is_the_bfs_optimum(name):
    world = NOT_DRAWN[name]
    res = dstar(world, trials=2, knowledge="known", engine="auto")
    assert res.steps[0].tolist() == [optimum(world)] * 2
    assert res.discovered is None  # a known map: nothing to discover


MINIGRID = ["MiniGrid-FourRooms-v0", "MiniGrid-DoorKey-8x8-v0", "MiniGrid-MultiRoom-N4-S5-v1",
            "MiniGrid-SimpleCrossingS11N5-v0", "MiniGrid-LavaCrossingS9N2-v0"]  # fmt: skip


@pytest.mark.skipif(
    importlib.util.find_spec("minigrid") is None, reason="minigrid is not installed"
)
@pytest.mark.parametrize("env_id", MINIGRID)
def test_minigrid_envs_lie_in_the_bfs_range_and_the_known_map_is_optimal(env_id):
    import gymnasium
    import minigrid  # noqa: F401

    from apf_robot.gym.minigrid import from_minigrid

    env = gymnasium.make(env_id)
    env.reset(seed=3)
    world = from_minigrid(env)
    res = dstar(world, trials=3, engine="auto")
    lengths = [len(Reference(world, o).trial()[0]) - 1 for o in ORDERS[::6]]
    assert min(lengths) <= res.steps[0, 0] <= max(lengths), (env_id, lengths)
    assert not res.failed.any() and res.reached.all()
    assert dstar(world, knowledge="known").steps[0, 0] == optimum(world)


def test_the_learned_map_settles_on_the_optimum():
    world = load_world("key_door")
    res = dstar(world, trials=6, engine="auto")
    assert res.steps[0, 0] > 83 and res.steps[0, -1] == 83  # key_door's optimum
    assert res.discovered[0, -1] == 0  # nothing left to learn on the optimal route
    assert res.raised[0, -1] == 0  # nor to search: no repair expands a state


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
@pytest.mark.parametrize("knowledge", ["known", "unknown"])
def test_numba_and_python_copies_are_equal_bit_for_bit(knowledge):
    world = maze_world(21, 25, seed=5)
    kw: dict = dict(trials=4, knowledge=knowledge)
    if knowledge == "unknown":  # a known map senses nothing, and a radius there is refused
        kw["sense_radius"] = 2
    py, nb = dstar(world, engine="python", **kw), dstar(world, engine="numba", **kw)
    assert py.engine == "python" and nb.engine == "numba"
    for name in ("steps", "raised", "collisions", "discovered", "obstacles_found", "known"):
        assert np.array_equal(getattr(py, name), getattr(nb, name)), name
    assert all(np.array_equal(p, q) for p, q in zip(py.paths[0], nb.paths[0], strict=True))
    many = dstar(world, engine="numba", simulations=3, **kw)  # numba's parallel copy
    assert (many.steps == py.steps).all()  # a simulation does not depend on its batch


def test_a_larger_sense_radius_learns_more_at_once():
    world = load_world("key_door")
    near, far = dstar(world, trials=3), dstar(world, trials=3, sense_radius=4)
    assert far.discovered[0, 0] > near.discovered[0, 0]
    assert far.steps[0, 0] <= near.steps[0, 0] and far.reached.all()


def test_bad_arguments_are_refused_in_one_line():
    m = maze_model(world_from(KEY_ROOM))
    other = unknown_run(load_world("key_door"), maze_model(load_world("key_door")))
    kw = dict(simulations=1, trials=1, max_steps=10, seed=0)
    with pytest.raises(InputError, match=r"is \(25, 28\), the model's grid \(6, 12\)"):
        run_dstar_lite(m, unknown=other, **kw)
    flat = dataclasses.replace(m, space=None, coords=m.coords)
    with pytest.raises(InputError, match="has no grid; D\\* Lite here needs cells to sense"):
        run_dstar_lite(flat, **kw)


def test_the_unknown_table_page_is_the_markdown_of_its_json():
    """docs/generated/unknown_table.md is what scripts/unknown_table.py makes of the JSON
    beside it, and the JSON holds every world and learner, known and unknown."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location(
        "unknown_table", root / "scripts" / "unknown_table.py"
    )
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    doc = json.loads((root / "docs" / "unknown_table.json").read_text())
    assert (root / "docs" / "generated" / "unknown_table.md").read_text() == script.markdown(doc)
    names = {"key_door", "big_maze", "open_room", "serpentine", "u_trap", "office"}
    assert names <= set(doc["worlds"]) and len(doc["worlds"]) + len(doc["missing"]) == 11
    keys = {(r["world"], r["map"], r["learner"]) for r in doc["rows"]}
    assert len(keys) == len(doc["worlds"]) * 2 * 3
    dstar_known = [r for r in doc["rows"] if r["learner"] == "dstar_lite" and r["map"] == "known"]
    assert all(set(r["first_trial_steps"]) == {r["optimal_steps"]} for r in dstar_known)


def test_the_baselines_command_has_a_dstar_lite_row_known_and_unknown(tmp_path):
    import json

    from apf_robot.cli import main

    firsts = {}
    for knowledge in ("known", "unknown"):
        out = tmp_path / f"{knowledge}.json"
        argv = ["baselines", "u_trap", "--map", knowledge, "--simulations", "1", "--trials", "3"]
        assert main([*argv, "--quiet", "--out", str(out)]) == 0
        rows = {m["method"]: m for m in json.loads(out.read_text())["methods"]}
        firsts[knowledge] = rows["dstar_lite"]["first_trial_steps"]
    world = load_world("u_trap")
    assert firsts["known"] == optimum(world) == 29
    assert firsts["unknown"] == len(Reference(world).trial()[0]) - 1
