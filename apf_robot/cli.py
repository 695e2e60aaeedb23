"""The ``apf-robot`` command line.

Exit codes: 0 success, 2 bad input or usage (a one-line message, no traceback), 1 anything
else, 130 when interrupted. Set ``APF_ROBOT_DEBUG=1`` to see the traceback of an internal
error.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
import traceback
from collections.abc import Sequence

import numpy as np

from apf_robot import __version__
from apf_robot.experiments import converged_trial, run_waterflow, table1
from apf_robot.field import potential
from apf_robot.model import maze_model, shortest_path_length, state_cell
from apf_robot.results import (
    OutputError,
    check_writable,
    header,
    load_field,
    plain,
    save_field,
    write_json,
)
from apf_robot.world import World, WorldError, bundled_worlds, load_world

PROG = "apf-robot"


class UsageError(ValueError):
    """Bad command-line usage; the message is shown as one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        raise UsageError(f"{self.prog}: {message} (see '{self.prog} --help')")


def _whole(minimum: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got '{text}'") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value
    return parse


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got '{text}'")
    return value


# ---------------------------------------------------------------------------- world figures


def world_figures(world: World) -> dict:
    """What ``apf-robot info`` reports; positions are 0-based ``[row, col]``."""
    model = maze_model(world)
    rep = model.repulsive_sources
    figures = {
        "world": world.name,
        "world_file": world.source,
        "description": world.description,
        "rows": world.shape[0],
        "cols": world.shape[1],
        "states": model.n_states,
        "has_key": world.has_key,
        "start": list(world.start),
        "goal": list(world.goal),
        "key": list(world.key) if world.key else None,
        "doors": [list(d) for d in world.doors],
        "attractive_sources": int(model.attractive_sources.size),
        "repulsive_sources": int(rep.size),
        "optimal_steps": shortest_path_length(model),
        "parameters": world.params,
    }
    if world.has_key:
        keyed = model.coords[rep, 2].astype(int)
        figures["repulsive_sources_by_key"] = {
            "0": int((keyed == 0).sum()), "1": int((keyed == 1).sum())}
    return figures


def cmd_info(args) -> int:
    figures = world_figures(load_world(args.world))
    if args.json:
        print(json.dumps(plain(figures), indent=2))
        return 0
    f = figures
    print(f"{f['world']}: {f['description']}" if f["description"] else f["world"])
    print(f"  file            {f['world_file']}")
    print(f"  size            {f['rows']} rows x {f['cols']} columns, {f['states']} states"
          + (" (row, col, has_key)" if f["has_key"] else " (row, col)"))
    print(f"  sources         {f['attractive_sources']} attractive, "
          f"{f['repulsive_sources']} repulsive"
          + (f" ({f['repulsive_sources_by_key']['1']} with the key, "
             f"{f['repulsive_sources_by_key']['0']} without)" if f["has_key"] else ""))
    print(f"  optimal path    {f['optimal_steps']} steps (breadth-first search)")
    p = f["parameters"]
    print(f"  parameters      rho0 {p['field']['rho0']}, d {p['field']['quadratic_radius']}, "
          f"fill speed {p['planner']['fill_speed']}, rewards {p['rewards']['goal']} / "
          f"{p['rewards']['obstacle']}")
    return 0


# ------------------------------------------------------------------------------- grid runs


def _parameters(world: World, args) -> dict:
    return {
        "rho0": world.param("field", "rho0"),
        "quadratic_radius": world.param("field", "quadratic_radius"),
        "fill_speed": world.param("planner", "fill_speed"),
        "rewards": dict(world.params["rewards"]),
        "max_steps": args.max_steps,
    }


def _apply_overrides(world: World, args) -> World:
    over: dict[str, dict[str, float]] = {}
    if getattr(args, "rho0", None) is not None:
        over["field"] = {"rho0": args.rho0}
    if getattr(args, "fill_speed", None) is not None:
        over["planner"] = {"fill_speed": args.fill_speed}
    return world.with_params(**over) if over else world


def _progress_bar(total: int, quiet: bool, desc: str):
    from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit="trial", leave=False,
                disable=quiet or not sys.stderr.isatty())


