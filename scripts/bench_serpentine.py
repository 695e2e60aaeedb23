"""The serpentine settling table (issue 18): corridors drawn like ``worlds/serpentine.toml``,
``L`` cells a run and ``R`` runs (the issue's ``LxR``), learned on the grid until the field
settles.

For each size: the optimum (BFS), the first trial from which every trial takes the optimum
("settles at"), the largest potential (log2; float64 ends at 2^1024), whether any
potential off the obstacles is non-finite, the decisions and the seconds. One simulation,
seed ``--seed``, ``--trials`` trials of at most ``--max-steps`` steps.

    python scripts/bench_serpentine.py [--sizes 40x11 60x13 80x13 100x13] [--trials 1500]

Takes about 15 s (the first call loads numba's compiled kernels).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.generate import serpentine_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.method.field import potential


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["40x11", "60x13", "80x13", "100x13"])
    ap.add_argument("--trials", type=int, default=1500)
    ap.add_argument("--max-steps", type=int, default=10000)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    print("| serpentine | path | settles at | max potential | non-finite | decisions | s |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for size in a.sizes:
        length, runs = (int(v) for v in size.split("x"))
        model = maze_model(
            parse_world(serpentine_text(length, runs, f"serpentine {length}x{runs}"), source=size)
        )
        field = potential(model)
        t = time.perf_counter()
        res = run_waterflow(
            model, field, simulations=1, trials=a.trials, max_steps=a.max_steps, seed=a.seed
        )
        secs = time.perf_counter() - t
        opt = model.optimal_steps
        ok = res.reached[0] & (res.steps[0] == opt)
        settle = next((i + 1 for i in range(a.trials) if ok[i:].all()), None)
        pots = res.potentials[0]
        bad = int((~np.isfinite(pots.log2()[~np.isinf(field)])).sum())
        print(
            f"| {size} | {opt:,} | {f'trial {settle}' if settle else 'not within the trials'} "
            f"| 2^{pots.max_log2():.0f} | {bad} | {res.decisions:,} | {secs:.1f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
