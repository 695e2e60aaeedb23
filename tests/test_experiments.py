"""Grid runs: limits, determinism, memory across trials, independence of simulations."""

import numpy as np

from apf_robot.grid.baselines import run_random_walk
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.outcomes import converged_trial


def setup(name="u_trap"):
    m = maze_model(load_world(name))
    return m, potential(m)


def test_never_enters_an_obstacle_and_moves_are_legal():
    m, u = setup("key_door")
    res = run_waterflow(
        m, u, simulations=3, trials=4, max_steps=3000, seed=2, fill_speed=2.0, record_paths=True
    )
    for sim in res.paths:
        for path in sim:
            assert not m.obstacle[path].any()
            a, b = path[:-1], path[1:]
            legal = (m.next_state[a] == b[:, None]) & ~m.blocked[a]
            assert legal.any(axis=1).all()
    assert (res.collisions == 0).all()


def test_trials_end_within_their_limit():
    m, u = setup("key_door")
    res = run_waterflow(m, u, simulations=4, trials=3, max_steps=150, seed=0, fill_speed=2.0)
    assert (res.steps <= 150).all()
    assert (res.steps[~res.reached] == 150).all()
    assert not res.reached[:, 0].any()  # nobody learns this maze in 150 steps


def test_same_seed_same_results_other_seed_other_results():
    m, u = setup("key_door")
    a = run_waterflow(m, u, simulations=5, trials=10, max_steps=10000, seed=11, fill_speed=2.0)
    b = run_waterflow(m, u, simulations=5, trials=10, max_steps=10000, seed=11, fill_speed=2.0)
    c = run_waterflow(m, u, simulations=5, trials=10, max_steps=10000, seed=12, fill_speed=2.0)
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.fields, b.fields)
    assert not np.array_equal(a.steps, c.steps)


def test_a_simulation_does_not_depend_on_its_batch():
    m, u = setup("key_door")
    small = run_waterflow(m, u, simulations=2, trials=6, max_steps=10000, seed=4, fill_speed=2.0)
    big = run_waterflow(m, u, simulations=7, trials=6, max_steps=10000, seed=4, fill_speed=2.0)
    assert np.array_equal(small.steps, big.steps[:2])


def test_raised_potentials_persist_across_trials():
    m, u = setup("u_trap")
    res = run_waterflow(
        m, u, simulations=1, trials=2, max_steps=10000, seed=0, fill_speed=2.0, record_paths=True
    )
    # trial 1 falls into the cup and fills it; trial 2 remembers and is shorter
    assert res.raised[0, 0] > 0
    assert res.steps[0, 1] < res.steps[0, 0]
    assert (res.fields[0] >= u).all() and (res.fields[0] > u).sum() >= res.raised[0, 0] // 4


def test_each_simulation_starts_from_the_untouched_field():
    m, u = setup("u_trap")
    before = u.copy()
    one = run_waterflow(m, u, simulations=1, trials=5, max_steps=10000, seed=0, fill_speed=2.0)
    assert np.array_equal(u, before)  # the caller's field is not modified
    again = run_waterflow(m, u, simulations=1, trials=5, max_steps=10000, seed=0, fill_speed=2.0)
    assert np.array_equal(one.steps, again.steps)
    # trial 1 of every simulation of a batch is what a lone agent does on the untouched
    # field with that simulation's stream (replayed here one decision at a time)
    many = run_waterflow(m, u, simulations=4, trials=5, max_steps=10000, seed=0, fill_speed=2.0)
    planner = WaterFlowPlanner.from_model(m, 2.0)
    for k in range(4):
        rng = seeding.stream(0, k, seeding.PLANNER)
        field, s, steps = u[None, :].copy(), m.start, 0
        while not m.terminal[s]:
            s = int(
                planner.decide(
                    field, np.array([0]), np.array([s]), np.array([rng.random()])
                ).next_state[0]
            )
            steps += 1
        assert many.steps[k, 0] == steps


def test_learned_field_can_be_handed_on():
    m, u = setup("u_trap")
    learn = run_waterflow(m, u, simulations=1, trials=100, max_steps=10000, seed=0, fill_speed=2.0)
    go = run_waterflow(
        m, learn.fields[0], simulations=1, trials=1, max_steps=100, seed=1, fill_speed=2.0
    )
    assert go.reached[0, 0] and go.steps[0, 0] == 29


def test_converged_trial():
    s = np.array([50, 40, 29, 31, 29, 29, 29])
    assert converged_trial(s, np.ones(7, bool), 29) == 5
    assert converged_trial(s, np.ones(7, bool), 28) is None
    assert converged_trial(np.array([29, 29]), np.array([True, True]), 29) == 1
    assert converged_trial(s, np.ones(7, bool), None) is None


def test_random_walk_collides_and_sometimes_arrives():
    m, _ = setup("u_trap")
    res = run_random_walk(m, simulations=20, max_steps=5000, seed=0)
    assert (res.collisions > 0).all()
    assert res.reached.any()
    assert (res.steps[res.reached] >= 29).all()


def test_the_serpentine_corridor_is_optimal_first_then_longer_then_settles():
    # the method's nature on a 1-cell-wide corridor (README: "Why a later trial can be
    # longer than the first"): the optimum is the corridor's length, counted here by hand:
    # 7 runs of 19 cells, 6 turns of 2 cells between runs, minus the start cell
    optimum = 7 * 19 + 6 * 1 - 1
    m = maze_model(load_world("serpentine"))
    res = run_waterflow(
        m, potential(m), simulations=6, trials=90, max_steps=10000, seed=0, fill_speed=2.0
    )
    assert (res.steps[:, 0] == optimum).all()  # trial 1 walks it without turning back
    assert (res.steps[:, 1:20] > optimum).all()  # then the filled climbs send it back
    conv = [converged_trial(res.steps[i], res.reached[i], optimum) for i in range(6)]
    assert all(c is not None and 40 <= c <= 85 for c in conv)


class _Watcher:
    """The smallest observer: it counts what it is told."""

    def __init__(self):
        self.decisions, self.ends = 0, []

    def decision(self, state, planned, raised, old, new, field, t=0.0):
        self.decisions += 1

    def trial_end(self, steps, outcome, collisions, raised, field, sim_time=0.0, counts=None):
        self.ends.append((steps, outcome, collisions))


def test_an_observed_boxed_in_agent_collides_every_step_like_the_batch_path():
    # state 0 has both its actions blocked, so every decision stays put and collides
    from apf_robot.method.model import TabularModel

    m = TabularModel(
        coords=np.array([[0.0], [1.0], [2.0]]),
        next_state=np.array([[0, 0], [2, 0], [2, 2]]),
        blocked=np.array([[True, True], [False, True], [True, True]]),
        reward=np.array([0.0, 0.0, 10.0]),
        obstacle=np.zeros(3, bool),
        terminal=np.array([False, False, True]),
        start=0,
        action_names=("right", "left"),
        coord_names=("x",),
    )
    u = potential(m)
    watch = _Watcher()
    seen = run_waterflow(
        m, u, simulations=1, trials=2, max_steps=7, seed=0, fill_speed=2.0, observer=watch
    )
    batch = run_waterflow(m, u, simulations=1, trials=2, max_steps=7, seed=0, fill_speed=2.0)
    assert seen.collisions.tolist() == batch.collisions.tolist() == [[7, 7]]
    assert watch.decisions == 14 and watch.ends == [(7, "step_limit", 7)] * 2
