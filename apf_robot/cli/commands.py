"""The commands of ``apf-robot``: read arguments, check outputs, call
[`apf_robot.runs`][apf_robot.runs], write files, print `apf_robot.report` text. Nothing here
computes a result."""

from __future__ import annotations

import contextlib
import errno
import importlib.util
import json
import os
import sys
from pathlib import Path

from apf_robot import report
from apf_robot.budget import check_baselines, check_workers, check_world
from apf_robot.cli.parser import PROG
from apf_robot.command_worlds import refuse_for_baselines, refuse_for_study, refuse_static
from apf_robot.errors import UsageError, WorldError
from apf_robot.extras import require
from apf_robot.files.fields import read_field, save_field, world_identity
from apf_robot.files.results import (
    check_distinct,
    check_not_input,
    check_writable,
    header,
    output_set,
    plain,
    write_json,
)
from apf_robot.grid.belief import believed_model, is_unknown, unknown_run
from apf_robot.grid.table1 import table1, table1_trials
from apf_robot.maze.model import figures, maze_space
from apf_robot.maze.team import single_robot
from apf_robot.maze.world import World, bundled_worlds, load_world, resolve_world
from apf_robot.messages import cut_path
from apf_robot.messages import one_line as shown
from apf_robot.overrides import override, with_lidar
from apf_robot.runs import (
    GridRun,
    RobotRun,
    compare,
    grid_parameters,
    knowledge_parameters,
    prepare,
    refuse_for_compare,
    refuse_for_mode,
    run_grid,
    run_robot,
    with_noise,
)


def say(text: str = "", **kwargs) -> None:
    """Print text from a world file or a result: control characters (an escape sequence in
    a world's name, say) are shown escaped, never sent to the terminal."""
    print("\n".join(shown(line) for line in str(text).split("\n")), **kwargs)


class _Checked:
    """A progress display whose ``update`` first raises a stopping signal that was lost on
    its way (`apf_robot.signals.check_signals`)."""

    def __init__(self, bar):
        self.bar = bar

    def update(self, n: int = 1) -> None:
        from apf_robot.signals import check_signals

        check_signals()
        self.bar.update(n)

    def __getattr__(self, name):
        return getattr(self.bar, name)

    def __enter__(self):
        self.bar.__enter__()
        return self

    def __exit__(self, *exc):
        return self.bar.__exit__(*exc)


def progress_bar(total: int, quiet: bool, desc: str, unit: str = "trial"):
    """A progress bar on a terminal; elsewhere (a log file, a pipe) one line on stderr at a
    steady pace (`apf_robot.report.ProgressLines`); nothing with ``quiet``."""
    from tqdm import tqdm

    if not quiet and not sys.stderr.isatty():
        return _Checked(report.ProgressLines(total, f"{PROG}: {shown(desc)}", unit))
    return _Checked(tqdm(total=total, desc=shown(desc), unit=unit, leave=False, disable=quiet))


def input_file(spec: str | None) -> str | None:
    """The file an input argument names (a world's path, or a bundled world's file), for
    the check that no output is an input; a symbolic link loop is refused here."""
    if not spec:
        return None
    if os.path.islink(spec):
        try:
            os.stat(spec)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise UsageError(
                    f"{shown(spec)}: is a symbolic link loop; point it at a file"
                ) from None
    try:
        return str(resolve_world(spec))
    except WorldError:
        return None  # reported when the world is read


def map_inputs(world: World) -> dict[str, str]:
    """An occupancy world's map files (its YAML and image), as inputs no output may be."""
    occ = world.occupancy
    return {f"the map file {Path(f).name}": f for f in occ.files} if occ is not None else {}


def check_map_outputs(args, world: World, *names: str) -> None:
    """`check_outputs`' rule for the inputs that are known only once the world is read:
    an occupancy map's files (still before any work)."""
    outputs = {f"--{n.replace('_', '-')}": getattr(args, n, None) for n in names}
    check_not_input(outputs, map_inputs(world))