def world_field(world: World, model) -> np.ndarray:
    return potential(model, world.param("field", "rho0"), world.param("field", "quadratic_radius"))


def prepare(world: World, field: np.ndarray | None = None):
    """The model, the starting field (the world's own unless one is given) and the BFS
    optimum of a world: built once per command and handed to runs and recorders."""
    model = maze_model(world)
    if field is None:
        field = world_field(world, model)
    return model, field, shortest_path_length(model)


def recorder(args, world: World, mode: str, field: np.ndarray):
    """A :class:`~apf_robot.recording.Recorder` when ``--record`` was given, else a no-op.

    rerun is imported only here, so runs without ``--record`` never load it.
    """
    path = getattr(args, "record", None)
    if getattr(args, "spawn", False):
        if not path:
            raise UsageError(f"{PROG}: --spawn goes with --record FILE.rrd (the file is kept "
                             "as well as the live view)")
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UsageError(f"{PROG}: --spawn needs a screen (neither DISPLAY nor "
                             "WAYLAND_DISPLAY is set); record without it and play the file "
                             "later with: rerun FILE.rrd")
    if not path:
        return contextlib.nullcontext(None)
    check_writable(path, force=args.force)
    from apf_robot.frame import Frame
    from apf_robot.recording import Recorder

    continuous = mode == "continuous"
    frame = Frame(world.param("continuous", "cell_size") if continuous else 1.0)
    meta = {"world": world.name, "world_file": world.source, "mode": mode, "seed": args.seed,
            "trials": args.trials, "parameters": world.params}
    return Recorder(path, world, frame, meta, field, continuous=continuous,
                    spawn=getattr(args, "spawn", False))


def grid_run(world: World, model, field: np.ndarray, *, trials: int, seed: int,
             max_steps: int, quiet: bool = True, record_paths: bool = False, observer=None):
    """One grid simulation of ``trials`` trials from ``field``."""
    with _progress_bar(trials, quiet, world.name) as bar:
        result = run_waterflow(model, field, simulations=1, trials=trials, max_steps=max_steps,
                               seed=seed, fill_speed=world.param("planner", "fill_speed"),
                               record_paths=record_paths, progress=bar.update,
                               observer=observer)
    return result


def continuous_document(world: World, args, run, optimal) -> dict:
    doc = header(world, "continuous", args.seed, _parameters(world, args))
    doc["parameters"]["continuous"] = dict(world.params["continuous"])
    doc["parameters"]["robot"] = dict(world.params["robot"])
    doc["optimal_steps"] = optimal
    doc["trials"] = [
        {"trial": i + 1, "steps": t.steps, "outcome": t.outcome, "collisions": t.collisions,
         "deviations": t.deviations, "sim_time_s": round(t.sim_time_s, 4),
         "path_length_m": round(t.path_length_m, 4)}
        for i, t in enumerate(run.trials)
    ]
    steps = np.array([t.steps for t in run.trials])
    reached = np.array([t.outcome == "reached" for t in run.trials])
    doc["converged_trial"] = converged_trial(steps, reached, optimal)
    doc["decisions"] = int(steps.sum())
    doc["wall_time_s"] = round(run.wall_time_s, 4)
    doc["real_time_factor"] = round(run.real_time_factor, 1)
    return doc


def continuous_run(world: World, model, field: np.ndarray, *, trials: int, seed: int,
                   max_steps: int, quiet: bool, observer=None):
    """One robot simulation of ``trials`` trials from ``field``."""
    from apf_robot.continuous import run_continuous

    with _progress_bar(trials, quiet, f"{world.name} (robot)") as bar:
        run = run_continuous(world, field, trials=trials, max_steps=max_steps, seed=seed,
                             model=model, progress=bar.update, observer=observer)
    return run


