"""Stable-Baselines3 beside the method on MiniGrid (issue 27): PPO and DQN as an RL user runs
them, counted in MiniGrid actions actually taken, and PPO with the learned field as reward
shaping ([`PotentialShaping`][apf_robot.gym.shaping.PotentialShaping]).

    pip install torch==2.13.0 -e '.[sb3]'     # CPU torch (see docs/sb3.md), then:
    python scripts/sb3_baseline.py --quick     # DoorKey-5x5 seed 0, PPO: a few minutes
    python scripts/sb3_baseline.py             # the table: hours of CPU
    python scripts/sb3_baseline.py --shaping   # PPO with and without shaping, 3 seeds

**Settings.** PPO: RL-Zoo's MiniGrid entry (``rl_zoo3/hyperparams/ppo.yml`` of rl-zoo3 2.9.2,
``MiniGrid-DoorKey-5x5-v0: <<: *minigrid-defaults``): 8 envs, ``n_steps`` 128, batch 64, 10
epochs, ``gae_lambda`` 0.95, ``gamma`` 0.99, lr 2.5e-4, clip 0.2, ``ent_coef`` 0.0, ``MlpPolicy``,
``normalize: true`` (``VecNormalize``). RL-Zoo flattens with ``FlatObsWrapper`` (image plus the
mission text); here the observation is ``ImgObsWrapper``'s 7x7x3 view, flattened by the
``MlpPolicy`` (the mission of these envs is one fixed sentence). DQN: rl-zoo3 2.9.2's
``hyperparams/dqn.yml`` has **no MiniGrid entry**; its tuned entry for a small discrete task,
``CartPole-v1`` (lr 2.3e-3, batch 64, buffer 100000, ``learning_starts`` 1000, ``gamma`` 0.99,
``target_update_interval`` 10, ``train_freq`` 256, ``gradient_steps`` 128,
``exploration_fraction`` 0.16, ``exploration_final_eps`` 0.04, ``net_arch`` [256, 256]) is used
as is, with the same observation. One torch thread (``torch.set_num_threads(1)``).

**Layout.** Fixed per seed: every episode is ``reset(seed=s)``'s layout
([`FixedLayout`][apf_robot.gym.layout.FixedLayout]), as the method sees it; ``--random``
rows draw a new layout per episode (generalisation, not the method's problem).

**Criteria**, in MiniGrid actions actually taken while learning (SB3's ``num_timesteps``, all
8 envs; evaluation episodes are not counted), checked every ``--eval-every`` frames:

- (a) the greedy policy's episode takes the breadth-first optimum (`bfs_optimum`: a search
  over MiniGrid's own state, the env itself stepped from copies);
- (b) 90 % success over an evaluation apart from training: greedy (on a fixed layout one
  deterministic episode, so 0 or 100 %) and stochastic (``--eval-episodes`` sampled episodes).

At the end a final evaluation (greedy, and ``--final-episodes`` stochastic episodes) is
printed with the frames and wall time. The method's side (`method_side`): the MiniGrid
actions of its trials, each trial's learned cell path played as MiniGrid actions
(``actions="cells"``, `apf_robot.gym.minigrid`), until (a) a trial's actions equal the
optimum and (b) a trial's replay succeeds in a fresh env (the method is greedy: one episode).
"""

from __future__ import annotations

import argparse
import copy
import importlib.util
import json
import os
import sys
import time
from collections import deque
from typing import Any

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid ids)
import numpy as np

import apf_robot.gym  # noqa: F401  (registers apf_robot/Maze-v0)
from apf_robot.gym import MAZE_ID
from apf_robot.gym.layout import FixedLayout

