"""Reward shaping with the learned field (Ng, Harada and Russell 1999): over any episode the
shaping terms sum, discounted, to ``gamma^T Phi(s_T) - Phi(s_0)`` with ``Phi = 0`` at a
terminal state, where ``Phi`` is computed here from the field's array and the agent's true
state read here from the env (not from the wrapper)."""

import warnings

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("minigrid")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from helpers import world_from  # noqa: E402
from minigrid.wrappers import ImgObsWrapper  # noqa: E402

from apf_robot import from_minigrid, run_grid  # noqa: E402
from apf_robot.errors import ArgumentError, InputError  # noqa: E402
from apf_robot.gym import MAZE_ID, PotentialShaping  # noqa: E402
from apf_robot.gym.layout import FixedLayout  # noqa: E402
from apf_robot.gym.minigrid import DROP, LEFT, TOGGLE, _read, plan_actions  # noqa: E402
from apf_robot.gym.shaping import shaping_potential  # noqa: E402
from apf_robot.method.potentials import Potentials  # noqa: E402

GAMMA = 0.9  # far from 1, so a term missing its gamma shows in the sums
DOORKEY = "MiniGrid-DoorKey-5x5-v0"
WRAPPED = r".*is different from the unwrapped version"
KEYED = """
#######
#S.D.G#
#K#####
#######
"""


def phi_by_hand(u: np.ndarray) -> np.ndarray:
    """-U / max finite |U|, +inf -> -1 (the documented normalisation), from the array."""
    finite = np.isfinite(u)
    m = np.abs(u[finite]).max()
    return np.where(finite, -np.where(finite, u, 0.0) / m, -1.0)


def doorkey(seed: int = 0):
    env = gym.make(DOORKEY)
    env.reset(seed=seed)
    world = from_minigrid(env)
    return env, world, run_grid(world, trials=10, seed=seed, record_paths=True)


def minigrid_state(env, rows: int, cols: int, door: tuple[int, int]) -> int:
    """(plane, row, col) in C order; plane 1 once the key is carried or the door is open."""
    u = env.unwrapped
    x, y = (int(v) for v in u.agent_pos)
    carrying = u.carrying is not None and u.carrying.type == "key"
    opened = u.grid.get(door[1], door[0]).is_open
    return (1 if carrying or opened else 0) * rows * cols + y * cols + x


def check_sums(shaped, plain, actions_of_episode, state_of, phi, episodes):
    """Play each episode in both envs in lockstep and compare the discounted shaping sum."""
    for e, actions in enumerate(episodes):
        shaped.reset(seed=e)
        plain.reset(seed=e)
        s0 = state_of(plain)
        total, t, terminated, truncated = 0.0, 0, False, False
        for a in actions_of_episode(actions):
            _, r, terminated, truncated, info = shaped.step(a)
            _, r0, term0, trunc0, _ = plain.step(a)
            assert (terminated, truncated) == (term0, trunc0)
            # each step's Phi(s') is the field's at the true state (0 once terminated)
            assert info["phi"] == (0.0 if terminated else phi[state_of(plain)])
            f = r - r0
            assert abs(f) <= 1 + GAMMA + 1e-12  # bounded, as documented
            total += GAMMA**t * f
            t += 1
            if terminated or truncated:
                break
        end = 0.0 if terminated else phi[state_of(plain)]
        assert total == pytest.approx(GAMMA**t * end - phi[s0], abs=1e-9)
        yield terminated


def test_shaping_sums_telescope_on_minigrid_doorkey():
    env, world, run = doorkey(0)
    phi = phi_by_hand(run.fields[0])
    rows, cols = world.shape
    state_of = lambda e: minigrid_state(e, rows, cols, world.doors[0])  # noqa: E731
    make = lambda: FixedLayout(gym.make(DOORKEY), 0)  # noqa: E731
    shaped, plain = PotentialShaping(make(), run, gamma=GAMMA), make()
    shaped.action_space.seed(0)
    rng = np.random.default_rng(0)
    # random episodes (MiniGrid truncates them at 250 steps), then the method's own path,
    # which ends on the goal (terminated: Phi = 0 there)
    _, layout = _read(env)
    r, c, _ = run.model.space.cell(np.asarray(run.result.paths[0][-1]))
    replay = plan_actions(layout, list(zip(r.tolist(), c.tolist(), strict=True)))
    # and the path up to the door's toggle, then the key put down behind: the key plane
    # still (the door is open), not the keyless one, where the doorway is +inf
    opened = replay[: replay.index(TOGGLE) + 1] + [LEFT, LEFT, DROP]
    episodes = [rng.integers(0, 6, 300).tolist() for _ in range(4)] + [opened, replay]
    ended = list(check_sums(shaped, plain, iter, state_of, phi, episodes))
    assert ended[-1] and not any(ended[:-1])


