"""Re-learning after a change (issue 26, docs/changing-worlds.md): how many trials each learner
needs after an event until it settles on the new breadth-first optimum.

Worlds (all small, drawn or generated here):

- ``two_routes``: a 10-step and a 12-step route; the short one is blocked before trial 100;
- ``maze 11x15``: a generated maze (``maze_world_text(11, 15, seed=3, loops=6)``), a cell of
  the route the method learned in 99 trials (seed 0) blocked before trial 100;
- ``door_shut_open``: a key and a door, the door the only way; it shuts before trial 100
  (the goal cannot be reached) and opens before trial 200;
- ``shortcut_opens``: ``two_routes`` the other way round: the 10-step shortcut opens before
  trial 100.

Learners: the method (water flow, its memory kept across the change, `apf_robot.grid.changing`)
with the map known (told at the event) and unknown (it senses the change), LRTA* with the
Manhattan heuristic (map known, its ``h`` kept), D* Lite (map unknown, its map kept, the
changed cells sensed anew). Per learner, over the simulations: the simulations that reached the
goal in every trial the goal could be reached, the steps of the first trial after the (last)
event, and the trials from that event until the first trial of the settled run (every trial
from it on takes the new optimum; "-" when it had not settled by the last trial).

    python scripts/changing_table.py                   # 20 simulations, about 1 min
    python scripts/changing_table.py --simulations 5 --out -
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from apf_robot.grid.changing import run_changing_dstar, run_changing_lrta
from apf_robot.maze.generate import maze_world_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World, load_world, parse_world
from apf_robot.outcomes import converged_trial
from apf_robot.runs import run_grid

ROOT = Path(__file__).resolve().parent.parent
TRIALS = 300
MAX_STEPS = 2000


def generated() -> World:
    """The generated maze with a cell of the method's learned route (seed 0) blocked before
    trial 100: the last cell of the 99th trial's path whose wall leaves the goal reachable."""
    text = maze_world_text(11, 15, seed=3, loops=6, name="maze_11x15")
    world = parse_world(text, source="maze_11x15")
    run = run_grid(world, trials=99, record_paths=True)
    space = maze_model(world).grid_space
    keep = {world.start, world.goal, world.key, *world.doors}
    for s in run.result.recorded_paths()[0][-1][::-1]:
        r, c, _ = space.cell(int(s))
        if (int(r), int(c)) in keep:
            continue
        event = f"[[events]]\nat_trial = 100\nblock = [[{int(r)}, {int(c)}]]\n"
        changed = parse_world(text + event, source="maze_11x15")
        from apf_robot.grid.changing import phases

        if phases(changed, TRIALS)[-1].optimal_steps is not None:
            return changed
    raise SystemExit("no cell of the learned route can be blocked")


def rows_for(world: World, simulations: int) -> list[dict]:
    """One row per learner on ``world``."""
    out = []
    runs = {
        "method, map known": lambda: _method(world, simulations, "known"),
        "method, map unknown": lambda: _method(world, simulations, "unknown"),
        "LRTA* (Manhattan), map known": lambda: run_changing_lrta(
            world, simulations=simulations, trials=TRIALS, max_steps=MAX_STEPS, seed=0
        ),
        "D* Lite, map unknown": lambda: run_changing_dstar(
            world, simulations=simulations, trials=TRIALS, max_steps=MAX_STEPS, seed=0
        ),
    }
    for learner, run in runs.items():
        res, plan = run()
        last = plan[-1]
        first = last.first_trial
        optimum = last.optimal_steps
        reachable = np.ones(TRIALS, dtype=bool)
        for ph in plan:
            if ph.optimal_steps is None:
                reachable[ph.first_trial - 1 : ph.first_trial - 1 + ph.trials] = False
        every = int((res.reached[:, reachable]).all(axis=1).sum())
        after = res.steps[:, first - 1]
        settle = []
        for i in range(simulations):
            conv = converged_trial(res.steps[i], res.reached[i], optimum)
            settle.append(None if conv is None or conv < first else conv - first)
        done = [s for s in settle if s is not None]
        out.append(
            {
                "world": world.name,
                "learner": learner,
                "optimum": f"{plan[0].optimal_steps} -> {optimum}",
                "reached": f"{every}/{simulations}",
                "first_after": f"{int(np.median(after))} ({int(after.min())}-{int(after.max())})",
                "settled": f"{len(done)}/{simulations}",
                "relearn": "-" if not done else f"{int(np.median(done))} ({min(done)}-{max(done)})",
            }
        )
    return out


def _method(world: World, simulations: int, mp: str):
    run = run_grid(
        world, trials=TRIALS, simulations=simulations, seed=0, max_steps=MAX_STEPS, map=mp
    )
    return run.result, list(run.phases)


def markdown(rows: list[dict], simulations: int) -> str:
    head = (
        f"{simulations} simulations of {TRIALS} trials each (step limit {MAX_STEPS}), seed 0; "
        "figures are the median (min-max) over the simulations.\n\n"
        "| world | learner | optimum before -> after | reached every reachable trial | "
        "steps, first trial after the event | settled on the new optimum | "
        "trials from the event to the settled run |\n|---|---|---|---:|---:|---:|---:|\n"
    )
    lines = [
        f"| {r['world']} | {r['learner']} | {r['optimum']} | {r['reached']} | "
        f"{r['first_after']} | {r['settled']} | {r['relearn']} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--simulations", type=int, default=20)
    parser.add_argument("--out", default=str(ROOT / "docs" / "generated" / "changing_table.md"))
    args = parser.parse_args(argv)
    worlds = [
        load_world(ROOT / "worlds" / "changing" / "two_routes.toml"),
        generated(),
        load_world(ROOT / "worlds" / "changing" / "door_shut_open.toml"),
        load_world(ROOT / "worlds" / "changing" / "shortcut_opens.toml"),
    ]
    rows = [r for w in worlds for r in rows_for(w, args.simulations)]
    text = markdown(rows, args.simulations)
    if args.out == "-":
        sys.stdout.write(text)
    else:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
