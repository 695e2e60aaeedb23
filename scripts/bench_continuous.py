"""Benchmark: how much faster than real time the robot runs, headless, on key_door.

Baselines, measured in the same run: the bare physics (pymunk stepping the same space with
constant wheel speeds, no controller, discretizer or planner) and the noiseless robot. The
figures reported are the real-time factor of the robot at each named noise level, its ratio
to the noiseless robot and to bare physics. The issues' floors: 200x real time for the
noiseless robot (target 1,000x), 1,000x for a medium-noise run, and every pose-measurement
level at 0.85 of the noiseless robot's speed or more (issue 24). The lidar robot's rows
(``lidar``: a ``[lidar]`` table with its defaults, ``[estimator] kind = "particle"``,
``measurement = "lidar"``, the figures of docs/robot.md) have issue 24's floor: 500x real
time at medium noise.

Each row's figure is its best repeat (the repeats differ in their seed, the same seeds
for every row). The rows of a repeat run interleaved, in an order that rotates from repeat
to repeat (so no row is always the first, or always the one after the lidar's), and every
timed run starts from a collected heap (``gc.collect()``, not timed): a run then pays for
the garbage it makes, not for what earlier rows left. ``run_continuous`` times its trials
alone; the kernels are compiled (and numba imported) before the first timed run. The
pose-noise rows' ratios are given twice: by the wall clock (the real-time factor) and by
the process's CPU time over the same trials, which leaves out the time other processes
held the cores (on the shared 2-core VM of docs/speed.md it swung as much as the wall
clock all the same).

The 0.85 of issue 24 is judged on pairs, not on the rows' best figures: on a shared VM one
row's best-of-3 swings by a third (the noiseless robot measured twice, the table's ``none
again`` row, came out at 0.72 of itself). ``--pairs N`` runs, for each pose-noise level, N
adjacent pairs (the noiseless robot and that level, the same seed and trials, in ABBA order
from pair to pair so a drift of the machine's speed cancels), and takes each pair's ratio;
the figure is the median over the pairs, with its range. An A/A pair (the noiseless robot
against itself) runs the same way: its median is the benchmark's own resolution, and the
verdict says "not resolved" when the A/A median is further from 1 than a level is from 0.85
(the machine was too noisy for the figure to mean anything).

    python scripts/bench_continuous.py [--trials 3] [--repeat 3] [--pairs 15]
"""

from __future__ import annotations

