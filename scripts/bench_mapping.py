"""Benchmark: the cost of putting one lidar scan into the robot's occupancy map
(`apf_robot.robot.mapping.OccupancyGrid.update`), against the cost of taking the scan (the
lidar's compiled ray march, `apf_robot.robot.lidar.Caster.scan`), on key_door and the office
map, in the same run.

The scans are the LDS-01's (360 beams, 3.5 m, 5 % range noise) from random poses in free
cells (fixed seed); every way is timed on the same scans, best of ``--repeat`` repeats, and
reported per scan and as a ratio to the ray march of the same run:

- **update, compiled**: the map's kernel (`_judge`) compiled by numba, with the log-odds
  update (numpy) around it: what a run with numba pays;
- **update, plain Python**: the same kernel uncompiled (``APF_ROBOT_JIT=0`` or no numba).

``--count N --only update|cast|none`` instead runs N compiled updates (or N ray marches, or
neither) of key_door and nothing else, for instruction counts that the machine's load does
not change::

    valgrind --tool=cachegrind --cache-sim=no \\
        python scripts/bench_mapping.py --count 1000 --only update

(the difference between ``update`` and ``none``, divided by N, is one update's instructions).

    python scripts/bench_mapping.py [--scans 300] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from apf_robot import engine as E
from apf_robot.maze.world import load_world
from apf_robot.params import KnowledgeParams, LidarParams
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Lidar, Scan
from apf_robot.robot.mapping import OccupancyGrid

ROOT = Path(__file__).resolve().parent.parent


def scans_of(name: str, n: int, seed: int):
    """``n`` noisy scans of world ``name`` from random poses in its free cells, with the
    world, its continuous geometry and the poses."""
    w = load_world(name if name == "key_door" else ROOT / "worlds" / "maps" / f"{name}.toml")
    cw = build(w, w.param("continuous", "cell_size"))
    lidar = Lidar(LidarParams(), cw, seed, 0)
    rng = np.random.default_rng(seed)
    free = np.argwhere(~(w.walls | w.door_mask))
    poses, scans = [], []
    for i in range(n):
        r, c = free[rng.integers(len(free))]
        x, y = cw.frame.centre(int(r), int(c))
        pose = (x, y, float(rng.uniform(-np.pi, np.pi)))
        found = lidar.sense(0.2 * (i + 1), *pose, False)
        assert found is not None
        poses.append(pose)
        scans.append(found)
    return w, cw, lidar, poses, scans


def time_updates(w, cw, poses, scans: list[Scan], engine: str, repeat: int) -> float:
    best = np.inf
    with E.using(engine, "bench_mapping"):  # type: ignore[arg-type]
        OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.05).update(scans[0], poses[0])
        for _ in range(repeat):
            g = OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.05)
            t0 = time.perf_counter()
            for s, p in zip(scans, poses, strict=True):
                g.update(s, p)
            best = min(best, (time.perf_counter() - t0) / len(scans))
    return best


def time_casts(lidar: Lidar, poses, repeat: int) -> float:
    best = np.inf
    caster = lidar.caster
    caster.scan(*poses[0], 360, 3.5, False)
    for _ in range(repeat):
        t0 = time.perf_counter()
        for p in poses:
            caster.scan(*p, 360, 3.5, False)
        best = min(best, (time.perf_counter() - t0) / len(poses))
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scans", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--count", type=int, default=0)
    ap.add_argument("--only", choices=("update", "cast", "none"), default="update")
    args = ap.parse_args()
    if args.count:
        w, cw, lidar, poses, scans = scans_of("key_door", 50, 1)
        with E.using("numba", "bench_mapping"):
            g = OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.05)
            g.update(scans[0], poses[0])  # compiled (or loaded) before the counted loop
            lidar.caster.scan(*poses[0], 360, 3.5, False)
            for i in range(args.count):
                k = i % len(scans)
                if args.only == "update":
                    g.update(scans[k], poses[k])
                elif args.only == "cast":
                    lidar.caster.scan(*poses[k], 360, 3.5, False)
        return
    print(f"{args.scans} scans per world, best of {args.repeat}; ratios against the ray march")
    for name in ("key_door", "office"):
        w, cw, lidar, poses, scans = scans_of(name, args.scans, 1)
        cast = time_casts(lidar, poses, args.repeat)
        numba = time_updates(w, cw, poses, scans, "numba", args.repeat)
        plain = time_updates(w, cw, poses, scans, "python", max(1, args.repeat // 3))
        print(
            f"{name:9s} {w.shape[0]}x{w.shape[1]} cells: ray march {cast * 1e6:7.1f} us/scan; "
            f"update compiled {numba * 1e6:7.1f} us ({numba / cast:5.2f}x), "
            f"plain Python {plain * 1e3:7.2f} ms ({plain / cast:6.0f}x)"
        )


if __name__ == "__main__":
    main()