SUCCESS = 0.9
PPO_SETTINGS = dict(
    n_steps=128,
    batch_size=64,
    n_epochs=10,
    gae_lambda=0.95,
    gamma=0.99,
    learning_rate=2.5e-4,
    clip_range=0.2,
    ent_coef=0.0,
)
PPO_ENVS = 8
DQN_SETTINGS = dict(
    learning_rate=2.3e-3,
    batch_size=64,
    buffer_size=100_000,
    learning_starts=1000,
    gamma=0.99,
    target_update_interval=10,
    train_freq=256,
    gradient_steps=128,
    exploration_fraction=0.16,
    exploration_final_eps=0.04,
    policy_kwargs=dict(net_arch=[256, 256]),
)
# frame budgets per env (MiniGrid actions while learning)
BUDGET = {
    "MiniGrid-Empty-8x8-v0": 100_000,
    "MiniGrid-DoorKey-5x5-v0": 100_000,
    "MiniGrid-DoorKey-8x8-v0": 250_000,
    MAZE_ID: 250_000,
}
TABLE_ENVS = ["MiniGrid-Empty-8x8-v0", "MiniGrid-DoorKey-5x5-v0", "MiniGrid-DoorKey-8x8-v0"]
SHAPING_ENVS = ["MiniGrid-DoorKey-8x8-v0", MAZE_ID]


# ------------------------------------------------------------------ the optimum (breadth-first)


def _key(u: Any) -> tuple[Any, ...]:
    carrying = None if u.carrying is None else (u.carrying.type, u.carrying.color)
    return (
        tuple(int(v) for v in u.agent_pos),
        int(u.agent_dir),
        carrying,
        u.grid.encode().tobytes(),
    )


def bfs_optimum(env: Any, limit: int = 200_000) -> int | None:
    """Fewest MiniGrid actions from ``env``'s current state to a rewarded end, searching over
    MiniGrid's own state (position, direction, what is carried, the grid: doors, keys) by
    stepping deep copies of the env with each of its actions; None if no end is reachable.
    For ``apf_robot/Maze-v0``, the model's own breadth-first optimum."""
    u = env.unwrapped
    if hasattr(u, "model") and hasattr(u.model, "optimal_steps"):
        return u.model.optimal_steps
    seen = {_key(u)}
    frontier: deque[tuple[Any, int]] = deque([(copy.deepcopy(u), 0)])
    n_actions = int(u.action_space.n)
    while frontier:
        node, depth = frontier.popleft()
        for a in range(n_actions):
            child = copy.deepcopy(node)
            _, reward, terminated, _, _ = child.step(a)
            if terminated:
                if reward > 0:
                    return depth + 1
                continue
            k = _key(child)
            if k not in seen:
                if len(seen) >= limit:
                    raise RuntimeError(f"bfs_optimum: more than {limit} states; raise limit")
                seen.add(k)
                frontier.append((child, depth + 1))
    return None


# ------------------------------------------------------------------------------- environments


def make_env(env_id: str, seed: int, *, random: bool = False, field: Any = None) -> gym.Env:
    """One training or evaluation env: the fixed layout of ``seed`` (or a random one),
    ``ImgObsWrapper`` for MiniGrid, and ``PotentialShaping`` with ``field``."""
    from apf_robot.gym import PotentialShaping

    env = gym.make(env_id) if env_id != MAZE_ID else gym.make(MAZE_ID)
    if env_id.startswith("MiniGrid-"):
        from minigrid.wrappers import ImgObsWrapper

        if not random:
            env = FixedLayout(env, seed)
        env = ImgObsWrapper(env)
    if field is not None:
        env = PotentialShaping(env, field, gamma=PPO_SETTINGS["gamma"])
    return env


def learned_field(env_id: str, seed: int, trials: int = 100) -> Any:
    """The method's field for shaping: ``run_grid`` on the env's layout (the cell model)."""
    from apf_robot import from_minigrid, run_grid

    if env_id == MAZE_ID:
        return run_grid(gym.make(MAZE_ID).unwrapped.world, trials=trials, seed=seed)
    env = gym.make(env_id)
    env.reset(seed=seed)
    return run_grid(from_minigrid(env), trials=trials, seed=seed)


# ------------------------------------------------------------------------------ the method


def _first(steps: np.ndarray, reached: np.ndarray, optimum: int | None) -> tuple[Any, Any]:
    """Actions (cumulative) to the first trial of the optimum, and to the first success."""
    cum = np.cumsum(steps)
    ts = range(len(steps))
    a = next((int(cum[t]) for t in ts if reached[t] and steps[t] == optimum), None)
    b = next((int(cum[t]) for t in ts if reached[t]), None)
    return a, b


