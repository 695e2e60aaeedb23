"""Events on a map the robot does not know (issue 26 item 1, docs/changing-worlds.md): the
physics changes at the event, and the robot learns of it only by sensing it, with its
lidar's occupancy map or, without one, from its reported cells as the grid does."""

from __future__ import annotations

import numpy as np
import pytest

from apf_robot.errors import WorldError
from apf_robot.maze.events import apply_change
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.runs import run_grid, run_robot
from tests.helpers import bfs

ROUTES = "worlds/changing/two_routes.toml"
UNKNOWN = "[knowledge]\nmap = 'unknown'\n"

# two routes round a block of wall, both corridors two cells wide (the lidar's occupancy map
# makes false obstacles in two_routes' one-cell corridors, events or not): the top one 12
# steps, the bottom one 18 (by the BFS of the tests)
WIDE = '''map = """
############
#S.........#
#..........#
#..######..#
#..######.G#
#..######..#
#..######..#
#..........#
#..........#
############
"""
[lidar]
'''
TOP = [[1, 5], [2, 5]]  # the top corridor's two cells at column 5


def wide(event: str, cells=None) -> object:
    pic = WIDE
    if cells is not None:  # the top corridor drawn blocked
        pic = pic.replace("#S.........#\n#..........#", "#S...#.....#\n#....#.....#")
    return parse_world(pic + UNKNOWN + event)


def field_at(run, world, cells) -> np.ndarray:
    space = maze_model(world).space
    return run.run.potentials.to_float()[[space.index(r, c) for r, c in cells]]


def test_a_block_on_the_route_is_sensed_by_the_lidar_and_the_robot_settles_on_the_new_optimum():
    world = wide(f"[[events]]\nat_trial = 3\nblock = {TOP}\n")
    before, after = bfs(world.cells), bfs(apply_change(world, world.events[0].change).cells)
    assert (before, after) == (12, 18)
    run = run_robot(world, trials=12, seed=0, max_steps=300)
    trials = run.run.trials
    assert all(t.outcome == "reached" for t in trials)
    assert [t.steps for t in trials[:2]] == [before, before]  # the short route, learned
    # trial 3 meets the block unannounced: it finds it with its scans, longer than the BFS
    assert trials[2].steps > after and trials[2].discovered >= 2
    # the water fills the old route over a few trials (seed 0: 26, 18, 24, 30), then the
    # run is settled on the new optimum (from trial 8 on)
    assert [t.steps for t in trials[7:]] == [after] * 5
    assert sum(t.collisions for t in trials) == 0 and sum(t.false_obstacles for t in trials) == 0
    # the blocked cells are the occupancy map's obstacles and walls of the field (+inf)
    assert all(run.run.obstacles[r, c] for r, c in TOP)
    assert np.isinf(field_at(run, world, TOP)).all()


def test_a_freed_wall_is_sensed_free_by_the_lidar_and_its_route_is_taken():
    world = wide(f"[[events]]\nat_trial = 3\nfree = {TOP}\n", cells="blocked")
    before, after = bfs(world.cells), bfs(apply_change(world, world.events[0].change).cells)
    assert (before, after) == (18, 12)
    run = run_robot(world, trials=4, seed=0, max_steps=300)
    trials = run.run.trials
    assert all(t.outcome == "reached" for t in trials)
    # before the event the top corridor is a wall the lidar found (+inf in the field) ...
    assert min(t.steps for t in trials[:2]) >= before
    # ... after it the scans find the cells free (made unknown at the event, then two
    # misses each), the field's walls there are removed, and the short route is driven.
    # With sensed_free made a no-op the cells stayed +inf and no trial took 12 steps.
    assert trials[3].steps == after
    assert np.isfinite(field_at(run, world, TOP)).all()
    # sensed free, they stay unknown, as every free cell of the lidar's map does
    assert not run.run.obstacles[tuple(np.array(TOP).T)].any()
    assert not run.run.known[tuple(np.array(TOP).T)].any()


def test_without_a_lidar_the_robot_senses_the_block_as_the_grid_does():
    """two_routes blocked before trial 3, map unknown, no lidar: at no noise the robot
    makes the unknown grid run's decisions across the event (the grid's own test holds the
    grid to the BFS), and settles on the new optimum."""
    world = parse_world(open(ROUTES).read().replace("at_trial = 100", "at_trial = 3") + UNKNOWN)
    run = run_robot(world, trials=6, seed=0)
    grid = run_grid(world, trials=6, seed=0)
    steps = [t.steps for t in run.run.trials]
    assert steps == grid.steps[0].tolist()
    assert all(t.outcome == "reached" for t in run.run.trials)
    after = bfs(apply_change(world, world.events[0].change).cells)
    assert after == 12 and steps[-2:] == [after, after]
    assert np.isinf(field_at(run, world, [(1, 4)])).all() and run.run.known[1, 4]


