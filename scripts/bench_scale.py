"""Benchmark: loading, modelling and the field of million-cell worlds, with peak memory.

For each size N (default 200, 500, 1000) a keyed N x N maze is generated with
:mod:`apf_robot.maze.generate` (about half its cells are walls, so about N^2 repulsive
sources per key plane: the field's worst case) and written to a temporary world file. Then,
in a fresh Python process per repeat so that the memory figure is that of a real run:

- ``load``: ``load_world`` (read, TOML, map checks, the reachability checks);
- ``model``: ``maze_model`` (2 N^2 states, 4 actions);
- ``field``: the world's potential (eqs. 5-7);
- ``total``: the three steps' wall-clock time, ``CPU``: their CPU time (less sensitive to
  other programs on the machine);
- ``peak``: the process's peak resident memory in MB (interpreter and numpy included) and
  the part of it the three steps ``added``;
- ``info``: ``figures`` (what ``apf-robot info`` prints: the BFS optimum included), timed
  after the peak memory was read.

    python scripts/bench_scale.py [--sizes 200 500 1000] [--repeat 3] [--pillars 0.08]
                                  [--baseline REV]

With ``--pillars FRAC`` the worlds are keyed N x N rooms with a fraction FRAC of random
pillars instead (1000 x 1000 at 0.08: about 168,000 repulsive sources, the issue's dense
world).

With ``--baseline REV`` the code of git revision REV is timed on the same world in as many
fresh processes, alternating with this tree's (so that other programs on the machine slow
both alike), and the ratios REV / this tree are printed: of the best times and of the
medians, per step and for the total.

The targets for 1000 x 1000: load + model + field <= 1 s and peak <= 400 MB (issue 10);
on the dense world, load + model + field <= 0.6 s and at least 2x faster than the code
before issue 18's local field (``--pillars 0.08 --baseline 70ae5e6``).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, resource, sys, time


def memory_mb(field):
    # /proc's VmHWM is this process's own peak; ru_maxrss can carry the parent's RSS
    # across fork and exec
    try:
        for line in open("/proc/self/status"):
            if line.startswith(field + ":"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


from apf_robot.maze.model import figures, maze_model
from apf_robot.maze.world import load_world
from apf_robot.runs import world_field
base = memory_mb("VmRSS")
cpu = time.process_time()
t = time.perf_counter()
world = load_world(sys.argv[1])
t_load = time.perf_counter() - t
t = time.perf_counter()
model = maze_model(world)
t_model = time.perf_counter() - t
t = time.perf_counter()
field = world_field(world, model)
t_field = time.perf_counter() - t
cpu = time.process_time() - cpu
peak = memory_mb("VmHWM")
t = time.perf_counter()
info = figures(world, model)
t_info = time.perf_counter() - t
print(json.dumps(dict(load=t_load, model=t_model, field=t_field, info=t_info, cpu=cpu,
                      peak_mb=peak, base_mb=base, states=model.n_states,
                      sources=info["repulsive_sources"], optimal=info["optimal_steps"])))
"""


def measure(path: Path, tree: Path = ROOT) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(path)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
        cwd=tree,  # python -c puts the working folder first on the path
        timeout=1800,
    )
    return json.loads(out.stdout)


def span(runs: list[dict], key: str) -> str:
    return f"{min(r[key] for r in runs):.3f}-{max(r[key] for r in runs):.3f}"


def row(label: str, runs: list[dict], gen: str = "") -> str:
    r0 = runs[0]
    return (
        f"{label:>10} {r0['states']:>9,} {r0['sources']:>9,} {span(runs, 'load'):>11} "
        f"{span(runs, 'model'):>11} {span(runs, 'field'):>11} {span(runs, 'total'):>11} "
        f"{span(runs, 'cpu'):>11} {max(r['peak_mb'] for r in runs):>8.0f} "
        f"{max(r['added_mb'] for r in runs):>6.0f} {span(runs, 'info'):>11}{gen}"
    )


def finish(run: dict) -> dict:
    run["total"] = run["load"] + run["model"] + run["field"]
    run["added_mb"] = run["peak_mb"] - run["base_mb"]
    return run


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[200, 500, 1000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--pillars", type=float, help="rooms with this fraction of random pillars")
    ap.add_argument(
        "--baseline",
        metavar="REV",
        help="also time this git revision's code, as often, alternating (e.g. 70ae5e6)",
    )
    a = ap.parse_args()
    sys.path.insert(0, str(ROOT))
    from apf_robot.maze.generate import maze_world_text, pillars_text

    print(f"{os.cpu_count()} cores; {a.repeat} fresh processes per size; times in s (min-max)")
    print(
        f"{'size':>10} {'states':>9} {'sources':>9} {'load':>11} {'model':>11} {'field':>11} "
        f"{'total':>11} {'CPU':>11} {'peak MB':>8} {'added':>6} {'info':>11}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        old_tree = None
        if a.baseline:
            old_tree = Path(tmp) / "baseline"
            old_tree.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", a.baseline, "apf_robot", "worlds"],
                check=True,
                capture_output=True,
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(old_tree)], input=archive, check=True)
        for n in a.sizes:
            path = Path(tmp) / f"maze{n}.toml"
            t = time.perf_counter()
            if a.pillars is None:
                path.write_text(maze_world_text(n, n, seed=7, loops=12, name=f"maze{n}"))
            else:
                path.write_text(pillars_text(n, a.pillars, name=f"pillars{n}"))
            gen = time.perf_counter() - t
            runs, old_runs = [], []
            for _ in range(a.repeat):  # alternating, so that both see the same load
                runs.append(finish(measure(path)))
                if old_tree is not None:
                    old_runs.append(finish(measure(path, old_tree)))
            print(row(f"{n:>4}x{n:<5}", runs, f"   (generated in {gen:.2f} s)"))
            if old_tree is not None:
                print(row(a.baseline, old_runs))
                steps = ("load", "model", "field", "total")
                for what, pick in (("best", min), ("median", statistics.median)):
                    ratios = ", ".join(
                        f"{k} {pick(o[k] for o in old_runs) / pick(r[k] for r in runs):.1f}x"
                        for k in steps
                    )
                    print(f"{'':>10} {a.baseline} / this tree, {what} times: {ratios}")
    print("targets at 1000x1000: total <= 1 s, peak <= 400 MB; dense: total <= 0.6 s, >= 2x")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