def method_side(
    env_id: str, seed: int, optimum: int | None, trials: int = 100, actions: str = "minigrid"
) -> dict[str, Any]:
    """The method's MiniGrid actions to (a) and (b) (module docstring). ``actions``: the model
    the method learns on, ``"minigrid"`` (MiniGrid's own MDP, ``from_minigrid(env,
    actions="minigrid")``: one decision is one MiniGrid action) or ``"cells"`` (the cell
    model; each trial's path turned into MiniGrid actions)."""
    from apf_robot import from_minigrid, minigrid_replay, run_grid
    from apf_robot.gym.minigrid import _read, plan_actions

    t0 = time.perf_counter()
    if env_id == MAZE_ID:
        run = run_grid(gym.make(MAZE_ID).unwrapped.world, trials=trials, seed=seed)
        a, b = _first(run.result.steps[0], run.result.reached[0], optimum)
        return {"frames_a": a, "frames_b": b, "trials": trials, "wall_s": time.perf_counter() - t0}
    env = gym.make(env_id)
    env.reset(seed=seed)
    fresh = gym.make(env_id)
    fresh.reset(seed=seed)
    if actions == "minigrid":
        model = from_minigrid(env, actions="minigrid")
        run = run_grid(model, trials=trials, seed=seed, record_paths=True)
        a, b = _first(run.result.steps[0], run.result.reached[0], optimum)
        rep = minigrid_replay(fresh, run)  # the last trial, in a fresh env
        return {
            "frames_a": a,
            "frames_b": b,
            "trials": trials,
            "model_optimum": model.optimal_steps,  # the MDP's own, beside the script's BFS
            "last_replay_actions": rep.env_steps,
            "last_replay_success": rep.success,
            "method_actions": actions,
            "wall_s": time.perf_counter() - t0,
        }
    world, layout = _read(env)  # from_minigrid's world, and what the replay needs
    run = run_grid(world, trials=trials, seed=seed, record_paths=True)
    space = run.model.space
    total, a, b, rep = 0, None, None, None
    for states in run.result.paths[0]:
        r, c, _ = space.cell(np.asarray(states))
        cells = list(zip(r.tolist(), c.tolist(), strict=True))
        total += len(plan_actions(layout, cells))
        total += int((np.asarray(states)[1:] == np.asarray(states)[:-1]).sum())
        replay_env = gym.make(env_id)
        replay_env.reset(seed=seed)
        rep = minigrid_replay(replay_env, cells)
        if b is None and rep.success:
            b = total
        if a is None and rep.success and rep.env_steps == optimum:
            a = total
    return {
        "frames_a": a,
        "frames_b": b,
        "trials": trials,
        "last_replay_actions": rep.env_steps if rep else None,
        "last_replay_success": rep.success if rep else None,
        "method_actions": actions,
        "wall_s": time.perf_counter() - t0,
    }


# ------------------------------------------------------------------------------- SB3's side


def _episode(model: Any, env: gym.Env, norm: Any, deterministic: bool) -> tuple[bool, int]:
    """One evaluation episode: (success, MiniGrid actions); success is a rewarded end."""
    obs, _ = env.reset()
    steps = 0
    while True:
        o = norm.normalize_obs(obs) if norm is not None else obs
        action, _ = model.predict(o, deterministic=deterministic)
        obs, reward, terminated, truncated, _ = env.step(int(action))
        steps += 1
        if terminated or truncated:
            return bool(terminated and reward > 0), steps


