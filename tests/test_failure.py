"""Failure states (a model's punishing terminal states, MiniGrid's lava): a trial that enters
one ends ``failed``, in every learner, compiled and in plain Python alike.

The worlds are hand-built corridors whose outcomes are worked out by hand here: the first
draw of a seed's stream (numpy's own generator) and the tie rule ``floor(u * n_ties)``
give the first action; the field is ``+inf`` on a repulsive source (FIRAS at distance 0).
"""

import math

import numpy as np
import pytest

from apf_robot.grid import baselines
from apf_robot.grid.baselines import run_lrta_star, run_plain_apf, run_q_learning, run_random_walk
from apf_robot.grid.compare_learners import LearnerRun, learner_row
from apf_robot.grid.runner import run_waterflow
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.outcomes import FAILED, REACHED, STEP_LIMIT, converged_trial

RIGHT, LEFT = 0, 1
BOTH = ["python", "numba"]  # the two engines (apf_robot.engine)
OTHER = {"python": "numba", "numba": "python"}


def corridor(n: int, start: int, goal: int | None, fail: list[int], **kw) -> TabularModel:
    """``n`` cells in a row, actions right and left (blocked at the ends); reward +1 at the
    goal, -1 (the obstacle reward) on the failure states."""
    right = np.minimum(np.arange(n) + 1, n - 1)
    left = np.maximum(np.arange(n) - 1, 0)
    next_state = np.stack([right, left], axis=1)
    blocked = np.zeros((n, 2), dtype=bool)
    blocked[n - 1, RIGHT] = blocked[0, LEFT] = True
    terminal = np.zeros(n, dtype=bool)
    reward = np.zeros(n)
    failure = np.zeros(n, dtype=bool)
    if goal is not None:
        terminal[goal] = True
        reward[goal] = 1.0
    failure[fail] = True
    reward[fail] = -1.0
    args = dict(
        coords=np.stack([np.zeros(n), np.arange(n, dtype=float)], axis=1),
        next_state=next_state,
        blocked=blocked,
        reward=reward,
        obstacle=np.zeros(n, dtype=bool),
        terminal=terminal,
        start=start,
        action_names=("right", "left"),
        failure=failure,
    )
    args.update(kw)
    return TabularModel(**args)


def first_action(seed: int, stream: int) -> int:
    """The first action of simulation 1 when both actions tie: tie ``floor(u * 2)``."""
    u = seeding.streams(seed, 1, stream)[0].random()
    return int(u * 2)


def q_corridor(seed: int = 0) -> TabularModel:
    """A failure state on the side Q-learning's first (tied, optimistic) move goes, the goal
    two cells the other way: 0 1 [2] 3 4 with the failure at 1 or 3."""
    if first_action(seed, seeding.Q_LEARNING) == LEFT:
        return corridor(5, start=2, goal=4, fail=[1])
    return corridor(5, start=2, goal=0, fail=[3])


def same(a, b):
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.reached, b.reached)
    assert np.array_equal(a.failed, b.failed) and np.array_equal(a.collisions, b.collisions)
    assert [[p.tolist() for p in s] for s in a.paths] == [[p.tolist() for p in s] for s in b.paths]


@pytest.mark.parametrize("engine", BOTH)
def test_q_learnings_first_move_enters_the_failure_state_and_the_trial_ends_there(engine):
    m = q_corridor()
    bad = int(np.flatnonzero(m.failure)[0])
    res = run_q_learning(
        m, simulations=1, trials=3, max_steps=50, seed=0, record_paths=True, engine=engine
    )
    assert res.paths[0][0].tolist() == [2, bad]  # one step, into the failure state
    assert res.steps[0, 0] == 1 and not res.reached[0, 0] and res.failed[0, 0]
    # later trials: that action is worth -1, every other one >= 0 (rewards are 0 but the
    # goal's, the table starts at 1): never again into the failure state, on to the goal
    assert res.outcomes(0) == [FAILED, REACHED, REACHED]
    assert not any(bad in p for p in res.paths[0][1:])
    assert converged_trial(res.steps[0], res.reached[0], m.optimal_steps) != 1


def test_q_learning_failure_is_the_same_compiled_and_in_python():
    m = q_corridor(3)
    runs = [
        run_q_learning(
            m, simulations=4, trials=6, max_steps=40, seed=3, record_paths=True, engine=j
        )
        for j in BOTH
    ]
    same(*runs)
    assert runs[0].failed.any()


def test_q_learning_learns_the_obstacle_reward_with_no_future_at_a_failure_state(monkeypatch):
    seen = {}
    real = baselines.run_batch

    def spy(model, tables, *args, **kw):
        seen["q"] = tables.before[3]  # the Q table, learned in place
        return real(model, tables, *args, **kw)

    monkeypatch.setattr(baselines, "run_batch", spy)
    m = q_corridor()
    bad = int(np.flatnonzero(m.failure)[0])
    run_q_learning(m, simulations=1, trials=1, max_steps=50, seed=0, engine="python")
    a = RIGHT if bad == 3 else LEFT
    # alpha 1: Q = r + 0 (no future beyond a failure state) = the obstacle reward, -1;
    # bootstrapping from the failure state's optimistic 1 would give -1 + 0.99 = -0.01
    assert seen["q"][0, 2 * 2 + a] == -1.0


