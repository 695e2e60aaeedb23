"""The planner's moves after a change the robot is not told of
(`apf_robot.robot.sensed_change.untold`): a changed cell it knew (here a wall, freed) is
unknown again, so under the free-space assumption the move into it is open, and the
planner is rebuilt on those moves; a change of a cell it did not know leaves the planner as
it was. Expectations by hand on a 2x5 room; the action into the cell is found in the
changed world's own model, where the cell is free."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from apf_robot.grid.belief import believe, believed_model
from apf_robot.maze.events import apply_change
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.robot.sensed_change import untold

PIC = 'map = """\n#######\n#S.#.G#\n#.....#\n#######\n"""\n'


def _loop(world, known):
    belief = believe(world, known)
    planner = WaterFlowPlanner.from_model(believed_model(world, known))
    return SimpleNamespace(world=world, model=None, belief=belief, omap=None, resense=None,
                           planning_known=known.copy(), planner=planner)  # fmt: skip


def _border(world):
    known = np.zeros(world.shape, dtype=bool)
    known[0, :] = known[-1, :] = known[:, 0] = known[:, -1] = True
    return known


def test_a_freed_wall_the_robot_knew_opens_its_move_in_the_rebuilt_planner():
    world = parse_world(PIC + "[[events]]\nat_trial = 2\nfree = [[1, 3]]\n")
    after = apply_change(world, world.events[0].change)
    truth = maze_model(after)
    s, into = truth.space.index(1, 2), truth.space.index(1, 3)  # key plane 0: no key here
    east = int(np.flatnonzero(truth.next_state[s] == into)[0])
    known = _border(world)
    known[1, 3] = True  # the wall was found before the event
    loop = _loop(world, known)
    before = loop.planner
    assert before.blocked[s, east]  # a known wall: the move into it is blocked
    untold(loop, after)
    assert not loop.planning_known[1, 3]
    assert loop.planner is not before
    assert not loop.planner.blocked[s, east] and loop.planner.next_state[s, east] == into
    # out of the other cells, the moves that changed are the three into (1, 3), from its
    # free neighbours (1, 2), (1, 4) and (2, 3)
    opened = loop.planner.blocked != before.blocked
    opened[into] = False  # the moves out of (1, 3) itself
    want = {(truth.space.index(*c), into) for c in ((1, 2), (1, 4), (2, 3))}
    assert {(int(a), int(truth.next_state[a, b])) for a, b in np.argwhere(opened)} == want
    assert int(opened.sum()) == 3 and not loop.planner.blocked[opened].any()


def test_a_change_of_a_cell_the_robot_did_not_know_leaves_its_planner():
    world = parse_world(PIC + "[[events]]\nat_trial = 2\nfree = [[1, 3]]\n")
    after = apply_change(world, world.events[0].change)
    loop = _loop(world, _border(world))  # (1, 3) never sensed: believed free already
    before = loop.planner
    untold(loop, after)
    assert loop.planner is before