def check_outputs(args, *names: str, inputs: dict[str, str | None] | None = None) -> None:
    """Every output the command will write, checked before any work: non-empty, distinct,
    none of them an input (``inputs``: what each input is called, and its path), regular
    files or absent, in folders where a file can be created; and the recorder available if
    one is asked for."""
    paths = {n: getattr(args, n, None) for n in names}
    for name, path in paths.items():
        if path is not None and str(path) == "":
            raise UsageError(f"--{name.replace('_', '-')} needs a file name, got ''")
    check_distinct(*paths.values())
    check_not_input({f"--{n.replace('_', '-')}": p for n, p in paths.items()}, inputs or {})
    for name, path in paths.items():
        if path and name != "record":
            check_writable(path)
    record = paths.get("record")
    if getattr(args, "spawn", False):
        if not record:
            raise UsageError(
                "--spawn goes with --record FILE.rrd (the file is kept as well as the live view)"
            )
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise UsageError(
                "--spawn needs a screen (neither DISPLAY nor WAYLAND_DISPLAY is "
                "set); record without it and play the file later with: rerun "
                "FILE.rrd"
            )
    if record:
        if importlib.util.find_spec("rerun") is None:
            raise UsageError(
                "--record needs rerun-sdk, which is not installed: pip install 'apf-robot[record]'"
            )
        check_writable(record)


def recorder(args, world: World, mode: str, field):
    """A `Recorder` when ``--record`` was given, else a
    no-op. rerun is imported only here, so runs without ``--record`` never load it."""
    path = getattr(args, "record", None)
    if not path:
        return contextlib.nullcontext(None)
    from apf_robot.files.recording import Recorder
    from apf_robot.robot.frame import Frame

    continuous = mode == "continuous"
    frame = Frame(world.param("continuous", "cell_size") if continuous else 1.0)
    meta = {
        "world": world.name,
        "world_file": world.source,
        "mode": mode,
        "seed": args.seed,
        "trials": args.trials,
        "parameters": world.params,
    }
    return Recorder(
        path, world, frame, meta, field, continuous=continuous, spawn=getattr(args, "spawn", False)
    )


def cmd_info(args) -> int:
    world = load_world(args.world)
    check_world(world)  # info builds the model too
    f = figures(world)
    say(json.dumps(plain(f), indent=2) if args.json else report.info_text(f))
    return 0


def cmd_run(args) -> int:
    robot = args.mode == "continuous"
    if args.noise is not None and not robot:
        raise UsageError("--noise is for the robot; add --mode continuous")
    if args.lidar and not robot:
        raise UsageError("--lidar is for the robot; add --mode continuous")
    inputs = {"the world file": input_file(args.world), "--load-field": args.load_field}
    check_outputs(args, "out", "save_field", "record", inputs=inputs)
    world = override(
        load_world(args.world), rho0=args.rho0, fill_speed=args.fill_speed, map=args.map
    )
    if args.lidar:
        world = with_lidar(world)
    # before any output is opened (with --noise applied: a robot team refuses noise)
    refuse_for_mode(with_noise(world, args.noise)[0] if robot else world, args.mode)
    unknown = is_unknown(world)
    check_map_outputs(args, world, "out", "save_field", "record")
    check_world(world, 1, args.trials)  # before the field file: an over-budget run never reads it
    space = maze_space(world)
    identity = world_identity(world.cells)
    start = known = None
    if args.load_field:  # with what it remembers of a map the agent did not know (format 3)
        start, known = read_field(args.load_field, world.name, space, identity)
        if known is not None and not unknown:  # a map is memory too: never dropped silently
            raise UsageError(
                f"--load-field {cut_path(args.load_field)}: remembers a map learned with --map "
                "unknown (field format 3); add --map unknown, or learn the field on the known map"
            )
    if world.robots and args.load_field:
        raise UsageError("--load-field does not take a world with [[robots]] yet")
    if world.movers and args.record and not robot:
        raise UsageError("--record does not take a grid run with [[movers]] yet")
    model, start, _ = prepare(world, start)  # the field file is read once, here
    desc = f"{world.name} (robot)" if robot else world.name
    with (
        recorder(args, with_noise(world, args.noise)[0], args.mode, start) as rec,
        progress_bar(args.trials, args.quiet, desc) as bar,
    ):
        kw = dict(
            trials=args.trials,
            seed=args.seed,
            max_steps=args.max_steps,
            field=None if world.robots else start,  # a team builds each robot's own
            progress=bar.update,
            observer=None if world.robots else rec,  # a team is recorded once it has run
            model=model,
        )
        if unknown:
            kw["known"] = known
        partial: list = []  # a team's trials so far, recorded if the run fails partway
        if world.robots and rec is not None:
            kw["record_poses" if robot else "record_paths"] = True
            kw["team_partial"] = partial
        try:
            run = run_robot(world, noise=args.noise, **kw) if robot else run_grid(world, **kw)
        except BaseException:
            if partial and rec is not None:
                from apf_robot.files.team_recording import record_partial_team

                record_partial_team(rec, partial[0])
            raise
        if world.robots and rec is not None:
            from apf_robot.files.team_recording import record_team

            record_team(rec, run)
    doc = run.to_dict()
    with output_set():  # the results and the field: both or neither
        if args.out:
            write_json(args.out, doc)
        if args.save_field:
            learned = run.result.learned()[0] if isinstance(run, GridRun) else run.potentials
            memory = None
            if isinstance(run, GridRun) and run.result.known is not None:
                memory = run.result.known[0]  # what was sensed is memory, as the field is
            elif isinstance(run, RobotRun) and run.run.known is not None:
                memory = run.run.known
            save_field(args.save_field, world.name, space, learned, identity, memory)
    if not args.quiet:
        say(report.run_summary(doc))
        if robot and not world.robots:  # a team's lines are in the summary
            say(report.robot_events(doc))
            say(report.robot_speed(doc))
        for label, path in (
            ("results", args.out),
            ("field", args.save_field),
            ("recording", args.record),
        ):
            if path:
                say(f"  {label:15s} {path}")
    return 0


