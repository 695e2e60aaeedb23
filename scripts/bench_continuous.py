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
the figure is the median over the pairs, with a distribution-free 95 % interval and its
range. The verdict (`verdict`) is "met" when every level's interval lies at 0.85 or above,
"NOT met" when one lies below, else "not resolved" (the machine was too noisy for the
pairs to tell). A/A pairs (the noiseless robot against itself) run interleaved with the
levels' and check the pairing: their median's interval must hold 1.

    python scripts/bench_continuous.py [--trials 3] [--repeat 3] [--pairs 15]
"""

from __future__ import annotations

import argparse
import gc
import math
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


def median_interval(xs: list[float], confidence: float = 0.95) -> tuple[float, float]:
    """A distribution-free interval for the median that ``xs`` were drawn from (the sign
    test's): the order statistics ``x_(k)`` and ``x_(n + 1 - k)``, ``k`` the largest with
    ``P(B < k) <= (1 - confidence) / 2`` for ``B ~ Binomial(n, 1/2)`` (n = 30 at 95 %: the
    10th and the 21st).

    Returns:
        ``(low, high)``; ``(-inf, inf)`` when ``xs`` are too few for any such interval.
    """
    s = sorted(xs)
    n = len(s)
    tail = (1.0 - confidence) / 2.0
    k, below = 0, 0.0  # below: P(B < k)
    while k < n and below + math.comb(n, k) / 2.0**n <= tail:
        below += math.comb(n, k) / 2.0**n
        k += 1
    return (-math.inf, math.inf) if k == 0 else (s[k - 1], s[n - k])


def verdict(levels: dict[str, list[float]], aa: list[float], target: float = 0.85) -> str:
    """Whether every level's ratio is at ``target`` or more, from each level's pair ratios
    and the A/A pairs' (the noiseless robot against itself).

    Each level's median gets its own 95 % interval (`median_interval`, at 1 - 0.05 / levels
    per level, so that the verdict on all of them together errs at most 5 % of the time):
    "met" when every interval lies at ``target`` or above, "NOT met" when one lies below it,
    else "not resolved". The pairs' noise is in each level's own ratios, so it widens the
    intervals; the A/A pairs check the pairing: their interval must hold 1, or the verdict
    is "not resolved" (the two places of a pair are not alike). The A/A median's distance
    from 1 is not a resolution: it is one draw of the median's error, near 0 half the time
    however noisy the pairs (with log-normal pairs of sigma 0.3, 30 a level, that rule said
    "met" for a true 0.83 in 15 % of draws, and "NOT met" for a true 0.87 in 15 %).
    """
    lo, hi = median_interval(aa)
    if not lo <= 1.0 <= hi:
        return f"not resolved (the A/A pairs' median lies in {lo:.2f}-{hi:.2f}, not about 1)"
    confidence = 1.0 - 0.05 / max(len(levels), 1)
    bounds = {name: median_interval(r, confidence) for name, r in levels.items()}
    if all(low >= target for low, _ in bounds.values()):
        return "met"
    below = [name for name, (_, high) in bounds.items() if high < target]
    if below:
        low, high = bounds[below[0]]
        return f"NOT met ({below[0]}: its median lies in {low:.2f}-{high:.2f})"
    shown = ", ".join(f"{name} {low:.2f}-{high:.2f}" for name, (low, high) in bounds.items())
    return f"not resolved (the medians lie in: {shown})"


def paired(world, model, field, learned, pairs: int, trials: int) -> None:
    """Issue 24's 0.85, on adjacent pairs: per level, ``pairs`` pairs (each on its own seed,
    learning and driving) of that level's real-time factor over the noiseless robot's in
    the same pair, the median with its 95 % interval, and the verdict (`verdict`); by the
    wall clock (the issue's figure) and by the process's CPU time (which leaves out the time
    other processes held the core). The levels' pairs interleave, seed after seed, so a
    change of the machine's load falls on every level and on the A/A pairs alike. A seed's
    learning pair and driving pair count as two ratios though they share the seed and the
    moment: the intervals are somewhat narrower than independent pairs would give."""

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
        "order; the median ratio, its 95 % interval and its range, by the wall clock and by "
        "CPU time"
    )
    order = ("none", *[lv for lv in NOISE_LEVELS if lv != "none"])  # "none": A/A
    wall: dict[str, list[float]] = {lv: [] for lv in order}
    cpu: dict[str, list[float]] = {lv: [] for lv in order}
    for k in range(pairs):
        for level in order:
            for start, n in ((field, trials), (learned, 10)):
                a_ = rate("none" if k % 2 == 0 else level, start, n, k)
                b_ = rate(level if k % 2 == 0 else "none", start, n, k)
                base, it = (a_, b_) if k % 2 == 0 else (b_, a_)
                wall[level].append(it[0] / base[0])
                cpu[level].append(it[1] / base[1])
    for level in order:
        name = "none (A/A)" if level == "none" else level
        cells = []
        for r in (wall[level], cpu[level]):
            lo, hi = median_interval(r)
            cells.append(
                f"median {statistics.median(r):.2f} [{lo:.2f}, {hi:.2f}] "
                f"({min(r):.2f}-{max(r):.2f})"
            )
        print(f"  {name:<11} wall {cells[0]}   CPU {cells[1]}")
    for clock, ratios in (("wall clock", wall), ("CPU time", cpu)):
        levels = {lv: r for lv, r in ratios.items() if lv != "none"}
        worst = min(statistics.median(r) for r in levels.values())
        print(
            "every noise level at 0.85 of the noiseless robot or more (issue 24), paired, "
            f"{clock}: worst median {worst:.2f} -> {verdict(levels, ratios['none'])}"
        )


if __name__ == "__main__":
    raise SystemExit(main())