def run_document(world: World, args, result, optimal) -> dict:
    doc = header(world, "grid", args.seed, _parameters(world, args))
    doc["optimal_steps"] = optimal
    doc["trials"] = [
        {"trial": t + 1, "steps": int(result.steps[0, t]), "outcome": outcome,
         "collisions": int(result.collisions[0, t]), "raised": int(result.raised[0, t])}
        for t, outcome in enumerate(result.outcomes(0))
    ]
    doc["converged_trial"] = converged_trial(result.steps[0], result.reached[0], optimal)
    doc["decisions"] = result.decisions
    return doc


def print_run_summary(doc: dict) -> None:
    trials = doc["trials"]
    steps = [t["steps"] for t in trials]
    longest = int(np.argmax(steps))
    reached = sum(t["outcome"] == "reached" for t in trials)
    print(f"{doc['world']} ({doc['mode']}, seed {doc['seed']}): {len(trials)} trials, "
          f"{reached} reached the goal; optimal path {doc['optimal_steps']} steps")
    print(f"  trial 1         {steps[0]} steps ({trials[0]['outcome']})")
    print(f"  longest         trial {longest + 1}, {steps[longest]} steps")
    print(f"  last            trial {len(trials)}, {steps[-1]} steps ({trials[-1]['outcome']})")
    conv = doc["converged_trial"]
    print("  converged       " + (
        f"every trial from {conv} on takes the optimal {doc['optimal_steps']} steps"
        if conv else "not yet: the last trial is not optimal, or a later one was not"))


def cmd_run(args) -> int:
    world = _apply_overrides(load_world(args.world), args)
    for path in (args.out, args.save_field):
        if path:
            check_writable(path)
    model, start, optimal = prepare(
        world, load_field(args.load_field, world) if args.load_field else None)
    with recorder(args, world, args.mode, start) as rec:
        if args.mode == "grid":
            result = grid_run(world, model, start, trials=args.trials, seed=args.seed,
                              max_steps=args.max_steps, quiet=args.quiet, observer=rec)
            doc = run_document(world, args, result, optimal)
            learned = result.fields[0]
        else:
            run = continuous_run(world, model, start, trials=args.trials, seed=args.seed,
                                 max_steps=args.max_steps, quiet=args.quiet, observer=rec)
            doc = continuous_document(world, args, run, optimal)
            learned = run.field
    doc["parameters"]["load_field"] = args.load_field
    if args.out:
        write_json(args.out, doc)
    if args.save_field:
        save_field(args.save_field, world, learned)
    if not args.quiet:
        print_run_summary(doc)
        if args.mode == "continuous":
            print(f"  robot           {doc['real_time_factor']:.0f}x real time "
                  f"({sum(t['sim_time_s'] for t in doc['trials']):.0f} s simulated in "
                  f"{doc['wall_time_s']:.1f} s)")
        for label, path in (("results", args.out), ("field", args.save_field),
                            ("recording", args.record)):
            if path:
                print(f"  {label:15s} {path}")
    return 0


def compare_document(world: World, args, grid, cont, transfer, optimal) -> dict:
    """Grid and robot runs side by side, and how far their planner decisions agree."""
    grid_doc = run_document(world, args, grid, optimal)
    cont_doc = continuous_document(world, args, cont, optimal)
    same = total = 0
    first = None
    for t, trial in enumerate(cont.trials):
        path = grid.paths[0][t]
        g = list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
        c = trial.decisions
        total += max(len(g), len(c))
        for k, (gd, cd) in enumerate(zip(g, c, strict=False)):
            if gd == cd:
                same += 1
            elif first is None:
                r, col, key = state_cell(world, cd[0])
                first = {"trial": t + 1, "step": k + 1,
                         "robot_state": [int(r), int(col), int(key)],
                         "reason": "the robot was not where the grid agent was (a deviation)"
                         if gd[0] != cd[0] else
                         "same state, different choice (the fields or draws had parted)"}
    agreement = {"decisions_compared": total, "same": same,
                 "fraction": same / total if total else 1.0, "first_divergence": first}
    t = transfer.trials[0]
    transfer_doc = {"learned_on": "grid", "learning_trials": args.trials, "steps": t.steps,
                    "outcome": t.outcome, "optimal_steps": optimal,
                    "collisions": t.collisions, "deviations": t.deviations,
                    "sim_time_s": round(t.sim_time_s, 4),
                    "path_length_m": round(t.path_length_m, 4)}
    return {**header(world, "compare", args.seed, _parameters(world, args)),
            "grid": grid_doc, "continuous": cont_doc, "transfer": transfer_doc,
            "agreement": agreement}


