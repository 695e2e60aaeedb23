"""Benchmark: the cost of one 360-beam lidar scan, three ways, on key_door and the office map.

- **march, compiled**: :func:`apf_robot.lidar_scan`'s exact grid march (Amanatides-Woo DDA
  over buckets of the physics' own segments), compiled by numba (the path runs take);
- **march, plain Python**: the same loop uncompiled (``APF_ROBOT_JIT=0``, or numba absent);
- **shapely 2, vectorised**: the 360 rays as one array of LineStrings, intersected at once
  with the world's solids (``shapely.intersection``), the nearest hit by ``shapely.distance``
  from the sensor (the baseline; the same figure against the solids' boundary lines is
  printed too).

Every way is timed on the same poses (random free cells, fixed seed), in the same run, best
of ``--repeat`` repeats; the ratios are against the compiled march in that run. The
robot's budget: at 5 scans per simulated second, 500x real time leaves 0.4 ms of wall time
per scan for everything; a scan should cost well under 0.2 ms.

Last, the robot loop on key_door at medium noise with and without a lidar (which only
senses there: nothing consumes the scans), its real-time factors and their ratio.

    python scripts/bench_lidar.py [--poses 50] [--repeat 3] [--trials 2]
"""

from __future__ import annotations

import argparse
import math
import os
import time
from pathlib import Path

import numpy as np
import shapely

from apf_robot.maze.world import load_world
from apf_robot.robot import lidar as L
from apf_robot.robot.geometry import build

ROOT = Path(__file__).resolve().parent.parent
BEAMS, RANGE = 360, 3.5


def solids(world):
    """The robot's obstacles (the door shut) as one shapely geometry."""
    cw = build(world, world.param("continuous", "cell_size"))
    return shapely.union_all([cw.walls, cw.outside, cw.door])


def shapely_scan(target, x, y, theta):
    a = theta + 2 * math.pi * np.arange(BEAMS) / BEAMS
    coords = np.empty((BEAMS, 2, 2))
    coords[:, 0] = x, y
    coords[:, 1, 0] = x + RANGE * np.cos(a)
    coords[:, 1, 1] = y + RANGE * np.sin(a)
    hit = shapely.intersection(shapely.linestrings(coords), target)
    d = shapely.distance(shapely.Point(x, y), hit)
    return np.where(np.isnan(d), RANGE, d)


def poses(world, n, seed=0):
    rng = np.random.default_rng(seed)
    s = world.param("continuous", "cell_size")
    free = np.argwhere(~world.walls & ~world.door_mask)  # the shut door's cells are not free
    out = []
    for r, c in free[rng.choice(len(free), n, replace=len(free) < n)]:
        out.append(
            ((c + rng.uniform(0.3, 0.7)) * s, (r + rng.uniform(0.3, 0.7)) * s, rng.uniform(-3, 3))
        )
    return out


def best_us(fn, ps, repeat):
    best = math.inf
    for _ in range(repeat):
        t = time.perf_counter()
        for p in ps:
            fn(*p)
        best = min(best, (time.perf_counter() - t) / len(ps) * 1e6)
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=50, help="scans per repeat and way")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--trials", type=int, default=2, help="robot trials per repeat")
    a = ap.parse_args()
    load = os.getloadavg()[0]
    print(
        f"{os.cpu_count()} cores, load average {load:.2f}; {BEAMS} beams, range {RANGE} m; "
        f"best of {a.repeat} repeats of {a.poses} scans; microseconds per scan"
    )
    print(f"{'world':<8} {'march, compiled':>16} {'march, Python':>14} {'shapely':>10} "
          f"{'shapely, lines':>15} {'shapely / march':>16}")  # fmt: skip
    for name in ("key_door", str(ROOT / "worlds" / "maps" / "office.toml")):
        world = load_world(name)
        ps = poses(world, a.poses)
        caster = L.caster_of(world)
        solid = solids(world)
        lines = solid.boundary
        shapely.prepare(solid)

        def march(x, y, th, c=caster):
            return c.scan(x, y, th, BEAMS, RANGE, False)

        march(*ps[0])  # compile (or load numba's cache) outside the timing
        assert L._cast.engine == "numba", (
            "numba is not installed or APF_ROBOT_JIT=0: no compiled figure"
        )
        worst = max(np.max(np.abs(march(*p) - shapely_scan(solid, *p))) for p in ps[:10])
        assert worst < 1e-6, f"{name}: the ways disagree by {worst} m"
        compiled = best_us(march, ps, a.repeat)
        kernel = L._cast
        L._cast = kernel.py_func  # type: ignore[assignment]
        try:
            plain = best_us(march, ps[: max(3, a.poses // 10)], a.repeat)
        finally:
            L._cast = kernel
        vec = best_us(lambda x, y, th, g=solid: shapely_scan(g, x, y, th), ps, a.repeat)
        vec_lines = best_us(lambda x, y, th, g=lines: shapely_scan(g, x, y, th), ps, a.repeat)
        print(
            f"{world.name:<8} {compiled:>16.1f} {plain:>14.0f} {vec:>10.0f} {vec_lines:>15.0f} "
            f"{min(vec, vec_lines) / compiled:>15.0f}x"
        )
    # the robot loop with and without the lidar (it only senses: no estimator consumes the
    # scans here), medium noise, the same seeds: the real-time factors and their ratio
    from apf_robot.params import NOISE_LEVELS
    from apf_robot.runs import run_robot

    world = load_world("key_door")
    with_lidar = world.with_params(lidar={"beams": 360})
    rtf = {}
    for label, w in (("without", world), ("with", with_lidar)):
        rtf[label] = max(
            run_robot(w, trials=a.trials, seed=s, noise=NOISE_LEVELS["medium"]).run.real_time_factor
            for s in range(a.repeat)
        )
    print(
        f"key_door robot loop, medium noise, {a.trials} trials, best of {a.repeat}: "
        f"{rtf['without']:,.0f}x real time without a lidar, {rtf['with']:,.0f}x with "
        f"({rtf['with'] / rtf['without']:.2f} of it)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
