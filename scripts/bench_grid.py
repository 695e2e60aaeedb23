"""Benchmark: planner decisions per second on key_door, batched and one simulation alone.

Every figure is a ratio against a baseline measured in the same run, so it survives a
noisy, shared machine:

- batches: the lockstep runner with a batch of ``--simulations`` against the same planner
  driven one simulation at a time through the batch code (a batch of one). The issue's
  floor is 1,000,000 decisions per second across a batch.
- one simulation: the runner's scalar path (plain Python, then numba-compiled) against a
  plain-Python loop of the same rule written below (lists, no numpy), which must make the
  same decisions (checked). The issue asks for at least 10x that loop. The compiled
  kernel's one-off cost (numba's import and loading the cached kernel, in a fresh process)
  is reported too: a run switches to it only after ``JIT_AFTER`` decisions.

    python scripts/bench_grid.py [--simulations 100] [--trials 30] [--repeat 3]

The baseline learners (Q-learning, LRTA* with both heuristics, plain descent) get a row
each, measured the same way: their batch against themselves one simulation at a time.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from apf_robot.grid.runner import JIT_AFTER, run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method import seeding
from apf_robot.method.field import potential

ROOT = Path(__file__).resolve().parent.parent


def rate(model, field, simulations, trials, seed, single=None):
    t = time.perf_counter()
    res = run_waterflow(
        model,
        field,
        simulations=simulations,
        trials=trials,
        max_steps=10000,
        seed=seed,
        fill_speed=2.0,
        single=single,
    )
    return res.decisions / (time.perf_counter() - t), res


def plain_loop(model, field, trials, seed, max_steps=10000, fill_speed=2.0):
    """The baseline: the water-flow rule (eq. 8, ties by one uniform draw) as a plain
    Python loop over lists. Returns ``(decisions, steps per trial, field)``."""
    nbrs = model.next_state.tolist()
    blocked = model.blocked.tolist()
    terminal = model.terminal.tolist()
    u_field = field.tolist()
    draws = seeding.stream(seed, 0, seeding.PLANNER)
    start = int(model.start)
    steps, decisions = [], 0
    for _ in range(trials):
        s, count = start, 0
        while True:
            us = draws.random()
            vals = [math.inf if b else u_field[t] for t, b in zip(nbrs[s], blocked[s], strict=True)]
            m = min(vals)
            cur = u_field[s]
            if cur < m and not terminal[s] and math.isfinite(m):
                u_field[s] = m + (fill_speed - 1) * abs(cur if m == 0 else m)
            ties = [a for a, v in enumerate(vals) if v <= m + 1e-12 * abs(m)]
            if math.isfinite(m):
                s = nbrs[s][ties[min(int(us * len(ties)), len(ties) - 1)]]
            count += 1
            decisions += 1
            if terminal[s] or count >= max_steps:
                break
        steps.append(count)
    return decisions, steps, np.array(u_field)


STARTUP = """
import sys, time
t = time.perf_counter()
from apf_robot.grid.runner import _compiled_block
_compiled_block()
print(time.perf_counter() - t)
"""


def kernel_startup() -> float:
    """Seconds to import numba and load the cached kernel in a fresh process."""
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    run = [sys.executable, "-c", STARTUP]
    subprocess.run(run, check=True, capture_output=True, env=env, timeout=300)  # fill the cache
    out = subprocess.run(run, check=True, capture_output=True, text=True, env=env, timeout=300)
    return float(out.stdout.split()[-1])


# ------------------------------------------------------------------ the baseline learners


def _learner_runs(model, field):
    """Each baseline learner as ``(name, run(simulations, trials, seed) -> BatchResult)``."""
    from apf_robot.grid import baselines as B

    return [
        ("q_learning", lambda s, t, seed: B.run_q_learning(
            model, simulations=s, trials=t, max_steps=10000, seed=seed)),
        ("lrta_star_manhattan", lambda s, t, seed: B.run_lrta_star(
            model, heuristic="manhattan", simulations=s, trials=t, max_steps=10000, seed=seed)),
        ("lrta_star_zero", lambda s, t, seed: B.run_lrta_star(
            model, heuristic="zero", simulations=s, trials=t, max_steps=10000, seed=seed)),
        ("plain_apf", lambda s, t, seed: B.run_plain_apf(
            model, field, simulations=s, trials=t, max_steps=10000, seed=seed)),
    ]  # fmt: skip


def bench_learners(model, field, simulations: int, trials: int, repeat: int) -> None:
    """Decisions per second of each baseline learner: a batch of ``simulations`` against the
    same learner one simulation at a time, in this run; best and range over ``repeat``."""
    print(f"\nbaseline learners on key_door ({trials} trials; best of {repeat}, range):")
    for name, run in _learner_runs(model, field):
        rates = {}
        for sims in (1, simulations):
            rates[sims] = []
            for seed in range(repeat):
                t = time.perf_counter()
                res = run(sims, trials, seed)
                rates[sims].append(res.decisions / (time.perf_counter() - t))
        one, batch = max(rates[1]), max(rates[simulations])
        print(
            f"  {name:20s} one at a time {one / 1e6:.3f} M/s ({min(rates[1]) / 1e6:.3f}-"
            f"{one / 1e6:.3f}); batch of {simulations} {batch / 1e6:.3f} M/s "
            f"({min(rates[simulations]) / 1e6:.3f}-{batch / 1e6:.3f}), "
            f"{batch / one:.0f}x; 1 M floor " + ("met" if batch >= 1e6 else "NOT met")
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--simulations", type=int, default=100)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args()
    model = maze_model(load_world("key_door"))
    field = potential(model)
    t = time.perf_counter()
    for _ in range(20):
        potential(model)
    field_ms = (time.perf_counter() - t) / 20 * 1e3
    t = time.perf_counter()
    potential(model, direct=True)
    direct_ms = (time.perf_counter() - t) * 1e3
    print(f"{os.cpu_count()} cores; key_door, {a.trials} trials per simulation, best of {a.repeat}")
    print(
        f"field (eqs. 5-7) on key_door:  {field_ms:.2f} ms  (plain per-source sum "
        f"{direct_ms:.1f} ms, {direct_ms / field_ms:.0f}x slower)"
    )

    # batches
    best_batch = max(rate(model, field, a.simulations, a.trials, s)[0] for s in range(a.repeat))
    best_one = max(rate(model, field, 1, a.trials, s, single=False)[0] for s in range(a.repeat))
    print(f"batch code, one simulation:    {best_one / 1e6:.3f} M decisions/s  (baseline)")
    print(
        f"batch of {a.simulations:<4d}                 {best_batch / 1e6:.3f} M decisions/s"
        f"  ({best_batch / best_one:.0f}x the baseline)"
    )

    # one simulation alone
    plain, same = [], True
    for s in range(a.repeat):
        t = time.perf_counter()
        n, steps, learned = plain_loop(model, field, a.trials, s)
        plain.append(n / (time.perf_counter() - t))
        ref = rate(model, field, 1, a.trials, s, single="python")[1]
        same &= steps == ref.steps[0].tolist() and np.array_equal(learned, ref.fields[0])
    best_plain = max(plain)
    best_py = max(rate(model, field, 1, a.trials, s, single="python")[0] for s in range(a.repeat))
    print(f"plain-Python loop, one sim:    {best_plain / 1e6:.3f} M decisions/s  (baseline)")
    print(
        f"scalar path, Python:           {best_py / 1e6:.3f} M decisions/s"
        f"  ({best_py / best_plain:.1f}x the baseline)"
    )
    jit_ok = _compiled_block() is not None
    if jit_ok:
        rate(model, field, 1, 1, 0, single="jit")  # compile or load once
        best_jit = max(rate(model, field, 1, a.trials, s, single="jit")[0] for s in range(a.repeat))
        long = rate(model, field, 1, 10 * a.trials, 0, single="jit")[0]
        print(
            f"scalar path, compiled:         {best_jit / 1e6:.3f} M decisions/s"
            f"  ({best_jit / best_plain:.0f}x the baseline; {long / 1e6:.1f} M/s over "
            f"{10 * a.trials} trials)"
        )
        print(
            f"compiled kernel's one-off cost: {kernel_startup():.2f} s (numba import and the "
            f"cached kernel, fresh process); runs switch to it after {JIT_AFTER:,} decisions"
        )
    else:
        best_jit = 0.0
        print("scalar path, compiled:         numba is not installed (pip install numba)")
    print(f"plain loop makes the same decisions as the runner: {'yes' if same else 'NO'}")
    print(
        "floors asked by the issue:     batch >= 1.000 M decisions/s -> "
        + ("met" if best_batch >= 1e6 else "NOT met")
        + "; one simulation >= 10x the plain loop -> "
        + ("met" if best_jit >= 10 * best_plain else "NOT met")
    )
    bench_learners(model, field, a.simulations, a.trials, a.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
