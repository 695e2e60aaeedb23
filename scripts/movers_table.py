"""Moving obstacles on the robot (issue 26, docs/changing-worlds.md#movers): success and
contacts on ``key_door`` with 0, 1, 2 and 4 movers crossing its corridors.

The movers (radius 0.15 m, 0.2 m/s, back and forth across a corridor, in metres of the
robot's frame, cells of 0.5 m): across the left corridor (columns 1-2) at rows 12 and 18,
across the door's corridor (columns 16-17) at rows 12 and 10; n movers take the first n.
The robot starts from the untouched field (eqs. 5-7) and learns over the trials, map known,
noise none, no lidar. Per row: trials that reached the goal, robot-mover and wall contacts,
mean decisions per trial.

    python scripts/movers_table.py                       # 2 seeds x 3 trials
    python scripts/movers_table.py --seeds 1 --trials 2 --out -
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from apf_robot.maze.movers import Mover
from apf_robot.maze.world import load_world
from apf_robot.runs import run_robot

CROSSINGS = (  # (x0, y0), (x1, y1) in metres: across a corridor, one cell's centre line
    ((0.6, 6.25), (1.4, 6.25)),  # the left corridor, row 12
    ((8.1, 6.25), (8.9, 6.25)),  # the door's corridor, row 12
    ((0.6, 9.25), (1.4, 9.25)),  # the left corridor, row 18
    ((8.1, 5.25), (8.9, 5.25)),  # the door's corridor, row 10
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--out", default="docs/generated/movers_table.md")
    args = ap.parse_args()
    import dataclasses

    base = load_world("key_door")
    rows = [
        "| movers | trials reached | mover contacts | wall contacts | mean decisions |",
        "|---|---|---|---|---|",
    ]
    t0 = time.perf_counter()
    for n in (0, 1, 2, 4):
        movers = tuple(Mover(i + 1, 0.15, 0.2, CROSSINGS[i]) for i in range(n))
        world = dataclasses.replace(base, movers=movers)
        reached = contacts = walls = decisions = total = 0
        for seed in range(args.seeds):
            doc = run_robot(world, trials=args.trials, seed=seed).to_dict()
            for t in doc["trials"]:
                total += 1
                reached += t["outcome"] == "reached"
                contacts += t.get("mover_contacts", 0)
                walls += t["collisions"]
                decisions += t["steps"]
        rows.append(f"| {n} | {reached}/{total} | {contacts} | {walls} | {decisions / total:.1f} |")
    wall = time.perf_counter() - t0
    text = "\n".join(rows) + (
        f"\n\n`python scripts/movers_table.py --seeds {args.seeds} --trials {args.trials}`: "
        f"key_door only, {wall:.0f} s by the wall clock (2 cores, shared).\n"
    )
    if args.out == "-":
        print(text)
    else:
        Path(args.out).write_text(text)
        print(text)


if __name__ == "__main__":
    main()