def cmd_compare(args) -> int:
    check_outputs(args, "out", "record", inputs={"the world file": input_file(args.world)})
    world = override(load_world(args.world), map=args.map)
    if args.lidar:
        world = with_lidar(world)
    refuse_for_compare(world, args.noise)  # before the recorder opens its file
    if world.robots and args.record:
        raise UsageError(
            f"--record {args.record}: compare on a world with [[robots]] is not recorded "
            "yet; record the team with run --record"
        )
    check_map_outputs(args, world, "out", "record")
    model, start, _ = prepare(world)
    with (
        recorder(args, with_noise(world, args.noise)[0], "continuous", start) as rec,
        progress_bar(2 * args.trials, args.quiet, world.name) as bar,
    ):
        result = compare(
            world,
            trials=args.trials,
            seed=args.seed,
            max_steps=args.max_steps,
            noise=args.noise,
            progress=bar.update,
            observer=rec,
            model=None if world.robots else model,  # a team's runs build their own
            field=None if world.robots else start,  # a team starts from its own fields
        )
        if rec is not None and not world.robots:  # the grid run beside the robot's
            rec.series("grid/steps", result.grid.steps[0])
            rec.series("grid/collisions", result.grid.result.collisions[0])
    doc = result.to_dict()
    if args.out:
        write_json(args.out, doc)
    if not args.quiet:
        say(report.compare_text(doc))
    return 0


def cmd_table1(args) -> int:
    check_outputs(args, "out", inputs={"the world file": input_file(args.world)})
    world = load_world(args.world)
    refuse_static(world, "table1")
    check_map_outputs(args, world, "out")
    check_world(world, args.simulations, args.trials + 1)
    model, field, optimal = prepare(world)
    total = table1_trials(args.simulations, args.trials, args.baselines)
    with progress_bar(total, args.quiet, "table 1") as bar:
        rows, _ = table1(
            model,
            field,
            simulations=args.simulations,
            trials=args.trials,
            max_steps=args.max_steps,
            test_step_limit=args.test_step_limit,
            seed=args.seed,
            fill_speed=world.param("planner", "fill_speed"),
            optimal=optimal,
            progress=bar.update,
            baselines=args.baselines,
        )
    if args.out:
        parameters = grid_parameters(
            world, world.table("field"), world.table("planner"), args.max_steps
        )
        doc = header(world.name, world.source, "grid", args.seed, parameters)
        doc.update(
            simulations=args.simulations,
            learning_trials=args.trials,
            test_step_limit=args.test_step_limit,
            optimal_steps=optimal,
            rows=rows,
        )
        write_json(args.out, doc)
    if not args.quiet:
        say(
            f"Table 1 on {world.name}: {args.simulations} simulations, seed {args.seed}, "
            f"optimal path {optimal} steps"
        )
        say(report.table1_markdown(rows))
    return 0


