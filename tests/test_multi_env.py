"""The team as a PettingZoo ParallelEnv (issue 26, docs/teams.md)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

pytest.importorskip("pettingzoo")

from pettingzoo.test import parallel_api_test  # noqa: E402

from apf_robot.errors import InputError  # noqa: E402
from apf_robot.gym import MultiRobotEnv  # noqa: E402
from apf_robot.maze.world import parse_world  # noqa: E402

EIGHT = '''
map = """
##########
#S.......#
#........#
#...##...#
#...##...#
#........#
#.......G#
##########
"""
''' + "".join(
    f"[[robots]]\nstart = [{r}, {c}]\ngoal = [{g}, {h}]\n"
    for (r, c), (g, h) in [
        ((1, 8), (6, 1)), ((6, 1), (1, 8)), ((6, 8), (1, 1)), ((1, 4), (6, 5)),
        ((6, 4), (1, 5)), ((3, 1), (4, 8)), ((4, 8), (3, 1)),
    ]
)  # fmt: skip


def test_the_env_passes_the_parallel_api_test_without_warnings():
    env = MultiRobotEnv("worlds/teams/key_door_team.toml", max_cycles=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a live agent missing from a dict is a warning there
        parallel_api_test(env, num_cycles=100)


def test_a_random_rollout_of_eight_robots_runs_to_termination():
    world = parse_world(EIGHT)
    env = MultiRobotEnv(world, max_cycles=400)
    assert len(env.possible_agents) == 8
    obs, _ = env.reset(seed=1)
    walls = world.walls
    steps, terminated = 0, set()
    while env.agents:
        actions = {a: int(env.action_space(a).sample()) for a in env.agents}
        obs, rew, term, trunc, _ = env.step(actions)
        steps += 1
        terminated |= {a for a, t in term.items() if t}
        on = [tuple(o[3 + 2 * i : 5 + 2 * i]) for o in obs.values() for i in range(8)]
        cells = {c for c in on if c != (-1, -1)}
        assert all(not walls[c] for c in cells)
        for a, o in obs.items():
            assert env.observation_space(a).contains(o)
            if term[a]:  # the goal reward, and the robot has left the world
                assert rew[a] == 10.0 and tuple(o[3 + 2 * env.possible_agents.index(a) :][:2]) == (
                    -1,
                    -1,
                )
        # no two live robots in one cell (read off one agent's view: all see the same)
        one = next(iter(obs.values()))
        seen = [tuple(one[3 + 2 * i : 5 + 2 * i]) for i in range(8)]
        live = [c for c in seen if c != (-1, -1)]
        assert len(live) == len(set(live))
    assert steps <= 400 and not env.agents
    assert terminated  # some robot reached its goal on the way (seed 1)


def test_the_door_opens_for_every_agent_once_one_has_the_key():
    env = MultiRobotEnv("worlds/teams/key_door_team.toml", max_cycles=10)
    env.reset(seed=0)
    assert not env._open((12, 18))  # a door cell, shut
    env._key = True
    assert env._open((12, 18))


def test_bad_arguments_are_refused():
    with pytest.raises(InputError, match="max_cycles: must be a whole number >= 1"):
        MultiRobotEnv("worlds/teams/corridor_swap.toml", max_cycles=0)
    env = MultiRobotEnv("worlds/teams/corridor_swap.toml")
    env.reset()
    with pytest.raises(InputError, match="must be 0-4, got 7"):
        env.step({"robot 1": 7})
    np.testing.assert_array_equal(env._observe("robot 1"), [0, 2, 11, 2, 1, 2, 11])


def test_actions_that_are_no_whole_number_or_of_no_live_agent_are_refused():
    env = MultiRobotEnv("worlds/teams/corridor_swap.toml", max_cycles=np.int64(5))
    env.reset(seed=0)
    before = env._observe("robot 1").tolist()
    for bad, words in [
        ({"robot 1": "x"}, r"actions\['robot 1'\]: must be 0-4, got x"),  # a bare ValueError
        ({"robot 1": 1.7}, r"must be 0-4, got 1.7"),  # was cut to 1 and made
        ({"robot 1": True}, r"must be 0-4, got True"),
        ({"robot 9": 1}, r"'robot 9' is no live agent"),  # was ignored
    ]:
        with pytest.raises(InputError, match=words):
            env.step(bad)
    assert env._observe("robot 1").tolist() == before  # refused before any move
    env.step({"robot 1": np.int64(4)})  # numpy's whole numbers are actions


def test_a_world_with_events_is_refused_not_run_as_if_it_never_changed():
    with pytest.raises(InputError, match=r"a PettingZoo environment does not apply \[\[events\]\]"):
        MultiRobotEnv("worlds/changing/two_routes.toml")
