"""The corridor swap on the robot team (issue 26, docs/teams.md): "never deadlocks in 20
seeds", at noise none and low (and medium), with the bay in the middle (column 6) and, over
fewer seeds, at columns 2, 3, 9 and 10 (both branches of the yielding rule).

For each world, level and seed, one run of ``--trials`` trials (600 simulated s each);
printed: the runs in which every robot reached its goal in every trial, the deadlocks
detected and those left unresolved, robot-robot and wall contacts, the recovery ladder's
phases, robots stuck, and the CPU time.

    python scripts/team_corridor_robot.py [--seeds 20] [--trials 2] [--levels none,low]

writes docs/generated/team_corridor_robot.md (and prints it).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from apf_robot import params as P
from apf_robot.maze.world import parse_world
from apf_robot.robot.team import run_team_robot

ROOT = Path(__file__).resolve().parent.parent


def corridor(bay: int) -> str:
    """The one-cell corridor (row 2, columns 1-11) with one bay above column ``bay``, as
    tests/test_team.py builds it; robot 1 goes left to right, robot 2 right to left."""
    top = ["#"] * 13
    top[bay] = "."
    return (
        f'name = "corridor_bay_{bay}"\nmap = """\n#############\n{"".join(top)}\n'
        '#S.........G#\n#############\n"""\n[[robots]]\nstart = [2, 11]\ngoal = [2, 1]\n'
    )


def with_noise(world, level: str):
    params = {t: dict(v) for t, v in world.params.items()}
    params["noise"] = dataclasses.asdict(P.noise_level(level))
    return dataclasses.replace(world, params=params)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--side-seeds", type=int, default=2, help="seeds for bays 2, 3, 9, 10")
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--levels", default="none,low,medium")
    ap.add_argument(
        "--out", type=Path, default=ROOT / "docs" / "generated" / "team_corridor_robot.md"
    )
    a = ap.parse_args()
    t0 = time.process_time()
    lines = [
        "| bay column | noise | seeds | runs all reached | deadlocks | unresolved "
        "| robot contacts | wall contacts | recoveries | stuck | makespan s (range) | CPU s |",
        "|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|",
    ]
    for bay in (6, 2, 3, 9, 10):
        seeds = a.seeds if bay == 6 else a.side_seeds
        for level in a.levels.split(","):
            world = with_noise(parse_world(corridor(bay)), level)
            began = time.process_time()
            ok = dl = un = rc = wc = rec = stuck = 0
            spans: list[float] = []
            for seed in range(seeds):
                r = run_team_robot(world, trials=a.trials, seed=seed, time_limit_s=600)
                ok += bool(r.counts.reached.all())
                dl += int(r.counts.deadlocks.sum())
                un += int(r.counts.unresolved.sum())
                rc += int(r.robot_contacts.sum())
                wc += int(r.wall_contacts.sum())
                rec += int(r.recoveries.sum())
                stuck += int(r.stuck.sum())
                spans += r.makespan_s.tolist()
            cpu = time.process_time() - began
            lo, hi = float(np.min(spans)), float(np.max(spans))
            lines.append(
                f"| {bay} | {level} | {seeds} | {ok} | {dl} | {un} | {rc} | {wc} | {rec} "
                f"| {stuck} | {lo:.1f}-{hi:.1f} | {cpu:.0f} |"
            )
    lines.append(
        f"\n{a.trials} trials per run (600 simulated s each); a run counts as all reached "
        "when every robot reached its goal in every trial; counts are sums over the runs. "
        f"CPU time of the whole script {time.process_time() - t0:.0f} s."
    )
    text = "\n".join(lines) + "\n"
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