def cmd_compare(args) -> int:
    from apf_robot.continuous import run_continuous

    world = load_world(args.world)
    if args.out:
        check_writable(args.out)
    model, field, optimal = prepare(world)
    grid = grid_run(world, model, field, trials=args.trials, seed=args.seed,
                    max_steps=args.max_steps, quiet=args.quiet, record_paths=True)
    with recorder(args, world, "continuous", field) as rec:
        cont = continuous_run(world, model, field, trials=args.trials, seed=args.seed,
                              max_steps=args.max_steps, quiet=args.quiet, observer=rec)
        if rec is not None:  # the grid run beside the robot's, per trial
            rec.series("grid/steps", grid.steps[0])
            rec.series("grid/collisions", grid.collisions[0])
    transfer = run_continuous(world, grid.fields[0], trials=1, max_steps=args.max_steps,
                              seed=args.seed, model=model)
    doc = compare_document(world, args, grid, cont, transfer, optimal)
    if args.out:
        write_json(args.out, doc)
    if not args.quiet:
        print_compare(doc)
    return 0


def print_compare(doc: dict) -> None:
    cell = doc["continuous"]["parameters"]["continuous"]["cell_size"]
    print(f"{doc['world']}, seed {doc['seed']}: grid against robot (cell {cell} m), "
          f"optimal {doc['grid']['optimal_steps']} steps")
    print(f"{'trial':>5} | {'grid steps':>10} {'outcome':<10} | {'robot steps':>11} "
          f"{'outcome':<10} {'path m':>8} {'steps x cell':>12} {'hits':>4} {'dev':>4} "
          f"{'sim s':>8}")
    for g, c in zip(doc["grid"]["trials"], doc["continuous"]["trials"], strict=True):
        print(f"{g['trial']:>5} | {g['steps']:>10} {g['outcome']:<10} | {c['steps']:>11} "
              f"{c['outcome']:<10} {c['path_length_m']:>8.1f} {c['steps'] * cell:>12.1f} "
              f"{c['collisions']:>4} {c['deviations']:>4} {c['sim_time_s']:>8.0f}")
    a = doc["agreement"]
    print(f"converged: grid at trial {doc['grid']['converged_trial']}, robot at trial "
          f"{doc['continuous']['converged_trial']}")
    print(f"same planner decisions: {a['same']} of {a['decisions_compared']} "
          f"({100 * a['fraction']:.1f} %)")
    if a["first_divergence"]:
        f = a["first_divergence"]
        print(f"first divergence: trial {f['trial']}, step {f['step']}, robot at "
              f"{f['robot_state']}: {f['reason']}")
    t = doc["transfer"]
    print(f"transfer: the grid-learned field on the robot: {t['steps']} steps ({t['outcome']}), "
          f"{t['path_length_m']:.1f} m, {t['collisions']} hits, {t['sim_time_s']:.0f} s")


# --------------------------------------------------------------------------------- table 1