def cmd_demo(args) -> int:
    check_outputs(args, "record", inputs={"the world file": input_file(args.world)})
    world = load_world(args.world)
    single_robot(world, "demo")
    model, start, optimal = prepare(world)
    f = figures(world, model)
    say(
        f"{world.name}: {f['rows']}x{f['cols']} maze, {f['states']} states, "
        f"{f['repulsive_sources']} repulsive sources, optimal path {f['optimal_steps']} steps"
    )
    say(
        f"Learning on the grid with virtual water flow ({args.trials} trials, seed {args.seed}) ..."
    )
    with (
        recorder(args, world, "grid", start) as rec,
        progress_bar(args.trials, args.quiet, world.name) as bar,
    ):
        grid = run_grid(
            world,
            model=model,
            trials=args.trials,
            seed=args.seed,
            field=start,
            record_paths=True,
            progress=bar.update,
            observer=rec,
        )
    say(report.run_summary(grid.to_dict()))
    say(f"\nThe learned path (trial {args.trials}; o before the key, * after it, + both):")
    say(report.draw_path(world, model.grid_space, grid.result.recorded_paths()[0][-1]))

    say(
        "\nThe simulated robot (a TurtleBot3 Burger-sized differential drive) drives the "
        "learned field once ..."
    )
    robot = run_robot(world, trials=1, seed=args.seed, field=grid.result.learned()[0], model=model)
    t = robot.trials[0]
    say(
        f"  {t.outcome} in {t.steps} planner steps (optimal {optimal}), "
        f"{t.path_length_m:.1f} m in {t.sim_time_s:.0f} s of simulated time, "
        f"{t.collisions} wall contacts, {t.deviations} deviations; "
        f"{robot.run.real_time_factor:.0f}x real time"
    )
    if args.record:
        say(f"\nRecording of the grid learning: {args.record} (play it with: rerun {args.record})")
    return 0


def cmd_worlds(args) -> int:
    for name, path in bundled_worlds().items():
        w = load_world(path)
        say(f"{name:14s} {w.shape[0]}x{w.shape[1]}  {w.description}")
    return 0


def cmd_study(args) -> int:
    from apf_robot.plots import have_matplotlib, study_figure
    from apf_robot.study import study

    if args.out_dir == "":
        raise UsageError("--out-dir needs a folder name, got ''")
    out = Path(args.out_dir) if args.out_dir else None
    if out is not None:
        if not have_matplotlib():
            raise UsageError(
                "--out-dir writes study.png, which needs matplotlib: pip install "
                "'apf-robot[figures]' (or leave out --out-dir)"
            )
        if out.exists() and not out.is_dir():
            raise UsageError(f"--out-dir {out} is not a folder")
        for name in ("study.json", "study.png"):
            check_writable(out / name, create_parent=True)
        check_not_input(
            {"--out-dir": out / "study.json", "--out-dir ": out / "study.png"},
            {"the world file": input_file(args.world)},
        )
    world = override(load_world(args.world), map=args.map)
    refuse_for_study(world)  # and the events its robot runs do not apply:
    refuse_for_mode(world, "continuous")
    if args.lidar:
        world = with_lidar(world)
    if out is not None:
        check_not_input(
            {"--out-dir": out / "study.json", "--out-dir ": out / "study.png"}, map_inputs(world)
        )
    check_world(world, args.simulations, args.trials)
    total = 2 * args.simulations * len(args.levels)
    with progress_bar(total, args.quiet, "study", unit="simulation") as bar:
        tty = not isinstance(bar.bar, report.ProgressLines) and not bar.disable

        def progress(level, done, per_level):
            bar.update(1)
            if not tty and not args.quiet and done == per_level:
                say(
                    f"{PROG} study: level {level} done ({per_level // 2} learning and "
                    f"{per_level // 2} transfer simulations)",
                    file=sys.stderr,
                    flush=True,
                )

        result = study(
            world,
            levels=tuple(args.levels),
            trials=args.trials,
            simulations=args.simulations,
            transfer_trials=args.transfer_trials,
            seed=args.seed,
            max_steps=args.max_steps,
            workers=args.workers,
            progress=progress,
        )
    doc = result.to_dict()
    if out is not None:
        out.mkdir(exist_ok=True)
        with output_set():  # study.json and study.png: both or neither
            write_json(out / "study.json", doc)
            study_figure(doc, out / "study.png")
    if not args.quiet:
        say(report.study_text(doc))
        if out is not None:
            say(f"  results         {out / 'study.json'}, {out / 'study.png'}")
    return 0


