"""The table of docs/unknown-worlds.md ("Against D* Lite and LRTA*"): per world, the map known
against unknown, for the water-flow method, D* Lite and LRTA* (Manhattan heuristic).

    python scripts/unknown_table.py   # 6 s on 2 cores at load 6 (60 s if numba compiles)

writes docs/unknown_table.json (every figure, per simulation where it varies) and
docs/generated/unknown_table.md (the Markdown table made from the JSON alone), and prints the
table. Worlds: every bundled world (key_door among them), the office map, and five MiniGrid
envs built as scripts/minigrid_table.py builds them (reset with seed 0; skipped, and said so,
without the minigrid extra). Every learner gets the same seed, trials and step limit; in an
unknown world each starts from the free-space belief (the border known) and senses with the
world's ``[knowledge] sense_radius`` (1: the four neighbours) before each decision.

Figures per learner (medians over the simulations; D* Lite is deterministic, so its
simulations agree): first-trial steps; the trial it settles on (every later trial takes the
optimal number of steps; "never" within the run); the steps summed over the trials up to and
including that one; the cells it discovered in all its trials (unknown only); decisions per
second (a batch's decisions over its wall time, numba's copies compiled beforehand, both
cores).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from apf_robot.grid.baselines import run_dstar_lite, run_lrta_star
from apf_robot.grid.belief import believed_model, unknown_run
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import bundled_worlds, load_world
from apf_robot.outcomes import converged_trial
from apf_robot.overrides import override
from apf_robot.runs import world_field

ROOT = Path(__file__).resolve().parents[1]
MINIGRID = [
    "MiniGrid-DoorKey-8x8-v0",
    "MiniGrid-FourRooms-v0",
    "MiniGrid-MultiRoom-N4-S5-v0",
    "MiniGrid-SimpleCrossingS11N5-v0",
    "MiniGrid-LavaCrossingS9N2-v0",
]
LEARNERS = ("waterflow", "dstar_lite", "lrta_star_manhattan")


def worlds(minigrid: bool) -> tuple[dict, list[str]]:
    """The worlds by name, and the MiniGrid envs left out (with why)."""
    out = {name: load_world(name) for name in bundled_worlds()}
    out["office"] = load_world(ROOT / "worlds" / "maps" / "office.toml")
    missing: list[str] = []
    if not minigrid:
        return out, [f"{e} (--no-minigrid)" for e in MINIGRID]
    try:
        import gymnasium
        import minigrid as _  # noqa: F401  (registers the ids)

        from apf_robot.gym.minigrid import from_minigrid
    except ImportError:
        return out, [f"{e} (minigrid is not installed)" for e in MINIGRID]
    for env_id in MINIGRID:
        env = gymnasium.make(env_id)
        env.reset(seed=0)
        out[env_id] = from_minigrid(env)
    return out, missing


def run(learner: str, world, knowledge: str, sims: int, trials: int, max_steps: int, seed: int):
    """One learner's batch on ``world`` with the map ``knowledge``: (result, seconds)."""
    w = override(world, map=knowledge)
    model = maze_model(w)
    unknown = unknown_run(w, model) if knowledge == "unknown" else None
    kw = dict(simulations=sims, trials=trials, max_steps=max_steps, seed=seed, engine="numba")
    t = time.perf_counter()
    if learner == "waterflow":
        res = run_waterflow(model, world_field(w, model), unknown=unknown, **kw)
    elif learner == "dstar_lite":
        res = run_dstar_lite(model, unknown=unknown, **kw)
    else:
        believed = believed_model(w, unknown.known) if unknown is not None else None
        res = run_lrta_star(model, heuristic="manhattan", heuristic_model=believed, **kw)
    return model, res, time.perf_counter() - t


def row(world_name, knowledge, learner, model, res, seconds) -> dict:
    optimal = model.optimal_steps
    settled = [converged_trial(s, r, optimal) for s, r in zip(res.steps, res.reached, strict=True)]
    until = [int(res.steps[i, :t].sum()) if t else None for i, t in enumerate(settled)]
    found = None if res.discovered is None else res.discovered.sum(axis=1).tolist()
    return {
        "world": world_name,
        "map": knowledge,
        "learner": learner,
        "optimal_steps": optimal,
        "first_trial_steps": res.steps[:, 0].tolist(),
        "settled_trial": settled,
        "steps_until_settled": until,
        "cells_discovered": found,
        "reached_share": float(res.reached.mean()),
        "decisions": int(res.decisions),
        "seconds": seconds,
    }


