"""Measure the lidar robot's localisation: the particle filter against the truth, per world.

The protocol of issue 24: on each world, the field learned on the grid by seed ``s`` in 100
trials is driven by the robot for ``--trials`` trials with a 2D lidar (the ``[lidar]``
table's defaults: a TurtleBot3's LDS-01) and ``[estimator] kind = "particle"``,
``measurement = "lidar"``, under each noise level, for ``--seeds`` seeds. ``--set KEY=VALUE``
sets further ``[estimator]`` keys (``--set alpha1=0.01``). Prints one markdown row per
(world, level): the share of trials that reached the goal, the mean over trials of each
trial's mean localisation error (the believed position's distance from the true one, per
control tick), the worst trial's mean, the largest error seen, localisation failures per
trial, the outcomes, and how many runs raised (a run that raises would exit 1 on the CLI).

``--time-limit`` caps each trial's simulated time (default: the world's 20,000 s); a robot
that lost itself under ``high*8`` may otherwise wander to it. Each run's line is printed as
it ends, the table at the end.

    python scripts/lidar_localization.py [--worlds key_door,u_trap,worlds/maps/office.toml]
        [--levels medium,high,high*8] [--seeds 2] [--trials 10] [--set KEY=VALUE ...]
        [--time-limit S]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.outcomes import REACHED
from apf_robot.overrides import with_lidar
from apf_robot.params import noise_level
from apf_robot.robot.loop import run_continuous


def drive(args):
    world_name, level, seed, trials, extra, limit = args
    world = load_world(world_name)
    model = maze_model(world)
    field = run_waterflow(
        model,
        potential(model),
        simulations=1,
        trials=100,
        max_steps=10000,
        seed=seed,
        fill_speed=world.param("planner", "fill_speed"),
    ).fields[0]
    lidar = with_lidar(world)  # the table's defaults, the particle filter on the scans
    if extra:
        lidar = lidar.with_params(estimator=extra)
    params = world.table("continuous")
    if limit:
        params = dataclasses.replace(params, time_limit_s=limit)
    try:
        run = run_continuous(
            lidar, field, trials=trials, max_steps=10000, seed=seed, model=model,
            noise=noise_level(level), params=params,
        )  # fmt: skip
    except Exception as exc:  # noqa: BLE001 - counted and shown: the row says a run failed
        return (world_name, level), None, f"{type(exc).__name__}: {exc}", 0.0
    return (world_name, level), run.trials, None, run.wall_time_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="key_door,u_trap,worlds/maps/office.toml")
    ap.add_argument("--levels", default="medium,high,high*8")
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--time-limit", type=float, default=0.0, help="s per trial; 0: the world's")
    a = ap.parse_args()
    extra = {}
    for item in a.set:
        key, _, value = item.partition("=")
        extra[key] = float(value)
    worlds, levels = a.worlds.split(","), a.levels.split(",")
    jobs = [
        (w, lv, s, a.trials, extra, a.time_limit)
        for lv in levels
        for w in worlds
        for s in range(a.seeds)
    ]
    t0 = time.perf_counter()
    by = collections.defaultdict(list)
    failed = collections.Counter()
    with ProcessPoolExecutor(a.workers) as pool:
        for done in as_completed([pool.submit(drive, j) for j in jobs]):
            key, trials, error, wall_s = done.result()
            if trials is None:
                failed[key] += 1
                print(f"{key}: {error}", flush=True)
                continue
            by[key] += trials
            print(
                f"{key}: reached {sum(t.outcome == REACHED for t in trials)}/{len(trials)}, "
                f"mean errors {[round(t.localization_error_mean_m, 4) for t in trials]}, "
                f"{wall_s:.0f} s",
                flush=True,
            )
    wall = time.perf_counter() - t0
    print(
        f"lidar + particle filter, {a.seeds} seeds x {a.trials} trials per row, estimator "
        f"{extra or 'defaults'}; {os.cpu_count()} cores; wall time {wall:.0f} s\n"
    )
    print(
        "| world | level | reached | mean loc. error (m) | worst trial's mean (m) | "
        "max error (m) | loc. failures/trial | outcomes | runs that raised |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---|---:|")
    for w in worlds:
        for lv in levels:
            ts = by[(w, lv)]
            if not ts:
                print(f"| {w} | {lv} | - | - | - | - | - | - | {failed[(w, lv)]} |")
                continue
            means = np.array([t.localization_error_mean_m for t in ts])
            reached = sum(t.outcome == REACHED for t in ts) / len(ts)
            outcomes = collections.Counter(t.outcome for t in ts)
            print(
                f"| {w} | {lv} | {100 * reached:.0f} % | {means.mean():.4f} | {means.max():.4f}"
                f" | {max(t.localization_error_max_m for t in ts):.3f}"
                f" | {np.mean([t.localization_failures for t in ts]):.1f}"
                f" | {', '.join(f'{k} {v}' for k, v in sorted(outcomes.items()))}"
                f" | {failed[(w, lv)]} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