def cmd_baselines(args) -> int:
    from apf_robot.grid.compare_learners import baselines_document, learner_row, run_baselines
    from apf_robot.plots import have_matplotlib, learning_curves

    check_outputs(args, "out", "plot", inputs={"the world file": input_file(args.world)})
    if args.plot and Path(args.plot).suffix.lower() != ".png":
        raise UsageError(f"--plot {args.plot}: the plot is a PNG; give a name ending .png")
    if args.plot and not have_matplotlib():
        raise UsageError(
            "--plot needs matplotlib, which comes with the 'figures' extra: "
            "pip install 'apf-robot[figures]'"
        )
    world = override(load_world(args.world), map=args.map)
    # every learner runs across [[events]] (grid/changing_learners.py) and among [[movers]]
    # (grid/movers_learners.py); teams not
    refuse_for_baselines(world)
    check_map_outputs(args, world, "out", "plot")
    model, field, optimal = prepare(world)  # the model's own budget is checked in prepare
    plan = None
    if world.events:  # the optimum the rows settle on is the last version's
        from apf_robot.grid.changing import phases

        plan = phases(world, args.trials, model)
        optimal = plan[-1].optimal_steps
    unknown = believed = None
    if is_unknown(world):  # the believed field (prepare's), the sensing, the believed model
        unknown = unknown_run(world, model)
        believed = believed_model(world, unknown.known)
    check_baselines(model.n_states, len(model.action_names), args.simulations, args.trials)
    fp = world.table("field")
    # the learners of run_baselines: the method, Q-learning, LRTA* (two heuristics), D* Lite,
    # plain descent (not on an unknown map) and the random walk
    total = (7 - (unknown is not None)) * args.simulations * args.trials
    with progress_bar(total, args.quiet, "baselines") as bar:
        runs = run_baselines(
            model,
            field,
            simulations=args.simulations,
            trials=args.trials,
            seed=args.seed,
            max_steps=args.max_steps,
            fill_speed=world.param("planner", "fill_speed"),
            optimal=optimal,
            field_parameters={"rho0": fp.rho0, "quadratic_radius": fp.quadratic_radius},
            progress=bar.update,
            unknown=unknown,
            believed=believed,
            world=world,
        )
    rows = [learner_row(r, optimal) for r in runs]
    events = None
    if plan is not None:
        from apf_robot.grid.changing import events_summary

        events = events_summary(plan)
    doc = baselines_document(
        world.name,
        args.seed,
        args.simulations,
        args.trials,
        optimal,
        rows,
        knowledge_parameters(world),
        events,
    )
    with output_set():  # the table and the plot: both or neither
        if args.out:
            write_json(args.out, doc)
        if args.plot:
            learning_curves(
                args.plot,
                {r.method: r.steps for r in runs if r.method != "optimal"},
                {r.method: float(r.reached.mean()) for r in runs},
                optimal,
                f"{world.name}: steps per trial, {args.simulations} simulations, seed {args.seed}",
            )
    if not args.quiet:
        say(
            f"{world.name}: {args.simulations} simulations of {args.trials} trials, seed "
            f"{args.seed}, step limit {args.max_steps}, optimal path {optimal} steps"
            + (" (after the last event)" if plan is not None and len(plan) > 1 else "")
        )
        if plan is not None:
            say("\n".join(report.baselines_events_lines(doc)))
        say(report.baselines_markdown(doc))
        if plan is not None and len(plan) > 1:
            say(report.baselines_phases_markdown(doc))
        if world.movers:
            say(report.baselines_movers_markdown(doc))
        for label, path in (("results", args.out), ("plot", args.plot)):
            if path:
                say(f"  {label:15s} {path}")
    return 0


