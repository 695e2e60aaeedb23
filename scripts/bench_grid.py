"""Benchmark: decisions per second of every grid learner on key_door, against baselines
measured in the same run (the machine may be shared: only ratios and ranges mean much).

- the plain-Python loop of the water-flow rule written below (lists, no numpy; it must
  make the runner's decisions, checked) is the baseline of the method's rows: a batch of
  ``--simulations`` compiled by numba over every core, the same on one core, the
  plain-Python engine (the same kernels uncompiled), and one simulation alone;
- every baseline learner's batch, compiled (Q-learning, both LRTA* heuristics, plain
  descent, the random walk);
- with ``--baseline REV``: ``table1 key_door`` and ``baselines key_door`` (their defaults:
  100 simulations of 100 trials) timed under this tree and under a git worktree of ``REV``
  (made in a temporary folder if needed), alternately, in fresh processes: the whole
  command, and the command after its imports (``main()`` alone).

    python scripts/bench_grid.py [--simulations 100] [--trials 30] [--repeat 3]
                                 [--baseline 70ae5e6]

Each figure is the range over ``--repeat`` runs (seeds 0, 1, ...).
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from apf_robot import engine
from apf_robot.grid import baselines as B
from apf_robot.grid.baselines import run_random_walk
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method import seeding
from apf_robot.method.field import potential

ROOT = Path(__file__).resolve().parent.parent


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


def timed(fn):
    t = time.perf_counter()
    res = fn()
    return res.decisions / (time.perf_counter() - t), res


def span(values, scale=1e6, fmt=".2f") -> str:
    lo, hi = min(values) / scale, max(values) / scale
    return f"{lo:{fmt}}-{hi:{fmt}}"


def bench_method(model, field, sims: int, trials: int, repeat: int) -> None:
    kw = dict(trials=trials, max_steps=10000, fill_speed=2.0)
    paths = {
        f"batch of {sims}, compiled, every core": dict(simulations=sims, engine="numba"),
        f"batch of {sims}, compiled, one core": dict(
            simulations=sims, engine="numba", parallel=False
        ),
        f"batch of {sims}, plain-Python kernels": dict(simulations=sims, engine="python"),
        "one simulation, compiled": dict(simulations=1, engine="numba"),
        "one simulation, plain-Python kernel": dict(simulations=1, engine="python"),
    }
    if not engine.numba_usable():
        print(f"({engine.describe()}: the compiled rows are left out)")
        paths = {k: v for k, v in paths.items() if v["engine"] != "numba"}
    for p in paths.values():  # load (or compile) every kernel once
        run_waterflow(model, field, seed=0, **(kw | p | dict(trials=1)))
    plain, rates, same = [], {k: [] for k in paths}, True
    ratios: dict[str, list[float]] = {k: [] for k in paths}
    for seed in range(repeat):
        t = time.perf_counter()
        n, steps, learned = plain_loop(model, field, trials, seed)
        plain.append(n / (time.perf_counter() - t))
        for name, p in paths.items():
            r, res = timed(lambda p=p, s=seed: run_waterflow(model, field, seed=s, **(kw | p)))
            rates[name].append(r)
            ratios[name].append(r / plain[-1])
            if p["simulations"] == 1:
                same &= steps == res.steps[0].tolist() and np.array_equal(learned, res.fields[0])
    print(
        f"plain-Python loop, one simulation       {span(plain, fmt='.3f')} M decisions/s (baseline)"
    )
    for name in paths:
        print(
            f"{name:40s}{span(rates[name])} M decisions/s, "
            f"{span(ratios[name], 1, '.1f')}x the plain loop"
        )
    print(f"the plain loop makes the runner's decisions: {'yes' if same else 'NO'}")


def bench_learners(model, field, sims: int, trials: int, repeat: int) -> None:
    print(f"\nbaseline learners, batch of {sims} x {trials} trials, compiled, every core:")
    kw = dict(simulations=sims, trials=trials, max_steps=10000, engine=engine.default())
    runs = {
        "q_learning": lambda s: B.run_q_learning(model, seed=s, **kw),
        "lrta_star_manhattan": lambda s: B.run_lrta_star(
            model, heuristic="manhattan", seed=s, **kw
        ),
        "lrta_star_zero": lambda s: B.run_lrta_star(model, heuristic="zero", seed=s, **kw),
        "plain_apf": lambda s: B.run_plain_apf(model, field, seed=s, **kw),
        "random_walk": lambda s: run_random_walk(model, seed=s, **(kw | dict(trials=1))),
    }
    for name, run in runs.items():
        run(0)  # load the kernel
        rates = [timed(lambda s=s, run=run: run(s))[0] for s in range(repeat)]
        print(f"  {name:22s}{span(rates)} M decisions/s")


CHILD = """
import sys, time
t0 = time.perf_counter()
from apf_robot.cli import main
t1 = time.perf_counter()
main(sys.argv[1:] + ["--quiet"])
t2 = time.perf_counter()
main(sys.argv[1:] + ["--quiet"])
t3 = time.perf_counter()
print(t1 - t0, t2 - t1, t3 - t2)
"""


def worktree(rev: str) -> tuple[Path, bool]:
    """A checkout of ``rev``: an existing ``/tmp/base`` at that commit, or a new worktree
    (then True: :func:`bench_baseline` removes it when done)."""
    want = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", rev], capture_output=True, text=True, check=True
    ).stdout.strip()
    for cand in (Path("/tmp/base"),):
        head = subprocess.run(
            ["git", "-C", str(cand), "rev-parse", "HEAD"], capture_output=True, text=True
        )
        if head.returncode == 0 and head.stdout.strip() == want and (cand / ".git").exists():
            return cand, False
    path = Path(tempfile.mkdtemp(prefix="apf-base-")) / "tree"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), want],
        check=True,
        capture_output=True,
    )
    return path, True


def command_time(tree: Path, argv: list[str]) -> tuple[float, float, float]:
    """Seconds: the whole command in a fresh process (imports included), the command
    after its imports, and the same command again in that process (kernels loaded)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    t = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", CHILD, *argv],
        capture_output=True,
        text=True,
        env=env,
        cwd=tempfile.gettempdir(),
        timeout=1800,
        check=True,
    )
    imports, first, again = (float(v) for v in out.stdout.split()[-3:])
    return imports + first + (time.perf_counter() - t - imports - first - again), first, again


