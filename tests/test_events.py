"""Worlds that change (issue 26): [[events]] parsed and validated, grid runs across events,
the water memory kept, the map learned again (docs/changing-worlds.md)."""

from __future__ import annotations

import dataclasses
import hashlib
import textwrap

import numpy as np
import pytest

from apf_robot.cli import main
from apf_robot.errors import WorldError
from apf_robot.grid import belief as B
from apf_robot.grid.changing import carry_memory
from apf_robot.maze.events import apply_change
from apf_robot.maze.generate import maze_world_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method.potentials import Potentials
from apf_robot.runs import run_grid
from tests.helpers import bfs, world_from

ROUTES = "worlds/changing/two_routes.toml"
DOOR = "worlds/changing/door_shut_open.toml"

SMALL = """
#######
#S....#
#.###.#
#....G#
#######
"""


def _changed(cells: np.ndarray, block=(), free=()) -> np.ndarray:
    """The picture after a change, edited here by hand (not by apply_change)."""
    out = cells.copy()
    for r, c in block:
        out[r, c] = "#"
    for r, c in free:
        out[r, c] = "."
    return out


# ------------------------------------------------------------------------------ parsing


def test_events_are_parsed_in_file_order():
    w = world_from(
        SMALL,
        """
        [[events]]
        at_trial = 5
        block = [[1, 3], [1, 3]]
        [[events]]
        at_time_s = 2.5
        free = [[2, 3]]
        """,
    )
    a, b = w.events
    assert (a.index, a.trigger.kind, a.trigger.value) == (1, "at_trial", 5)
    assert (a.change.kind, a.change.cells) == ("block", ((1, 3),))  # listed twice, once
    assert (b.trigger.kind, b.trigger.value, b.change.kind) == ("at_time_s", 2.5, "free")
    assert world_from(SMALL).events == ()
    # a world copied with other parameters keeps its events
    assert w.with_params(field={"rho0": 2.0}).events == w.events


@pytest.mark.parametrize(
    "event, where, words",
    [
        ("at_trial = 3\nblock = [[1, 3]]\ncolour = 1", "[[events]] 1", "unknown key 'colour'"),
        ("at_trial = 0\nblock = [[1, 3]]", "[[events]] 1", "between 1 and"),
        ("at_trial = 2.0\nblock = [[1, 3]]", "[[events]] 1", "whole number"),
        ("at_trial = true\nblock = [[1, 3]]", "[[events]] 1", "whole number"),
        ("at_time_s = -1\nblock = [[1, 3]]", "[[events]] 1", "above 0"),
        ("at_time_s = nan\nblock = [[1, 3]]", "[[events]] 1", "above 0"),
        ("block = [[1, 3]]", "[[events]] 1", "exactly one trigger"),
        ("at_trial = 2\nat_time_s = 1.0\nblock = [[1, 3]]", "[[events]] 1", "exactly one trigger"),
        ("at_trial = 2", "[[events]] 1", "exactly one change"),
        ("at_trial = 2\nblock = [[1, 3]]\nfree = [[2, 3]]", "[[events]] 1", "exactly one change"),
        ("at_trial = 2\nblock = [[9, 3]]", "[[events]] 1", "off the 5x7 map"),
        ("at_trial = 2\nblock = [[1, -1]]", "[[events]] 1", "off the 5x7 map"),
        ("at_trial = 2\nblock = [[1, 1]]", "[[events]] 1", "is the start"),
        ("at_trial = 2\nfree = [[1, 1]]", "[[events]] 1", "is the start"),
        ("at_trial = 2\nblock = [[3, 5]]", "[[events]] 1", "is the goal"),
        ("at_trial = 2\nblock = []", "[[events]] 1", "non-empty list"),
        ("at_trial = 2\nblock = [[1, 2, 3]]", "[[events]] 1", "[row, col]"),
        ("at_trial = 2\nblock = [[1.0, 2]]", "[[events]] 1", "[row, col]"),
        ("at_trial = 2\ndoor = 'shut'", "[[events]] 1", "without door cells"),
    ],
)
def test_a_bad_event_is_refused_in_one_line_naming_the_file_and_the_event(event, where, words):
    ok = "[[events]]\nat_trial = 9\nblock = [[1, 2]]\n"
    with pytest.raises(WorldError) as exc:
        world_from(SMALL, ok + "[[events]]\n" + event)
    msg = str(exc.value)
    assert msg.startswith(f"test: {where.replace('1', '2')}:") and words in msg, msg
    assert "\n" not in msg