def cmd_sweep(args) -> int:
    if args.out == "":
        raise UsageError("--out needs a file name, got ''")
    try:
        from apf_robot.sweep import load_spec, run_sweep
        from apf_robot.sweep.cluster import scheduler_host
    except ImportError as exc:
        raise UsageError(
            f"sweep needs dask and pyarrow ({exc}); pip install 'apf-robot[sweep]'"
        ) from None
    for module in ("dask", "distributed", "pyarrow"):  # imported only once tasks run
        require(module, "sweep", "sweep")
    if args.scheduler is not None:
        scheduler_host(args.scheduler)
    input_file(args.spec)  # a symbolic link loop
    spec = load_spec(args.spec)
    out = args.out or str(Path(args.spec).with_suffix(".parquet"))
    inputs = {"the spec": args.spec}
    inputs.update({f"the world {t.world.name}": t.world.source for t in spec.tasks})
    for t in spec.tasks:  # an occupancy world's map files are inputs too
        inputs.update({f"the map file {Path(f).name}": f for f in t.world.map_files})
    check_not_input({"--out": out, "--out (its parts folder)": out + ".parts"}, inputs)
    check_writable(out)
    if args.scheduler is None:  # local workers: each one's process and task in the budget
        check_workers(min(args.workers or os.cpu_count() or 1, len(spec.tasks)), spec.task_bytes)
    rep = run_sweep(spec, out, scheduler=args.scheduler, workers=args.workers, quiet=args.quiet)
    if not args.quiet:
        where = f"{rep.rows} rows in {out}" if rep.complete else f"{rep.rows} rows stored"
        print(
            f"{rep.done} task(s) run, {rep.skipped} already done, {len(rep.failed)} failed, "
            f"of {rep.total}; {where} ({rep.seconds:.1f} s)"
        )
    if rep.failed:
        print(
            f"{PROG}: {len(rep.failed)} task(s) failed (rerun the same command to retry them):",
            file=sys.stderr,
        )
        for task, err in rep.failed:
            print(f"  {task.label()}: {err}", file=sys.stderr)
        return 1
    return 0


def cmd_minigrid(args) -> int:
    check_outputs(args, "out")
    try:
        import gymnasium  # noqa: F401
        import minigrid  # noqa: F401
    except ImportError as exc:
        raise UsageError(
            f"minigrid needs gymnasium and minigrid ({exc}); pip install 'apf-robot[minigrid]'"
        ) from None
    from apf_robot.gym.minigrid import minigrid_table, table_markdown

    doc = minigrid_table(
        args.env_id, args.seeds, trials=args.trials, max_steps=args.max_steps, map=args.map,
        actions=args.actions,
    )  # fmt: skip
    refused = [r for r in doc["rows"] if "refused" in r]
    if refused and len(refused) == len(doc["rows"]):  # nothing ran: no table of refusals
        raise UsageError(
            f"minigrid: every seed was refused; seed {refused[0]['seed']}: {refused[0]['refused']}"
        )
    if args.out:
        write_json(args.out, doc)
    say(
        f"{args.env_id}: {len(args.seeds)} seed(s), {args.trials} trials each; the last trial "
        f"played in MiniGrid ({args.actions} actions)"
    )
    say(table_markdown(doc))
    if args.actions == "minigrid":  # the table has no LRTA* row: say why, not leave it out
        say(
            "  LRTA* is left out with --actions minigrid: its Manhattan heuristic needs cells "
            "on a grid (docs/minigrid.md)"
        )
    if args.out:
        say(f"  {'results':15s} {args.out}")
    return 0
