"""Every figure the paper publishes about its maze, checked on the reconstruction.

Numbers come from the paper (section 3); the optimum from a breadth-first search written
here, over the map picture alone, independent of the package's model and field.
"""

import numpy as np
import pytest

from apf_robot.grid.runner import run_waterflow
from apf_robot.grid.table1 import table1
from apf_robot.maze.components import reachable_cells
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.method.model import shortest_path_length
from apf_robot.outcomes import converged_trial
from tests.helpers import bfs


@pytest.fixture(scope="module")
def world():
    return load_world("key_door")


@pytest.fixture(scope="module")
def model(world):
    return maze_model(world)


def test_size_and_states(world, model):
    assert world.shape == (25, 28)
    assert model.n_states == 1400
    cells = world.cells
    assert (cells[0] == "#").all() and (cells[-1] == "#").all()
    assert (cells[:, 0] == "#").all() and (cells[:, -1] == "#").all()


def test_repulsive_sources(world, model):
    assert (world.cells == "#").sum() == 204
    assert len(world.doors) == 3
    rep = model.repulsive_sources
    assert rep.size == 411
    has_key = model.coords[rep, 2]
    assert (has_key == 1).sum() == 204
    assert (has_key == 0).sum() == 207
    assert model.attractive_sources.size == 1


def test_goal_position(world, model):
    # the paper's S+ = {(24, 27, 1)}, 1-based
    assert (world.goal[0] + 1, world.goal[1] + 1) == (24, 27)
    (goal,) = model.attractive_sources
    assert tuple(model.coords[goal]) == (23, 26, 1)


def test_optimal_path_is_83(world, model):
    assert bfs(world.cells) == 83
    assert shortest_path_length(model) == 83


def test_door_is_the_only_way_through(world):
    no_door = ~world.walls & ~world.door_mask
    assert not reachable_cells(no_door, world.start)[world.goal]
    # and each door cell alone would connect the two sides
    for d in world.doors:
        one = no_door.copy()
        one[d] = True
        assert reachable_cells(one, world.start)[world.goal]


def test_key_is_a_real_detour(world, model):
    # the key is far from the straight segment between the start and the door
    s = np.array(world.start, float)
    door = np.mean(world.doors, axis=0)
    k = np.array(world.key, float)
    t = np.clip(np.dot(k - s, door - s) / np.dot(door - s, door - s), 0, 1)
    assert np.linalg.norm(k - (s + t * (door - s))) > 10
    # the optimum is much longer than walking straight to the goal with no key
    assert shortest_path_length(model) > 1.5 * (
        abs(world.goal[0] - world.start[0]) + abs(world.goal[1] - world.start[1])
    )


def test_keyless_agent_falls_into_local_minima_first(world, model):
    res = run_waterflow(
        model,
        potential(model),
        simulations=1,
        trials=1,
        max_steps=10000,
        seed=0,
        fill_speed=2.0,
        record_paths=True,
    )
    path = res.paths[0][0]
    key_step = int(np.argmax(model.coords[path, 2] == 1))
    assert key_step > 0
    # fields are only raised at local minima: count raises made before the key was taken
    u0 = potential(model)
    raised = np.flatnonzero(res.fields[0] != u0)
    keyless_raised = raised[model.coords[raised, 2] == 0]
    assert keyless_raised.size > 20
    assert key_step > 3 * 22  # it wandered far longer than the 22 steps straight to the key


def test_early_trials_cost_hundreds_to_thousands_of_steps(model):
    res = run_waterflow(
        model, potential(model), simulations=10, trials=15, max_steps=10000, seed=0, fill_speed=2.0
    )
    assert res.reached.all()
    assert np.all((res.steps[:, 0] >= 300) & (res.steps[:, 0] <= 3000))
    assert np.median(res.steps.max(axis=1)) <= 5000


LEARNING_TRIALS = 70  # every one of 100 simulations has settled by then (latest: 60)


@pytest.mark.slow
def test_every_simulation_converges_to_the_optimum(model):
    res = run_waterflow(
        model,
        potential(model),
        simulations=100,
        trials=LEARNING_TRIALS,
        max_steps=10000,
        seed=0,
        fill_speed=2.0,
    )
    conv = [converged_trial(res.steps[i], res.reached[i], 83) for i in range(100)]
    assert all(c is not None for c in conv)
    assert max(conv) <= LEARNING_TRIALS - 5  # at least five optimal trials at the end


@pytest.mark.slow
def test_table1_test_trial(model):
    rows, _ = table1(
        model,
        potential(model),
        simulations=100,
        trials=LEARNING_TRIALS,
        max_steps=10000,
        test_step_limit=100,
        seed=0,
        fill_speed=2.0,
        optimal=83,
    )
    ours = rows[1]
    assert (ours["L1"], ours["P1"], ours["L2"], ours["P2"]) == (83, 100, 83, 100)
    walk = rows[0]
    assert walk["step_limit"] == 10000 and 0 <= walk["P1"] < 100 and walk["P2"] == 0
