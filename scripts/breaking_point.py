"""Measure where the robot breaks: the grid-learned field driven under scaled "high" noise.

The protocol of issue 16: on ``key_door``, the field learned on the grid by seed ``s`` in
100 trials is driven by the robot for ``--trials`` trials under noise ``high*k`` (every key of
``high`` multiplied by ``k`` and clipped to its range), for ``--seeds`` seeds, with each
estimator and with recovery on and off. The estimators ``ekf`` and ``constant_gain`` measure
the pose (the world's defaults); ``particle`` is the lidar robot of issue 24: the ``[lidar]``
table's defaults (a TurtleBot3's LDS-01) and ``[estimator] kind = "particle"``,
``measurement = "lidar"``, the filter's other keys at their defaults. Prints one markdown row
per (k, estimator, recovery): the share reached, the mean extra steps of the reached trials
over the optimum, recoveries, localisation failures and speed clips per trial, and the
deepest wall overlap.

    python scripts/breaking_point.py [--scales 1,2,4,8,16] [--seeds 3] [--trials 10]
        [--kinds ekf,constant_gain,particle] [--recovery 1,0]
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import itertools
import os
import time
from concurrent.futures import ProcessPoolExecutor

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.outcomes import REACHED
from apf_robot.overrides import with_lidar
from apf_robot.params import EstimatorParams, RecoveryParams, noise_level
from apf_robot.robot.loop import run_continuous

LIDAR_ROBOT = "particle"  # [lidar] defaults, [estimator] kind = "particle", measurement = "lidar"


def drive(args):
    world_name, k, kind, recovery, seed, trials, confidence, limit = args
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
    if kind == LIDAR_ROBOT:  # the lidar robot: it localises from its scans, not a pose fix
        world = with_lidar(world)  # the table's defaults, the particle filter on the scans
        estimator = dataclasses.replace(world.table("estimator"), confidence_m=confidence)
    else:
        estimator = EstimatorParams(kind=kind, confidence_m=confidence)
    run = run_continuous(
        world,
        field,
        trials=trials,
        max_steps=10000,
        seed=seed,
        model=model,
        noise=noise_level(f"high*{k:g}"),
        estimator=estimator,
        recovery=RecoveryParams(enabled=recovery),
        params=dataclasses.replace(world.table("continuous"), time_limit_s=limit),
    )
    return (k, kind, recovery), run.trials, model.optimal_steps, run.wall_time_s


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="key_door")
    ap.add_argument("--scales", default="1,2,4,8,16")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--kinds", default="ekf,constant_gain,particle")
    ap.add_argument("--recovery", default="1,0")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--time-limit", type=float, default=3000.0, help="simulated s per trial")
    ap.add_argument(
        "--confidence", type=float, default=EstimatorParams().confidence_m, help="confidence_m"
    )
    a = ap.parse_args()
    scales = [float(x) for x in a.scales.split(",")]
    kinds = a.kinds.split(",")
    recs = [int(x) for x in a.recovery.split(",")]
    jobs = [
        (a.world, k, kind, r, seed, a.trials, a.confidence, a.time_limit)
        for k, kind, r, seed in itertools.product(scales, kinds, recs, range(a.seeds))
    ]
    t0 = time.perf_counter()
    print(
        f"{a.world}, {a.seeds} seeds x {a.trials} trials per row, trials capped at "
        f"{a.time_limit:g} s simulated, {os.cpu_count()} cores",
        flush=True,
    )
    print(
        "| k x high | estimator | recovery | reached | extra steps | recoveries/trial "
        "| loc. failures/trial | speed clips/trial | max penetration (m) | outcomes |"
    )
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|---|", flush=True)
    results: dict = {}
    with ProcessPoolExecutor(max_workers=a.workers) as pool:
        for key, trials, optimal, _ in pool.map(drive, jobs):
            results.setdefault(key, []).extend(trials)
            if len(results[key]) < a.seeds * a.trials:
                continue
            k, kind, r = key
            ts = results[key]
            hit = [t.steps - optimal for t in ts if t.outcome == REACHED]
            extra = f"{sum(hit) / len(hit):+,.0f}" if hit else "-"
            n = len(ts)
            outcomes = collections.Counter(t.outcome for t in ts)
            shown = "particle + lidar" if kind == LIDAR_ROBOT else kind
            print(
                f"| {k:g} | {shown} | {'on' if r else 'off'} | {100 * len(hit) / n:.0f} % "
                f"| {extra} | {sum(t.recoveries for t in ts) / n:.1f} "
                f"| {sum(t.localization_failures for t in ts) / n:.1f} "
                f"| {sum(t.speed_clips for t in ts) / n:.1f} "
                f"| {max(t.max_penetration_m for t in ts):.4f} "
                f"| {', '.join(f'{o} {c}' for o, c in sorted(outcomes.items()))} |",
                flush=True,
            )
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