import argparse
import gc
import os
import statistics
import time

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.overrides import with_lidar
from apf_robot.params import NOISE_LEVELS, RobotParams
from apf_robot.robot.geometry import build
from apf_robot.robot.loop import run_continuous
from apf_robot.robot.physics import Physics


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3, help="robot trials per repeat")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pairs", type=int, default=15, help="A/B pairs per pose-noise level")
    a = ap.parse_args()
    if a.trials < 1 or a.repeat < 1 or a.pairs < 0:
        ap.error("--trials and --repeat take 1 or more, --pairs 0 or more")
    world = load_world("key_door")
    model = maze_model(world)
    field = potential(model)
    # the learning run's field and a grid-learned one (the transfer of a study)
    learned = run_waterflow(
        model, field, simulations=1, trials=70, max_steps=10000, seed=0, fill_speed=2.0
    ).fields[0]
    params = world.table("continuous")
    print(
        f"{os.cpu_count()} cores; key_door; best of {a.repeat} repeats; absolute figures "
        "are machine-specific, ratios are measured in the same run"
    )
    lidar = with_lidar(world)  # the [lidar] defaults, the particle filter on the scans
    # compile the lidar's and the filters' kernels (numba's first call) outside the timing
    run_continuous(lidar, learned, trials=1, max_steps=10000, seed=0, model=model)
    run_continuous(
        world, learned, trials=1, max_steps=10000, seed=0, model=model, noise=NOISE_LEVELS["low"]
    )
    rates: dict[tuple[str, str], float] = {}
    cpu: dict[tuple[str, str], float] = {}  # simulated seconds per second of process CPU
    for what, start, trials in (("learning", field, a.trials), ("transfer", learned, 10)):
        # every level, interleaved within a repeat: a change of the machine's load (other
        # processes on its cores) then falls on all levels alike
        levels = (*NOISE_LEVELS, "none again", "lidar medium", "lidar high")
        for seed in range(a.repeat):
            shift = seed % len(levels)
            for level in levels[shift:] + levels[:shift]:
                gc.collect()  # the garbage of earlier rows is not this row's to collect
                run = run_continuous(
                    lidar if level.startswith("lidar") else world,
                    start,
                    trials=trials,
                    max_steps=10000,
                    seed=seed,
                    model=model,
                    noise=NOISE_LEVELS["none" if level == "none again" else level.split()[-1]],
                )
                key = (what, level)
                rates[key] = max(rates.get(key, 0.0), run.real_time_factor)
                cpu[key] = max(cpu.get(key, 0.0), run.sim_time_s / run.cpu_time_s)
    physics = Physics(build(world, params.cell_size), RobotParams(), (0.75, 0.75, 0.0))
    steps = 60 * 600
    t = time.perf_counter()
    for _ in range(steps // params.control_substeps):
        physics.step(0.1, 0.12, params.control_substeps)
    bare = steps * params.physics_dt / (time.perf_counter() - t)
    print(f"bare physics (baseline):             {bare:8.0f}x real time")
    for (what, level), r in rates.items():
        base = rates[(what, "none")]
        print(
            f"robot, {what:<8} noise {level:<12}  {r:8.0f}x real time  ({r / base:.2f} of "
            f"noiseless, {r / bare:.2f} of bare physics)"
        )
    medium = min(rates[(w, "medium")] for w in ("learning", "transfer"))
    print(
        "floor for the noiseless robot:   200x -> "
        + ("met" if rates[("learning", "none")] >= 200 else "NOT met")
    )
    print("floor for medium noise:         1000x -> " + ("met" if medium >= 1000 else "NOT met"))
    # the same ratios in process CPU time, which leaves out the time other processes held
    # the cores (the wall clock counts it); alike on a quiet machine
    pose = [(w, lv) for (w, lv) in cpu if lv not in ("none", "none again") and "lidar" not in lv]
    print(
        "the same in CPU time (simulated s per CPU s, vs noiseless): "
        + ", ".join(f"{w} {lv} {cpu[(w, lv)] / cpu[(w, 'none')]:.2f}" for w, lv in pose)
        + f"; worst {min(cpu[(w, lv)] / cpu[(w, 'none')] for w, lv in pose):.2f}"
    )
    lid = min(rates[(w, "lidar medium")] for w in ("learning", "transfer"))
    print("floor for lidar, medium noise:   500x -> " + ("met" if lid >= 500 else "NOT met"))
    if a.pairs > 0:
        paired(world, model, field, learned, a.pairs, a.trials)
    return 0


def paired(world, model, field, learned, pairs: int, trials: int) -> None:
    """Issue 24's 0.85, on adjacent pairs: per level, the median over ``pairs`` pairs (each
    on its own seed, learning and driving) of that level's real-time factor over the
    noiseless robot's in the same pair; by the wall clock (the issue's figure) and by the
    process's CPU time (which leaves out the time other processes held the core)."""

    def rate(level: str, start, n: int, seed: int) -> tuple[float, float]:
        gc.collect()
        run = run_continuous(
            world,
            start,
            trials=n,
            max_steps=10000,
            seed=seed,
            model=model,
            noise=NOISE_LEVELS[level],
        )
        return run.real_time_factor, run.sim_time_s / run.cpu_time_s

    print(
        f"pairs: {pairs} seeds per level, each the noiseless robot and the level ({trials} "
        "learning trial(s) from the initial field, and 10 driving the learned one), in ABBA "
        "order; the median ratio and its range over the pairs, by the wall clock and by CPU time"
    )
    medians: dict[str, list[float]] = {}
    for level in ("none", *[lv for lv in NOISE_LEVELS if lv != "none"]):  # "none": A/A
        wall: list[float] = []
        cpu: list[float] = []
        for k in range(pairs):
            for start, n in ((field, trials), (learned, 10)):
                a_ = rate("none" if k % 2 == 0 else level, start, n, k)
                b_ = rate(level if k % 2 == 0 else "none", start, n, k)
                base, it = (a_, b_) if k % 2 == 0 else (b_, a_)
                wall.append(it[0] / base[0])
                cpu.append(it[1] / base[1])
        medians[level] = [statistics.median(wall), statistics.median(cpu)]
        name = "none (A/A)" if level == "none" else level
        print(
            f"  {name:<11} wall median {medians[level][0]:.2f} ({min(wall):.2f}-{max(wall):.2f})"
            f"   CPU median {medians[level][1]:.2f} ({min(cpu):.2f}-{max(cpu):.2f})"
        )
    aa = medians.pop("none")
    for i, clock in enumerate(("wall clock", "CPU time")):
        off = abs(aa[i] - 1.0)
        worst = min(m[i] for m in medians.values())
        if worst - off >= 0.85:
            verdict = "met"
        elif worst + off < 0.85:
            verdict = "NOT met"
        else:
            verdict = f"not resolved (the A/A median is {off:.2f} from 1)"
        print(
            "every noise level at 0.85 of the noiseless robot or more (issue 24), paired, "
            f"{clock}: worst median {worst:.2f} -> {verdict}"
        )


if __name__ == "__main__":
    raise SystemExit(main())