def test_an_at_time_event_on_an_unknown_map_is_met_by_sensing_and_forgotten_after_the_trial():
    world = parse_world(open(ROUTES).read().replace("at_trial = 100", "at_time_s = 3.0") + UNKNOWN)
    run = run_robot(world, trials=2, seed=0)
    space = maze_model(world).space
    assert all(t.outcome == "reached" for t in run.run.trials)
    assert sum(t.collisions for t in run.run.trials) == 0
    second = run.run.trials[1]
    assert second.time_events[0][0] == 1
    cells = [space.cell(s)[:2] for s, _ in second.decisions]
    # the robot is not told: it drives up to the block's neighbour (1, 3), where it senses
    # the wall, and turns back; it never enters the blocked cell
    assert (1, 3) in cells and (1, 4) not in cells and (6, 4) in cells
    # the trial ended in the world it began in: the block's cell unknown again
    assert not run.run.known[1, 4]


def test_door_events_on_an_unknown_map_with_a_lidar_are_refused_in_one_line():
    pic = 'map = """\n#######\n#SK.DG#\n#######\n"""\n[lidar]\n'
    world = parse_world(pic + UNKNOWN + '[[events]]\nat_trial = 2\ndoor = "shut"\n')
    with pytest.raises(WorldError, match="door events with a .lidar. on an unknown map") as e:
        run_robot(world, trials=2)
    assert "\n" not in str(e.value)


def test_without_a_lidar_a_freed_wall_is_re_sensed_free_as_on_the_grid():
    from apf_robot.grid.belief import believed_field

    pic = 'map = """\n#########\n#S.#...G#\n#.......#\n#########\n"""\n'
    world = parse_world(pic + UNKNOWN + "[[events]]\nat_trial = 3\nfree = [[1, 3]]\n")
    space = maze_model(world).space
    cell = space.index(1, 3)
    before = run_robot(world, trials=2, seed=0)
    assert before.run.known[1, 3] and np.isinf(before.run.potentials.to_float()[cell])
    run = run_robot(world, trials=4, seed=0)
    assert [t.steps for t in run.run.trials] == run_grid(world, trials=4, seed=0).steps[0].tolist()
    # sensed again from (2, 3) in trial 3: free, and never visited since, so its potential
    # is the full field (eqs. 5-7) of what the robot now believes, computed from scratch
    after = apply_change(world, world.events[0].change)
    assert run.run.known[1, 3]
    want = believed_field(after, run.run.known)[cell]
    assert np.isfinite(want)
    assert np.isclose(run.run.potentials.to_float()[cell], want, rtol=1e-12, atol=0)


def test_a_freed_cell_is_sensed_free_after_two_misses_not_at_the_event():
    """The mirrored threshold by hand (octomap's numbers: a miss logit(0.4), the threshold
    logit(0.65)): a freed cell made unknown at the event (log-odds 0) is not free yet, nor
    after one miss (-0.41 > -0.62), and is after two (-0.81): only then is its +inf removed
    from the field. With the rule made ``logodds <= 0`` the whole file stayed green."""
    from types import SimpleNamespace

    from apf_robot.grid.belief import believe
    from apf_robot.robot.sensed_change import sensed_free, untold

    world = parse_world('map = """\n#######\n#S.#.G#\n#.....#\n#######\n"""\n'
                        "[[events]]\nat_trial = 2\nfree = [[1, 3]]\n")  # fmt: skip
    after = apply_change(world, world.events[0].change)
    known = np.zeros(world.shape, dtype=bool)
    known[0, :] = known[-1, :] = known[:, 0] = known[:, -1] = True
    known[1, 3] = True  # the wall was found before the event
    belief = believe(world, known)
    at = maze_model(world).space.index(1, 3)
    assert np.isinf(belief.field[at])
    omap = SimpleNamespace(
        logodds=np.zeros(world.shape),
        obstacle=np.zeros(world.shape, dtype=bool),
        threshold=np.log(0.65 / 0.35),
    )
    loop = SimpleNamespace(world=world, model=None, belief=belief, omap=omap, resense=None,
                           planning_known=known.copy(), planner=None)  # fmt: skip
    untold(loop, after)
    assert not loop.belief.known[1, 3] and loop.resense[1, 3]
    miss = np.log(0.4 / 0.6)
    for logodds, freed in ((0.0, 0), (miss, 0), (2 * miss, 1)):
        omap.logodds[1, 3] = logodds
        assert sensed_free(loop) == freed
        assert np.isfinite(loop.belief.field[at]) == bool(freed)
    assert not loop.resense[1, 3] and not loop.belief.known[1, 3]  # free, still unknown
