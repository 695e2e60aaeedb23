"""Benchmark: the million-cell maze, learned (issue 18 item 6).

Generates a ``--size`` x ``--size`` keyed maze with :mod:`apf_robot.maze.generate` (the
same as ``scripts/generate_maze.py --rows N --cols N --seed S --loops L``), then learns it
on the grid for ``--trials`` trials of at most ``--max-steps`` steps, one simulation, and
prints per trial: the steps, whether the goal was reached, the decisions per second and
the seconds; then the largest potential (log2), whether any potential is non-finite off
the obstacles, and the process's peak resident memory (VmHWM).

    python scripts/bench_million.py [--size 1001] [--seed 7] [--loops 12] [--trials 20]
                                    [--max-steps 20000000]

Takes about a minute at 1001 (the first trial is the longest).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.generate import maze_world
from apf_robot.maze.model import maze_model
from apf_robot.method.field import potential


def peak_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1001)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--loops", type=int, default=12)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--max-steps", type=int, default=20_000_000)
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args()
    t = time.perf_counter()
    world = maze_world(a.size, a.size, seed=a.seed, loops=a.loops)
    model = maze_model(world)
    field = potential(model)
    setup = time.perf_counter() - t
    optimum = model.optimal_steps
    stamps = [time.perf_counter()]

    def progress(k: int) -> None:
        stamps.extend([time.perf_counter()] * k)

    res = run_waterflow(
        model,
        field,
        simulations=1,
        trials=a.trials,
        max_steps=a.max_steps,
        seed=0,
        progress=progress,
    )
    total = time.perf_counter() - stamps[0]
    pots = res.potentials[0]
    open_ = ~np.isinf(field)
    bad = int((~np.isfinite(pots.log2()[open_])).sum())
    rows = []
    # progress is told between blocks of draws: per-trial seconds are from those stamps,
    # so a trial shorter than a block shares its block's time
    for t_i in range(a.trials):
        secs = stamps[t_i + 1] - stamps[t_i] if t_i + 1 < len(stamps) else float("nan")
        rows.append(
            {
                "trial": t_i + 1,
                "steps": int(res.steps[0, t_i]),
                "reached": bool(res.reached[0, t_i]),
                "raised": int(res.raised[0, t_i]),
                "seconds": round(secs, 3),
            }
        )
    doc = {
        "size": a.size,
        "states": model.n_states,
        "optimum": optimum,
        "setup_seconds": round(setup, 2),
        "learning_seconds": round(total, 2),
        "decisions": res.decisions,
        "decisions_per_second": round(res.decisions / total),
        "reached": int(res.reached.sum()),
        "max_log2_potential": round(pots.max_log2(), 1),
        "non_finite_off_obstacles": bad,
        "peak_mb": round(peak_mb(), 1),
        "trials": rows,
    }
    if a.json:
        print(json.dumps(doc, indent=2))
        return 0
    print(
        f"{a.size}x{a.size} maze (seed {a.seed}, loops {a.loops}): {model.n_states:,} states, "
        f"optimum {optimum:,} steps; world + model + field {setup:.2f} s"
    )
    for r in rows:
        print(
            f"  trial {r['trial']:2d}: {r['steps']:>10,} steps, "
            f"{'reached' if r['reached'] else 'NOT reached':11s} {r['raised']:>9,} raised"
        )
    print(
        f"{res.reached.sum()} of {a.trials} trials reach the goal; {res.decisions:,} decisions "
        f"in {total:.1f} s ({res.decisions / total / 1e6:.2f} M/s); largest potential "
        f"2^{pots.max_log2():.0f}; non-finite potentials off the obstacles: {bad}; peak "
        f"memory {peak_mb():.0f} MB"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
