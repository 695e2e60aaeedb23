"""Runs from Python: the functions the command line is a thin layer over.

[`run_grid`][apf_robot.runs.run_grid] learns on the tabular model,
[`run_robot`][apf_robot.runs.run_robot] on (or with) the simulated robot,
[`compare`][apf_robot.runs.compare] does both with one seed. Each returns a run object whose
``to_dict()`` is exactly the document the CLI writes with ``--out``. Parameters come from the world
file unless overridden by keyword, by their key name in the world file's tables (``fill_speed=3.0``,
``rho0=2.0``, ``cell_size=0.4``, ...; see [`apf_robot.params`][apf_robot.params])."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from apf_robot import engine as E
from apf_robot import params as P
from apf_robot.budget import check_world
from apf_robot.errors import ArgumentError
from apf_robot.files.fields import read_field, world_identity
from apf_robot.files.results import header
from apf_robot.grid.belief import believed_field, border, is_unknown, unknown_run
from apf_robot.grid.runner import BatchResult, run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World, load_world
from apf_robot.messages import cut, cut_path
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.potentials import Potentials
from apf_robot.method.space import StateSpace
from apf_robot.observer import Observer
from apf_robot.outcomes import REACHED, converged_trial
from apf_robot.overrides import GRID_TABLES, ROBOT_TABLES, model_params, with_overrides
from apf_robot.robot.trial import ContinuousTrial, robot_counts

if TYPE_CHECKING:  # imported lazily at run time (pymunk)
    from apf_robot.compare_worlds import TeamComparison
    from apf_robot.robot.loop import ContinuousRun


def robot_parameters(world: World) -> dict[str, Any]:
    """The robot's tables as a document records them; ``lidar`` only when the world has one
    (a document of a robot without a lidar is the same as before lidars existed)."""
    return {t: dict(world.params[t]) for t in ROBOT_TABLES if t != "lidar" or world.has_lidar}


def world_field(world: World, model: TabularModel) -> np.ndarray:
    """The untouched potential of a world, with its own ``[field]`` parameters; in a world
    the agent does not know (``[knowledge] map = "unknown"``), the believed one: the full
    field of the free-space model with the border known (`apf_robot.grid.belief`)."""
    f = world.table("field")
    if is_unknown(world):
        return believed_field(world, border(world.shape))
    return potential(model, f.rho0, f.quadratic_radius)


def prepare(
    world: World, field: np.ndarray | Potentials | None = None
) -> tuple[TabularModel, Any, int | None]:
    """The model, the starting field (the world's own unless one is given) and the BFS
    optimum of a world: built once and handed to runs and recorders. The field is typed
    ``Any``: the world's float64 array, or whatever array or Potentials was given. A world
    too large for the memory budget is refused before its model is built
    (`apf_robot.budget`)."""
    check_world(world)
    model = maze_model(world)
    if field is None:
        field = world_field(world, model)
    return model, field, model.optimal_steps


def knowledge_parameters(world: World) -> dict[str, Any]:
    """The ``[knowledge]`` table as a grid run's document records it: ``map`` always, and
    ``sense_radius`` in an unknown world (the occupancy grid's keys are the robot's)."""
    k = world.table("knowledge")
    if k.map == "unknown":
        return {"map": "unknown", "sense_radius": int(k.sense_radius)}
    return {"map": "known"}


def grid_parameters(
    world: World | None, fp: P.FieldParams, pp: P.PlannerParams, max_steps: int
) -> dict[str, Any]:
    """The parameters a grid run's document records (a world's rewards, not a model's)."""
    out: dict[str, Any] = {
        "rho0": fp.rho0,
        "quadratic_radius": fp.quadratic_radius,
        "fill_speed": pp.fill_speed,
    }
    if world is not None:
        out["rewards"] = dict(world.params["rewards"])
        out["knowledge"] = knowledge_parameters(world)
    out["max_steps"] = max_steps
    return out


def _start_field(
    field: np.ndarray | Potentials | str | Path | None,
    name: str,
    model: TabularModel,
    default: Callable[[], np.ndarray],
    identity: str | None = None,
) -> tuple[np.ndarray | Potentials, str | None]:
    """``(field, file)``: a given array or Potentials, a field file's contents (checked
    against the world's ``identity``), or the default field.

    Raises:
        ArgumentError: a field of the wrong shape or type, or with a NaN; a field file's path
            for a model that is not a grid.
        FieldFileError: a field file that cannot be used.
    """
    if field is None:
        return default(), None
    n = model.n_states
    if isinstance(field, str | Path):
        if model.space is None:
            raise ArgumentError(
                f"field={str(field)!r}: a field file is read against a model's state space, and "
                f"the model {model.name!r} has none (it is not a grid); pass the field as an "
                f"array of shape ({n},)"
            )
        path = field
        field, remembered = read_field(path, name, model.space, identity)
        if remembered is not None:  # a map is memory too: never dropped without a word
            raise ArgumentError(
                f"field={cut_path(path)}: remembers a map learned with "
                "map='unknown' (field format 3); run with map='unknown', or learn the field "
                "on the known map"
            )
    if isinstance(field, Potentials):
        if field.shape != (n,):
            raise ArgumentError(
                f"field: must have shape ({n},) (one value per state), got {field.shape}"
            )
        return field, field.source
    try:
        arr = np.asarray(field, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ArgumentError(
            f"field: must be an array of {n} numbers (shape ({n},)), a Potentials or a field "
            f"file's path, got {type(field).__name__}"
        ) from None
    if arr.shape != (n,):
        raise ArgumentError(f"field: must have shape ({n},) (one value per state), got {arr.shape}")
    bad = np.flatnonzero(np.isnan(arr))
    if bad.size:
        raise ArgumentError(
            f"field: a NaN at state {int(bad[0])} ({bad.size} in all); every potential must be a "
            "number (inf marks an obstacle)"
        )
    return arr, None


def _counts(**values: Any) -> None:
    """Each whole-number argument checked against its range (`apf_robot.params.COUNTS`)
    before any work; None (a default to be chosen) passes."""
    for name, value in values.items():
        if value is not None:
            P.count(name, value)


# ------------------------------------------------------------------------------ the grid


@dataclass(frozen=True, eq=False)
class GridRun:
    """A grid run: ``result`` holds arrays ``(simulations, trials)``; see
    [`to_dict`][apf_robot.runs.GridRun.to_dict].

    Attributes:
        name: the world's (or the model's) name.
        source: the world file's path, or None (a bundled world's name, a bare model).
        seed: the run's seed (every simulation's stream derives from it).
        parameters: what the run's document records: ``rho0`` (cells), ``quadratic_radius``
            (cells), ``fill_speed``, a world's ``rewards``, ``max_steps`` (decisions per trial)
            and ``load_field`` (the field file's path, or None); in a world with
            ``[[movers]]`` also ``mover_step_s`` (`apf_robot.grid.movers.step_seconds`).
        optimal_steps: the breadth-first optimum from the start (decisions), or None when the
            goal cannot be reached.
        result: the batch: ``steps``, ``reached``, ``collisions``, ``raised`` and ``failed``,
            each ``(simulations, trials)``, and the learned fields.
        model: the tabular model the run learned on.
        team: a world with ``[[robots]]``: the team's run
            (`apf_robot.grid.team.TeamTrials`; ``result`` is then the map's own robot's),
            else None.
        phases: in a world that changes (``[[events]]``), its phases
            (`apf_robot.grid.changing.Phase`: the trials run in each version of the world);
            ``()`` otherwise. ``optimal_steps`` is then the last phase's.
    """

    name: str
    source: str | None
    seed: int
    parameters: dict[str, Any]
    optimal_steps: int | None
    result: BatchResult
    model: TabularModel = field(repr=False)
    team: Any = field(default=None, repr=False)  # TeamTrials of a world with [[robots]]
    # a world that changes (``[[events]]``): its phases (apf_robot.grid.changing.Phase)
    phases: tuple[Any, ...] = field(default=(), repr=False)

    @property
    def steps(self) -> np.ndarray:
        return self.result.steps

    @property
    def fields(self) -> np.ndarray:
        """The learned field of each simulation at the end, ``(simulations, n_states)``."""
        return self.result.learned_fields()

    def converged_trial(self, simulation: int = 0) -> int | None:
        """The first trial (1-based) from which every trial takes the optimal steps."""
        r = self.result
        return converged_trial(r.steps[simulation], r.reached[simulation], self.optimal_steps)

    def _trials(self, sim: int) -> list[dict[str, Any]]:
        r = self.result
        return [
            {
                "trial": t + 1,
                "steps": int(r.steps[sim, t]),
                "outcome": outcome,
                "collisions": int(r.collisions[sim, t]),
                "raised": int(r.raised[sim, t]),
                **self._discoveries(sim, t),
                **self._changes(t),
                **self._movers(sim, t),
            }
            for t, outcome in enumerate(r.outcomes(sim))
        ]

    def _changes(self, t: int) -> dict[str, Any]:
        """A trial's record in a world that changes (nothing in one that does not): the
        events applied just before it, and ``goal_unreachable`` on every trial whose world
        leaves the goal unreachable (docs/changing-worlds.md)."""
        if not self.phases:
            return {}
        from apf_robot.grid.changing import phase_of

        ph = phase_of(self.phases, t + 1)
        out: dict[str, Any] = {}
        if ph.first_trial == t + 1 and ph.events:
            out["events"] = [e.index for e in ph.events]
        if ph.optimal_steps is None:
            out["goal_unreachable"] = True
        return out

    def _movers(self, sim: int, t: int) -> dict[str, int]:
        """A trial's ``mover_waits`` and ``mover_contacts`` in a world with ``[[movers]]``
        (nothing without: `apf_robot.grid.movers`)."""
        r = self.result
        if r.mover_waits is None or r.mover_contacts is None:
            return {}
        return {
            "mover_waits": int(r.mover_waits[sim, t]),
            "mover_contacts": int(r.mover_contacts[sim, t]),
        }

    def _discoveries(self, sim: int, t: int) -> dict[str, int]:
        """A trial's discoveries in an unknown world (nothing in a known one): the cells
        that became known and the obstacle cells among them."""
        r = self.result
        if r.discovered is None or r.obstacles_found is None:
            return {}
        return {
            "discovered": int(r.discovered[sim, t]),
            "obstacles_discovered": int(r.obstacles_found[sim, t]),
        }

    def to_dict(self) -> dict[str, Any]:
        """The ``run --mode grid --out`` document. With one simulation: ``trials`` and
        ``converged_trial``; with several: ``simulations``, a list of those per simulation."""
        doc = header(self.name, self.source, "grid", self.seed, self.parameters)
        doc["optimal_steps"] = self.optimal_steps
        sims = self.result.steps.shape[0]
        if sims == 1:
            doc["trials"] = self._trials(0)
            doc["converged_trial"] = self.converged_trial(0)
        else:
            doc["simulations"] = [
                {
                    "simulation": i + 1,
                    "trials": self._trials(i),
                    "converged_trial": self.converged_trial(i),
                }
                for i in range(sims)
            ]
        doc["decisions"] = self.result.decisions
        if self.team is not None:  # a world with [[robots]]: every robot, and the team
            doc.update(self.team.to_dict())
        if self.phases:
            from apf_robot.grid.changing import events_summary

            doc["events"] = events_summary(self.phases)
        return doc


def refuse_for_mode(world: World, mode: str) -> None:
    """Refuse, in one line and before any work, what a run of ``mode`` (``"grid"`` or
    ``"continuous"``) does not model yet: on the grid, movers on an unknown or occupancy map
    or with events (`apf_robot.grid.movers.check_grid_movers`) and what a grid team does not
    model (`apf_robot.grid.team.refuse_grid_team`); on the robot, what a team does not model
    (`apf_robot.robot.team.refuse_robot_team`) and the events a robot run does not apply
    (`apf_robot.robot.changing.check_robot_events`). The runs call it, and ``run`` before it
    opens an output.

    Raises:
        WorldError: the world holds what ``mode`` does not model.
    """
    if mode == "grid":
        from apf_robot.grid.movers import check_grid_movers

        check_grid_movers(world)
        if world.robots:
            from apf_robot.grid.team import refuse_grid_team

            refuse_grid_team(world)
        return
    if world.robots:  # what a robot team does not model yet (robot/team_run.py)
        from apf_robot.robot.team import refuse_robot_team

        refuse_robot_team(world)
    if world.events:
        from apf_robot.robot.changing import check_robot_events

        check_robot_events(world)


def refuse_for_compare(world: World, noise: Any = None) -> None:
    """Refuse, in one line and before any work, what ``compare`` cannot put side by side:
    an ``at_time_s`` event (`apf_robot.command_worlds.refuse_timed`), and what the grid
    run or the robot run (under ``noise``) of ``world`` refuses (`refuse_for_mode`);
    docs/changing-worlds.md#which-commands-take-which-worlds.

    Raises:
        WorldError: one line naming the file and why.
    """
    from apf_robot.command_worlds import refuse_timed

    refuse_timed(world, "compare")
    refuse_for_mode(world, "grid")
    refuse_for_mode(with_noise(world, noise)[0], "continuous")


@E.takes_engine
def run_grid(
    world_or_model: World | TabularModel | str | Path,
    *,
    trials: int,
    simulations: int = 1,
    seed: int = 0,
    max_steps: int = P.TRIAL_STEPS,
    field: np.ndarray | Potentials | str | Path | None = None,
    record_paths: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    model: TabularModel | None = None,
    engine: E.Engine = "auto",
    known: np.ndarray | None = None,
    team_partial: list[Any] | None = None,
    **overrides: Any,
) -> GridRun:
    """Learn on the grid: ``simulations`` independent simulations of ``trials`` trials.

    Every simulation starts from the same field and learns its own raised potentials from
    trial to trial; its draws come from its own stream of ``seed``, so a simulation's result
    does not depend on how many run beside it.

    Args:
        world_or_model: a [`World`][apf_robot.maze.world.World], a bundled world's name or a
            world file's path, or any [`TabularModel`][apf_robot.method.model.TabularModel]
            (from [`from_gymnasium`][apf_robot.gym.adapter.from_gymnasium], say).
        trials: trials per simulation (each from the start to a terminal state, a failure
            state or ``max_steps``).
        simulations: independent simulations, each with its own stream of ``seed``.
        seed: the run's seed.
        max_steps: the step limit of one trial (decisions).
        field: the starting potential ``(n_states,)``, float64 or `Potentials`, or a field
            file's path (read against the world's cells); by default the model's own (eqs.
            5-7).
        record_paths: keep every trial's state sequence (``result.recorded_paths()``); in a
            world with ``[[robots]]``, every robot's positions (``team.positions``).
        progress: called with the number of trials just finished (for a progress bar).
        observer: told of each decision (a `Recorder`, say); one simulation only.
        model: the world's [`maze_model`][apf_robot.maze.model.maze_model], when the caller
            has built it already (it must be of this world, overrides included).
        engine: the kernels' copy, ``"auto"``, ``"python"`` or ``"numba"``
            ([`apf_robot.engine`][apf_robot.engine]).
        known: in a world the agent does not know (``map="unknown"``), the cells it knows
            at the start, ``(rows, cols)`` bool (a field file's memory,
            `apf_robot.files.fields.load_known`); by default what ``field``'s file remembers,
            else the map's border (docs/unknown-worlds.md).
        team_partial: in a world with ``[[robots]]``, a list the team's trials
            (`apf_robot.grid.team.TeamTrials`) are appended to before the first trial: what
            finished when the run fails partway (the CLI records it); unused otherwise.
        **overrides: parameters by key name: ``rho0`` (cells), ``quadratic_radius`` (cells),
            ``fill_speed``, and for a world also ``goal`` and ``obstacle`` (rewards) and
            ``map`` (``"known"`` or ``"unknown"``) and ``sense_radius`` (cells).

    Returns:
        The [`GridRun`][apf_robot.runs.GridRun]; its ``to_dict()`` is ``run --mode grid
        --out``'s document.

    Raises:
        InputError: a bad argument, before any work: a bad world file
            ([`WorldError`][apf_robot.errors.WorldError]), a field file that is not this
            world's ([`FieldFileError`][apf_robot.errors.FieldFileError]), a run larger than
            the memory budget ([`BudgetError`][apf_robot.errors.BudgetError]), a bad
            ``engine`` or the old ``single=``/``jit=``.
        ParameterError: an override that is no parameter of the allowed tables (with the
            nearest key name; also a ``TypeError``).
        ArgumentError: a count or seed out of range, a ``field`` array of another shape than
            ``(n_states,)`` or with a NaN, a field file for a model with no state space.
        PotentialFault: a NaN met in a potential during the run (naming the simulation, trial
            and state).
    """
    _counts(trials=trials, simulations=simulations, seed=seed, max_steps=max_steps)
    if observer is not None and simulations != 1:
        raise ArgumentError(
            f"observer: follows one simulation, and simulations={simulations}; run simulations=1"
        )
    if isinstance(world_or_model, TabularModel):
        world, model = None, world_or_model
        given = world_or_model  # the closure's model, never None
        fp, pp = model_params(overrides)
        name, source = model.name, None

        def default() -> np.ndarray:
            return potential(given, fp.rho0, fp.quadratic_radius)
    else:
        world = world_or_model if isinstance(world_or_model, World) else load_world(world_or_model)
        world = with_overrides(world, overrides, GRID_TABLES)
        refuse_for_mode(world, "grid")
        fp, pp = world.table("field"), world.table("planner")
        if model is None:
            check_world(world, simulations, trials)
            model = maze_model(world)
        name, source = world.name, world.source
        built, of = model, world  # the closure's, never None

        def default() -> np.ndarray:
            return world_field(of, built)

    identity = world_identity(world.cells) if world is not None else None
    unknown = None
    if known is not None and (world is None or not is_unknown(world)):
        raise ArgumentError(
            "known: is the memory of a world the agent does not know; give map='unknown' "
            "with a world, or leave known out"
        )
    if world is not None and is_unknown(world):
        if isinstance(field, str | Path):  # read once, with the map learned with the field
            field, remembered = read_field(field, name, model.grid_space, identity)
            known = remembered if known is None else known
        unknown = unknown_run(world, model, known)
        memory = unknown.known  # the closure's, never None

        def default() -> np.ndarray:
            return believed_field(of, memory)

    if world is not None and world.robots:  # a team (docs/teams.md)
        from apf_robot.grid.team import team_run

        refused = {"field": field is not None, "observer": observer is not None}
        result, team = team_run(
            world, model, trials=trials, simulations=simulations, seed=seed,
            max_steps=max_steps, given=refused, progress=progress, record=record_paths,
            partial=team_partial,
        )  # fmt: skip
        parameters = grid_parameters(world, fp, pp, max_steps)
        parameters["load_field"] = None
        return GridRun(
            name, source, seed, parameters, model.optimal_steps, result, model, team=team
        )
    start, field_file = _start_field(field, name, model, default, identity)
    parameters = grid_parameters(world, fp, pp, max_steps)
    parameters["load_field"] = field_file
    # any event, so that the document lists those a grid run does not apply (at_time_s)
    if world is not None and world.events:
        from apf_robot.grid.changing import run_changing

        result, plan = run_changing(
            world, model, start, simulations=simulations, trials=trials, max_steps=max_steps,
            seed=seed, fill_speed=pp.fill_speed, unknown=unknown is not None,
            known=None if unknown is None else unknown.known, record_paths=record_paths,
            progress=progress, observer=observer, engine=engine,
        )  # fmt: skip
        optimum = plan[-1].optimal_steps
        return GridRun(name, source, seed, parameters, optimum, result, model, phases=tuple(plan))
    if world is not None and world.movers:  # discs moving over the cells (grid/movers.py)
        from apf_robot.grid.movers import run_movers, step_seconds

        if observer is not None:
            raise ArgumentError("observer: a grid run with [[movers]] is not recorded yet")
        parameters["mover_step_s"] = step_seconds(world)
        result = run_movers(
            world, model, start, simulations=simulations, trials=trials, max_steps=max_steps,
            seed=seed, fill_speed=pp.fill_speed, record_paths=record_paths, progress=progress,
            engine=engine,
        )  # fmt: skip
        return GridRun(name, source, seed, parameters, model.optimal_steps, result, model)
    result = run_waterflow(
        model,
        start,
        simulations=simulations,
        trials=trials,
        max_steps=max_steps,
        seed=seed,
        fill_speed=pp.fill_speed,
        record_paths=record_paths,
        progress=progress,
        observer=observer,
        engine=engine,
        unknown=unknown,
    )
    return GridRun(name, source, seed, parameters, model.optimal_steps, result, model)


# ----------------------------------------------------------------------------- the robot


@dataclass(frozen=True, eq=False)
class RobotRun:
    """A run on the simulated robot.

    Attributes:
        world: the world as run, overrides and noise level applied.
        seed: the run's seed.
        parameters: what the run's document records: the grid's (``rho0``, ``fill_speed``, ...,
            see [`GridRun`][apf_robot.runs.GridRun]), each robot table (``continuous``,
            ``robot``, ``controller``, ``recovery``, ``estimator``, ``noise``, and ``lidar``
            when the robot has one: lengths in metres, times in seconds, angles in radians),
            ``noise_level`` (its name or None)
            and ``load_field``.
        optimal_steps: the breadth-first optimum from the start (decisions), or None.
        run: the `apf_robot.robot.loop.ContinuousRun`: ``trials`` (one record each), the
            learned ``potentials``, ``wall_time_s`` and ``real_time_factor``.
    """

    world: World
    seed: int
    parameters: dict[str, Any]
    optimal_steps: int | None
    run: ContinuousRun

    @property
    def trials(self) -> list[ContinuousTrial]:
        return self.run.trials

    @property
    def field(self) -> np.ndarray:
        """The learned field at the end as float64, ``(n_states,)``;
        [`RangeError`][apf_robot.errors.RangeError] if it has grown beyond float64
        ([`potentials`][apf_robot.runs.RobotRun.potentials] holds it whatever its size)."""
        return self.run.field

    @property
    def potentials(self) -> Potentials:
        """The learned field at the end, ``(n_states,)``, overflow-free."""
        return self.run.potentials

    def converged_trial(self) -> int | None:
        steps = np.array([t.steps for t in self.run.trials])
        reached = np.array([t.outcome == REACHED for t in self.run.trials])
        return converged_trial(steps, reached, self.optimal_steps)

    def to_dict(self) -> dict[str, Any]:
        """The ``run --mode continuous --out`` document."""
        doc = header(self.world.name, self.world.source, "continuous", self.seed, self.parameters)
        doc["optimal_steps"] = self.optimal_steps
        doc["trials"] = [trial_dict(i, t) for i, t in enumerate(self.run.trials)]
        doc["converged_trial"] = self.converged_trial()
        doc["decisions"] = int(sum(t.steps for t in self.run.trials))
        doc["wall_time_s"] = round(self.run.wall_time_s, 4)
        doc["real_time_factor"] = round(self.run.real_time_factor, 1)
        if self.world.events:  # a world that changes between trials
            from apf_robot.grid.changing import events_summary, phases

            doc["events"] = events_summary(phases(self.world, len(self.run.trials)))
            for e in doc["events"]:  # at_time_s: applied within the trials (robot.changing)
                if "at_time_s" in e:
                    done = [
                        w for t in self.run.trials for i, _, w in t.time_events if i == e["event"]
                    ]
                    e["applied_in_trials"] = len(done)
                    e["waited_in_trials"] = sum(w > 0 for w in done)
        return doc


def trial_dict(i: int, t: ContinuousTrial) -> dict[str, Any]:
    """Robot trial ``i`` (0-based) as it appears in result documents."""
    return {"trial": i + 1, **t.to_dict()}


def with_noise(
    world: World, noise: Any, keys: dict[str, float] | None = None
) -> tuple[World, str | None]:
    """``world`` with its ``[noise]`` table set, and the level's name: the one way a noise
    level is applied (``run``, ``compare``, ``study`` and sweep tasks).

    ``noise``: None (keep the world's own table), a level name from
    `apf_robot.params.NOISE_LEVELS` (``"none"``, ``"low"``, ``"medium"``, ``"high"``) or
    a scaled one (``"high*4"``, [`apf_robot.params.noise_level`][apf_robot.params.noise_level]), a
    [`NoiseParams`][apf_robot.params.NoiseParams], or a dict of ``[noise]`` keys (the others 0). A
    level *replaces* the whole table; then ``keys`` (single ``[noise]`` keys, as a sweep
    gives them) override single values.
    """
    if noise is None:
        values, level = dict(world.params["noise"]), None
    elif isinstance(noise, str):
        try:
            values, level = dataclasses.asdict(P.noise_level(noise)), noise
        except ValueError as exc:  # the command line's --noise says the same
            raise ArgumentError(f"noise={noise[:30]!r}: {exc}") from None
    elif isinstance(noise, P.NoiseParams):
        values, level = dataclasses.asdict(noise), None
    elif isinstance(noise, Mapping):
        values, level = {**P.defaults("noise"), **dict(noise)}, None
    else:
        raise ArgumentError(
            f"noise={cut(noise, 40)}: must be None, a level name (none, low, medium, high, "
            f"high*4), NoiseParams or a dict of [noise] keys, not {type(noise).__name__}"
        )
    if noise is None and not keys:
        return world, None
    return world.with_params(noise={**values, **(keys or {})}), level


@E.takes_engine
def run_robot(
    world: World | str | Path,
    *,
    trials: int,
    seed: int = 0,
    field: np.ndarray | Potentials | str | Path | None = None,
    noise: Any = None,
    max_steps: int = P.TRIAL_STEPS,
    simulation: int = 0,
    noise_seed: int | None = None,
    model: TabularModel | None = None,
    record_poses: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    engine: E.Engine = "auto",
    known: np.ndarray | None = None,
    team_partial: list[Any] | None = None,
    **overrides: Any,
) -> RobotRun:
    """Drive (and learn on) the simulated robot: ``trials`` trials of one simulation.

    The robot plans on overflow-free potentials, as the grid does. Simulation ``simulation``
    of run ``seed`` makes the grid's decisions for the same seed wherever the robot lands
    where it was sent. On a map it does not know (``[knowledge] map = "unknown"``) it plans on
    the believed field and discovers the walls with its lidar's occupancy map, or without a
    lidar by sensing as the grid does (`apf_robot.robot.loop.run_continuous`).

    Args:
        world: a [`World`][apf_robot.maze.world.World], a bundled world's name or a world
            file's path.
        trials: trials of the one simulation.
        seed: the run's seed (the planner's draws).
        field: the starting potential ``(n_states,)``, float64 or `Potentials` of any size (a
            grid-learned one, say: ``run_grid(...).result.learned()[0]``), or a field file's
            path; by default the world's own.
        noise: a level name (``"low"``, ``"medium"``, ``"high*4"``, ...), a
            [`NoiseParams`][apf_robot.params.NoiseParams] or a dict of ``[noise]`` keys; by
            default the world's ``[noise]`` table (none).
        max_steps: the step limit of one trial (decisions, one per cell change).
        simulation: which simulation's stream of ``seed`` the robot draws from.
        noise_seed: seeds the noise alone (default ``seed``).
        model: the world's [`maze_model`][apf_robot.maze.model.maze_model], when the caller
            has built it already (overrides included).
        record_poses: keep every trial's poses (metres, radians).
        progress: called with the number of trials just finished.
        observer: told of each decision and control step (a `Recorder`, say).
        engine: the copy of the robot's kernels (the lidar's ray march, the particle
            filter's), ``"auto"``, ``"python"`` or ``"numba"``
            ([`apf_robot.engine`][apf_robot.engine]).
        known: on an unknown map, the cells known at the start, ``(rows, cols)`` bool (a
            field file's memory); by default the map's border.
        team_partial: in a world with ``[[robots]]``, a list the team's trials
            (`apf_robot.robot.team.TeamRobotTrials`) are appended to before the first
            trial: what finished when the run fails partway (the CLI records it); unused
            otherwise.
        **overrides: any key of the ``[field]``, ``[planner]``, ``[continuous]``,
            ``[robot]``, ``[controller]``, ``[recovery]``, ``[estimator]`` or ``[lidar]``
            tables (``kind="constant_gain"``, ``cell_size=0.4`` in metres, ``beams=180``;
            any ``[lidar]`` key gives the robot a lidar).

    Returns:
        The [`RobotRun`][apf_robot.runs.RobotRun]; its ``to_dict()`` is ``run --mode
        continuous --out``'s document. A world with ``[[robots]]`` gives a
        `apf_robot.robot.team_run.TeamRobotRun` instead (docs/teams.md): its ``to_dict()``
        adds ``robots`` and ``team``; ``record_poses`` keeps every robot's poses.

    Raises:
        InputError: a bad argument, before any work: a bad world file or noise level
            ([`WorldError`][apf_robot.errors.WorldError]), a field file that is not this
            world's ([`FieldFileError`][apf_robot.errors.FieldFileError]), a world larger than
            the memory budget ([`BudgetError`][apf_robot.errors.BudgetError]), a bad
            ``engine`` (or ``"numba"`` where numba cannot run).
        ParameterError: an override that is no parameter of the allowed tables (also a
            ``TypeError``).
        ArgumentError: a count or seed out of range, a ``field`` array of another shape than
            ``(n_states,)`` or with a NaN.
        PotentialFault: a NaN met in a potential during the run.
    """
    from apf_robot.robot.loop import run_continuous

    _counts(trials=trials, seed=seed, max_steps=max_steps, simulation=simulation)
    if noise_seed is not None:
        P.count("seed", noise_seed, "noise_seed")
    if engine != "auto":  # "numba" where it cannot run is refused before any work
        E.start(engine, "run_robot")
    world = world if isinstance(world, World) else load_world(world)
    world = with_overrides(world, overrides, GRID_TABLES + ROBOT_TABLES)
    refuse_for_mode(world, "continuous")
    if known is not None and not is_unknown(world):
        raise ArgumentError(
            "known: is the memory of a world the agent does not know; give map='unknown' "
            "(or leave known out)"
        )
    world, level = with_noise(world, noise)
    if model is None:
        check_world(world)
        model = maze_model(world)
    if world.robots:  # a team (docs/teams.md)
        from apf_robot.robot.team_run import run_robot_team

        parameters = grid_parameters(world, world.table("field"), world.table("planner"), max_steps)
        parameters.update(robot_parameters(world))
        parameters["noise_level"] = level
        parameters["load_field"] = None
        given = {"field": field is not None, "observer": observer is not None,
                 "known": known is not None, "simulation": simulation != 0,
                 "noise_seed": noise_seed is not None}  # fmt: skip
        with E.using(engine, "run_robot"):  # the lidars' ray march
            return run_robot_team(  # type: ignore[return-value]
                world, trials=trials, seed=seed, max_steps=max_steps, parameters=parameters,
                optimal_steps=model.optimal_steps, given=given, record_poses=record_poses,
                progress=progress, partial=team_partial,
            )  # fmt: skip
    if is_unknown(world) and isinstance(field, str | Path):  # read once, with its map
        field, remembered = read_field(
            field, world.name, model.grid_space, world_identity(world.cells)
        )
        known = remembered if known is None else known
    start, field_file = _start_field(
        field,
        world.name,
        model,
        lambda: world_field(world, model) if known is None else believed_field(world, known),
        world_identity(world.cells),
    )
    with E.using(engine, "run_robot"):
        run = run_continuous(
            world,
            start,
            trials=trials,
            max_steps=max_steps,
            seed=seed,
            simulation=simulation,
            noise_seed=noise_seed,
            model=model,
            known=known,
            record_poses=record_poses,
            progress=progress,
            observer=observer,
        )
    parameters = grid_parameters(world, world.table("field"), world.table("planner"), max_steps)
    parameters.update(robot_parameters(world))
    if is_unknown(world) and world.has_lidar:  # the occupancy map's keys too
        parameters["knowledge"] = dict(world.params["knowledge"])
    parameters["noise_level"] = level
    parameters["load_field"] = field_file
    optimum = model.optimal_steps
    if world.events:  # the optimum of the world after the last event the run reached
        from apf_robot.grid.changing import phases

        optimum = phases(world, trials, model)[-1].optimal_steps
    return RobotRun(world, seed, parameters, optimum, run)


def decision_agreement(
    paths: list[np.ndarray], trials: list[ContinuousTrial], space: StateSpace
) -> dict[str, Any]:
    """How many planner decisions of robot ``trials`` equal the grid's (``paths``, one state
    sequence per trial, start included), trial by trial, and where they first part."""
    same = total = 0
    first = None
    for t, trial in enumerate(trials):
        path = paths[t]
        g = list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
        c = trial.decisions
        total += max(len(g), len(c))
        for k, (gd, cd) in enumerate(zip(g, c, strict=False)):
            if gd == cd:
                same += 1
            elif first is None:
                r, col, key = space.cell(cd[0])
                first = {
                    "trial": t + 1,
                    "step": k + 1,
                    "robot_state": [int(r), int(col), int(key)],
                    "reason": "the robot was not where the grid agent was (a deviation)"
                    if gd[0] != cd[0]
                    else "same state, different choice (the fields or draws had parted)",
                }
    return {
        "decisions_compared": total,
        "same": same,
        "fraction": same / total if total else 1.0,
        "first_divergence": first,
    }


# -------------------------------------------------------------------------- comparisons


@dataclass(frozen=True, eq=False)
class Comparison:
    """The same seed on the grid and on the robot, and the grid-learned field on the robot.

    Attributes:
        world: the world as run.
        seed: the seed of all three runs.
        grid: the grid run, ``learning_trials`` trials of one simulation, paths recorded.
        robot: the robot's learning run on the same starting field, same trials and seed.
        transfer: one robot trial on the grid's learned field.
        learning_trials: the number of trials of ``grid`` and ``robot``.
    """

    world: World
    seed: int
    grid: GridRun
    robot: RobotRun
    transfer: RobotRun
    learning_trials: int

    def agreement(self) -> dict[str, Any]:
        """How many planner decisions agree, trial by trial, and where they first part. In a
        world with ``[[movers]]`` the grid's waits (a move not taken: the agent stays, a
        decision the robot, which waits in its physics, does not make) are left out of its
        paths, so that the moves line up."""
        paths = self.grid.result.recorded_paths()[0]
        if self.grid.result.mover_waits is not None:
            from apf_robot.compare_worlds import without_waits

            paths = [without_waits(p) for p in paths]
        return decision_agreement(paths, self.robot.trials, self.grid.model.grid_space)

    def to_dict(self) -> dict[str, Any]:
        """The ``compare --out`` document. Under noise (``noise_level`` set) it adds
        ``noise``: the level, its parameters and the robot's summed counts."""
        t = self.transfer.trials[0]
        transfer = {
            "learned_on": "grid",
            "learning_trials": self.learning_trials,
            "optimal_steps": self.grid.optimal_steps,
            **t.to_dict(),
        }
        from apf_robot.compare_worlds import side_by_side

        params, grid_doc, robot_doc = side_by_side(self.grid, self.robot)
        doc = {
            **header(self.world.name, self.world.source, "compare", self.seed, params),
            "grid": grid_doc,
            "continuous": robot_doc,
            "transfer": transfer,
            "agreement": self.agreement(),
        }
        level = self.robot.parameters["noise_level"]
        if level is not None:
            doc["noise"] = {
                "level": level,
                "parameters": self.robot.parameters["noise"],
                "learning": robot_counts(self.robot.trials),
                "transfer": robot_counts(self.transfer.trials),
            }
        return doc


@E.takes_engine
def compare(
    world: World | str | Path,
    *,
    trials: int,
    seed: int = 0,
    max_steps: int = P.TRIAL_STEPS,
    noise: Any = None,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
    model: TabularModel | None = None,
    field: np.ndarray | Potentials | None = None,
    engine: E.Engine = "auto",
) -> Comparison | TeamComparison:
    """``trials`` trials on the grid and on the robot with one seed, then the grid-learned
    field driven once by the robot (both under ``noise``). On a map the agent does not know
    (``[knowledge] map = "unknown"``) both learning runs start from the free-space belief,
    and the transfer drives the grid's field with the map the grid learned. In a world with
    ``at_trial`` events both runs apply them and the transfer drives the version of the
    world after the last event the run reached; with ``[[movers]]`` both runs meet them (the
    grid's waits left out of the decisions compared); with ``[[robots]]`` the grid team and
    the robot team run instead (`apf_robot.compare_worlds.TeamComparison` is returned).
    What the two runs cannot put side by side is refused in one line
    (`refuse_for_compare`).

    Args:
        world: a [`World`][apf_robot.maze.world.World], a bundled world's name or a world
            file's path.
        trials: learning trials of the grid run and of the robot run.
        seed: the seed of all three runs.
        max_steps: the step limit of one trial (decisions).
        noise: the robot's noise, as [`run_robot`][apf_robot.runs.run_robot] takes it.
        progress: called with the number of trials just finished (both learning runs).
        observer: follows the robot's learning run.
        model: the world's model, when the caller has built it
            (see [`prepare`][apf_robot.runs.prepare]).
        field: the starting field ``(n_states,)``, when the caller has built it; by default
            the world's own.
        engine: the kernels' copy of all three runs (the grid's learners, the robot's
            lidar and particle filter), ``"auto"``, ``"python"`` or ``"numba"``
            ([`apf_robot.engine`][apf_robot.engine]).

    Returns:
        The [`Comparison`][apf_robot.runs.Comparison] (on a world with ``[[robots]]``, a
        `apf_robot.compare_worlds.TeamComparison`); its ``to_dict()`` is ``compare
        --out``'s document.

    Raises:
        InputError: a bad world, count, seed, noise level or ``engine``, before any work.
        PotentialFault: a NaN met in a potential during a run.
    """
    _counts(trials=trials, seed=seed, max_steps=max_steps)
    world = world if isinstance(world, World) else load_world(world)
    with_noise(world, noise)  # a bad level is refused before the grid runs
    refuse_for_compare(world, noise)  # what the two runs cannot put side by side (one line)
    if world.robots:  # the grid team against the robot team (compare_worlds.py)
        from apf_robot.compare_worlds import compare_team, refuse_team_arguments

        refuse_team_arguments(  # each team's model is its own run's: a given one is not used
            {"observer": observer is not None, "field": field is not None,
             "model": model is not None}
        )  # fmt: skip
        team_grid = run_grid(world, trials=trials, seed=seed, max_steps=max_steps,
                             progress=progress)  # fmt: skip
        team_robot = run_robot(world, trials=trials, seed=seed, max_steps=max_steps,
                               noise=noise, progress=progress, engine=engine)  # fmt: skip
        return compare_team(
            world, team_grid, team_robot, trials=trials, seed=seed, max_steps=max_steps,
            engine=engine,
        )  # fmt: skip
    if world.table("estimator").kind == "particle":  # so is a likelihood field too large
        from apf_robot.budget import check_likelihood_field
        from apf_robot.robot.particle import field_shape

        size = world.size_m(world.param("continuous", "cell_size"))
        check_likelihood_field(str(world.source or world.name), *field_shape(size))
    model = model or maze_model(world)
    start = world_field(world, model) if field is None else field
    grid = run_grid(
        world,
        model=model,
        trials=trials,
        seed=seed,
        max_steps=max_steps,
        field=start,
        record_paths=True,
        progress=progress,
        engine=engine,
    )
    robot = run_robot(
        world,
        trials=trials,
        seed=seed,
        max_steps=max_steps,
        field=start,
        noise=noise,
        model=model,
        progress=progress,
        observer=observer,
        engine=engine,
    )
    # on a map the agent did not know, the field travels with the map it learned with it
    learned_map = grid.result.known[0] if grid.result.known is not None else None
    # in a world that changed, the field is driven in the version it was learned in last
    last = grid.phases[-1].world if grid.phases else world
    transfer = run_robot(
        last,
        trials=1,
        seed=seed,
        max_steps=max_steps,
        field=grid.result.learned()[0],
        noise=noise,
        model=model if last is world else None,
        engine=engine,
        **({"known": learned_map} if learned_map is not None else {}),
    )
    return Comparison(world, seed, grid, robot, transfer, trials)
