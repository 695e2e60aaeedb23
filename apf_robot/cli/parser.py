"""The argument parser of ``apf-robot``: commands, options, their types and help."""

from __future__ import annotations

import argparse
import re
import sys

from apf_robot._version import __version__
from apf_robot.errors import UsageError
from apf_robot.messages import closest, cut, suggest
from apf_robot.params import (
    COUNTS,
    NOISE_LEVELS,
    TRIAL_STEPS,
    check,
    noise_level,
    parse_levels,
    whole_problem,
)

PROG = "apf-robot"


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Defaults in ``--help``, except where the help text already says what happens by
    default, or there is nothing to say (a flag, no default)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default is None or action.default is False:
            return text
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors, suggestions for misspelt options and commands (Python
    3.14's ``suggest_on_error`` does not exist yet on 3.11) and defaults in ``--help``."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", _Formatter)
        kwargs.setdefault("allow_abbrev", False)  # --tri is not --trials: a typo is refused
        super().__init__(*args, **kwargs)

    def _options(self) -> list[str]:
        """The long options a mistyped one is matched against: those of the command on the
        command line (argparse reports an unknown option from the top parser, whichever
        command it followed), or the top parser's own when no command is named. Never
        another command's: ``run --simulation`` must not suggest ``table1``'s
        ``--simulations``."""
        parser: argparse.ArgumentParser = self
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction) and self.command:
                parser = action.choices[self.command]
        return sorted({o for a in parser._actions for o in a.option_strings if o[:2] == "--"})

    def error(self, message: str):  # one line instead of usage + message
        hint = ""
        if message.startswith("unrecognized arguments:"):
            for token in message.split(":", 1)[1].split():
                # names without their dashes: a shared "--" would make "--mod" look like
                # "--record"
                close = closest(token.split("=")[0].lstrip("-"), [o[2:] for o in self._options()])
                if token.startswith("-") and close:
                    hint = f"; did you mean --{close}?"
                    break
        elif "invalid choice:" in message:
            bad = message.split("invalid choice:", 1)[1].split("'")[1]
            choices = message.split("(choose from", 1)[-1]
            names = [c.strip(" ')") for c in choices.split(",")]
            if closest(bad, names):
                hint = f"; {suggest(bad, names)}"
        where = self.prog.removeprefix(PROG).strip()
        lead = f"{where}: " if where else ""
        helped = self.prog
        if not where and self.command:  # extra arguments are the top parser's to report
            helped = f"{PROG} {self.command}"
        raise UsageError(f"{lead}{message}{hint} (see '{helped} --help')")

    command: str | None = None  # the subcommand on the command line, for help hints

    def parse_args(self, args=None, namespace=None):
        words = list(sys.argv[1:] if args is None else args)
        names = next(
            (a.choices for a in self._actions if isinstance(a, argparse._SubParsersAction)), {}
        )
        self.command = next((w for w in words if w in names), None)
        return super().parse_args(words, namespace)


_DECIMAL = re.compile(r"-?[0-9]+")


def whole(minimum: int, maximum: int = 10**9):
    """A whole number in ``[minimum, maximum]``, refused in the Python API's words
    (`apf_robot.params.whole_problem`)."""

    def parse(text: str) -> int:
        # plain ASCII decimals only: int() would also take " 4 ", "1_000", "+4" and
        # full-width or Arabic-Indic digits
        if len(text) > 4000 or not _DECIMAL.fullmatch(text):  # int() stops at 4,300 digits
            raise argparse.ArgumentTypeError(
                f"expected a whole number in plain digits (0-9), got {cut(text, 50)}"
            )
        value = int(text)
        problem = whole_problem(value, minimum, maximum)
        if problem is not None:
            raise argparse.ArgumentTypeError(problem)
        return value

    return parse


SEED = whole(*COUNTS["seed"])
TRIALS = whole(*COUNTS["trials"])
SIMULATIONS = whole(*COUNTS["simulations"])
STEPS = whole(*COUNTS["max_steps"])
WORKERS = whole(*COUNTS["workers"])