def test_shaping_sums_telescope_on_maze_v0():
    world = world_from(KEYED)
    run = run_grid(world, trials=10, seed=0, record_paths=True)
    phi = phi_by_hand(run.fields[0])
    assert (phi == -1).any()  # the walls and the keyless door: +inf -> -1
    make = lambda: gym.make(MAZE_ID, world=world, max_episode_steps=60)  # noqa: E731
    shaped, plain = PotentialShaping(make(), run, gamma=GAMMA), make()
    model = run.model
    path = np.asarray(run.result.paths[0][-1])
    # the learned path's actions: the one action from each state to the next
    replay = [
        int(np.flatnonzero(model.next_state[a] == b)[0])
        for a, b in zip(path[:-1], path[1:], strict=True)
    ]
    rng = np.random.default_rng(1)
    episodes = [rng.integers(0, 4, 60).tolist() for _ in range(4)] + [replay]
    state_of = lambda e: int(e.unwrapped._state)  # noqa: E731
    ended = list(check_sums(shaped, plain, iter, state_of, phi, episodes))
    assert ended[-1]


def test_phi_normalisation_by_hand():
    # -U / 4, +inf -> -1, a negative potential gives a positive Phi
    got = shaping_potential(np.array([0.0, 2.0, np.inf, -4.0, 1.0]))
    assert got.tolist() == [0.0, -0.5, -1.0, 1.0, -0.25]
    # beyond float64: 2 x 2^(3 x 512) is the largest; 1.0 is 0 next to it
    big = Potentials(np.array([1.0, 2.0, np.inf]), np.array([0, 3, 0]))
    assert shaping_potential(big).tolist() == [0.0, -1.0, -1.0]
    assert shaping_potential(np.zeros(3)).tolist() == [0.0, 0.0, 0.0]


def test_check_env_passes_on_the_wrapped_envs():
    _, _, run = doorkey(0)
    maze_run = run_grid(world_from(KEYED), trials=3, seed=0)
    envs = [
        (PotentialShaping(gym.make(MAZE_ID, world=world_from(KEYED)), maze_run), False),
        (PotentialShaping(FixedLayout(gym.make(DOORKEY), 0), run), False),
        # what scripts/sb3_baseline.py trains on; the render and close checks make the env again
        # from its spec, which MiniGrid's ImgObsWrapper does not record (its limit, not ours)
        (PotentialShaping(ImgObsWrapper(FixedLayout(gym.make(DOORKEY), 0)), run), True),
    ]
    for env, skip_render in envs:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=WRAPPED)
            check_env(env, skip_render_check=skip_render, skip_close_check=skip_render)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"gamma": 0.0}, "gamma: must be in"),
        ({"gamma": 1.5}, "gamma: must be in"),
        ({"gamma": "0.9"}, "gamma: must be a number"),
        ({"field": np.array([0.0, np.nan])}, "field: has a NaN"),
        ({"field": np.zeros((2, 2))}, "field: must be one field"),
        ({"field": "no such"}, "field: must be a potential field"),
        ({"state": 3}, "state: must be a function"),
    ],
)
def test_bad_arguments_are_one_line_input_errors(kw, match):
    args = {"env": gym.make(MAZE_ID, world=world_from(KEYED)), "field": np.zeros(56)}
    args.update(kw)
    with pytest.raises(ArgumentError, match=match) as err:
        PotentialShaping(**args)
    assert isinstance(err.value, InputError) and "\n" not in str(err.value)


def test_a_field_of_another_world_or_layout_is_refused():
    with pytest.raises(ArgumentError, match="field: has 3 states"):
        PotentialShaping(gym.make(MAZE_ID, world=world_from(KEYED)), np.zeros(3))
    _, _, run = doorkey(0)
    shaped = PotentialShaping(gym.make(DOORKEY), run)
    shaped.reset(seed=0)
    with pytest.raises(ArgumentError, match="not the field's") as err:
        shaped.reset(seed=1)  # another layout
    assert "pass state=" in str(err.value)  # the way for a field over MiniGrid's own states


def test_a_state_function_that_returns_no_index_is_refused_in_one_line():
    # returning a float or None reached numpy as a bare IndexError / TypeError at reset
    for bad in (1.5, None, "3"):
        env = PotentialShaping(
            gym.make(MAZE_ID, world=world_from(KEYED)), np.zeros(56), state=lambda u, b=bad: b
        )
        with pytest.raises(ArgumentError, match="state: must return a state index") as err:
            env.reset(seed=0)
        assert "\n" not in str(err.value)
    # numpy's whole numbers are indices, numpy's floats gammas
    env = PotentialShaping(
        gym.make(MAZE_ID, world=world_from(KEYED)),
        np.arange(56.0),
        gamma=np.float32(0.5),
        state=lambda u: np.int64(7),
    )
    env.reset(seed=0)
    assert env.gamma == 0.5 and env._phi() == -7 / 55  # -U / max|U|, by hand