def median(values: list) -> float | None:
    """The median with None (never) counted above every number; None when that is where it
    falls."""
    if values is None:
        return None
    ranked = sorted(values, key=lambda v: (v is None, v if v is not None else 0))
    mid = ranked[(len(ranked) - 1) // 2]
    return None if mid is None else float(mid)


def fmt(v: float | None, never: str = "never") -> str:
    return never if v is None else f"{v:,.0f}"


def markdown(doc: dict) -> str:
    """The Markdown table of a document of this script (its JSON alone)."""
    by = {(r["world"], r["map"], r["learner"]): r for r in doc["rows"]}
    head = (
        "| world (optimum) | learner | first trial known / unknown | settles on trial "
        "known / unknown | steps until settled known / unknown | cells discovered | "
        "decisions/s known / unknown |\n|---|---|---|---|---|---|---|\n"
    )
    lines = []
    for name in doc["worlds"]:
        for learner in LEARNERS:
            k, u = by[(name, "known", learner)], by[(name, "unknown", learner)]

            def pair(key, k=k, u=u):
                return f"{fmt(median(k[key]))} / {fmt(median(u[key]))}"

            rate = " / ".join(f"{r['decisions'] / r['seconds']:,.3g}" for r in (k, u))
            lines.append(
                f"| `{name}` ({k['optimal_steps']}) | {learner} | {pair('first_trial_steps')} | "
                f"{pair('settled_trial')} | {pair('steps_until_settled')} | "
                f"{fmt(median(u['cells_discovered']), '-')} | {rate} |"
            )
    foot = (
        f"\n\n{doc['simulations']} simulations of {doc['trials']} trials, seed {doc['seed']}, "
        f"step limit {doc['max_steps']:,}; medians over simulations. "
        f"{doc['cores']} cores, load {doc['load'][0]:.1f} at the start; "
        f"{doc['seconds']:.0f} s in all."
    )
    if doc["missing"]:
        foot += f" Not run: {', '.join(doc['missing'])}."
    return head + "\n".join(lines) + foot + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--simulations", type=int, default=10)
    ap.add_argument("--trials", type=int, default=300)
    ap.add_argument("--max-steps", type=int, default=10_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "docs" / "unknown_table.json"))
    ap.add_argument("--markdown", default=str(ROOT / "docs" / "generated" / "unknown_table.md"))
    ap.add_argument("--no-minigrid", action="store_true")
    ap.add_argument("--worlds", nargs="*", help="only these (names as in the table)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    load = os.getloadavg()
    found, missing = worlds(not args.no_minigrid)
    if args.worlds:
        found = {k: v for k, v in found.items() if k in args.worlds}
    # numba's copies compiled (or read from its cache) before anything is timed
    for learner in LEARNERS:
        for knowledge in ("known", "unknown"):
            run(learner, load_world("key_door"), knowledge, args.simulations, 1, 100, 0)
    rows = []
    for name, world in found.items():
        for knowledge in ("known", "unknown"):
            for learner in LEARNERS:
                model, res, sec = run(
                    learner, world, knowledge, args.simulations, args.trials, args.max_steps,
                    args.seed,
                )  # fmt: skip
                rows.append(row(name, knowledge, learner, model, res, sec))
        print(f"{name}: done at {time.perf_counter() - t0:.0f} s", flush=True)
    doc = {
        "command": "python scripts/unknown_table.py",
        "simulations": args.simulations,
        "trials": args.trials,
        "max_steps": args.max_steps,
        "seed": args.seed,
        "cores": os.cpu_count(),
        "load": list(load),
        "worlds": list(found),
        "missing": missing,
        "rows": rows,
        "seconds": time.perf_counter() - t0,
    }
    Path(args.out).write_text(json.dumps(doc, indent=1) + "\n")
    text = markdown(doc)
    Path(args.markdown).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
