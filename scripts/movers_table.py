"""Moving obstacles on the robot and on the grid (issue 26, docs/changing-worlds.md#movers):
success, contacts and waits on ``key_door`` with 0, 1, 2 and 4 movers crossing its corridors.

The movers (radius 0.15 m, 0.2 m/s, back and forth across a corridor, in metres of the
robot's frame, cells of 0.5 m): across the left corridor (columns 1-2) at rows 12 and 18,
across the door's corridor (columns 16-17) at rows 12 and 10; n movers take the first n.
Each run starts from the untouched field (eqs. 5-7) and learns over the trials, map known,
noise none, no lidar; the robot (``run_robot``, simulation 0 of each seed) and the grid
(``run_grid``, the same seeds and trials: simulation 0 of each seed, then a larger grid
sample of ``--grid-simulations`` simulations of ``--grid-trials`` trials, seed 0). Per row:
trials that reached the goal, mover contacts, mover waits (the grid's moves not taken into a
covered cell; the robot's trial record has none), wall contacts, mean decisions per trial.

    python scripts/movers_table.py                       # 2 seeds x 3 trials
    python scripts/movers_table.py --seeds 1 --trials 2 --out -
    python scripts/movers_table.py --no-robot --out -    # the grid rows alone (seconds)
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from apf_robot.maze.movers import Mover
from apf_robot.maze.world import load_world
from apf_robot.runs import run_grid, run_robot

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
    ap.add_argument("--grid-simulations", type=int, default=20)
    ap.add_argument("--grid-trials", type=int, default=20)
    ap.add_argument("--no-robot", action="store_true", help="the grid rows alone")
    ap.add_argument("--out", default="docs/generated/movers_table.md")
    args = ap.parse_args()
    import dataclasses

    base = load_world("key_door")
    rows = [
        "| mode | movers | trials reached | mover contacts | mover waits | wall contacts "
        "| mean decisions |",
        "|---|---|---|---|---|---|---|",
    ]
    t0 = time.perf_counter()
    seeds = f"{args.seeds} seeds x {args.trials} trials"
    big = f"{args.grid_simulations} simulations x {args.grid_trials} trials"
    modes = [("grid", seeds), ("grid", big)] + ([] if args.no_robot else [("robot", seeds)])
    clocks = {}
    for mode, sample in modes:
        c0 = time.perf_counter()
        for n in (0, 1, 2, 4):
            movers = tuple(Mover(i + 1, 0.15, 0.2, CROSSINGS[i]) for i in range(n))
            world = dataclasses.replace(base, movers=movers)
            trials = []
            if mode == "robot":
                for seed in range(args.seeds):
                    trials += run_robot(world, trials=args.trials, seed=seed).to_dict()["trials"]
            elif sample == seeds:
                for seed in range(args.seeds):
                    trials += run_grid(world, trials=args.trials, seed=seed).to_dict()["trials"]
            else:
                doc = run_grid(
                    world, trials=args.grid_trials, simulations=args.grid_simulations, seed=0
                ).to_dict()
                sims = doc.get("simulations", [doc])
                trials = [t for sim in sims for t in sim["trials"]]
            total = len(trials)
            reached = sum(t["outcome"] == "reached" for t in trials)
            contacts = sum(t.get("mover_contacts", 0) for t in trials)
            waits = "-" if mode == "robot" else str(sum(t.get("mover_waits", 0) for t in trials))
            walls = sum(t["collisions"] for t in trials)
            mean = sum(t["steps"] for t in trials) / total
            rows.append(
                f"| {mode} ({sample}) | {n} | {reached}/{total} | {contacts} | {waits} | {walls} "
                f"| {mean:.1f} |"
            )
        clocks[f"{mode} ({sample})"] = time.perf_counter() - c0
    wall = time.perf_counter() - t0
    command = f"python scripts/movers_table.py --seeds {args.seeds} --trials {args.trials}"
    command += f" --grid-simulations {args.grid_simulations} --grid-trials {args.grid_trials}"
    command += " --no-robot" if args.no_robot else ""
    times = ", ".join(f"{k} {v:.0f} s" for k, v in clocks.items())
    text = "\n".join(rows) + (
        f"\n\n`{command}`: key_door only, {wall:.0f} s by the wall clock ({times}; 2 cores, "
        "shared).\n"
    )
    if args.out == "-":
        print(text)
    else:
        Path(args.out).write_text(text)
        print(text)


if __name__ == "__main__":
    main()