def bench_baseline(rev: str, repeat: int) -> None:
    base, made = worktree(rev)
    try:
        _bench_commands(base, rev, repeat)
    finally:
        if made:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=True
            )


def _bench_commands(base: Path, rev: str, repeat: int) -> None:
    print(f"\ncommands, this tree against {rev} ({base}), {repeat} alternating runs each:")
    for argv in (["table1", "key_door"], ["baselines", "key_door"]):
        old, new = [], []
        for _ in range(repeat):
            old.append(command_time(base, argv))
            new.append(command_time(ROOT, argv))
        print(f"  {' '.join(argv)}:")
        for k, what in enumerate(("whole command", "after its imports", "run again, warm")):
            ratio = [o[k] / n[k] for o, n in zip(old, new, strict=True)]
            print(
                f"    {what:18s} {rev} {span([o[k] for o in old], 1)} s, this tree "
                f"{span([n[k] for n in new], 1)} s: {span(ratio, 1, '.1f')}x faster"
            )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--simulations", type=int, default=100)
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", metavar="REV", help="also time the commands against REV")
    a = ap.parse_args()
    model = maze_model(load_world("key_door"))
    field = potential(model)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"{os.cpu_count()} cores (load average {load:.1f} at the start); key_door, "
        f"{a.trials} trials per simulation; ranges over {a.repeat} runs"
    )
    bench_method(model, field, a.simulations, a.trials, a.repeat)
    bench_learners(model, field, a.simulations, a.trials, a.repeat)
    if a.baseline:
        bench_baseline(a.baseline, a.repeat)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
