"""The belief of a world the agent does not know (`apf_robot.grid.belief`): the local field
after discoveries against the full field of a believed model built here, by hand, from the
true model and the known cells."""

import math

import numpy as np
import pytest

import apf_robot as apf
from apf_robot import engine
from apf_robot.errors import ArgumentError
from apf_robot.grid import belief as B
from apf_robot.maze.generate import maze_world
from apf_robot.method import field as F
from apf_robot.method.model import TabularModel
from tests.helpers import world_from


def model_by_hand(world, known):
    """The believed model's field inputs, from the true model: a state's reward and
    obstacle flag are the truth's where its cell is known, 0 and free elsewhere (the goal's
    reward is kept: it is known)."""
    truth = apf.maze_model(world)
    space = truth.grid_space
    cell_known = np.broadcast_to(known, space.shape).reshape(-1)
    reward = np.where(cell_known | truth.terminal, truth.reward, 0.0)
    return TabularModel.on_space(
        space,
        truth.next_state,
        truth.blocked,
        reward,
        truth.obstacle & cell_known,
        truth.terminal,
        truth.start,
        truth.action_names,
    )


def full_field(world, known):
    return F.potential(
        model_by_hand(world, known),
        world.param("field", "rho0"),
        world.param("field", "quadratic_radius"),
    )


def assert_close(local, full):
    # the same terms added in another order (the module docstring): 1e-12 relative
    assert np.array_equal(np.isinf(local), np.isinf(full))
    fin = np.isfinite(full)
    np.testing.assert_allclose(local[fin], full[fin], rtol=1e-12, atol=0)


def walk(belief, rng, steps, radius):
    """Sense along a random walk of the true model; the number of new obstacle cells."""
    truth = belief.truth
    space = truth.grid_space
    s = truth.start
    total = 0
    for _ in range(steps):
        r, c, _ = space.cell(int(s))
        total += belief.sense(r, c, radius)
        s = truth.next_state[s, rng.integers(truth.n_actions)]
    return total


WORLDS = [
    pytest.param(lambda: apf.load_world("key_door"), id="key_door"),
    pytest.param(lambda: maze_world(21, 31, seed=3), id="maze21x31"),
]


@pytest.mark.parametrize("make", WORLDS)
@pytest.mark.parametrize("radius", [1, 3])
@pytest.mark.parametrize("copy", ["python"] + (["numba"] if engine.numba_usable() else []))
def test_the_local_field_is_the_full_field_of_the_believed_model(make, radius, copy):
    world = make()
    rng = np.random.default_rng(11)
    with engine.using(copy):
        b = B.believe(world)
        assert b.known.sum() == 2 * sum(world.shape) - 4  # the border only
        assert np.array_equal(b.field, full_field(world, b.known))  # one full field
        obstacles_by_hand = 0
        for _ in range(6):
            before = b.known.copy()
            found = walk(b, rng, 40, radius)
            new = b.known & ~before
            obstacles_by_hand += int((new & (world.walls | world.door_mask)).sum())
            assert found == int((new & (world.walls | world.door_mask)).sum())
            assert_close(b.field, full_field(world, b.known))
        assert obstacles_by_hand > 0
        # the rest of the map in a few batches: the full field of the true model
        cells = np.flatnonzero(~b.known)
        for part in np.array_split(rng.permutation(cells), 3):
            b.discover(part)
        assert b.known.all()
        assert_close(b.field, F.potential(apf.maze_model(world), b.rho0, b.quadratic_radius))
    # the believed model the module builds has the field of the one built here, exactly
    some = B.border(world.shape) | (rng.random(world.shape) < 0.5)
    assert np.array_equal(
        F.potential(B.believed_model(world, some), b.rho0), full_field(world, some)
    )


def test_raised_potentials_are_kept_and_a_raised_wall_drops_its_raise():
    world = world_from(
        """
        #######
        #S....#
        #..#..#
        #....G#
        #######
        """
    )
    b = B.believe(world)
    space = b.truth.grid_space
    wall = space.index(2, 3)
    near = space.index(1, 2)  # distance sqrt(2) from the wall
    far = space.index(1, 1)  # distance sqrt(5), within rho0 = 3, not raised
    m = b.potentials.mantissa
    m[near] += 1000.0  # the water memory
    m[wall] += 50.0
    raised_near, raised_far = m[near], m[far]
    assert b.discover(np.array([2 * 7 + 3])) == 1
    rho0, gain = 3.0, 1.0
    term = 0.5 * gain * (1 / math.sqrt(2) - 1 / rho0) ** 2
    assert m[near] == raised_near + term
    assert m[far] == raised_far + 0.5 * gain * (1 / math.sqrt(5) - 1 / rho0) ** 2
    assert m[wall] == math.inf
    # a second discovery of the same cell changes nothing
    before = m.copy()
    assert b.discover(np.array([2 * 7 + 3, 1 * 7 + 1])) == 0
    assert np.array_equal(before, m)


def test_a_world_whose_only_walls_are_its_border_has_nothing_to_discover():
    world = world_from("#######\n#S....#\n#.....#\n#....G#\n#######")
    b = B.believe(world)
    full = F.potential(apf.maze_model(world), b.rho0)
    assert np.array_equal(b.field, full)
    assert b.discover(np.arange(world.cells.size)) == 0
    assert np.array_equal(b.field, full)


def test_bad_cells_are_refused():
    b = B.believe(apf.load_world("key_door"))
    for bad in (np.array([-1]), np.array([10**6]), np.array([1.5])):
        with pytest.raises(ArgumentError, match="cells: must be flat cell indices"):
            b.discover(bad)
    with pytest.raises(ArgumentError, match="known: must be a bool array"):
        B.believe(apf.load_world("key_door"), np.zeros((3, 3), bool))


def test_obstacles_a_sensor_reports_are_believed_whatever_the_truth():
    picture = """
        #######
        #S....#
        #.....#
        #....G#
        #######
        """
    world = world_from(picture)
    walled = world_from(picture.replace("#S....#", "#S.#..#"))  # (1, 3) a wall
    b = B.believe(world)
    cell = np.array([1 * 7 + 3])
    assert b.add_obstacles(cell) == 1
    known = B.border(world.shape)
    known[1, 3] = True
    assert_close(b.field, full_field(walled, known))
    assert b.add_obstacles(cell) == 0  # reported again: counted once
    assert_close(b.field, full_field(walled, known))


def test_a_reported_door_is_an_obstacle_without_the_key_only():
    world = apf.load_world("key_door")
    (door,) = world.doors[:1]
    cell = np.array([door[0] * world.shape[1] + door[1]])
    by_truth, by_report = B.believe(world), B.believe(world)
    assert by_truth.discover(cell) == by_report.add_obstacles(cell) == 1
    assert by_truth.potentials.equal(by_report.potentials)
