"""Benchmark: the cost of recording a run with rerun, against the same run unrecorded.

Both measured in the same process and run (the import of rerun excluded: it is paid once).
The ceiling set for recording is 1.5x. An unrecorded run may be compiled and is then very
fast, so the ratio against it is large; the unrecorded plain-Python kernel (a recorded
run decides one by one in plain Python) is measured beside it.

    python scripts/bench_recording.py [--trials 60] [--mode grid|continuous]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from apf_robot.files.recording import Recorder
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.robot.frame import Frame
from apf_robot.robot.loop import run_continuous


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    ap.add_argument("--mode", choices=["grid", "continuous"], default="grid")
    a = ap.parse_args()
    world = load_world("key_door")
    model = maze_model(world)
    field = potential(model)
    cont = a.mode == "continuous"

    def once(observer, engine="auto"):
        if cont:
            run_continuous(
                world,
                field,
                trials=a.trials,
                max_steps=10000,
                seed=0,
                model=model,
                observer=observer,
            )
        else:
            run_waterflow(
                model,
                field,
                simulations=1,
                trials=a.trials,
                max_steps=10000,
                seed=0,
                fill_speed=2.0,
                observer=observer,
                engine=engine,
            )

    t = time.perf_counter()
    once(None)
    plain = time.perf_counter() - t
    # a recorded run decides one by one in plain Python: the unrecorded plain-Python kernel
    # is measured beside it for comparison
    batch = None
    if not cont:
        t = time.perf_counter()
        once(None, engine="python")
        batch = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.rrd"
        t = time.perf_counter()
        frame = Frame(world.param("continuous", "cell_size") if cont else 1.0)
        with Recorder(path, world, frame, {"seed": 0}, field, continuous=cont) as rec:
            once(rec)
        recorded = time.perf_counter() - t
        size = path.stat().st_size
    print(
        f"{a.mode}, {a.trials} trials of key_door: unrecorded {plain:.2f} s, recorded "
        f"{recorded:.2f} s -> {recorded / plain:.2f}x; file {size / 1e6:.1f} MB"
    )
    if batch is not None:
        print(
            f"  the same run unrecorded on the batch path: {batch:.2f} s; the recorded run "
            f"takes {recorded / batch:.2f}x of that (the ceiling set for recording is 1.5x)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
