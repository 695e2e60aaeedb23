"""The MiniGrid table of docs/minigrid.md: every supported env id x 10 seeds, the method
beside LRTA* (Manhattan) and Q-learning, each learner's last trial played in MiniGrid.

    python scripts/minigrid_table.py --out docs/minigrid_table.json   # about 3 minutes
    python scripts/minigrid_table.py --actions minigrid   # MiniGrid's own MDP, a second table

It prints the summary (one row per env and learner) as markdown; the JSON holds every row.
"""

from __future__ import annotations

import argparse
import json
import os
import time

from apf_robot.gym.minigrid import minigrid_table, summary_markdown
from apf_robot.gym.minigrid_mdp import comparison_markdown

ENV_IDS = [
    "MiniGrid-Empty-5x5-v0",
    "MiniGrid-Empty-8x8-v0",
    "MiniGrid-Empty-16x16-v0",
    "MiniGrid-FourRooms-v0",
    "MiniGrid-DoorKey-5x5-v0",
    "MiniGrid-DoorKey-6x6-v0",
    "MiniGrid-DoorKey-8x8-v0",
    "MiniGrid-DoorKey-16x16-v0",
    "MiniGrid-MultiRoom-N2-S4-v0",
    "MiniGrid-MultiRoom-N4-S5-v0",
    "MiniGrid-MultiRoom-N6-v0",
    "MiniGrid-SimpleCrossingS9N1-v0",
    "MiniGrid-SimpleCrossingS9N2-v0",
    "MiniGrid-SimpleCrossingS9N3-v0",
    "MiniGrid-SimpleCrossingS11N5-v0",
    "MiniGrid-LavaCrossingS9N1-v0",
    "MiniGrid-LavaCrossingS9N2-v0",
    "MiniGrid-LavaCrossingS9N3-v0",
    "MiniGrid-LavaCrossingS11N5-v0",
    "MiniGrid-LavaGapS5-v0",
    "MiniGrid-LavaGapS6-v0",
    "MiniGrid-LavaGapS7-v0",
    "MiniGrid-Unlock-v0",
    "MiniGrid-KeyCorridorS3R1-v0",
    "MiniGrid-KeyCorridorS3R2-v0",
    "MiniGrid-KeyCorridorS3R3-v0",
    "MiniGrid-KeyCorridorS4R3-v0",
    "MiniGrid-KeyCorridorS5R3-v0",
    "MiniGrid-KeyCorridorS6R3-v0",
]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--out", default="docs/minigrid_table.json")
    ap.add_argument(
        "--actions",
        choices=("cells", "minigrid"),
        default="cells",
        help="cells: the world's cell moves ('tables'); minigrid: MiniGrid's own MDP "
        "('minigrid_tables'); the other key of an existing --out file is kept",
    )
    args = ap.parse_args()
    t0 = time.perf_counter()
    docs = [
        minigrid_table(e, range(args.seeds), trials=args.trials, actions=args.actions)
        for e in ENV_IDS
    ]
    seconds = time.perf_counter() - t0
    key = "tables" if args.actions == "cells" else "minigrid_tables"
    out = {"seeds": args.seeds, "trials": args.trials}
    if os.path.exists(args.out):
        with open(args.out) as fh:
            old = json.load(fh)
        if (old.get("seeds"), old.get("trials")) == (args.seeds, args.trials):
            out = old  # the other table was made with the same seeds and trials: keep it
    out[key] = docs
    out[f"{key}_seconds"] = round(seconds)
    with open(args.out, "w") as fh:
        json.dump(out, fh, indent=1)
    print(summary_markdown(docs))
    if "tables" in out and "minigrid_tables" in out:
        print()
        print(comparison_markdown(out["tables"], out["minigrid_tables"]))
    print(f"\n{len(ENV_IDS)} envs x {args.seeds} seeds in {seconds:.0f} s ({args.actions} actions)")


if __name__ == "__main__":
    main()
