"""Sweep specifications: a TOML file naming worlds, modes, seeds and parameter lists.

::

    worlds = ["key_door", "u_trap"]   # bundled names or paths (relative to this file)
    modes = ["grid"]                  # grid, continuous (default: grid)
    seeds = [0, 1, 2, 3]
    simulations = 1                   # independent simulations per task (default 1)
    trials = 50
    max_steps = 20000                 # step limit of each trial (default 10,000)
    [parameters]                      # any world-file parameter, by its table.key name
    "planner.fill_speed" = [1.5, 2.0, 3.0]

A task is one (world, mode, parameter combination, seed); the sweep runs the Cartesian
product. Everything is checked here, before any work: an unknown key (with a suggestion), a
value of the wrong type or out of its range ([`apf_robot.params.check`][apf_robot.params.check]), an
unknown world, a parameter no swept mode uses, a repeated value (``[2, 2.0]`` and ``[0.0, -0.0]``
are repeats), a count out of range (seeds up to 2^63 - 1, simulations and trials up to 10^6,
``max_steps`` up to 10^9, as on the command line), a sweep of more than `MAX_TASKS` tasks (counted
before any is built), a task too large for the memory budget (`apf_robot.budget`). The spec and the
worlds it lists are read as world files are: regular files only (a FIFO or a device is refused
before it is opened), the spec at most `MAX_SPEC_BYTES`, each world at most `MAX_WORLD_BYTES`. Every
problem is a [`SpecError`][apf_robot.errors.SpecError] (an
[`InputError`][apf_robot.errors.InputError]) whose message is one line naming the file, the key and
the fix.

Parameters are generic: any ``table.key`` of `apf_robot.params.TABLES` may be swept,
so a table added there is sweepable with no change here. A top-level list of named noise
levels (``noise = ["none", "low"]``) is accepted only where [`apf_robot.params`][apf_robot.params]
defines ``NOISE_LEVELS``."""

from __future__ import annotations

import dataclasses
import errno
import hashlib
import itertools
import json
import math
import os
import stat
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from apf_robot import params as P
from apf_robot.budget import check_world, world_bytes
from apf_robot.errors import BudgetError, InputError, SpecError, WorldError
from apf_robot.maze.world import MAX_WORLD_BYTES, World, bundled_worlds, parse_world
from apf_robot.messages import cut, size, suggest
from apf_robot.messages import limit as limit_text
from apf_robot.messages import one_line as shown

MODES = ("grid", "continuous")
TOP_LEVEL = (
    "worlds",
    "modes",
    "seeds",
    "simulations",
    "trials",
    "max_steps",
    "parameters",
    "noise",
)
MAX_TASKS = 1_000_000
MAX_SPEC_BYTES = 1_000_000  # 1 MB: a spec is a few lines
MAX_SEED = 2**63 - 1
MAX_COUNT = 10**6  # simulations, trials
MAX_STEPS = P.TRIAL_STEPS_MAX


