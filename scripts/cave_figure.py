"""A robot run on IR-sim's cave.png (docs/worlds-from-maps.md): write the world, learn on the
grid, drive the learned field on the simulated robot, draw the run.

    python scripts/cave_figure.py --world cave.toml                       # the world only
    python scripts/cave_figure.py --world cave.toml --png docs/cave_run.png   # about 10 s

cave.png comes from the installed ir-sim distribution (the test extra), found through
importlib.metadata without importing irsim. It is 500 x 500 pixels; at 0.1 m a pixel the cave
is 50 m square.
"""

from __future__ import annotations

import argparse
import importlib.metadata
from pathlib import Path

START, GOAL = (5.0, 5.0), (45.0, 45.0)


def cave_png() -> Path:
    dist = importlib.metadata.distribution("ir-sim")
    return Path(str(dist.locate_file("irsim/world/map/cave.png")))


def write_world(path: Path) -> None:
    path.write_text(
        'name = "cave"\n'
        'description = "IR-sim\'s cave.png at 0.1 m a pixel"\n'
        "[occupancy]\n"
        f'image = "{cave_png()}"\n'
        "resolution = 0.1\n"
        "origin = [0.0, 0.0, 0.0]\n"
        f"start = [{START[0]}, {START[1]}]\n"
        f"goal = [{GOAL[0]}, {GOAL[1]}]\n"
    )


def draw(world_path: Path, png: Path, trials: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from apf_robot import load_world, run_grid, run_robot

    world = load_world(world_path)
    occ = world.occupancy
    grid = run_grid(world, trials=trials, seed=0)
    robot = run_robot(world, trials=1, seed=0, field=grid.fields[0], record_poses=True)
    trial = robot.trials[0]
    w, h = occ.size
    ox, oy, _ = occ.origin
    fig, ax = plt.subplots(figsize=(6.4, 6.4), dpi=110)
    ax.imshow(occ.pixels, cmap="gray", vmin=0, vmax=255, extent=(ox, ox + w, oy, oy + h))
    blocked = np.ma.masked_where(world.cells != "#", np.ones(world.shape))
    s = occ.cell
    rows, cols = world.shape
    ax.imshow(
        blocked,
        cmap="autumn",
        alpha=0.25,
        extent=(ox, ox + cols * s, oy + h - rows * s, oy + h),
        interpolation="nearest",
    )
    xy = np.array([occ.to_map(x, y) for x, y in trial.poses[:, 1:3]])
    ax.plot(xy[:, 0], xy[:, 1], color="tab:blue", lw=1.5, label="robot")
    ax.plot(*START, "o", color="tab:blue", ms=8, label="start")
    ax.plot(*GOAL, "*", color="tab:green", ms=14, label="goal")
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m)")
    ax.set_title(
        f"cave.png: {trial.outcome} in {trial.steps} cells, {trial.path_length_m:.0f} m, "
        f"{trial.collisions} wall contacts\n(shaded: cells not free after inflation, "
        f"cell {s:g} m, clearance {occ.clearance:g} m)",
        fontsize=9,
    )
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(png)
    print(f"{png}: {trial.outcome}, {trial.steps} steps, {trial.collisions} contacts")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--world", default="cave.toml", help="where to write the world file")
    ap.add_argument("--png", help="also draw a robot run into this PNG (needs matplotlib)")
    ap.add_argument("--trials", type=int, default=30, help="grid trials before the robot drives")
    args = ap.parse_args()
    write_world(Path(args.world))
    print(f"{args.world}: IR-sim's cave.png, start {START}, goal {GOAL} (metres)")
    if args.png:
        draw(Path(args.world), Path(args.png), args.trials)


if __name__ == "__main__":
    main()