def sb3_side(
    algo: str,
    env_id: str,
    seed: int,
    budget: int,
    optimum: int | None,
    *,
    eval_every: int,
    eval_episodes: int,
    final_episodes: int,
    random: bool = False,
    field: Any = None,
    stop_early: bool = True,
) -> dict[str, Any]:
    """Train ``algo`` (``ppo`` or ``dqn``) for at most ``budget`` frames and return the frames
    to (a) and (b) (module docstring), the final evaluation and the wall time."""
    import torch
    from stable_baselines3 import DQN, PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    n_envs = PPO_ENVS if algo == "ppo" else 1
    fns = [lambda: make_env(env_id, seed, random=random, field=field) for _ in range(n_envs)]
    venv: Any = DummyVecEnv(fns)
    norm = None
    if algo == "ppo":
        box = isinstance(venv.observation_space, gym.spaces.Box)
        venv = norm = VecNormalize(venv, norm_obs=box, norm_reward=True, gamma=0.99)
        model: Any = PPO("MlpPolicy", venv, seed=seed, device="cpu", **PPO_SETTINGS)
    elif algo == "dqn":
        model = DQN("MlpPolicy", venv, seed=seed, device="cpu", **DQN_SETTINGS)
    else:
        raise SystemExit(f"--algos: ppo or dqn, not {algo}")
    eval_env = make_env(env_id, seed, random=random)  # unshaped: MiniGrid's own success
    eval_env.reset(seed=10_000 + seed)
    found: dict[str, int | None] = {"a": None, "b_greedy": None, "b_stochastic": None}

    class Checkpoints(BaseCallback):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__()
            self.next = eval_every

        def _on_step(self) -> bool:
            if self.num_timesteps < self.next:
                return True
            self.next += eval_every
            frames = int(self.num_timesteps)
            ok, steps = _episode(model, eval_env, norm, True)
            if found["b_greedy"] is None and ok:
                found["b_greedy"] = frames
            if found["a"] is None and ok and steps == optimum:
                found["a"] = frames
            wins = None
            if found["b_stochastic"] is None:
                wins = sum(_episode(model, eval_env, norm, False)[0] for _ in range(eval_episodes))
                if wins >= SUCCESS * eval_episodes:
                    found["b_stochastic"] = frames
            print(
                f"  {frames:,} frames: greedy {'success' if ok else 'no'} in {steps} actions, "
                f"stochastic {wins}/{eval_episodes}, {time.perf_counter() - t0:.0f} s",
                file=sys.stderr, flush=True,
            )  # fmt: skip
            done = all(v is not None for v in found.values())
            return not (stop_early and done)

    model.learn(total_timesteps=budget, callback=Checkpoints())
    train_s = time.perf_counter() - t0
    greedy_ok, greedy_steps = _episode(model, eval_env, norm, True)
    wins = sum(_episode(model, eval_env, norm, False)[0] for _ in range(final_episodes))
    return {
        "learner": f"{algo}" + ("+shaping" if field is not None else ""),
        "budget": budget,
        "frames_used": int(model.num_timesteps),
        "frames_a": found["a"],
        "frames_b_greedy": found["b_greedy"],
        "frames_b_stochastic": found["b_stochastic"],
        "final_greedy_success": greedy_ok,
        "final_greedy_actions": greedy_steps,
        "final_stochastic_success": wins / final_episodes,
        "final_episodes": final_episodes,
        "train_s": round(train_s, 1),
        "wall_s": round(time.perf_counter() - t0, 1),
        "load": [round(load0, 2), round(os.getloadavg()[0], 2)],
    }


# ------------------------------------------------------------------------------------ output


def _shown(v: Any) -> str:
    if v is None:
        return "never"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.0%}"
    return f"{v:,}" if isinstance(v, int) else str(v)


HEADER = (
    "| env | seed | learner | optimum | budget | frames used | (a) optimum | (b) greedy "
    "| (b) stochastic | final greedy | final stochastic | wall s | load |\n"
    "|---|---:|---|---:|---:|---:|---:|---:|---:|---|---:|---:|---|"
)


def row_markdown(r: dict[str, Any]) -> str:
    """One row of the docs table."""
    if r["learner"] == "waterflow":
        return (
            f"| {r['env']} | {r['seed']} | waterflow ({r.get('method_actions', 'cells')}, "
            f"{r['trials']} trials) | {r['optimum']} | "
            f"- | - | {_shown(r['frames_a'])} | {_shown(r['frames_b'])} | (greedy) | "
            f"{r.get('last_replay_actions', '-')} actions | - | {r['wall_s']:.1f} | - |"
        )
    return (
        f"| {r['env']}{' (random layouts)' if r.get('random') else ''} | {r['seed']} | "
        f"{r['learner']} | {r['optimum']} | {r['budget']:,} | {r['frames_used']:,} | "
        f"{_shown(r['frames_a'])} | {_shown(r['frames_b_greedy'])} | "
        f"{_shown(r['frames_b_stochastic'])} | {_shown(r['final_greedy_success'])} "
        f"({r['final_greedy_actions']} actions) | {_shown(r['final_stochastic_success'])} of "
        f"{r['final_episodes']} | {r['wall_s']:.0f} | {r['load'][0]:.1f}-{r['load'][1]:.1f} |"
    )