def read_regular(path: Path, limit: int, what: str) -> str:
    """The UTF-8 text of ``path``, which must be a regular file of at most ``limit`` bytes
    (checked before it is opened: a FIFO would block, ``/dev/zero`` never ends)."""
    where = shown(str(path))
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise SpecError(f"{where}: no such file") from None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise SpecError(f"{where}: is a symbolic link loop; point it at a file") from None
        raise SpecError(f"{where}: cannot read the file ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise SpecError(f"{where}: cannot read the file ({kind}); give a {what}")
    most = limit_text(limit)  # as the world-file message words it
    if st.st_size > limit:
        raise SpecError(f"{where}: is {size(st.st_size)}; a {what} is at most {most}")
    try:
        with open(path, "rb") as fh:
            raw = fh.read(limit + 1)
        if len(raw) > limit:
            raise SpecError(f"{where}: is larger than {most}; a {what} is at most {most}")
        return raw.decode("utf-8").removeprefix("\ufeff")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise SpecError(f"{where}: cannot read the file ({reason})") from None


@dataclass(frozen=True)
class WorldSource:
    """A world's file text, so that a task carries its world to any machine. An occupancy
    world's map files are not carried: a worker reads them at ``source``'s paths, and
    ``map_digest`` (their SHA-256) makes an edited map a different task and lets the worker
    refuse a map that differs from the one the sweep was given."""

    name: str
    source: str  # the path it was read from (for messages and the results)
    text: str
    map_digest: str = ""
    map_files: tuple[str, ...] = ()

    @property
    def digest(self) -> str:
        return hashlib.sha1((self.text + self.map_digest).encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Task:
    """One run of a sweep: a pure function of these fields (see `run_task`).

    ``params`` holds ``(table.key, value)`` pairs in the spec's order; ``noise`` a noise
    level's name or None.
    """

    world: WorldSource
    mode: str
    params: tuple[tuple[str, float], ...]
    seed: int
    simulations: int
    trials: int
    max_steps: int
    noise: str | None = None

    @property
    def id(self) -> str:
        """A stable name for the task's results: changes with any input, the world file's
        text included, so a resumed sweep never keeps rows of an edited world."""
        doc = [
            self.world.digest,
            self.mode,
            [[k, repr(v)] for k, v in self.params],
            self.seed,
            self.simulations,
            self.trials,
            self.max_steps,
            self.noise,
        ]
        return hashlib.sha1(json.dumps(doc).encode()).hexdigest()[:20]

    def label(self) -> str:
        """The task in words, for progress lines and failure reports."""
        parts = [self.world.name, self.mode, f"seed={self.seed}"]
        parts += [f"{k}={v:g}" for k, v in self.params]
        if self.noise is not None:
            parts.append(f"noise={self.noise}")
        return " ".join(parts)


@dataclass(frozen=True)
class Spec:
    """A validated sweep: the tasks in a fixed order, and the swept parameter names."""

    path: str
    tasks: tuple[Task, ...]
    parameters: tuple[str, ...]
    noise: bool
    task_bytes: int = 0  # the largest task's memory estimate (`apf_robot.budget.world_bytes`)


def _fail(path, what: str):
    raise SpecError(f"{path}: {what}")


def _suggest(word: str, valid) -> str:
    return suggest(word, valid, f"valid: {', '.join(valid)}")


def _whole(path, key: str, value: Any, minimum: int, maximum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not minimum <= value <= maximum:
        _fail(
            path,
            f"'{key}' must be a whole number in [{minimum}, {maximum:,}], got "
            f"{cut(value, 40, quote=False)}",
        )
    return value


def _same(v: Any) -> Any:
    """What makes two spec values the same: numbers by value (``2`` is ``2.0``, ``-0.0``
    is ``0.0``), anything else by type and text."""
    if isinstance(v, int | float) and not isinstance(v, bool):
        return ("number", v)  # 2 == 2.0 and -0.0 == 0.0, with equal hashes
    return (type(v).__name__, repr(v))


def _list(path, key: str, value: Any) -> list:
    if not isinstance(value, list) or not value:
        _fail(path, f"'{key}' must be a non-empty list, e.g. {key} = [...], got {cut(value)}")
    seen: dict[Any, Any] = {}
    for v in value:
        marker = _same(v)
        if marker in seen:
            again = (
                "" if repr(seen[marker]) == repr(v) else f" (as {cut(seen[marker])} and {cut(v)})"
            )
            _fail(path, f"'{key}' lists {cut(v)} twice{again}; each value once")
        seen[marker] = v
    return value


def _mode_tables() -> dict[str, tuple[str, ...]]:
    from apf_robot.overrides import GRID_TABLES, ROBOT_TABLES

    return {"grid": GRID_TABLES, "continuous": GRID_TABLES + ROBOT_TABLES}


def load_spec(path: str | Path) -> Spec:
    """Read and validate a sweep specification (see the module docstring)."""
    path = Path(path)
    return parse_spec(read_regular(path, MAX_SPEC_BYTES, "sweep spec (.toml)"), path)


def parse_spec(text: str, path: str | Path = "<spec>") -> Spec:
    """Validate a specification's TOML text; ``path`` names it and anchors relative world
    paths."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        _fail(path, f"not valid TOML: {exc}")
    except ValueError as exc:  # an integer of more than 4300 digits, say
        _fail(path, f"a value cannot be read ({exc})")
    except RecursionError:
        _fail(path, "arrays or tables nested too deeply; a spec needs no nesting")
    levels = getattr(P, "NOISE_LEVELS", None)
    for key in data:
        if key not in TOP_LEVEL:
            _fail(path, f"unknown key {cut(key)}; {_suggest(key, TOP_LEVEL)}")
    if "noise" in data and levels is None:
        _fail(
            path,
            "'noise' levels are not available in this version of apf-robot; sweep noise "
            "parameters by their table.key name under [parameters] once they exist",
        )
    for key in ("worlds", "seeds", "trials"):
        if key not in data:
            _fail(path, f"missing the required key '{key}'")

    modes = _list(path, "modes", data.get("modes", ["grid"]))
    for m in modes:
        if m not in MODES:
            _fail(path, f"modes: unknown mode {m!r}; use {' or '.join(MODES)}")
    seeds = _list(path, "seeds", data["seeds"])
    for s in seeds:
        if isinstance(s, bool) or not isinstance(s, int) or not 0 <= s <= MAX_SEED:
            _fail(path, f"seeds: {str(s)[:40]} is not a whole number in [0, 2**63 - 1]")
    simulations = _whole(path, "simulations", data.get("simulations", 1), 1, MAX_COUNT)
    trials = _whole(path, "trials", data["trials"], 1, MAX_COUNT)
    max_steps = _whole(path, "max_steps", data.get("max_steps", P.TRIAL_STEPS), 1, MAX_STEPS)

    loaded = [_world(path, i, w) for i, w in enumerate(_list(path, "worlds", data["worlds"]))]
    worlds = [w for w, _ in loaded]
    names = [w.name for w in worlds]
    for name in names:
        if names.count(name) > 1:
            _fail(path, f"worlds: two worlds are named {cut(name)}; rename one (name = ...)")

    table_of = _mode_tables()
    raw = data.get("parameters", {})
    if not isinstance(raw, dict):
        _fail(path, "'parameters' must be a table, written [parameters]")
    swept: dict[str, list[float]] = {}
    for name, values in raw.items():
        table, _, key = name.partition(".")
        if table not in P.TABLES or key not in P.settings(P.TABLES[table]):
            valid = [f"{t}.{k}" for t, cls in P.TABLES.items() for k in P.settings(cls)]
            _fail(path, f"parameters: unknown parameter {cut(name)}; {_suggest(name, valid)}")
        values = _list(path, f"parameters.{name}", values)
        checked = []
        for v in values:
            try:
                checked.append(P.check(table, key, v))
            except ValueError as exc:
                _fail(path, f"parameters: {exc}")
        unused = [m for m in modes if table not in table_of[m]]
        if unused:
            _fail(
                path,
                f"parameters: '{name}' has no effect in mode {unused[0]!r}; sweep it in "
                f"a spec whose modes are {[m for m in MODES if table in table_of[m]]}",
            )
        swept[name] = checked

    noise_levels: list[Any] = [None]  # names once checked below
    if "noise" in data:
        assert levels is not None  # refused above otherwise
        noise_levels = _list(path, "noise", data["noise"])
        for level in noise_levels:
            if not isinstance(level, str):
                _fail(path, f"noise: {level!r} is not a level's name; use {', '.join(levels)}")
            if level not in levels:
                _fail(path, f"noise: unknown level {level!r}; {_suggest(str(level), levels)}")
            _check_level(path, level, levels[level])

    names_ = list(swept)
    n_combos = math.prod(len(v) for v in swept.values())  # counted before any is built
    total = len(worlds) * len(modes) * n_combos * len(noise_levels) * len(seeds)
    if total > MAX_TASKS:
        _fail(path, f"the sweep has {total:,} tasks, more than {MAX_TASKS:,}; split it")
    combos = list(itertools.product(*swept.values())) if swept else [()]
    task_bytes = 0
    for world, parsed in loaded:
        try:
            check_world(parsed, simulations, trials, where=f"{path}: worlds: {world.source}")
        except InputError as exc:
            raise SpecError(str(exc)) from None
        task_bytes = max(task_bytes, world_bytes(parsed, simulations, trials))
    tasks = []
    for world, parsed in loaded:
        _check_combinations(path, parsed, names_, combos)
        for mode, combo, level, seed in itertools.product(modes, combos, noise_levels, seeds):
            if mode == "grid" and level != noise_levels[0]:
                continue  # noise is the robot's: a grid task runs once, with no level
            level = None if mode == "grid" else level
            params = tuple(zip(names_, combo, strict=True))
            tasks.append(Task(world, mode, params, seed, simulations, trials, max_steps, level))
    return Spec(str(path), tuple(tasks), tuple(names_), "noise" in data, task_bytes)


def _check_level(path, name: str, values: Any) -> None:
    """A noise level is applied as values of the ``[noise]`` table; refuse one that is not."""
    if "noise" not in P.TABLES or not dataclasses.is_dataclass(values):
        _fail(path, f"noise: level {name!r} is not a set of [noise] values; cannot sweep it")
    for key, value in dataclasses.asdict(values).items():
        try:
            P.check("noise", key, value)
        except ValueError as exc:
            _fail(path, f"noise: level {name!r}: {exc}")


def _world(path, i: int, spec: Any) -> tuple[WorldSource, World]:
    if not isinstance(spec, str) or not spec:
        _fail(path, f"worlds[{i}] must be a bundled world's name or a path, got {spec!r}")
    candidate = Path(path).parent / spec if not Path(spec).is_absolute() else Path(spec)
    if os.path.lexists(candidate):
        where = candidate
    elif os.path.lexists(spec):
        where = Path(spec)
    elif spec in bundled_worlds():
        where = bundled_worlds()[spec]
    else:
        hint = suggest(spec, bundled_worlds(), "give a path (relative to the spec) or a name")
        _fail(path, f"worlds[{i}]: {spec!r} is no file and no bundled world; {hint}")
    try:
        text = read_regular(where, MAX_WORLD_BYTES, "world file (.toml)")
        world = parse_world(text, source=str(where), default_name=where.stem)
    except (SpecError, WorldError, BudgetError) as exc:  # a world too large is refused here
        _fail(path, f"worlds[{i}]: {exc}")
    occ = world.occupancy
    if occ is None:
        return WorldSource(world.name, str(where), text), world
    return WorldSource(world.name, str(where), text, occ.digest, occ.files), world


def _check_combinations(path, base: World, names: list[str], combos) -> None:
    """Every parameter combination must make a valid world (the robot must fit its cells)."""
    for combo in combos:
        by_table: dict[str, dict[str, float]] = {}
        for name, value in zip(names, combo, strict=True):
            table, _, key = name.partition(".")
            by_table.setdefault(table, {})[key] = value
        try:
            base.with_params(**by_table)
        except WorldError as exc:
            _fail(path, f"parameters: with {dict(zip(names, combo, strict=True))}: {exc}")
