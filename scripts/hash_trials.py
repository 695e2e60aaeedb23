"""Fingerprints of whole robot trial records, to check that a speed-up changes no result.

For each world, noise level, estimator, start field (``learning``: the initial field;
``transfer``: one learned on the grid) and seed, it runs a few robot trials with poses
recorded and prints one SHA-256 over everything they return: each trial's fields at full
float precision (not the documents' rounding), its decisions, its true and believed poses,
and the learned field. Two trees give the same lines if and only if (up to hash collisions)
their runs are bit-identical. Diff the output of two trees:

    python scripts/hash_trials.py > before.txt   # on the old tree
    python scripts/hash_trials.py > after.txt    # on the new one
    diff before.txt after.txt
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import struct

import numpy as np

from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.params import noise_level
from apf_robot.robot.loop import run_continuous
from apf_robot.robot.trial import RECORD


def fingerprint(run) -> str:
    """SHA-256 of a `ContinuousRun`'s trials (every field, unrounded) and learned field."""
    h = hashlib.sha256()
    for t in run.trials:
        for f in RECORD:
            v = getattr(t, f.name)
            h.update(f.name.encode())
            h.update(struct.pack("<d", v) if isinstance(v, float) else repr(v).encode())
        h.update(np.asarray(t.decisions, dtype=np.int64).tobytes())
        for arr in (t.poses, t.estimates):
            h.update(b"-" if arr is None else np.ascontiguousarray(arr, dtype=np.float64).tobytes())
    for part in (run.potentials.mantissa, run.potentials.exponent):
        h.update(np.ascontiguousarray(part).tobytes())
    return h.hexdigest()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", default="key_door,u_trap")
    ap.add_argument("--levels", default="none,low,medium,high,high*2,high*4")
    ap.add_argument("--trials", type=int, default=3, help="robot trials per run")
    ap.add_argument("--seeds", type=int, default=2)
    a = ap.parse_args()
    for name in a.worlds.split(","):
        world = load_world(name)
        model = maze_model(world)
        field = potential(model)
        learned = run_waterflow(
            model, field, simulations=1, trials=70, max_steps=10000, seed=0, fill_speed=2.0
        ).fields[0]
        est = world.table("estimator")
        for level in a.levels.split(","):
            for kind in ("ekf", "constant_gain"):
                for what, start in (("learning", field), ("transfer", learned)):
                    for seed in range(a.seeds):
                        run = run_continuous(
                            world,
                            start,
                            trials=a.trials,
                            max_steps=10000,
                            seed=seed,
                            model=model,
                            noise=noise_level(level),
                            estimator=dataclasses.replace(est, kind=kind),
                            record_poses=True,
                        )
                        print(name, level, kind, what, seed, fingerprint(run), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
