"""Benchmark: the cost of one discovery (a wall cell found in a world the agent does not
know: +inf there and eq. 6's term added within rho0, `apf_robot.grid.belief.reveal`, the
function the water-flow kernel runs) against a full recomputation of the believed field
(`apf_robot.method.field.potential` of the believed model), in the same run.

Worlds: ``key_door`` and a generated 1000x1000 maze with a key (``maze_world(1000, 1000)``).
A discovery is of a wall cell chosen at random among the walls not yet known (on both
planes when the world has a key: two sources). Issue 25's target: one discovery at most
1/100 of a full recomputation on the 1000x1000 world.

Reported per world: the median over ``--discoveries`` single discoveries, in the kernel's
copy (numba's when installed: what a grid run executes) and through the Python API
(``Belief.discover``, which also checks and deduplicates its argument); the fastest of
``--repeat`` full recomputations of the believed field after those discoveries (mostly free
space: few sources, the field's cheapest case) and of the true map's field (every wall a
source); and their ratios.

    python scripts/bench_discovery.py [--discoveries 2000] [--repeat 3] [--size 1000]
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from apf_robot import engine
from apf_robot.grid import belief as B
from apf_robot.maze.generate import maze_world
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential


def bench(world, discoveries: int, repeat: int, rng: np.random.Generator) -> dict:
    b = B.believe(world)
    walls = np.flatnonzero((world.walls | world.door_mask) & ~b.known)
    cells = rng.choice(walls, size=min(discoveries, walls.size), replace=False)
    space = b.truth.grid_space
    o = b.offsets
    pots = b.potentials
    one = np.zeros(1, dtype=np.int64)
    # warm the kernel's copy (its compilation is not a discovery's cost)
    B._reveal(one, 0, b.sources, pots.mantissa, pots.exponent, space.planes, space.rows,
              space.cols, o.dplane, o.drow, o.dcol, o.weight, b.gain, b.attract)  # fmt: skip
    kernel = []
    for cell in cells[: len(cells) // 2]:
        one[0] = cell
        b.known.reshape(-1)[cell] = True
        t = time.perf_counter()
        B._reveal(one, 1, b.sources, pots.mantissa, pots.exponent, space.planes, space.rows,
                  space.cols, o.dplane, o.drow, o.dcol, o.weight, b.gain, b.attract)  # fmt: skip
        kernel.append(time.perf_counter() - t)
    api = []
    for cell in cells[len(cells) // 2 :]:
        arr = np.array([cell])
        t = time.perf_counter()
        b.discover(arr)
        api.append(time.perf_counter() - t)
    model = b.model()
    full = []
    for _ in range(repeat):
        t = time.perf_counter()
        potential(model, b.rho0, b.quadratic_radius)
        full.append(time.perf_counter() - t)
    truth = []
    for _ in range(repeat):
        t = time.perf_counter()
        potential(b.truth, b.rho0, b.quadratic_radius)
        truth.append(time.perf_counter() - t)
    return {
        "truth_s": float(min(truth)),
        "kernel_s": float(np.median(kernel)),
        "api_s": float(np.median(api)),
        "full_s": float(min(full)),
        "n": len(cells),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--discoveries", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--size", type=int, default=1000, help="rows and columns of the maze")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    print(f"{engine.describe()}; {os.cpu_count()} cores")
    for name, make in (
        ("key_door", lambda: load_world("key_door")),
        (f"maze {a.size}x{a.size}", lambda: maze_world(a.size, a.size)),
    ):
        r = bench(make(), a.discoveries, a.repeat, rng)
        print(
            f"{name}: one discovery {r['kernel_s'] * 1e6:.2f} us in the kernel's copy, "
            f"{r['api_s'] * 1e6:.1f} us by Belief.discover (medians of {r['n'] // 2}); full "
            f"field {r['full_s'] * 1e3:.2f} ms (best of {a.repeat}); ratio "
            f"1/{r['full_s'] / r['kernel_s']:,.0f} (kernel), 1/{r['full_s'] / r['api_s']:,.0f} "
            f"(API); the true map's full field {r['truth_s'] * 1e3:.2f} ms, ratio "
            f"1/{r['truth_s'] / r['kernel_s']:,.0f} (kernel)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
