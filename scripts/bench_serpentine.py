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
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.method.field import potential


def serpentine(length: int, runs: int) -> str:
    """The world file of a serpentine of ``runs`` runs of ``length`` cells: S at the top
    left, G at the far end of the last run (``runs * length - 1 + runs - 1`` steps)."""
    rows = ["#" * (length + 2)]
    for r in range(runs):
        line = ["#"] + ["."] * length + ["#"]
        if r == 0:
            line[1] = "S"
        if r == runs - 1:
            line[length if r % 2 == 0 else 1] = "G"
        rows.append("".join(line))
        if r < runs - 1:
            wall = ["#"] * (length + 2)
            wall[length if r % 2 == 0 else 1] = "."
            rows.append("".join(wall))
    rows.append("#" * (length + 2))
    return f'name = "serpentine {length}x{runs}"\nmap = """\n' + "\n".join(rows) + '\n"""\n'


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
        model = maze_model(parse_world(serpentine(length, runs), source=size))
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