@pytest.mark.parametrize("engine", BOTH)
def test_the_random_walk_enters_failure_states_and_fails(engine):
    m = corridor(7, start=3, goal=None, fail=[0, 6])
    res = run_random_walk(m, simulations=3, trials=5, max_steps=1000, seed=1, record_paths=True)
    # no goal: every trial of an unbounded walk on 7 cells ends in a failure state
    assert res.failed.all() and not res.reached.any()
    for sim in range(3):
        assert all(int(p[-1]) in (0, 6) for p in res.paths[sim])
        assert all(not np.isin(p[:-1], [0, 6]).any() for p in res.paths[sim])
    same(res, run_random_walk(m, simulations=3, trials=5, max_steps=1000, seed=1,
                              record_paths=True, engine=OTHER[engine]))  # fmt: skip


@pytest.mark.parametrize("engine", BOTH)
def test_lrta_star_knows_the_model_and_never_enters_a_failure_state(engine):
    m = corridor(7, start=3, goal=6, fail=[2])
    res = run_lrta_star(m, heuristic="zero", simulations=6, trials=8, max_steps=200, seed=2,
                        record_paths=True, engine=engine)  # fmt: skip
    assert not res.failed.any() and res.reached.all()
    assert not any(2 in p for s in res.paths for p in s)


@pytest.mark.parametrize("engine", BOTH)
def test_the_method_never_enters_a_failure_state(engine):
    m = corridor(7, start=3, goal=6, fail=[2])
    field = potential(m)
    assert field[2] == math.inf  # a repulsive source: FIRAS at distance 0
    res = run_waterflow(m, field, simulations=4, trials=10, max_steps=200, seed=0,
                        record_paths=True, engine=engine)  # fmt: skip
    assert not res.failed.any() and res.reached.all()
    assert not any(2 in p for s in res.paths for p in s)


def test_the_method_stays_put_rather_than_enter_when_every_neighbour_is_a_failure():
    # 0 [1] 2 3, failure at 0 and 2: both neighbours of the start are +inf
    m = corridor(4, start=1, goal=3, fail=[0, 2])
    res = run_waterflow(m, potential(m), simulations=2, trials=2, max_steps=30, seed=0,
                        record_paths=True)  # fmt: skip
    assert res.outcomes(0) == [STEP_LIMIT, STEP_LIMIT] and not res.failed.any()
    assert all(set(p.tolist()) == {1} for s in res.paths for p in s)
    assert m.optimal_steps is None  # the goal lies behind a failure state


class Outcomes:
    """An observer that keeps the trials' outcomes."""

    def __init__(self):
        self.outcomes = []

    def decision(self, *args):
        pass

    def trial_end(self, steps, outcome, *args):
        self.outcomes.append(outcome)


def test_a_method_on_a_field_that_is_finite_at_a_failure_state_fails_and_says_so():
    # a flat field (not the method's: the failure state is no repulsive source here) ties
    # everywhere, so the method steps into the failure state on the side its draw picks
    m = corridor(5, start=2, goal=4, fail=[1])
    flat = np.zeros(m.n_states)
    runs = [
        run_waterflow(
            m, flat, simulations=1, trials=6, max_steps=60, seed=s, record_paths=True, engine=engine
        )  # fmt: skip
        for s in range(4)
        for engine in BOTH
    ]
    for a, b in zip(runs[::2], runs[1::2], strict=True):
        same(a, b)
    assert any(r.failed.any() for r in runs)
    for r in runs:
        for p, f in zip(r.paths[0], r.failed[0], strict=True):
            assert (int(p[-1]) == 1) == f
    # the observed path (recordings) reports the same outcomes
    obs = Outcomes()
    r = run_waterflow(m, flat, simulations=1, trials=6, max_steps=60, seed=0, observer=obs)
    assert obs.outcomes == runs[0].outcomes(0) and np.array_equal(r.failed, runs[0].failed)


@pytest.mark.parametrize("engine", BOTH)
def test_plain_descent_on_the_field_never_enters_and_on_a_finite_one_does(engine):
    m = corridor(6, start=2, goal=5, fail=[1])
    res = run_plain_apf(
        m, potential(m), simulations=1, trials=2, max_steps=50, seed=0, engine=engine
    )
    assert res.outcomes(0) == [REACHED, REACHED] and res.steps[0].tolist() == [3, 3]
    low = np.array([5.0, 0.0, 1.0, 2.0, 3.0, 4.0])  # the failure state is the lowest
    res = run_plain_apf(m, low, simulations=1, trials=2, max_steps=50, seed=0, engine=engine)
    assert res.outcomes(0) == [FAILED, FAILED] and res.steps[0].tolist() == [1, 1]