def format_table1(rows: list[dict]) -> str:
    """Table 1 as Markdown; published rows are marked as such."""

    def num(x, pct=False):
        if x is None:
            return "n/a"
        return f"{x:.0f}" if float(x).is_integer() or abs(x) >= 100 else f"{x:.1f}"

    lines = ["| Method | Step limit | L1 | P1 (%) | L2 | P2 (%) | Source |",
             "|---|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        src = "published in the paper" if r["published"] else "computed here"
        lines.append(f"| {r['method']} | {r['step_limit']} | {num(r['L1'])} | {num(r['P1'])} "
                     f"| {num(r['L2'])} | {num(r['P2'])} | {src} |")
    return "\n".join(lines)


def cmd_table1(args) -> int:
    world = load_world(args.world)
    if args.out:
        check_writable(args.out)
    model, field, optimal = prepare(world)
    with _progress_bar(args.simulations * (args.trials + 1), args.quiet, "table 1") as bar:
        rows, _ = table1(model, field, simulations=args.simulations, trials=args.trials,
                         max_steps=args.max_steps, test_step_limit=args.test_step_limit,
                         seed=args.seed, fill_speed=world.param("planner", "fill_speed"),
                         optimal=optimal, progress=bar.update)
    if args.out:
        doc = header(world, "grid", args.seed, _parameters(world, args))
        doc.update(simulations=args.simulations, learning_trials=args.trials,
                   test_step_limit=args.test_step_limit, optimal_steps=optimal, rows=rows)
        write_json(args.out, doc)
    if not args.quiet:
        print(f"Table 1 on {world.name}: {args.simulations} simulations, seed {args.seed}, "
              f"optimal path {optimal} steps")
        print(format_table1(rows))
    return 0


# ------------------------------------------------------------------------------------ demo


def draw_path(world: World, path: np.ndarray) -> str:
    """The maze as text with a path drawn on it: ``o`` without the key, ``*`` with it."""
    pic = world.cells.copy()
    r, c, k = state_cell(world, path)
    for rr, cc, kk in zip(r, c, k, strict=True):
        if pic[rr, cc] == ".":
            pic[rr, cc] = "*" if kk else "o"
    return "\n".join("".join(row) for row in pic)


def cmd_demo(args) -> int:
    world = load_world(args.world)
    figures = world_figures(world)
    print(f"{world.name}: {figures['rows']}x{figures['cols']} maze, {figures['states']} states, "
          f"{figures['repulsive_sources']} repulsive sources, "
          f"optimal path {figures['optimal_steps']} steps")
    print(f"Learning on the grid with virtual water flow ({args.trials} trials, "
          f"seed {args.seed}) ...")
    args.max_steps = 10000
    model, field, optimal = prepare(world)
    with recorder(args, world, "grid", field) as rec:
        result = grid_run(world, model, field, trials=args.trials, seed=args.seed,
                          max_steps=args.max_steps, quiet=args.quiet, record_paths=True,
                          observer=rec)
    doc = run_document(world, args, result, optimal)
    print_run_summary(doc)
    print(f"\nThe learned path (trial {args.trials}; o before the key, * after it):")
    print(draw_path(world, result.paths[0][-1]))

    from apf_robot.continuous import run_continuous

    print("\nThe simulated robot (a TurtleBot3 Burger-sized differential drive) drives the "
          "learned field once ...")
    run = run_continuous(world, result.fields[0], trials=1, max_steps=args.max_steps,
                         seed=args.seed, model=model)
    t = run.trials[0]
    print(f"  {t.outcome} in {t.steps} planner steps (optimal {optimal}), "
          f"{t.path_length_m:.1f} m in {t.sim_time_s:.0f} s of simulated time, "
          f"{t.collisions} wall contacts, {t.deviations} deviations; "
          f"{run.real_time_factor:.0f}x real time")
    if args.record:
        print(f"\nRecording of the grid learning: {args.record} (play it with: rerun "
              f"{args.record})")
    return 0


def cmd_worlds(args) -> int:
    for name, path in bundled_worlds().items():
        w = load_world(path)
        print(f"{name:14s} {w.shape[0]}x{w.shape[1]}  {w.description}")
    return 0


# ------------------------------------------------------------------------------ the parser


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog=PROG, description="Reinforcement-learning navigation with an artificial "
                "potential field and virtual water flow.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    def record_args(sp):
        sp.add_argument("--record", metavar="FILE.rrd",
                        help="write a rerun recording (play it back with: rerun FILE.rrd)")
        sp.add_argument("--force", action="store_true", help="overwrite an existing recording")
        sp.add_argument("--spawn", action="store_true",
                        help="also open a live rerun viewer (needs a screen; with --record)")

    def world_arg(sp):
        sp.add_argument("world", metavar="WORLD",
                        help="a world file (.toml) or the name of a bundled world")

    demo = sub.add_parser("demo", help="learn the bundled key-and-door maze and show the result")
    demo.add_argument("--world", default="key_door", help=argparse.SUPPRESS)
    demo.add_argument("--trials", type=_whole(1), default=80)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--quiet", action="store_true", help="no progress bar")
    record_args(demo)
    demo.set_defaults(func=cmd_demo)

    info = sub.add_parser("info", help="print a world's figures")
    world_arg(info)
    info.add_argument("--json", action="store_true", help="as JSON")
    info.set_defaults(func=cmd_info)

    run = sub.add_parser("run", help="one simulation of N trials")
    world_arg(run)
    run.add_argument("--mode", choices=["grid", "continuous"], default="grid",
                     help="grid: the tabular model; continuous: the simulated robot")
    run.add_argument("--trials", type=_whole(1), default=100)
    run.add_argument("--seed", type=int, default=0)
    run.add_argument("--max-steps", type=_whole(1), default=10000,
                     help="step limit of each trial (default 10000)")
    run.add_argument("--fill-speed", type=_positive_float, help="v in eq. 8 (world's value)")
    run.add_argument("--rho0", type=_positive_float, help="influence distance (world's value)")
    run.add_argument("--out", metavar="FILE.json", help="write the results as JSON")
    run.add_argument("--save-field", metavar="FILE.npz", help="store the learned potential")
    run.add_argument("--load-field", metavar="FILE.npz", help="start from a stored potential")
    run.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    record_args(run)
    run.set_defaults(func=cmd_run)

    cmp_ = sub.add_parser("compare", help="the same seed on the grid and on the robot")
    world_arg(cmp_)
    cmp_.add_argument("--trials", type=_whole(1), default=10)
    cmp_.add_argument("--seed", type=int, default=0)
    cmp_.add_argument("--max-steps", type=_whole(1), default=10000)
    cmp_.add_argument("--out", metavar="FILE.json")
    cmp_.add_argument("--quiet", action="store_true")
    record_args(cmp_)
    cmp_.set_defaults(func=cmd_compare)

    t1 = sub.add_parser("table1", help="the paper's Table 1 on a world")
    world_arg(t1)
    t1.add_argument("--simulations", type=_whole(1), default=100)
    t1.add_argument("--trials", type=_whole(1), default=100, help="learning trials")
    t1.add_argument("--test-step-limit", type=_whole(1), default=100)
    t1.add_argument("--max-steps", type=_whole(1), default=10000,
                    help="step limit of each learning trial")
    t1.add_argument("--seed", type=int, default=0)
    t1.add_argument("--out", metavar="FILE.json")
    t1.add_argument("--quiet", action="store_true")
    t1.set_defaults(func=cmd_table1)

    worlds = sub.add_parser("worlds", help="list the bundled worlds")
    worlds.set_defaults(func=cmd_worlds)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except (UsageError, WorldError, OutputError) as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, exit 1
        if os.environ.get("APF_ROBOT_DEBUG"):
            traceback.print_exc()
        print(f"{PROG}: internal error: {type(exc).__name__}: {exc} "
              "(set APF_ROBOT_DEBUG=1 for the traceback)", file=sys.stderr)
        return 1
