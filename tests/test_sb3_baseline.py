"""scripts/sb3_baseline.py: its breadth-first optimum over MiniGrid's own state against
counts made by hand, and (only where Stable-Baselines3 is installed, the ``sb3`` extra,
never in the default run) one short PPO run through the shaping wrapper."""

import importlib.util
from pathlib import Path

import pytest

gym = pytest.importorskip("gymnasium")
pytest.importorskip("minigrid")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location(
        "sb3_baseline", ROOT / "scripts" / "sb3_baseline.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.parametrize(
    ("env_id", "seed", "optimum"),
    [
        # the agent starts at (1, 1) facing +x, the goal is in the far corner: forward to the
        # last column, one right turn, forward to the last row
        ("MiniGrid-Empty-5x5-v0", 0, 2 + 1 + 2),
        # the count on this layout: 7 (the cell model's replay takes 11)
        ("MiniGrid-DoorKey-5x5-v0", 1, 7),
    ],
)
def test_bfs_optimum_over_minigrid_state(script, env_id, seed, optimum):
    env = gym.make(env_id)
    env.reset(seed=seed)
    assert script.bfs_optimum(env) == optimum


@pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is None,
    reason="stable-baselines3 is not installed (the sb3 extra)",
)
def test_a_short_shaped_ppo_run_counts_its_frames(script):
    field = script.learned_field("MiniGrid-DoorKey-5x5-v0", 0, trials=5)
    r = script.sb3_side(
        "ppo", "MiniGrid-DoorKey-5x5-v0", 0, 1024, 11,
        eval_every=512, eval_episodes=2, final_episodes=2, field=field,
    )  # fmt: skip
    # one PPO rollout is 8 envs x 128 steps: the budget of 1024 frames is exactly one
    assert r["frames_used"] == 1024 and r["learner"] == "ppo+shaping"
    assert r["final_stochastic_success"] in (0.0, 0.5, 1.0)


@pytest.mark.skipif(
    importlib.util.find_spec("stable_baselines3") is not None
    and importlib.util.find_spec("torch") is not None,
    reason="the sb3 extra is installed: nothing to refuse",
)
def test_without_the_sb3_extra_the_script_refuses_in_one_line_before_any_work(script, capsys):
    assert script.main(["--quick"]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # not even the header: nothing ran
    assert err.count("\n") == 1 and "pip install -e '.[sb3]'" in err
