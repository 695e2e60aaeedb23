"""Continuous execution: the water-flow planner driving the simulated robot.

The loop is closed. The discretizer reports the robot's state; the planner, unchanged,
chooses the next state; that cell's centre becomes the controller's waypoint. When the
discretizer reports a new cell, the planner decides again *from the reported state*, even
if the robot ended up somewhere other than where it was sent (counted as a ``deviation``).
A trial's ``steps`` counts planner decisions, as on the grid.

The planner of simulation ``i`` draws its tie-breaking numbers from the same stream as the
grid runner's simulation ``i`` ([`apf_robot.method.seeding`][apf_robot.method.seeding]), one per
decision. So a continuous run makes exactly the grid run's decisions for the same seed whenever the
robot lands where it was sent.

The robot may be imperfect (`apf_robot.robot.noise`): its wheels do not turn as
commanded, it sees its pose only through noisy measurements (`apf_robot.robot.estimate`
makes the estimate that the controller and the discretizer use), and people push it. The
planner still decides from the reported state. Per trial the loop counts (see
`ContinuousTrial`) ``deviations``, ``misreports`` (a reported
cell change at which the robot's true centre lies in another cell), ``pushes``,
``recoveries`` (`apf_robot.robot.recovery`) and ``localization_failures``.

**Localisation failures.** When the estimate leaves the free space (off the map, inside a
wall or a closed door), the loop never turns it into a state: it counts a failure (once per
excursion), puts the estimate's position back at the nearest point of the reported cell
(widening the EKF's covariance), and keeps the reported cell. **Uncertainty.** With the EKF
a cell change (and so the key and the goal) is reported only while the estimate's position
standard deviation is at most ``[estimator] confidence_m``.

Every trial is bounded by a limit on planner steps, a limit on simulated time, and the
recovery budget (``stuck`` when the trial's stalled time reaches ``[recovery] budget_s``).
Outcomes: ``reached``, ``step_limit``, ``time_limit``, ``stuck``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from apf_robot import params as P
from apf_robot.errors import InputError, PotentialFault
from apf_robot.grid.belief import Belief, believe
from apf_robot.maze.events import time_events, trial_events
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import OK, WaterFlowPlanner, stop_cause
from apf_robot.method.potentials import Potentials, start_potentials, value
from apf_robot.observer import Observer
from apf_robot.outcomes import REACHED, STEP_LIMIT, STUCK, TIME_LIMIT
from apf_robot.params import (
    ContinuousParams,
    ControllerParams,
    EstimatorParams,
    LidarParams,
    NoiseParams,
    RecoveryParams,
    RobotParams,
)
from apf_robot.robot.body import Body
from apf_robot.robot.changing import (
    blocked_by_robot,
    change_now,
    change_world,
    check_robot_events,
    restore,
)
from apf_robot.robot.control import wheel_speeds
from apf_robot.robot.discretize import Discretizer, FreeSpace, Relocaliser
from apf_robot.robot.estimate import confident
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Lidar, Scan
from apf_robot.robot.mapping import OccupancyGrid
from apf_robot.robot.noise import Noise
from apf_robot.robot.particle import lidar_map
from apf_robot.robot.recovery import Recovery
from apf_robot.robot.sensed_change import sensed_free
from apf_robot.robot.trial import SERIES, ContinuousTrial

__all__ = ["ContinuousRun", "ContinuousTrial", "run_continuous"]


@dataclass(eq=False)
class ContinuousRun:
    trials: list[ContinuousTrial]
    potentials: Potentials  # the learned field at the end, (n_states,), overflow-free
    wall_time_s: float
    # an unknown map's (None on a known one), at the end, (rows, cols): the known cells, and
    # with a lidar the cells its occupancy map made obstacles
    known: np.ndarray | None = None
    obstacles: np.ndarray | None = None
    # the process's CPU time over the same trials (s): unlike the wall time it leaves out
    # the time other processes held the cores, though not what they slow by sharing them
    # (caches, a core's other thread); scripts/bench_continuous.py reports both
    cpu_time_s: float = 0.0

    @property
    def field(self) -> np.ndarray:
        """The learned field as float64 ``(n_states,)``;
        [`RangeError`][apf_robot.errors.RangeError] if it has grown beyond float64
        (keep `potentials` then)."""
        return self.potentials.to_float()

    @property
    def sim_time_s(self) -> float:
        return sum(t.sim_time_s for t in self.trials)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def run_continuous(
    world: World,
    field: np.ndarray | Potentials,
    *,
    trials: int,
    max_steps: int,
    seed: int,
    simulation: int = 0,
    params: ContinuousParams | None = None,
    robot: RobotParams | None = None,
    controller: ControllerParams | None = None,
    recovery: RecoveryParams | None = None,
    noise: NoiseParams | None = None,
    estimator: EstimatorParams | None = None,
    lidar: LidarParams | None = None,
    noise_seed: int | None = None,
    model: TabularModel | None = None,
    known: np.ndarray | None = None,
    record_poses: bool = False,
    progress: Callable[[int], None] | None = None,
    observer: Observer | None = None,
) -> ContinuousRun:
    """``trials`` trials of simulation ``simulation`` of run ``seed`` on the robot.

    ``field`` is the starting potential ``(n_states,)``, float64 or
    `Potentials` (a grid-learned field beyond float64's
    range, say): the planner raises it in overflow-free form, making float64's decisions
    wherever float64 stays finite, so no size of potential stops a run. A NaN or ``-inf`` in
    it is a [`PotentialError`][apf_robot.errors.PotentialError] before the first trial.
    Parameters default to the world's tables. ``noise_seed`` (default ``seed``) seeds the
    noise alone, so two runs can share the planner's numbers and differ in their noise.
    ``lidar`` (default: the world's `World.lidar`, None without a ``[lidar]`` table) gives
    the robot a lidar that scans from its true pose (`apf_robot.robot.lidar`), its noise
    drawn from the noise seed's `apf_robot.method.seeding.LIDAR` stream.
    ``observer`` (e.g. a `apf_robot.files.recording.Recorder`) is told of every
    decision, decimated poses, every scan, events and each trial's end; it does not change
    the results.

    **Unknown maps.** With ``[knowledge] map = "unknown"`` the robot is not handed the map
    (docs/unknown-worlds.md): it plans with the free-space model
    (`apf_robot.grid.belief.believed_model` of what is ``known``, the map's border by
    default) on the believed field ``field`` (`apf_robot.grid.belief.believe`'s
    potentials), updated locally as walls are found: with a ``[lidar]``, the robot's
    occupancy map (`apf_robot.robot.mapping`, from every scan at the pose the robot
    believes) makes its new obstacles walls of the field whatever the truth
    (`apf_robot.grid.belief.Belief.add_obstacles`; false ones counted); without one it
    senses from each reported cell as the grid does (``sense_radius``,
    `apf_robot.grid.belief.Belief.sense`). The physics collides with the true
    walls throughout. A ``field`` that holds ``+inf`` at a wall not yet ``known`` is refused
    (it is the true map's field, not a belief). The occupancy map and the known cells last
    across the trials, as the field does.
    """
    loop = _Loop(
        world,
        field,
        max_steps=max_steps,
        seed=seed,
        simulation=simulation,
        params=params or world.table("continuous"),
        robot=robot or world.table("robot"),
        controller=controller or world.table("controller"),
        recovery=recovery or world.table("recovery"),
        noise=noise or world.table("noise"),
        estimator=estimator or world.table("estimator"),
        lidar=lidar or world.lidar,
        noise_seed=seed if noise_seed is None else noise_seed,
        model=model or maze_model(world),
        known=known,
        record_poses=record_poses,
        observer=observer,
    )
    out = []
    t_wall, t_cpu = time.perf_counter(), time.process_time()
    changes = trial_events(world.events)  # a world that changes (apf_robot.robot.changing)
    if world.events:
        check_robot_events(world)
    for k in range(trials):
        if k + 1 in changes:
            change_world(loop, changes[k + 1])
        out.append(loop.trial())
        if progress is not None:
            progress(1)
    return ContinuousRun(
        out,
        loop.learned.copy(),
        time.perf_counter() - t_wall,
        loop.belief.known.copy() if loop.belief is not None else None,
        loop.omap.obstacle.copy() if loop.omap is not None else None,
        cpu_time_s=time.process_time() - t_cpu,
    )


def _start(field: np.ndarray | Potentials, n_states: int) -> Potentials:
    """The planner's own copy of a starting field, as ``(n_states,)`` Potentials; a NaN or
    ``-inf`` in it is refused (no decision could be made on it)."""
    size = np.size(field.mantissa if isinstance(field, Potentials) else field)
    if size != n_states:
        raise ValueError(f"field must have {n_states} values (one per state), got ({size},)")
    if isinstance(field, Potentials):
        field = Potentials(field.mantissa.reshape(-1), field.exponent.reshape(-1))
    else:
        field = np.asarray(field, dtype=np.float64).reshape(-1)
    return start_potentials(field, 1, n_states)[0]


class _Trial:
    """What changes during one trial: the robot, its reported state and its counts."""

    __slots__ = (
        "body", "disc", "rec", "state", "planned", "waypoint", "log", "steps", "t",
        "length", "hits", "pressed_since", "outcome", "poses", "seen", "next_pose",
        "reloc", "counts", "x", "y", "heading", "ex", "ey", "eh", "max_penetration_m",
        "err_sum", "err_max", "ticks", "pending", "applied", "waited",
    )  # fmt: skip

    def __init__(self, body: Body, disc: Discretizer, rec: Recovery, reloc: Relocaliser):
        self.body, self.disc, self.rec, self.reloc = body, disc, rec, reloc
        self.state = disc.state
        self.planned = self.state
        self.waypoint = (0.0, 0.0)
        self.log: list[tuple[int, int]] = []
        self.steps, self.t, self.length, self.hits = 0, 0.0, 0.0, 0
        self.pressed_since: float | None = None
        self.outcome: str | None = None
        self.poses: list[tuple[float, float, float, float]] = []
        self.seen: list[tuple[float, float, float, float]] = []
        self.next_pose = 0.0
        self.counts = dict.fromkeys(("deviations", "misreports", "pushes"), 0)
        for k in ("discovered", "obstacles_discovered", "false_obstacles"):
            self.counts[k] = 0
        self.counts["localization_failures"] = 0
        self.x, self.y, self.heading = body.true
        self.ex, self.ey, self.eh = body.seen
        self.max_penetration_m = 0.0
        self.err_sum = self.err_max = 0.0  # m: the estimate's distance from the truth
        self.ticks = 0
        self.pending: list[Any] = []  # the at_time_s events still to apply, in time order
        self.applied: list[tuple[int, float]] = []  # (event, simulated time applied, s)
        self.waited: dict[int, float] = {}  # event -> when it first waited for the robot


class _Loop:
    """What stays fixed across the trials of one simulation: the world, the planner with its
    learned field and random stream, the noise and its streams."""

    def __init__(
        self,
        world: World,
        field: np.ndarray | Potentials,
        *,
        max_steps: int,
        seed: int,
        simulation: int,
        params: ContinuousParams,
        robot: RobotParams,
        controller: ControllerParams,
        recovery: RecoveryParams,
        noise: NoiseParams,
        estimator: EstimatorParams,
        lidar: LidarParams | None,
        noise_seed: int,
        model: TabularModel,
        known: np.ndarray | None = None,
        record_poses: bool,
        observer: Observer | None,
    ):
        if model.space is None:
            raise ValueError("the robot needs a model with a state space (maze_model(world))")
        self.world, self.model, self.space = world, model, model.space
        self.params, self.robot, self.controller = params, robot, controller
        self.recovery_params, self.estimator = recovery, estimator
        self.max_steps = max_steps
        self.cworld = build(world, params.cell_size)
        self.frame = self.cworld.frame
        self.learned = _start(field, model.n_states)
        self._mant, self._expo = self.learned.mantissa.data, self.learned.exponent.data
        self.belief = self._believe(known) if world.table("knowledge").map == "unknown" else None
        planning = self.belief.model() if self.belief is not None else model
        # an unknown map in a world that changes (apf_robot.robot.sensed_change): the known
        # cells the planner's moves are built from, and the changed cells to sense again
        self.planning_known = self.belief.known.copy() if self.belief is not None else None
        self.resense: np.ndarray | None = None
        self.planner = WaterFlowPlanner.from_model(planning, world.param("planner", "fill_speed"))
        self.trial_no = 0  # 1-based once a trial runs
        self.rng = seeding.stream(seed, simulation, seeding.PLANNER)
        self.noise = Noise(noise, noise_seed, simulation)
        problem = P.estimator_problem(
            estimator.kind,
            estimator.measurement,
            lidar is not None,
            max_beams=estimator.max_beams,
            beams=lidar.beams if lidar else 1,
            dropout=lidar.dropout if lidar else 0.0,
        )
        if problem:
            raise InputError(f"{world.name}: {problem}")
        self.lidar = Lidar(lidar, self.cworld, noise_seed, simulation) if lidar else None
        # an unknown map: the lidar's occupancy map finds the walls, or the grid's sensing
        self.omap = (
            OccupancyGrid(
                world.shape,
                self.frame,
                world.table("knowledge"),
                lidar.range_noise,
                world.occupancy.clearance if world.occupancy is not None else 0.0,
            )
            if self.belief is not None and lidar is not None
            else None
        )
        self.free_truth = ~(world.walls | world.door_mask)  # for counting false obstacles
        # the robot acts on an estimate (not the truth): pose noise, or the lidar's localisation
        self.believes = self.noise.sensing_on or estimator.measurement == "lidar"
        self.where = (
            lidar_map(self.cworld, estimator, lidar, noise_seed, simulation, world.source)
            if lidar is not None and estimator.measurement == "lidar"
            else None
        )
        self.record_poses, self.observer = record_poses, observer
        self.watch = record_poses or observer is not None
        self.sub_dt = params.physics_dt * params.control_substeps
        self.lifted = 0
        self.free = FreeSpace(self.frame, world.walls, world.door_mask)
        # gate cell changes on the EKF's uncertainty (the constant-gain filter has none)
        self.confidence = estimator.confidence_m
        # at_time_s events (apf_robot.robot.changing): applied within every trial; the world
        # the trial began in is kept in base while they are in force
        self.timed = time_events(world.events)
        self.base: World | None = None

    def _believe(self, known: np.ndarray | None) -> Belief:
        """The free-space belief whose field is the planner's own (`learned`): a discovery
        and a raise change the same arrays."""
        belief = believe(self.world, known)
        hidden = belief.sources & ~np.tile(
            belief.known.reshape(-1), belief.sources.size // belief.known.size
        )
        if np.isinf(self.learned.mantissa[hidden]).any():
            raise InputError(
                f'{self.world.name}: [knowledge] map = "unknown", but the starting field is '
                "+inf at walls the robot has not sensed (the true map's field); start from "
                "apf_robot.grid.belief.believe(world).potentials"
            )
        return dataclasses.replace(belief, potentials=self.learned)

    def _discover_scan(self, tr: _Trial, scan: Scan) -> None:
        """Put a scan into the occupancy map at the believed pose; its new obstacle cells
        become the field's obstacles, whatever the truth (`Belief.add_obstacles`: the lidar
        can be wrong), and the false ones are counted."""
        assert self.omap is not None and self.belief is not None
        new = self.omap.update(scan, (tr.ex, tr.ey, tr.eh))
        if not len(new):
            return
        rows, cols = new[:, 0], new[:, 1]
        fresh = ~self.belief.known[rows, cols]
        rows, cols = rows[fresh], cols[fresh]
        if not len(rows):
            return
        wrong = self.free_truth[rows, cols]
        self.belief.add_obstacles(rows * self.world.shape[1] + cols)
        tr.counts["discovered"] += len(rows)
        tr.counts["obstacles_discovered"] += int((~wrong).sum())
        tr.counts["false_obstacles"] += int(wrong.sum())
        if wrong.any():
            self.note(
                f"{int(wrong.sum())} false obstacle(s): the occupancy map made free cell(s) "
                f"{list(zip(rows[wrong].tolist(), cols[wrong].tolist(), strict=True))} "
                "obstacles",
                tr.t,
                kind="mapping",
            )
        told = getattr(self.observer, "discovered", None)  # optional, as the grid's
        if told is not None:
            told(
                self.belief.known, tr.t, (self.belief.known & ~self.free_truth) | self.omap.obstacle
            )

    def _sense(self, tr: _Trial) -> None:
        """Without a lidar: sense from the reported cell as the grid does."""
        assert self.belief is not None
        r, c = tr.disc.cell
        before = int(self.belief.known.sum())
        found = self.belief.sense(r, c, int(self.world.param("knowledge", "sense_radius")))
        tr.counts["discovered"] += int(self.belief.known.sum()) - before
        tr.counts["obstacles_discovered"] += found
        told = getattr(self.observer, "discovered", None)  # optional, as the grid's
        if found and told is not None:
            told(self.belief.known, tr.t)

    # ------------------------------------------------------------------ decisions

    def decide(self, state: int, t: float) -> int:
        mant, expo = self._mant, self._expo
        before = mant[state], expo[state]
        nxt, _, raised, status = self.planner.decide_exact(mant, expo, state, self.rng.random())
        if status != OK:
            r, c, k = self.space.cell(state)
            raise PotentialFault(
                f"{self.world.name}: trial {self.trial_no}, at state {state} (row {r}, col {c}, "
                f"has_key {k}): {stop_cause(status)}; the run stops (check the starting field)"
            )
        self.lifted += int(raised)
        if self.observer is not None:
            old = value(*before)
            new = value(mant[state], expo[state]) if raised else old
            self.observer.decision(state, nxt, raised, old, new, self.learned, t)
        return nxt

    def centre(self, state: int) -> tuple[float, float]:
        r, c, _ = self.space.cell(state)
        return self.frame.centre(r, c)

    def _plan(self, tr: _Trial) -> None:
        """A planner decision from the reported state: the next waypoint."""
        tr.planned = self.decide(tr.state, tr.t)
        tr.log.append((tr.state, tr.planned))
        tr.waypoint = self.centre(tr.planned)
        tr.steps += 1

    def note(self, text: str, t: float, kind: str | None = None) -> None:
        if self.observer is not None:
            self.observer.note(text, t, kind=kind)

    # ------------------------------------------------------------------ one trial

    def trial(self) -> ContinuousTrial:
        """Run one trial to its outcome."""
        frame, params = self.frame, self.params
        x0, y0 = frame.centre(*self.world.start)
        body = Body(
            self.cworld,
            self.robot,
            params,
            self.noise,
            (x0, y0, 0.0),
            self.estimator,
            self.lidar,
            self.where,
        )
        if self.world.movers:  # moving discs (apf_robot.maze.movers), from their paths' starts
            body.phys.add_movers(self.world.movers)
        disc = Discretizer(frame, self.space, self.world.key, params.hysteresis, x0, y0)
        reloc = Relocaliser(self.free, params.hysteresis)
        tr = _Trial(body, disc, Recovery(self.recovery_params, self.robot), reloc)
        tr.pending = list(self.timed)
        self.lifted = 0
        self.trial_no += 1
        if self.belief is not None and self.omap is None:
            self._sense(tr)
        self._plan(tr)
        while tr.outcome is None:
            self._tick(tr)
            if tr.pending and tr.t >= tr.pending[0].trigger.value:
                self._change_now(tr)
            if self._reported_change(tr):
                self._cell_change(tr)
            else:
                self._no_change(tr)
        done = self._finish(tr)
        restore(self)  # the next trial begins in the world this one began in
        return done

    def _change_now(self, tr: _Trial) -> None:
        """Apply the ``at_time_s`` events that are due, in order; one that would make a wall
        of a cell the disc overlaps waits (and those after it) until the disc is clear."""
        while tr.pending and tr.t >= tr.pending[0].trigger.value:
            e = tr.pending[0]
            if blocked_by_robot(e.change, self.frame, tr.x, tr.y, self.robot.radius, self.world):
                if e.index not in tr.waited:
                    tr.waited[e.index] = tr.t
                    self.note(f"event {e.index} waits: the robot is on a cell it blocks", tr.t)
                return
            tr.pending.pop(0)
            change_now(self, tr.body.phys, e, tr.body.filter)
            tr.reloc.free = self.free  # an estimate in a new wall is put back (its state goes on)
            tr.applied.append((e.index, tr.t))
            self.note(f"event {e.index} applied at {tr.t:.3f} s", tr.t, kind="event")

    def _tick(self, tr: _Trial) -> None:
        """One control step: command the wheels, move, sense; pushes, poses, contacts."""
        body, rec, phys = tr.body, tr.rec, tr.body.phys
        pose = (tr.ex, tr.ey, tr.eh)
        if rec.active:
            left, right = rec.command(tr.t, pose, tr.waypoint)
        else:
            left, right = wheel_speeds(pose, tr.waypoint, self.robot, self.controller)
        tr.t += self.sub_dt
        t = tr.t
        for _ in body.tick(left, right, t):
            tr.counts["pushes"] += 1
            self.note(
                f"push of {self.noise.params.push_impulse:g} N s at x {tr.x:.2f} m, y {tr.y:.2f} m",
                t,
                kind="push",
            )
        nx, ny, tr.heading = body.true
        if body.scan is not None and self.observer is not None:
            self.observer.scan(body.scan, body.true)
        tr.length += math.hypot(nx - tr.x, ny - tr.y)
        tr.x, tr.y = nx, ny
        tr.ex, tr.ey, tr.eh = body.seen
        if body.scan is not None and self.omap is not None:
            self._discover_scan(tr, body.scan)
            if self.resense is not None:  # changed cells the scans must find again
                sensed_free(self)
            shown = getattr(self.observer, "occupancy", None)  # optional (a recording)
            if shown is not None:
                shown(t, self.omap.probability)
        if body.updated and body.filter is not None and self.observer is not None:
            self.observer.particles(t, body.filter.cloud)
        # the disc against the world's polygons, on the ticks it can overlap them: while it
        # touches them (pymunk's contact) or when its centre is off the free cells (never
        # expected: it tunnelled); the free cells alone would misjudge a map's walls
        if phys.in_contact or not self.free.contains(nx, ny, phys.door_open):
            depth = self.cworld.penetration(nx, ny, self.robot.radius, phys.door_open)
            tr.max_penetration_m = max(tr.max_penetration_m, depth)
        fix = tr.reloc.check(body, tr.disc.cell, phys.door_open)
        if fix is not None:
            if fix[2]:
                tr.counts["localization_failures"] += 1
                self.note(
                    f"localisation failure: estimate at x {tr.ex:.2f} m, y {tr.ey:.2f} m is "
                    f"not free space; put back into cell {tr.disc.cell}",
                    tr.t,
                    kind="localization",
                )
            tr.ex, tr.ey = fix[0], fix[1]
        err = math.hypot(tr.ex - nx, tr.ey - ny)  # what the robot acts on, against the truth
        tr.err_sum += err
        tr.ticks += 1
        if err > tr.err_max:
            tr.err_max = err
        if self.watch and t >= tr.next_pose:
            self._watch(tr)
        if phys.collisions != tr.hits:
            tr.hits = phys.collisions
            self.note(f"collision at x {nx:.2f} m, y {ny:.2f} m", t)
        if phys.in_contact:
            if tr.pressed_since is None:
                tr.pressed_since = t
        else:
            tr.pressed_since = None

    def _watch(self, tr: _Trial) -> None:
        t, sensing = tr.t, self.believes
        tr.poses.append((t, tr.x, tr.y, tr.heading))
        if sensing:
            tr.seen.append((t, tr.ex, tr.ey, tr.eh))
        if self.observer is not None:
            self.observer.pose(
                t, tr.x, tr.y, tr.heading, (tr.ex, tr.ey, tr.eh) if sensing else None
            )
        tr.next_pose += self.params.pose_period_s

    def _reported_change(self, tr: _Trial) -> bool:
        """Whether the discretizer reports a new cell now (only while the estimate is
        confident enough)."""
        disc = tr.disc
        if self.frame.cell(tr.ex, tr.ey) == disc.cell:  # the usual tick: no new cell, so the
            return False  # (costlier) confidence is not asked; the same answer
        if not confident(tr.body.estimate, self.confidence):
            return False
        return disc.update(tr.ex, tr.ey)

    def _cell_change(self, tr: _Trial) -> None:
        """A new reported cell: the key, the goal, the step limit, or the next decision."""
        t, disc, phys = tr.t, tr.disc, tr.body.phys
        tr.rec.progress(t)
        true_cell = self.frame.cell(tr.x, tr.y)
        if true_cell != disc.cell:
            tr.counts["misreports"] += 1
            self.note(
                f"misreport: reported cell {disc.cell}, the robot is in {true_cell}",
                t,
                kind="misreport",
            )
        if disc.has_key and not phys.door_open:
            phys.open_door()
            self.note("key taken; the door opens", t)
        new = disc.state
        if new != tr.planned:
            tr.counts["deviations"] += 1
        tr.state = new
        if self.belief is not None and self.omap is None:
            self._sense(tr)
        if self.model.terminal[new]:
            tr.outcome = REACHED
        elif tr.steps >= self.max_steps:
            tr.outcome = STEP_LIMIT
        else:
            self._plan(tr)

    def _no_change(self, tr: _Trial) -> None:
        """No new cell: the time limit, the recovery budget, or a recovery due."""
        t, rec = tr.t, tr.rec
        if rec.spent(t):
            tr.outcome = STUCK
        elif t >= self.params.time_limit_s:
            tr.outcome = TIME_LIMIT
        elif why := rec.due(t, tr.pressed_since):
            what = rec.start(t, tr.ex, tr.ey)
            self.note(f"recovery {rec.count}: {why}; {what}", t, kind="recovery")
            if what == "re-plan":
                if tr.steps >= self.max_steps:
                    tr.outcome = STEP_LIMIT
                else:
                    self._plan(tr)

    def _finish(self, tr: _Trial) -> ContinuousTrial:
        phys, sensing = tr.body.phys, self.believes
        assert tr.outcome is not None
        trial = ContinuousTrial(
            steps=tr.steps,
            outcome=tr.outcome,
            collisions=phys.collisions,
            sim_time_s=tr.t,
            path_length_m=tr.length,
            raised=self.lifted,
            recoveries=tr.rec.count,
            speed_clips=phys.speed_clips,
            max_penetration_m=max(tr.max_penetration_m, phys.max_penetration_m),
            localization_error_mean_m=tr.err_sum / tr.ticks if tr.ticks else 0.0,
            localization_error_max_m=tr.err_max,
            decisions=tr.log,
            mover_contacts=phys.mover_contacts if self.world.movers else None,
            time_events=tuple(
                (i, t, t - tr.waited[i] if i in tr.waited else 0.0) for i, t in tr.applied
            ),
            poses=np.array(tr.poses) if self.record_poses else None,
            estimates=np.array(tr.seen) if self.record_poses and sensing else None,
            **tr.counts,
        )
        if self.observer is not None:
            record = trial.to_dict()
            self.observer.trial_end(
                tr.steps,
                tr.outcome,
                phys.collisions,
                self.lifted,
                self.learned,
                tr.t,
                counts={k: record[k] for k in SERIES},
            )
        return trial
