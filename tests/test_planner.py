"""The water-flow rule (eq. 8) on hand-made models, starting with the paper's Fig. 2."""

import numpy as np
import pytest

from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import DecisionStream, WaterFlowPlanner

# Fig. 2: a robot that can only go forward or backward along I A B C D E G
NAMES = "IABCDEG"
I, A, B, C, D, E, G = range(7)  # noqa: E741 - the figure's names


def chain_model() -> TabularModel:
    n = len(NAMES)
    idx = np.arange(n)
    forward = np.minimum(idx + 1, n - 1)
    backward = np.maximum(idx - 1, 0)
    next_state = np.stack([forward, backward], axis=1)
    blocked = np.stack([idx == n - 1, idx == 0], axis=1)
    next_state[blocked] = np.broadcast_to(idx[:, None], blocked.shape)[blocked]
    reward = np.zeros(n)
    reward[G] = 10.0
    return TabularModel(
        coords=idx[:, None].astype(float),
        next_state=next_state,
        blocked=blocked,
        reward=reward,
        obstacle=np.zeros(n, bool),
        terminal=idx == G,
        start=I,
        action_names=("forward", "backward"),
        coord_names=("x",),
    )


# U(D) < U(E) < U(C): D is a local minimum (the figure's shape, numbers of our choosing)
FIG2 = np.array([[9.0, 8.0, 7.0, 5.0, 2.0, 3.0, 0.0]])


def decide(planner, field, state, u=0.0):
    return planner.decide(field, np.array([0]), np.array([state]), np.array([u]))


def test_fig2_c_is_not_a_local_minimum():
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=2.0)
    field = FIG2.copy()
    d = decide(p, field, C)
    assert d.next_state[0] == D and not d.raised[0]
    assert np.array_equal(field, FIG2)


@pytest.mark.parametrize("v", [2.0, 3.0, 1.5])
def test_fig2_d_is_raised_to_v_times_u_e(v):
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=v)
    field = FIG2.copy()
    d = decide(p, field, D)
    assert d.raised[0]
    assert field[0, D] == pytest.approx(v * FIG2[0, E])  # D1D2 = v * EE1
    assert d.next_state[0] == E  # it escapes towards E
    # nothing else changed
    others = np.arange(7) != D
    assert np.array_equal(field[0, others], FIG2[0, others])


def test_release_when_v_below_one():
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=0.5)
    field = FIG2.copy()
    decide(p, field, D)
    assert field[0, D] == pytest.approx(3.0 + (0.5 - 1) * 3.0)


def test_zero_neighbour_branch():
    # min U(s') = 0: U(s) = 0 + (v - 1)|U(s)|
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=2.0)
    field = np.array([[9.0, 8.0, 0.0, -4.0, 0.0, 3.0, 0.0]])
    d = decide(p, field, C)
    assert d.raised[0] and field[0, C] == pytest.approx(4.0)


def test_goal_is_never_raised():
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=2.0)
    field = np.array([[9.0, 8.0, 7.0, 5.0, 4.0, 3.0, 1.0]])
    decide(p, field, G)
    assert field[0, G] == 1.0


def test_blocked_neighbours_count_as_infinite():
    # at I only "forward" is open; even a lower value behind the blocked action is ignored
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=2.0)
    field = np.array([[1.0, 8.0, 7.0, 5.0, 4.0, 3.0, 0.0]])
    d = decide(p, field, I)
    assert d.next_state[0] == A and d.raised[0] and field[0, I] == 16.0


def test_ties_follow_the_uniform_draw():
    p = WaterFlowPlanner.from_model(chain_model(), fill_speed=2.0)
    field = np.array([[9.0, 8.0, 7.0, 5.0, 7.0, 3.0, 0.0]])  # at C: B and D both 7
    assert decide(p, field.copy(), C, u=0.2).next_state[0] == D  # tie 0: forward
    assert decide(p, field.copy(), C, u=0.7).next_state[0] == B  # tie 1: backward
    # a rounding-level difference is still a tie; a real one is not
    field[0, B] = 7.0 * (1 + 1e-14)
    assert decide(p, field.copy(), C, u=0.7).next_state[0] == B
    field[0, B] = 7.0 * (1 + 1e-9)
    assert decide(p, field.copy(), C, u=0.7).next_state[0] == D


def test_batch_equals_one_by_one():
    m = maze_model(load_world("key_door"))
    p = WaterFlowPlanner.from_model(m, 2.0)
    base = potential(m)
    rng = np.random.default_rng(1)
    free = np.flatnonzero(~m.obstacle)
    states = rng.choice(free, 8)
    u = rng.random(8)
    fields = np.tile(base, (8, 1)) * rng.uniform(0.5, 2.0, (8, 1))
    batch = fields.copy()
    d = p.decide(batch, np.arange(8), states, u)
    for i in range(8):
        single = fields[i : i + 1].copy()
        di = p.decide(single, np.array([0]), states[i : i + 1], u[i : i + 1])
        assert di.next_state[0] == d.next_state[i]
        assert np.array_equal(single[0], batch[i])


def test_decision_stream_matches_one_by_one_draws():
    gens = [np.random.default_rng(s) for s in (3, 4)]
    stream = DecisionStream(gens, block=5)
    got = [stream.take(np.array([0, 1])) for _ in range(12)]
    ref = [np.random.default_rng(s) for s in (3, 4)]
    for row in got:
        assert row[0] == ref[0].random() and row[1] == ref[1].random()


def test_the_largest_draw_picks_the_last_tie_and_the_smallest_the_first():
    # tie_pick is floor(u n) for u in [0, 1): for the largest double below 1, u n rounds
    # below n for every n below 2^53 (n - n 2^-53 is more than half an ulp below n, or
    # exact when n is a power of two), so the last tie is reached without a clamp
    import math

    from apf_robot.method.planner import tie_pick

    u = math.nextafter(1.0, 0.0)
    for n in (1, 2, 3, 4, 5, 7, 8, 9, 255, 2**20 + 1):
        assert tie_pick(u, n) == n - 1
        assert tie_pick(0.0, n) == 0
        assert tie_pick((n - 1) / n, n) == n - 1