def test_failed_trials_are_counted_in_the_learner_rows():
    m = q_corridor()
    res = run_q_learning(m, simulations=2, trials=3, max_steps=50, seed=0)
    row = learner_row(LearnerRun.of("q_learning", {}, res, 1.0), m.optimal_steps)
    n_failed = int(res.failed.sum())
    assert n_failed >= 1
    assert row["outcomes"] == {
        "reached": 6 - n_failed,
        "step_limit": 0,
        "local_minimum": 0,
        "failed": n_failed,
    }


@pytest.mark.parametrize(
    "change, words",
    [
        (dict(failure=np.zeros(4, dtype=bool)), "failure must be a bool array of shape (5,)"),
        (dict(failure=np.zeros(5, dtype=int)), "failure must be a bool array of shape (5,)"),
        (dict(failure=[False] * 5), "failure must be a bool array of shape (5,), got list"),
        (dict(failure=np.eye(1, 5, 4, dtype=bool)[0]), "state 4 is both terminal and a failure"),
        (dict(failure=np.eye(1, 5, 2, dtype=bool)[0]), "start 2 is a failure state"),
        (
            dict(failure=np.eye(1, 5, 0, dtype=bool)[0], obstacle=np.eye(1, 5, 0, dtype=bool)[0]),
            "state 0 is both an obstacle and a failure",
        ),
    ],
)
def test_a_bad_failure_array_is_refused(change, words):
    with pytest.raises(ValueError) as err:
        corridor(5, start=2, goal=4, fail=[], **change)
    assert words in str(err.value)


def test_failure_defaults_to_none_of_the_states():
    m = corridor(5, start=2, goal=4, fail=[])
    args = {k: getattr(m, k) for k in ("coords", "next_state", "blocked", "reward", "obstacle",
                                       "terminal", "start", "action_names")}  # fmt: skip
    plain = TabularModel(**args)
    assert plain.failure.dtype == bool and not plain.failure.any()
    assert plain.ends.tolist() == [0, 0, 0, 0, 1]


# ------------------------------------------------------------------------------ MiniGrid


def test_minigrid_lava_is_a_failure_state_and_q_learning_fails_in_it():
    gymnasium = pytest.importorskip("gymnasium")
    pytest.importorskip("minigrid")
    from apf_robot import from_minigrid
    from apf_robot.gym.minigrid import minigrid_table
    from apf_robot.maze.model import maze_model

    env = gymnasium.make("MiniGrid-LavaGapS5-v0")
    env.reset(seed=0)
    world = from_minigrid(env)
    m = maze_model(world)
    lava = {(r, c) for r, c in world.lava}
    assert lava  # LavaGapS5 has a lava column
    r, c, _ = m.space.cell(np.flatnonzero(m.failure))
    assert set(zip(r.tolist(), c.tolist(), strict=True)) == lava
    assert not (m.failure & m.obstacle).any() and (m.reward[m.failure] < 0).all()
    into = m.failure[m.next_state] & ~m.failure[:, None]  # moves from elsewhere into lava
    assert into.any() and not m.blocked[into].any()  # not blocked
    res = run_q_learning(m, simulations=2, trials=20, max_steps=1000, seed=0)
    assert res.failed.any()
    doc = minigrid_table("MiniGrid-LavaGapS5-v0", [0], trials=20)
    by = {row["learner"]: row for row in doc["rows"]}
    assert by["q_learning"]["failed_trials"] > 0
    assert by["waterflow"]["failed_trials"] == 0 and by["lrta_star_manhattan"]["failed_trials"] == 0
    assert by["waterflow"]["success"]


def test_maze_v0_ends_an_episode_that_enters_lava_with_the_obstacle_reward():
    """Maze-v0 on a MiniGrid world: a step into lava terminates, pays the obstacle reward
    and says failed (it walked on through lava before)."""
    gymnasium = pytest.importorskip("gymnasium")
    pytest.importorskip("minigrid")
    from apf_robot import from_minigrid
    from apf_robot.gym.envs import MazeEnv

    mg = gymnasium.make("MiniGrid-LavaGapS5-v0")
    mg.reset(seed=0)
    env = MazeEnv(world=from_minigrid(mg))
    m = env.model
    into = m.failure[m.next_state] & ~m.failure[:, None] & ~m.blocked
    s, a = (int(v) for v in np.argwhere(into)[0])
    env.reset(seed=0)
    env._state = s  # beside the lava
    obs, reward, terminated, truncated, info = env.step(a)
    assert m.failure[obs] and terminated and not truncated and info["failed"]
    assert reward == float(env.world.param("rewards", "obstacle"))
    _, info = env.reset(seed=0)
    assert info["failed"] is False