def optimum_of(env_id: str, seed: int) -> int | None:
    env = gym.make(env_id)
    env.reset(seed=seed)
    return bfs_optimum(env)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="DoorKey-5x5 seed 0, PPO only")
    ap.add_argument("--shaping", action="store_true", help="PPO with and without shaping")
    ap.add_argument("--envs", nargs="+", default=None)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--algos", nargs="*", default=["ppo", "dqn"], help="none: the method only")
    ap.add_argument("--budget", type=int, default=None, help="frames (default: per env)")
    ap.add_argument("--eval-every", type=int, default=2048)
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--final-episodes", type=int, default=50)
    ap.add_argument(
        "--variants", nargs="+", default=["plain", "shaped"], choices=["plain", "shaped"],
        help="with --shaping: which PPO runs (to run them as separate processes)",
    )  # fmt: skip
    ap.add_argument("--random", action="store_true", help="also a random-layout row per env")
    ap.add_argument(
        "--method-actions", default="minigrid", choices=["minigrid", "cells"],
        help="the model the method learns on (from_minigrid's actions=)",
    )  # fmt: skip
    ap.add_argument("--no-stop", action="store_true", help="train the whole budget")
    ap.add_argument("--out", default=None, help="write the rows as JSON")
    args = ap.parse_args(argv)
    envs = args.envs or TABLE_ENVS
    seeds, algos = args.seeds, args.algos
    if args.quick:
        envs, seeds, algos = ["MiniGrid-DoorKey-5x5-v0"], [0], ["ppo"]
    if args.shaping:
        envs, algos = args.envs or SHAPING_ENVS, ["ppo"]
    missing = [m for m in ("torch", "stable_baselines3") if importlib.util.find_spec(m) is None]
    if algos and missing:  # refused before any work, in one line naming the fix
        print(
            f"sb3_baseline: {' and '.join(missing)} not installed; pip install -e '.[sb3]' "
            "(CPU torch first: docs/sb3.md; or run the method alone: --algos with no value)",
            file=sys.stderr,
        )
        return 2
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    print(f"cores {os.cpu_count()}, load {os.getloadavg()[0]:.1f} at the start")
    print(HEADER)
    for env_id in envs:
        budget = args.budget or BUDGET.get(env_id, 250_000)
        for seed in seeds:
            optimum = optimum_of(env_id, seed)
            base = {"env": env_id, "seed": seed, "optimum": optimum}
            if env_id.startswith("MiniGrid-") or env_id == MAZE_ID:
                side = method_side(env_id, seed, optimum, actions=args.method_actions)
                m = {**base, "learner": "waterflow", **side}
                rows.append(m)
                print(row_markdown(m), flush=True)
            variants: list[tuple[str, Any, bool]] = [(a, None, False) for a in algos]
            if args.shaping:
                variants = [("ppo", None, False)] if "plain" in args.variants else []
                if "shaped" in args.variants:
                    variants.append(("ppo", learned_field(env_id, seed), False))
            if args.random and env_id.startswith("MiniGrid-"):
                variants += [(a, None, True) for a in algos]
            for algo, field, random in variants:
                r = sb3_side(
                    algo, env_id, seed, budget, optimum,
                    eval_every=args.eval_every, eval_episodes=args.eval_episodes,
                    final_episodes=args.final_episodes, random=random, field=field,
                    stop_early=not args.no_stop,
                )  # fmt: skip
                r = {**base, **r, "random": random}
                rows.append(r)
                print(row_markdown(r), flush=True)
    print(f"total wall time {time.perf_counter() - t0:.0f} s, load {os.getloadavg()[0]:.1f}")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(rows, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