def setting_value(table: str, key: str):
    """A value for ``[table] key``, checked against its range in
    [`apf_robot.params`][apf_robot.params]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number, got '{text}'") from None
        try:
            return check(table, key, value)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc).removeprefix(f"[{table}] {key} ")) from None

    return parse


def seed_list(text: str) -> list[int]:
    """Seeds as ``0-9`` (both ends included) or ``0,3,5``; at most 10,000 of them."""
    out: list[int] = []
    for part in text.split(","):
        if part.strip().startswith("-"):
            raise argparse.ArgumentTypeError(
                f"seeds are whole numbers of at least 0 (as 0-9 or 0,3,5), got {cut(part.strip())}"
            )
        lo, sep, hi = part.strip().partition("-")
        a = SEED(lo)
        b = SEED(hi) if sep else a
        if b < a or b - a >= 10_000:
            raise argparse.ArgumentTypeError(f"a seed range runs low-high, got {cut(part.strip())}")
        out += range(a, b + 1)
    if len(out) > 10_000 or len(set(out)) != len(out):
        raise argparse.ArgumentTypeError(f"give at most 10,000 distinct seeds, got '{text[:30]}'")
    return out


def levels(text: str) -> list[str]:
    try:
        return parse_levels(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def level(text: str) -> str:
    try:
        noise_level(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


# -------------------------------------------------------------- options shared by commands


def _world(sp) -> None:
    sp.add_argument(
        "world", metavar="WORLD", help="a world file (.toml) or the name of a bundled world"
    )


def _seed(sp) -> None:
    sp.add_argument("--seed", type=SEED, default=0, help="the run's one seed")


def _trials(sp, default: int, help: str) -> None:
    sp.add_argument("--trials", type=TRIALS, default=default, help=help)


def _simulations(sp, default: int, help: str = "independent simulations") -> None:
    sp.add_argument("--simulations", type=SIMULATIONS, default=default, help=help)


def _max_steps(sp, help: str = "step limit of each trial") -> None:
    sp.add_argument("--max-steps", type=STEPS, default=TRIAL_STEPS, help=help)


def _out(sp, help: str) -> None:
    sp.add_argument("--out", metavar="FILE.json", help=help)


def _quiet(sp, help: str = "no progress bar, no table") -> None:
    sp.add_argument("--quiet", action="store_true", help=help)


def _workers(sp, help: str) -> None:
    sp.add_argument("--workers", type=WORKERS, help=help)


def _noise(sp) -> None:
    sp.add_argument(
        "--noise",
        type=level,
        help="an imperfect robot: a named noise level, "
        + ", ".join(NOISE_LEVELS)
        + ", or one scaled as high*4 (default: the world's own [noise] table, none "
        "unless it has one)",
    )


def _lidar(sp) -> None:
    sp.add_argument(
        "--lidar",
        action="store_true",
        help="the robot senses with a 2D lidar and localises against the map with a particle "
        'filter (the world\'s [lidar] table or its defaults; [estimator] kind = "particle", '
        'measurement = "lidar")',
    )


def _map(sp) -> None:
    sp.add_argument(
        "--map",
        choices=["known", "unknown"],
        help="known: the learners are handed the whole map; unknown: they start from the "
        "free-space assumption and discover walls and doors by sensing (default: the "
        "world's [knowledge] map, known unless it says)",
    )


def _record(sp) -> None:
    sp.add_argument(
        "--record",
        metavar="FILE.rrd",
        help="write a rerun recording (play it back with: rerun FILE.rrd)",
    )
    sp.add_argument(
        "--force",
        action="store_true",
        help="no longer needed: every output is replaced (accepted for old scripts)",
    )
    sp.add_argument(
        "--spawn",
        action="store_true",
        help="also open a live rerun viewer (needs a screen; with --record)",
    )


class _Version(argparse.Action):
    """``--version``: the version and which engine runs the kernels, numba's or plain
    Python's (`apf_robot.engine.describe`, asked only when the option is given)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from apf_robot import engine

        print(f"{PROG} {__version__} ({engine.describe()})")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    """The parser of every command; each shared option is defined once, above."""
    p = _Parser(
        prog=PROG,
        description="Reinforcement-learning navigation with an artificial "
        "potential field and virtual water flow.",
    )
    p.add_argument(
        "--version", action=_Version, nargs=0, help="the version, and which engine runs the kernels"
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    demo = sub.add_parser("demo", help="learn the bundled key-and-door maze and show the result")
    demo.add_argument("--world", default="key_door", help=argparse.SUPPRESS)
    _trials(demo, 80, "learning trials")
    _seed(demo)
    _quiet(demo, "no progress bar")
    _record(demo)

    info = sub.add_parser("info", help="print a world's figures")
    _world(info)
    info.add_argument("--json", action="store_true", help="as JSON")

    run = sub.add_parser("run", help="one simulation of N trials")
    _world(run)
    run.add_argument(
        "--mode",
        choices=["grid", "continuous"],
        default="grid",
        help="grid: the tabular model; continuous: the simulated robot",
    )
    _trials(run, 100, "trials of the simulation")
    _seed(run)
    _max_steps(run)
    run.add_argument(
        "--fill-speed",
        type=setting_value("planner", "fill_speed"),
        help="v in eq. 8 (default: the world's value)",
    )
    run.add_argument(
        "--rho0",
        type=setting_value("field", "rho0"),
        help="influence distance (default: the world's value)",
    )
    _out(run, "write the results as JSON")
    run.add_argument("--save-field", metavar="FILE.npz", help="store the learned potential")
    run.add_argument("--load-field", metavar="FILE.npz", help="start from a stored potential")
    _quiet(run, "no progress bar, no summary")
    _noise(run)
    _lidar(run)
    _map(run)
    _record(run)

    cmp_ = sub.add_parser("compare", help="the same seed on the grid and on the robot")
    _world(cmp_)
    _trials(cmp_, 10, "learning trials, grid and robot")
    _seed(cmp_)
    _max_steps(cmp_)
    _out(cmp_, "write the comparison as JSON")
    _quiet(cmp_)
    _noise(cmp_)
    _lidar(cmp_)
    _map(cmp_)
    _record(cmp_)

    t1 = sub.add_parser("table1", help="the paper's Table 1 on a world")
    _world(t1)
    _simulations(t1, 100)
    _trials(t1, 100, "learning trials")
    t1.add_argument(
        "--test-step-limit", type=STEPS, default=100, help="step limit of the test trial"
    )
    _max_steps(t1, "step limit of each learning trial")
    _seed(t1)
    _out(t1, "write the table as JSON")
    _quiet(t1)
    t1.add_argument(
        "--baselines",
        action="store_true",
        help="also compute Q-learning and LRTA* under the same protocol",
    )

    st = sub.add_parser("study", help="the method on an imperfect robot, level by level")
    _world(st)
    st.add_argument(
        "--levels",
        type=levels,
        default=list(NOISE_LEVELS),
        help="comma-separated noise levels, scaled ones as high*4 (default: "
        + ",".join(NOISE_LEVELS)
        + ")",
    )
    _trials(st, 100, "learning trials, on the robot and on the grid")
    _simulations(st, 10, "independent simulations per level")
    st.add_argument(
        "--transfer-trials",
        type=TRIALS,
        default=50,
        help="trials driving each grid-learned field",
    )
    _seed(st)
    _max_steps(st)
    _workers(st, "processes (default: one per core)")
    st.add_argument(
        "--out-dir", metavar="DIR", help="write DIR/study.json and DIR/study.png (DIR is created)"
    )
    _quiet(st, "no progress, no table")
    _lidar(st)
    _map(st)

    bl = sub.add_parser(
        "baselines", help="the method against Q-learning, LRTA*, plain descent, random walk"
    )
    _world(bl)
    _simulations(bl, 100)
    _trials(bl, 100, "trials of each simulation")
    _seed(bl)
    _max_steps(bl)
    _out(bl, "write the table as JSON")
    bl.add_argument(
        "--plot", metavar="FILE.png", help="draw the learning curves (needs matplotlib)"
    )
    _quiet(bl)
    _map(bl)

    sweep = sub.add_parser(
        "sweep", help="a parameter sweep (a TOML spec) on Dask: local cores or a cluster"
    )
    sweep.add_argument("spec", metavar="SPEC.toml", help="the sweep specification")
    sweep.add_argument(
        "--out",
        metavar="RESULTS.parquet",
        help="the results table (.parquet, or .csv); default: the spec's name with .parquet",
    )
    where = sweep.add_mutually_exclusive_group()
    where.add_argument(
        "--scheduler", metavar="ADDRESS", help="a running Dask scheduler, e.g. tcp://host:8786"
    )
    _workers(where, "local worker processes (default: one per core)")
    _quiet(sweep, "no progress bar or task lines (failures still)")

    mg = sub.add_parser(
        "minigrid", help="a MiniGrid env learned, played back in MiniGrid, beside the baselines"
    )
    mg.add_argument("env_id", metavar="ENV_ID", help="a MiniGrid id, e.g. MiniGrid-DoorKey-8x8-v0")
    mg.add_argument(
        "--seeds", type=seed_list, default=[0], help="seeds, as 0-9 or 0,3,5 (default: 0)"
    )
    mg.add_argument("--trials", type=TRIALS, default=100, help="trials of each learner")
    _max_steps(mg)
    mg.add_argument("--out", metavar="FILE.json", help="write the table as JSON")
    _map(mg)
    mg.add_argument(
        "--actions",
        choices=("cells", "minigrid"),
        default="cells",
        help="cells: the world's cell moves (default); minigrid: MiniGrid's own states and "
        "actions (the method and Q-learning)",
    )

    sub.add_parser("worlds", help="list the bundled worlds")
    return p