def test_a_door_event_needs_open_or_shut_and_a_door_cell_changes_only_by_door():
    pic = "######\n#SKD.#\n#...G#\n######"
    with pytest.raises(WorldError, match="door must be"):
        world_from(pic, "[[events]]\nat_trial = 2\ndoor = 'ajar'")
    with pytest.raises(WorldError, match="is a door cell"):
        world_from(pic, "[[events]]\nat_trial = 2\nblock = [[1, 3]]")
    with pytest.raises(WorldError, match="is the key"):
        world_from(pic, "[[events]]\nat_trial = 2\nblock = [[1, 2]]")
    with pytest.raises(WorldError, match="an array of tables"):
        world_from(pic, "[events]\nat_trial = 2\ndoor = 'shut'")


def test_a_bad_event_exits_2_before_any_work(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    text = textwrap.dedent(SMALL).strip("\n")
    path.write_text(f'map = """\n{text}\n"""\n[[events]]\nat_trial = 3\nblock = [[7, 1]]\n')
    assert main(["run", str(path), "--trials", "2", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "bad.toml: [[events]] 1: block entry 1, cell [7, 1], is off the 5x7 map" in err


def test_apply_change_edits_the_cells_and_the_doors():
    w = load_world(DOOR)
    shut = apply_change(w, w.events[0].change)
    assert shut.doors == () and shut.cells[2, 6] == "#" and w.cells[2, 6] == "D"
    opened = apply_change(shut, w.events[1].change)
    assert opened.doors == ((2, 6),) and np.array_equal(opened.cells, w.cells)
    r = load_world(ROUTES)
    blocked = apply_change(r, r.events[0].change)
    assert np.array_equal(blocked.cells, _changed(r.cells, block=[(1, 4)]))
    assert blocked.events == () and maze_model(blocked).optimal_steps == bfs(blocked.cells) == 12


# ---------------------------------------------------------------------- the grid, known


# digests of the trial records and learned fields, computed by `_digest` on the tree this
# branch started from (commit 38cab87, before [[events]] existed), from a clean export
@pytest.mark.parametrize(
    "name, mp, digest",
    [
        ("key_door", "known", "1d364629556103d5"),
        ("key_door", "unknown", "8d24d8e642991d21"),
        ("u_trap", "known", "9cfacecfea3a23ee"),
        ("u_trap", "unknown", "a6d0f8a4822ee51b"),
        ("open_room", "known", "f2547ef2bbf1f79b"),
        ("serpentine", "unknown", "8d729bea279b2f7a"),
        ("big_maze", "known", "dd1de179f8eea035"),
    ],
)
def test_a_world_without_events_runs_bit_for_bit_as_before(name, mp, digest):
    run = run_grid(name, trials=60, simulations=2, seed=5, map=mp)
    h = hashlib.sha256(repr(run.to_dict()["simulations"]).encode())
    r = run.result
    for a in (r.potentials.mantissa, r.potentials.exponent):
        h.update(np.ascontiguousarray(a).tobytes())
    assert h.hexdigest()[:16] == digest


@pytest.mark.parametrize("copy", ["python", "numba"])
@pytest.mark.parametrize("mp", ["known", "unknown"])
def test_an_event_that_changes_nothing_gives_the_run_without_it(copy, mp):
    # blocking border cells (walls already) at trials 7 and 20: three phases, each its own
    # kernel call, must make the decisions of one call: the streams go on where they
    # stopped and the memory is carried exactly
    text = open("worlds/u_trap.toml").read()
    base = run_grid(parse_world(text), trials=30, simulations=2, seed=3, engine=copy, map=mp)
    events = "[[events]]\nat_trial = 7\nblock = [[0, 3]]\n[[events]]\nat_trial = 20\n"
    ev = run_grid(
        parse_world(text + events + "block = [[0, 5]]\n"),
        trials=30,
        simulations=2,
        seed=3,
        engine=copy,
        map=mp,
    )
    assert np.array_equal(base.result.steps, ev.result.steps)
    assert np.array_equal(base.result.raised, ev.result.raised)
    assert base.result.potentials.equal(ev.result.potentials)
    assert ev.to_dict()["simulations"][0]["trials"][6]["events"] == [1]


def test_the_memory_is_kept_on_free_states_dropped_on_new_walls_and_none_on_freed_ones():
    old = np.array([1.0, 2.0, np.inf, 4.0, 5.0])
    new = np.array([1.5, 2.0, 3.0, np.inf, 5.25])
    learned = Potentials.from_float(np.array([[7.0, 2.5, np.inf, 9.0, 5.0]]))
    big = Potentials(np.array([[1.0, 1.0, np.inf, 1.0, 1.0]]), np.array([[3, 0, 0, 0, 0]]))
    out = carry_memory(learned, old, new)
    # by hand: 1.5 + (7 - 1); 2.5 kept (field unchanged); freed: 3.0; walled: inf; 5.25 + 0
    assert out.to_float().tolist() == [[7.5, 2.5, 3.0, np.inf, 5.25]]
    assert learned.to_float()[0, 0] == 7.0  # the caller's untouched
    kept = carry_memory(big, old, new)
    assert (kept.mantissa[0, 0], kept.exponent[0, 0]) == (1.0, 3)  # beyond 2^256: kept


def test_trial_records_count_the_events_and_an_unreachable_goal():
    doc = run_grid(DOOR, trials=205, max_steps=60).to_dict()
    t = doc["trials"]
    assert t[99]["events"] == [1] and t[199]["events"] == [2] and "events" not in t[100]
    assert all(x.get("goal_unreachable") for x in t[99:199])
    assert not any(x.get("goal_unreachable") for x in t[:99] + t[199:])
    assert all(x["outcome"] == "step_limit" for x in t[99:199])
    first, second = doc["events"]
    assert first["door"] == "shut" and first["applied_before_trial"] == 100
    assert first["goal_reachable_after"] is False and first["optimal_steps_after"] is None
    assert second["optimal_steps_after"] == bfs(load_world(DOOR).cells)
    # an event after the last trial is listed, not applied
    late = run_grid(ROUTES, trials=20).to_dict()
    assert late["events"][0]["applied_before_trial"] is None
    assert late["optimal_steps"] == bfs(load_world(ROUTES).cells) == 10


# ------------------------------------------------------------- done when: the learned route


def _generated_with_a_block_on_the_learned_route() -> tuple[str, tuple[int, int], np.ndarray]:
    """A generated maze (loops knocked out, so more than one way), the learned route after
    99 trials, and a cell on it whose wall leaves the goal reachable (the test's BFS)."""
    text = maze_world_text(11, 15, seed=3, loops=6, name="maze")
    world = parse_world(text, source="maze")
    run = run_grid(world, trials=99, record_paths=True)
    assert run.converged_trial() is not None  # it had settled on a route
    path = run.result.recorded_paths()[0][-1]
    space = maze_model(world).grid_space
    keep = {world.start, world.goal, world.key, *world.doors}
    for s in path[::-1]:
        r, c, _ = space.cell(int(s))
        cell = (int(r), int(c))
        if cell in keep:
            continue
        blocked = _changed(world.cells, block=[cell])
        try:
            bfs(blocked)
        except AssertionError:  # the only way: a block there cuts the goal off
            continue
        return text, cell, blocked
    raise AssertionError("no cell of the learned route can be blocked")


@pytest.mark.parametrize("mp", ["known", "unknown"])
@pytest.mark.parametrize("which", ["two_routes", "generated"])
def test_a_block_on_the_learned_route_is_followed_by_the_new_optimum(which, mp):
    if which == "two_routes":
        world = load_world(ROUTES)
        cell = world.events[0].change.cells[0]
        blocked = _changed(world.cells, block=[cell])
    else:
        text, cell, blocked = _generated_with_a_block_on_the_learned_route()
        world = parse_world(
            text + f"[[events]]\nat_trial = 100\nblock = [[{cell[0]}, {cell[1]}]]\n"
        )
    before, after = bfs(world.cells), bfs(blocked)
    run = run_grid(world, trials=250, record_paths=True, map=mp)
    steps, reached = run.result.steps[0], run.result.reached[0]
    space = maze_model(world).grid_space
    # the route learned before the event passes the cell the event blocks
    assert steps[98] == before
    last = [tuple(space.cell(int(s))[:2]) for s in run.result.recorded_paths()[0][98]]
    assert cell in last
    assert reached[99:].all()  # every trial after the event reaches the goal
    assert run.optimal_steps == after
    conv = run.converged_trial()
    assert conv is not None and 100 <= conv <= 200  # settled on the new optimum
    assert (steps[conv - 1 :] == after).all()


@pytest.mark.parametrize("mp", ["known", "unknown"])
def test_a_door_that_shuts_at_100_and_opens_at_200(mp):
    world = load_world(DOOR)
    run = run_grid(world, trials=260, max_steps=300, map=mp)
    steps, reached = run.result.steps[0], run.result.reached[0]
    optimum = bfs(world.cells)
    assert reached[:99].all() and steps[98] == optimum
    assert not reached[99:199].any()  # shut: the goal cannot be reached
    assert reached[199:].all()  # open again: every trial reaches it
    conv = run.converged_trial()
    assert conv is not None and 200 <= conv <= 240
    assert (steps[conv - 1 :] == optimum).all()


# ------------------------------------------------------------------- the grid, unknown


def test_a_freed_cell_believed_a_wall_is_re_sensed_free():
    """A wall the agent knows is removed; sensed again from beside it, the field is the full
    field of what it now believes (eqs. 5-7, `believed_field`), computed from scratch."""
    w = world_from(
        """
        ########
        #S.....#
        #..#...#
        #......#
        #.....G#
        ########
        """
    )
    b = B.believe(w)
    b.sense(2, 2, radius=1)  # the wall at (2, 3) becomes known
    assert b.known[2, 3] and np.isinf(b.field[b.truth.grid_space.index(2, 3)])
    freed = dataclasses.replace(w, cells=_changed(w.cells, free=[(2, 3)]))
    truth = maze_model(freed)
    b2 = dataclasses.replace(
        b, world=freed, truth=truth, opaque=B.opaque_cells(freed), sources=truth.reward < 0
    )
    b2.known[2, 3] = False  # a changed cell is sensed again
    assert b2.sense(2, 2, radius=1) == 0
    want = B.believed_field(freed, b2.known)
    assert np.isfinite(b2.field).sum() == np.isfinite(want).sum()
    np.testing.assert_allclose(b2.field, want, rtol=1e-12)


# ------------------------------------------------------------------ baselines across events


def test_lrta_and_dstar_across_an_event_that_changes_nothing_are_their_runs_without_it():
    from apf_robot.grid.baselines import run_dstar_lite, run_lrta_star
    from apf_robot.grid.changing import run_changing_dstar, run_changing_lrta

    text = open("worlds/u_trap.toml").read()
    plain = parse_world(text)
    model = maze_model(plain)
    world = parse_world(text + "[[events]]\nat_trial = 4\nblock = [[0, 3]]\n")
    kw = dict(simulations=2, trials=8, max_steps=2000, seed=1)
    a = run_lrta_star(model, heuristic="manhattan", **kw)
    b, plan = run_changing_lrta(world, **kw)
    assert len(plan) == 2 and np.array_equal(a.steps, b.steps)
    assert np.array_equal(a.raised, b.raised)
    a = run_dstar_lite(model, unknown=B.unknown_run(plain, model), **kw)
    b, _ = run_changing_dstar(world, **kw)
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.raised, b.raised)


def test_lrta_and_dstar_find_the_other_route_after_the_block():
    from apf_robot.grid.changing import run_changing_dstar, run_changing_lrta

    world = load_world(ROUTES)
    after = bfs(_changed(world.cells, block=[(1, 4)]))
    for run in (run_changing_lrta, run_changing_dstar):
        res, _ = run(world, simulations=1, trials=130, max_steps=500, seed=0)
        assert res.reached[0].all(), run.__name__
        assert (res.steps[0, 110:] == after).all(), run.__name__


@pytest.mark.parametrize(
    "argv",
    [
        ["table1", ROUTES, "--trials", "2"],
    ],
)
def test_where_events_are_not_applied_yet_they_are_refused_not_ignored(argv, capsys):
    # compare, study and baselines take them (tests/test_compare_worlds.py,
    # test_study_events.py, test_baselines_events.py)
    assert main([*argv, "--quiet"]) == 2
    assert f"{argv[0]} runs worlds without [[events]]" in capsys.readouterr().err


# ---------------------------------------------------------------------------- the robot


def test_a_robot_run_applies_at_trial_events_its_physics_and_its_planner():
    import shapely

    from apf_robot.robot.changing import change_world
    from apf_robot.robot.loop import _Loop
    from apf_robot.runs import run_robot

    world = parse_world(open(ROUTES).read().replace("at_trial = 100", "at_trial = 3"))
    run = run_robot(world, trials=5, seed=0)
    grid = run_grid(world, trials=5, seed=0)
    # at no noise the robot makes the grid's decisions, before and after the change
    assert [t.steps for t in run.run.trials] == grid.steps[0].tolist()
    assert all(t.outcome == "reached" for t in run.run.trials)
    assert sum(t.collisions for t in run.run.trials) == 0
    doc = run.to_dict()
    assert doc["events"][0]["applied_before_trial"] == 3 and doc["optimal_steps"] == 12
    # the walls the next trial's physics is built from hold the new wall (shapely here)
    loop = _Loop(
        world, grid.result.learned()[0], max_steps=100, seed=0, simulation=0,
        params=world.table("continuous"), robot=world.table("robot"),
        controller=world.table("controller"), recovery=world.table("recovery"),
        noise=world.table("noise"), estimator=world.table("estimator"), lidar=None,
        noise_seed=0, model=maze_model(world), record_poses=False, observer=None,
    )  # fmt: skip
    x, y = loop.frame.centre(1, 4)  # the blocked cell (the one cells <-> metres conversion)
    assert not shapely.contains_xy(loop.cworld.walls, x, y)
    change_world(loop, list(world.events))
    assert shapely.contains_xy(loop.cworld.walls, x, y)
    assert loop.model.optimal_steps == 12


def test_robot_events_not_applied_yet_are_refused():
    from apf_robot.runs import run_robot

    located = world_from(
        SMALL,
        "[lidar]\n[estimator]\nkind = 'particle'\nmeasurement = 'lidar'\n[[events]]\nat_trial = 2\n"
        "block = [[1, 3]]\n[knowledge]\nmap = 'unknown'\n",
    )
    with pytest.raises(WorldError, match="unknown map with the lidar localisation"):
        run_robot(located, trials=1)


def test_on_an_occupancy_map_a_change_is_a_rectangle_in_metres(tmp_path):
    import shutil

    for name in ("office.yaml", "office.pgm", "office.toml"):
        shutil.copy(f"worlds/maps/{name}", tmp_path / name)
    path = tmp_path / "office.toml"
    text = path.read_text()
    # a 0.1 m square around the map-frame point (6.0, 1.0): the planning cell holding it
    path.write_text(text + "\n[[events]]\nat_trial = 2\nblock = [[5.95, 0.95, 6.05, 1.05]]\n")
    world = load_world(path)
    (cell,) = world.events[0].change.cells
    occ = world.occupancy
    # the cell's bounds, in the map frame, hold the point (the one conversion of the map)
    r, c = cell
    corners = [occ.to_map(x * occ.cell, y * occ.cell) for x in (c, c + 1) for y in (r, r + 1)]
    xs, ys = zip(*corners, strict=True)
    assert min(xs) <= 6.0 <= max(xs) and min(ys) <= 1.0 <= max(ys)
    # the robot drives in the map's polygons: a robot run adds the rectangle to them
    # (tests/test_robot_map_events.py), on the grid it changes the planning cells
    import shapely

    from apf_robot.robot.changing import robot_change
    from apf_robot.robot.geometry import build

    point = occ.to_internal(6.0, 1.0)
    assert not shapely.contains_xy(build(world, occ.cell).walls, *point)
    assert shapely.contains_xy(
        build(robot_change(world, world.events[0].change), occ.cell).walls, *point
    )
    assert run_grid(world, trials=2, max_steps=2000).result.reached.all()
    path.write_text(text + "\n[[events]]\nat_trial = 2\nblock = [[100, 100, 101, 101]]\n")
    with pytest.raises(WorldError, match=r"\[\[events\]\] 1: block entry 1, rectangle .* holds no"):
        load_world(path)
    path.write_text(text + "\n[[events]]\nat_trial = 2\nfree = [[1, 1]]\n")
    with pytest.raises(WorldError, match="rectangle"):
        load_world(path)


def test_a_team_in_a_world_that_changes_is_refused_in_one_line():
    """[[robots]] with [[events]]: the team runner would ignore the events (and the phases
    run one robot), so the file is refused, whichever table comes first."""
    pic = "#######\n#S...G#\n#.....#\n#######"
    robots = "[[robots]]\nstart = [2, 1]\ngoal = [2, 5]\n"
    events = "[[events]]\nat_trial = 3\nblock = [[1, 3]]\n"
    for extra in (robots + events, events + robots):
        with pytest.raises(WorldError, match=r"\[\[robots\]\] and \[\[events\]\] together") as e:
            world_from(pic, extra)
        assert "\n" not in str(e.value)
    assert world_from(pic, robots).robots and world_from(pic, events).events  # each alone runs


def test_a_grid_run_lists_an_at_time_s_event_as_not_applied():
    # docs/changing-worlds.md: "a grid run lists it as not applied" (a world whose only
    # event is at_time_s ran as a static world with no word of the event)
    text = "[[events]]\nat_time_s = 2.5\nblock = [[2, 1]]\n"
    doc = run_grid(world_from(SMALL, text), trials=3, max_steps=100, seed=1).to_dict()
    base = run_grid(world_from(SMALL), trials=3, max_steps=100, seed=1).to_dict()
    assert doc["events"] == [
        {"event": 1, "at_time_s": 2.5, "block": [[2, 1]], "applied_before_trial": None,
         "optimal_steps_after": None, "goal_reachable_after": None}
    ]  # fmt: skip
    assert doc["trials"] == base["trials"]  # not applied: the static world's run
    assert doc["optimal_steps"] == base["optimal_steps"] == bfs(world_from(SMALL).cells) == 6


def test_a_block_of_several_cells_walls_every_one():
    # by hand: both cells of a two-cell block become walls, the free cell of a free event
    # too (every bundled event world blocks one cell)
    w = world_from(SMALL, "[[events]]\nat_trial = 2\nblock = [[1, 3], [3, 3]]\n")
    blocked = apply_change(w, w.events[0].change)
    assert np.array_equal(blocked.cells, _changed(w.cells, block=[(1, 3), (3, 3)]))
    assert maze_model(blocked).optimal_steps is None  # both routes cut
    f = world_from(SMALL, "[[events]]\nat_trial = 2\nfree = [[2, 2], [2, 3]]\n")
    freed = apply_change(f, f.events[0].change)
    assert np.array_equal(freed.cells, _changed(f.cells, free=[(2, 2), (2, 3)]))


def test_an_unknown_map_senses_a_cell_the_event_blocked_as_a_wall():
    # every changed cell becomes unknown again in each simulation's map, so a cell the agent
    # knew free and that an event blocked is sensed anew: a wall, +inf (eq. 6's source). Made
    # no-op, the cell stayed believed free (a finite potential) and every other test passed.
    world = load_world(ROUTES)
    cell = world.events[0].change.cells[0]
    assert world.events[0].trigger.value == 100 and world.cells[cell] == "."
    run = run_grid(world, trials=103, simulations=2, map="unknown")
    space = run.model.grid_space
    states = [space.index(*cell, p) for p in range(space.planes)]
    assert run.result.known[:, cell[0], cell[1]].all()
    assert np.isinf(run.result.learned().to_float()[:, states]).all()


def test_the_summary_says_the_optimum_is_the_changed_worlds(capsys):
    """two_routes: the short route (10 steps by BFS) is blocked before trial 100, the other
    takes 12; trial 1 ran in the first world, so a bare "optimal path 12" read as if trial 1
    beat the optimum. Both optima from the BFS here."""
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "worlds" / "changing" / "two_routes.toml"
    world = load_world(path)
    before = bfs(world.cells)
    after = bfs(apply_change(world, world.events[0].change).cells)
    assert (before, after) == (10, 12)
    assert main(["run", str(path), "--trials", "120"]) == 0
    text = capsys.readouterr().out
    assert f"optimal path {after} steps (after the last event)" in text
    assert f"  trial 1         {before} steps (reached)" in text
    assert main(["run", "u_trap", "--trials", "2"]) == 0  # no events: the plain line
    assert "(after the last event)" not in capsys.readouterr().out


@pytest.mark.parametrize("command", ["compare", "study"])
def test_a_command_that_refuses_events_writes_nothing(tmp_path, capsys, command):
    """compare refused a world with events only after its recorder had opened: a 100 KB
    recording was left behind an exit 2. Refused before any output now (compare takes
    at_trial events, as study does, and both refuse an at_time_s one)."""
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "worlds" / "changing" / "two_routes.toml"
    timed = tmp_path / "timed" / "w.toml"
    timed.parent.mkdir()
    timed.write_text(path.read_text().replace("at_trial = 100", "at_time_s = 3.0"))
    outputs = (
        ["--record", str(tmp_path / "x.rrd"), "--out", str(tmp_path / "x.json")]
        if command == "compare"
        else ["--out-dir", str(tmp_path / "study")]
    )
    assert main([command, str(timed), "--trials", "2", *outputs]) == 2
    assert f"{command} cannot put [[events]] 1 (at_time_s" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.rglob("*") if p.suffix != ".toml") == ["timed"]


def test_a_robot_run_refuses_its_events_before_it_writes_anything(tmp_path, capsys):
    """Door events on an unknown map with a lidar are refused by robot runs; the CLI opened
    the recording first and left it behind the exit 2."""
    from pathlib import Path

    path = Path(__file__).resolve().parent.parent / "worlds" / "changing" / "door_shut_open.toml"
    out = ["--record", str(tmp_path / "x.rrd"), "--out", str(tmp_path / "x.json")]
    args = ["run", str(path), "--mode", "continuous", "--map", "unknown", "--lidar"]
    assert main([*args, "--trials", "1", *out]) == 2
    assert "door events with a [lidar] on an unknown map" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
