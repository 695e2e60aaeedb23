"""Several differential-drive robots in one pymunk space (issue 26, docs/teams.md).

Every robot of the world (`apf_robot.maze.team.team_of`) is a dynamic disc of
``[robot] radius``, driven like the lone robot (`apf_robot.robot.physics`: a kinematic
control body, a pivot and a gear joint), in one space with the walls and the door. Each disc
is an obstacle to the others in the physics, and pymunk reports their contacts, which are
counted (``robot_contacts``, each new touch of two discs), as are each robot's wall contacts.

The decisions are the grid's (`apf_robot.grid.team.decide_one`): a robot that has reached
its cell's centre (within ``[controller] tolerance``) decides its next cell by the team
rules: eq. 8 on its own field, the others as FIRAS obstacles, the reservation, the
deadlock's yield. A cell stays reserved for a robot from its decision until it has arrived
in the next cell, and is reserved for the robot in it, so two robots are never sent into one
cell. The waypoint follower (`apf_robot.robot.control`) drives each disc to its cell's
centre at the control rate (20 Hz). The key opens the door for all when a robot arrives on
it (the door's segments leave the space). A robot that arrives on its goal leaves the space.

With ``[team] orca = "on"``, each tick's follower commands go through ORCA
(`apf_robot.robot.orca`, pyrvo) against the other discs before they drive the discs.

With a ``[lidar]`` table each robot has a lidar (`apf_robot.robot.lidar.Lidar`, its own
streams: simulation ``i``'s), whose rays are cast against the walls, the door while it is
shut and the other robots' discs (`team_scan`). With pose measurements nothing in the
team's decisions reads the scans (a robot knows the others' cells, as on the grid): they are
counted and, with ``record_poses``, kept for the recording. With ``[estimator] measurement =
"lidar"`` (``kind = "particle"``) each robot's `Body` scans instead, the other robots seen
as moving discs (`apf_robot.robot.team_member.TeamDisc.mover_discs`), and its own particle
filter matches the scans against the map (`_Crew`); they are counted and kept alike.

Each robot is the lone robot's `apf_robot.robot.body.Body` on its disc
(`apf_robot.robot.team_member`): its wheels' noise, its pushes and its pose measurements from
simulation ``i``'s streams, the estimate it acts on (the EKF by default), the reported cell
(gated by the estimate's confidence) that its arrivals and so its decisions and reservations
read, and the recovery ladder (`apf_robot.robot.recovery`). At noise ``none`` the estimate is
the true pose and the team drives as it did before it had noise.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pymunk

from apf_robot import params as P
from apf_robot.errors import InputError, WorldError
from apf_robot.grid.team import TeamTrials, _arrive, _free, _Robot, _Team, decide_one
from apf_robot.maze.team import team_of
from apf_robot.maze.world import World
from apf_robot.method import seeding
from apf_robot.robot.control import wheel_speeds
from apf_robot.robot.discretize import FreeSpace
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Lidar, Scan
from apf_robot.robot.noise import Noise
from apf_robot.robot.orca import Orca, command, load_pyrvo
from apf_robot.robot.particle import LidarMap, lidar_map
from apf_robot.robot.physics import DOOR, MAX_SPLIT, SLOP, SPLIT_ABOVE, TRAVEL, WALL, drive
from apf_robot.robot.team_member import Member

ROBOT = 4  # the team's discs (physics.ROBOT is the lone robot's)


@dataclass(frozen=True, eq=False)
class TeamScan:
    """One robot's kept lidar scan.

    Attributes:
        robot: the robot's index in the team.
        scan: the `apf_robot.robot.lidar.Scan` (its ``t``: seconds into the trial).
        poses: ``(robots, 3)``: every robot's true ``(x, y, heading)`` (m, rad) when it was
            taken; NaN for a robot that has left the world.
    """

    robot: int
    scan: Scan
    poses: np.ndarray


@dataclass
class TeamRobotTrials:
    """A team's robot run.

    Attributes:
        counts: the decision counters (`apf_robot.grid.team.TeamTrials`: ``reached``,
            ``raised``, ``waits``, ``deadlocks``, ``unresolved``; its ``steps`` are each
            robot's decisions).
        time_s: ``(robots, trials)`` simulated seconds until each robot reached its goal
            (the trial's time when it did not).
        makespan_s: ``(trials,)`` simulated seconds until the last robot reached.
        robot_contacts: ``(trials,)`` new contacts between two discs (pymunk's).
        wall_contacts: ``(robots, trials)`` new contacts of each disc with a wall or the door.
        orca_changes: ``(trials,)`` robot-ticks whose command ORCA changed (0 when off).
        pose_times: with ``record_poses=True``, per trial ``(k,)``: the seconds into the
            trial of each kept pose (every ``ContinuousParams.pose_period_s``, from 0).
        poses: with ``record_poses=True``, per trial ``(k, robots, 3)``: each robot's true
            ``(x, y, heading)`` (m, rad) at those times; NaN once it has left the world (on
            its goal). The tick a robot arrives on its goal is kept too, so its last pose
            is on its goal; when no pose is due then, that row holds the arriving robots'
            poses alone (NaN for the others).
        scans_taken: ``(trials,)``: the lidar scans the robots took (0 without a
            ``[lidar]`` table).
        moves: ``(robots, trials)``: each robot's cell changes (the decisions that moved
            it; ``counts.steps`` counts its waiting decisions too).
        scans: with ``record_poses=True`` and a ``[lidar]``, per trial, each robot's first
            scan after each `apf_robot.params.SCAN_PERIOD_S` of the trial's clock (`TeamScan`).
        recoveries: ``(robots, trials)``: the recovery ladder's phases each robot ran
            (`apf_robot.robot.recovery`).
        pushes: ``(robots, trials)``: the pushes each robot received (``[noise]``).
        localization_failures: ``(robots, trials)``: the times each robot's estimate left
            the free space and was put back into its reported cell.
        deviations: ``(robots, trials)``: the times each robot's reported cell became one it
            was not sent to.
        stuck: ``(robots, trials)`` bool: the robot's recovery budget was spent (it stopped).
        replans: ``(robots, trials)``: the ladder's re-plans (its fourth rung).
        gave_up: ``(robots, trials)``: the re-plans that gave up a cell the robot had been
            sent to and not entered (it decided again from its cell).
        localization_error_mean_m: ``(robots, trials)``: the mean, over the robot's control
            ticks, of the distance (m) from the position it acts on to its true one (0 at
            noise none with pose measurements: it acts on the truth).
        localization_error_max_m: ``(robots, trials)``: its largest.
        speed_clips: ``(trials,)``: the times a disc was slowed to what the split physics
            steps resolve (`_Space.step`; violent pushes only).
    """

    counts: TeamTrials
    time_s: np.ndarray
    makespan_s: np.ndarray
    robot_contacts: np.ndarray
    wall_contacts: np.ndarray
    orca_changes: np.ndarray
    scans_taken: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    moves: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    pose_times: list[np.ndarray] = field(default_factory=list, repr=False)
    poses: list[np.ndarray] = field(default_factory=list, repr=False)
    scans: list[list[TeamScan]] = field(default_factory=list, repr=False)
    recoveries: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    pushes: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    localization_failures: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    deviations: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    stuck: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), bool))
    replans: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    gave_up: np.ndarray = field(default_factory=lambda: np.zeros((0, 0), np.int64))
    localization_error_mean_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    localization_error_max_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    speed_clips: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))


class _Space:
    """The pymunk space of a team: walls, the door, one disc per robot."""

    def __init__(self, cw: Any, robot: P.RobotParams, starts: list[tuple[float, float]]):
        space = pymunk.Space()
        space.gravity = (0.0, 0.0)
        space.collision_slop = SLOP
        space.iterations = 20
        for a, b in cw.wall_segments():
            seg = pymunk.Segment(space.static_body, a, b, 0.0)
            seg.collision_type = WALL
            space.add(seg)
        self.door_shapes = []
        for a, b in cw.door_segments():
            seg = pymunk.Segment(space.static_body, a, b, 0.0)
            seg.collision_type = DOOR
            self.door_shapes.append(seg)
        space.add(*self.door_shapes)
        self.door_open = False
        self.parts: list[tuple[Any, ...]] = []
        self.bodies: list[pymunk.Body] = []
        self.controls: list[pymunk.Body] = []
        self.index: dict[Any, int] = {}
        for i, (x, y) in enumerate(starts):
            body = pymunk.Body(robot.mass, pymunk.moment_for_circle(robot.mass, 0, robot.radius))
            body.position = x, y
            disc = pymunk.Circle(body, robot.radius)
            disc.collision_type = ROBOT
            disc.friction = 0.0
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = body.position
            pivot = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            pivot.max_bias = 0.0
            pivot.max_force = 20.0 * robot.mass
            gear = pymunk.GearJoint(control, body, 0.0, 1.0)
            gear.error_bias = 0.0
            gear.max_bias = robot.max_turn_rate
            gear.max_force = 5.0 * robot.mass
            space.add(body, disc, control, pivot, gear)
            self.parts.append((body, disc, control, pivot, gear))
            self.bodies.append(body)
            self.controls.append(control)
            self.index[disc] = i
        self.space = space
        self.robot_contacts = 0
        self.wall_contacts = [0] * len(starts)
        # the contacts each disc is in now (walls and the door; other discs): a robot
        # pressed against either runs the recovery ladder (apf_robot.robot.team_member)
        self.touching_walls = [0] * len(starts)
        self.touching_robots = [0] * len(starts)
        self.present = [True] * len(starts)  # False once the robot left the world (`leave`)
        # against tunnelling, the lone robot's thresholds (apf_robot.robot.physics)
        self.travel = min(TRAVEL, 0.5 * robot.radius)
        self.split_above = min(SPLIT_ABOVE, 0.5 * robot.radius)
        self.speed_clips = 0

        def robots_touch(arbiter: Any, space: Any, data: Any) -> None:
            self.robot_contacts += 1
            for shape in arbiter.shapes:
                self.touching_robots[self.index[shape]] += 1

        def robots_part(arbiter: Any, space: Any, data: Any) -> None:
            for shape in arbiter.shapes:
                i = self.index[shape]
                self.touching_robots[i] = max(0, self.touching_robots[i] - 1)

        def wall_touch(arbiter: Any, space: Any, data: Any) -> None:
            for shape in arbiter.shapes:
                if shape in self.index:
                    self.wall_contacts[self.index[shape]] += 1
                    self.touching_walls[self.index[shape]] += 1

        def wall_part(arbiter: Any, space: Any, data: Any) -> None:
            for shape in arbiter.shapes:
                if shape in self.index:
                    i = self.index[shape]
                    self.touching_walls[i] = max(0, self.touching_walls[i] - 1)

        space.on_collision(ROBOT, ROBOT, begin=robots_touch, separate=robots_part)
        for other in (WALL, DOOR):
            space.on_collision(ROBOT, other, begin=wall_touch, separate=wall_part)

    def open_door(self) -> None:
        if not self.door_open and self.door_shapes:
            self.space.remove(*self.door_shapes)
        self.door_open = True

    def step(self, dt: float) -> None:
        """One physics step of ``dt`` s for every disc, split against tunnelling as a lone
        robot's is (`apf_robot.robot.physics`): when a disc still in the world would move
        more than the split threshold, the step is cut into equal substeps for the fastest
        one, each disc faster than they resolve slowed to what they do (counted in
        ``speed_clips``). At the robots' own speeds a step is pymunk's step alone."""
        fastest = 0.0
        for body, control, here in zip(self.bodies, self.controls, self.present, strict=True):
            if here:
                vx, vy = body.velocity
                cx, cy = control.velocity
                fastest = max(fastest, math.hypot(vx, vy), math.hypot(cx, cy))
        if fastest * dt <= self.split_above:  # the usual case
            self.space.step(dt)
            return
        n = math.ceil(fastest * dt / self.travel)
        if n > MAX_SPLIT:
            self._clip(MAX_SPLIT * self.travel / dt)
            n = MAX_SPLIT
        h = dt / n
        for _ in range(n):
            self.space.step(h)
            self._clip(self.travel / h)

    def _clip(self, top: float) -> None:
        """Slow every disc still in the world that is faster than ``top`` m/s to it."""
        for body, here in zip(self.bodies, self.present, strict=True):
            vx, vy = body.velocity
            speed = math.hypot(vx, vy)
            if here and speed > top:
                body.velocity = (vx * top / speed, vy * top / speed)
                self.speed_clips += 1

    def leave(self, i: int) -> None:
        self.space.remove(*self.parts[i])
        self.present[i] = False

    def others(self, i: int, radius: float) -> list[tuple[float, float, float]]:
        """Every robot but ``i`` still in the world, as a disc ``(x, y, radius)`` (m) at
        its true position: what robot ``i``'s lidar sees of them."""
        return [
            (b.position.x, b.position.y, radius)
            for j, b in enumerate(self.bodies)
            if j != i and self.present[j]
        ]


def refuse_robot_team(world: World) -> None:
    """Refuse, in one line and before any work, a robot team world with what the robot team
    does not model: an unknown map, lava. Noise, the pose estimators (EKF, constant gain),
    localisation from each robot's lidar (the particle filter, the other robots seen as
    moving discs) and the recovery ladder it takes (`apf_robot.robot.team_member`). An
    ``[estimator]`` that cannot run (``kind = "particle"`` without ``measurement = "lidar"``,
    say) never reaches here: the world refuses it when it is loaded or its parameters are
    set, as every world (`apf_robot.params.estimator_problem`).

    Raises:
        WorldError: naming the table and the fix.
    """
    src = world.source or world.name
    if world.param("knowledge", "map") != "known" or world.lava:
        raise WorldError(f"{src}: the robot team runs known maps without lava only")


def run_team_robot(
    world: World,
    *,
    trials: int,
    seed: int,
    learned: TeamTrials | None = None,
    time_limit_s: float | None = None,
    max_steps: int | None = None,
    record_poses: bool = False,
    progress: Callable[[int], None] | None = None,
    partial: list[Any] | None = None,
) -> TeamRobotTrials:
    """Every robot of ``world`` on the continuous robot, ``trials`` trials, memory kept.

    Args:
        world: a world with or without ``[[robots]]``.
        trials: trials, >= 1.
        seed: the run's seed (robot ``i`` draws from simulation ``i``'s planner stream).
        learned: a grid team run of this world to start from (its learned fields), or None
            for the world's own fields.
        time_limit_s: simulated seconds per trial (``[continuous] time_limit_s`` when None).
        max_steps: a trial also ends once one robot has changed cells this many times (its
            moves, as a lone robot's trial ends after ``max_steps`` cell changes; a robot
            waiting at a cell's centre decides again every tick, so its decisions count
            the waiting ticks too); None: no such limit.
        record_poses: keep each robot's poses (`TeamRobotTrials.poses`).
        progress: called with 1 after each trial, or None.
        partial: a list the `TeamRobotTrials` is appended to before the first trial, so
            that a caller keeps the trials that finished when the run fails partway (a
            recording logs them: `apf_robot.files.team_recording.record_partial_team`).

    Returns:
        The `TeamRobotTrials`.

    Raises:
        InputError: a world the team does not take (as `apf_robot.grid.team.run_team_grid`),
            ``learned`` from another team, or ``[team] orca = "on"`` without pyrvo; a count,
            seed or time limit out of its range (an `apf_robot.errors.ArgumentError`).
    """
    P.count("trials", trials)  # an ArgumentError naming the keyword, before any work
    P.count("seed", seed)
    if max_steps is not None:
        P.count("max_steps", max_steps)
    if time_limit_s is not None:
        P.argument("continuous", "time_limit_s", time_limit_s)
    refuse_robot_team(world)
    pyrvo = load_pyrvo() if world.param("team", "orca") == "on" else None
    robots = team_of(world)
    team = _Team(world, robots, str(world.param("team", "memory")))
    if learned is not None:
        if len(learned.fields) != len(team.fields) or learned.memory != team.memory:
            raise InputError("learned: is not a grid run of this world's team")
        for f, (m, e) in enumerate(zip(learned.fields, learned.exponents, strict=True)):
            team.fields[f][:] = m
            team.expo[f][:] = e
    cont, robot, ctl = world.table("continuous"), world.table("robot"), world.table("controller")
    limit = float(cont.time_limit_s if time_limit_s is None else time_limit_s)
    v = float(world.param("planner", "fill_speed"))
    patience = int(world.param("team", "patience"))
    n = len(robots)
    shape = (n, trials)
    counts = TeamTrials(
        robots, np.zeros(shape, np.int64), np.zeros(shape, bool), np.zeros(shape, np.int64),
        np.zeros(shape, np.int64), np.zeros(trials, np.int64), np.zeros(trials, np.int64),
        np.zeros(trials, np.int64), np.zeros(trials, np.int64), team.fields, team.expo,
        team.memory,
    )  # fmt: skip
    out = TeamRobotTrials(
        counts,
        np.zeros(shape),
        np.zeros(trials),
        np.zeros(trials, np.int64),
        np.zeros(shape, np.int64),
        np.zeros(trials, np.int64),
        np.zeros(trials, np.int64),
        np.zeros(shape, np.int64),
        recoveries=np.zeros(shape, np.int64),
        pushes=np.zeros(shape, np.int64),
        localization_failures=np.zeros(shape, np.int64),
        deviations=np.zeros(shape, np.int64),
        stuck=np.zeros(shape, bool),
        replans=np.zeros(shape, np.int64),
        gave_up=np.zeros(shape, np.int64),
        localization_error_mean_m=np.zeros(shape),
        localization_error_max_m=np.zeros(shape),
        speed_clips=np.zeros(trials, np.int64),
    )
    gens = seeding.streams(seed, n, seeding.PLANNER)
    cw = build(world, cont.cell_size)
    orca = None if pyrvo is None else Orca(pyrvo, robot, cont.physics_dt * cont.control_substeps)
    # robot i's lidar draws from simulation i's lidar streams, as robot i plans from its own
    lidars = [Lidar(world.lidar, cw, seed, i) for i in range(n)] if world.lidar else None
    crew = _Crew(world, team, seed, cw, lidars)
    steps_limit = math.inf if max_steps is None else int(max_steps)
    if partial is not None:
        partial.append(out)
    for t in range(trials):
        trace = _Trace(cont.pose_period_s) if record_poses else None
        _trial(team, cw, robot, ctl, cont, out, t, limit, v, patience, gens, orca, trace,
               steps_limit, lidars, crew)  # fmt: skip
        if trace is not None:
            out.pose_times.append(np.array(trace.times))
            out.poses.append(np.array(trace.poses).reshape(len(trace.times), n, 3))
            out.scans.append(trace.scans)
        if progress is not None:
            progress(1)
    return out


class _Trace:
    """A trial's kept poses: every ``period`` s of the trial's clock, from 0."""

    def __init__(self, period: float):
        self.period = period
        self.next = 0.0
        self.times: list[float] = []
        self.poses: list[list[tuple[float, float, float]]] = []
        self.scans: list[TeamScan] = []
        self.next_scan: dict[int, float] = {}

    def scan(self, i: int, scan: Scan, space: _Space, bots: list[_Robot]) -> None:
        """Robot ``i``'s scan, the first after each `apf_robot.params.SCAN_PERIOD_S` of the
        trial's clock, with every robot's pose."""
        if scan.t + 1e-9 < self.next_scan.get(i, 0.0):
            return
        self.next_scan[i] = (math.floor(scan.t / P.SCAN_PERIOD_S + 1e-9) + 1) * P.SCAN_PERIOD_S
        poses = np.array([_pose(b) if bot.active else (math.nan,) * 3
                          for b, bot in zip(space.bodies, bots, strict=True)])  # fmt: skip
        self.scans.append(TeamScan(i, scan, poses))

    def keep(
        self, time_s: float, space: _Space, bots: list[_Robot], left: tuple[int, ...] = ()
    ) -> None:
        """The poses now if one is due; and the pose of each robot that ``left`` the world
        this tick (its last, on its goal), alone in its row when no pose is due."""
        due = time_s + 1e-9 >= self.next
        if not due and not left:
            return
        if due:
            self.next += self.period
        self.times.append(time_s)
        nan = (math.nan, math.nan, math.nan)
        self.poses.append(
            [
                (b.position.x, b.position.y, b.angle) if (bot.active and due) or i in left else nan
                for i, (b, bot) in enumerate(zip(space.bodies, bots, strict=True))
            ]
        )


def _pose(body: pymunk.Body) -> tuple[float, float, float]:
    return (body.position.x, body.position.y, body.angle)


def team_scan(
    lidar: Lidar, i: int, time_s: float, space: _Space, bots: list[_Robot], radius: float
) -> Scan | None:
    """Robot ``i``'s lidar scan, if one is due at the trial's clock ``time_s``: cast against
    the walls, the door while it is shut, and every other robot still in the world, a disc
    of ``radius`` m at its true position (`apf_robot.robot.lidar.disc_ranges`)."""
    x, y, heading = _pose(space.bodies[i])
    return lidar.sense(time_s, x, y, heading, space.door_open, lambda: space.others(i, radius))


def _trial(
    team, cw, robot, ctl, cont, out: TeamRobotTrials, t, limit, v, patience, gens, orca,
    trace: _Trace | None = None, steps_limit: float = math.inf,
    lidars: list[Lidar] | None = None, crew: _Crew | None = None,
) -> None:  # fmt: skip
    frame = cw.frame
    n = len(team.robots)
    bots = [_Robot(r.start) for r in team.robots]
    space = _Space(cw, robot, [frame.centre(*r.start) for r in team.robots])
    assert crew is not None
    members = crew.members(space, cw)
    held = {b.cell: i for i, b in enumerate(bots)}
    transit: list[tuple[int, int] | None] = [None] * n
    plane = 0
    vals = [0.0] * team.n_actions
    dt = cont.physics_dt
    sub = cont.control_substeps
    period = dt * sub
    time_s = 0.0
    counts = out.counts
    for lidar in lidars or ():
        lidar.start_trial()
    if trace is not None:
        trace.keep(time_s, space, bots)

    def running() -> bool:
        return any(b.active and not m.stuck for b, m in zip(bots, members, strict=True))

    while time_s < limit and running() and out.moves[:, t].max() < steps_limit:
        wanted: list[tuple[int, float, float]] = []  # (robot, v, omega) of the followers
        for i, b in enumerate(bots):
            m = members[i]
            if not b.active or m.stuck:
                continue
            if m.rec.active:  # a recovery's phase drives the wheels; no decision meanwhile
                m.wheels = m.rec.command(time_s, m.seen, frame.centre(*b.cell))
            else:
                if transit[i] is None:
                    here = b.cell
                    counts.steps[i, t] += 1
                    if decide_one(team, bots, i, plane, held, counts, t, gens[i], v, vals,
                                  patience):  # fmt: skip
                        out.moves[i, t] += 1
                        transit[i] = here
                        held[here] = i  # still held until the disc has left it
                m.wheels = wheel_speeds(m.seen, frame.centre(*b.cell), robot, ctl)
            wanted.append((i, *drive(*m.wheels, robot)))
        applied = wanted
        if orca is not None and len(wanted) > 1:
            applied = _through_orca(orca, space, wanted, robot, ctl)
            out.orca_changes[t] += sum(a != b for a, b in zip(applied, wanted, strict=True))
        for (i, fwd, omega), want in zip(applied, wanted, strict=True):
            if (i, fwd, omega) == want:
                members[i].command(*members[i].wheels)
            else:
                members[i].command_motion(fwd, omega)
        for _ in range(sub):
            space.step(dt)
        time_s += period
        arrived: list[int] = []
        for i, b in enumerate(bots):
            m = members[i]
            if not b.active or m.stuck:
                continue
            if m.sense(time_s):
                _reported(team, bots, i, m, plane, held, transit)
            if crew.localises and m.body.scan is not None:  # its Body scanned this tick
                out.scans_taken[t] += 1
                if trace is not None:
                    trace.scan(i, m.body.scan, space, bots)
            prev = transit[i]
            if prev is not None and m.at(b.cell, ctl.tolerance):
                transit[i] = None
                m.rec.progress(time_s)
                if held.get(prev) == i:
                    del held[prev]
                was = plane
                plane = _arrive(team, bots, i, plane, held, counts, t)
                if plane != was:
                    space.open_door()
                if not b.active:
                    out.time_s[i, t] = time_s
                    space.leave(i)
                    arrived.append(i)
                    continue
            _recover(bots, i, m, held, transit, time_s)
        for i, lidar in enumerate(() if crew.localises else lidars or ()):
            if bots[i].active:
                scan = team_scan(lidar, i, time_s, space, bots, robot.radius)
                if scan is not None:
                    out.scans_taken[t] += 1
                    if trace is not None:
                        trace.scan(i, scan, space, bots)
        if trace is not None:
            trace.keep(time_s, space, bots, tuple(arrived))
    for i, b in enumerate(bots):
        if b.active:
            out.time_s[i, t] = time_s
    for i, m in enumerate(members):
        out.recoveries[i, t] = m.rec.count
        out.pushes[i, t] = m.pushes
        out.localization_failures[i, t] = m.localization_failures
        out.deviations[i, t] = m.deviations
        out.stuck[i, t] = m.stuck
        out.replans[i, t] = m.replans
        out.gave_up[i, t] = m.gave_up
        out.localization_error_mean_m[i, t] = m.err_sum / m.ticks if m.ticks else 0.0
        out.localization_error_max_m[i, t] = m.err_max
    out.makespan_s[t] = time_s
    out.robot_contacts[t] = space.robot_contacts
    out.speed_clips[t] = space.speed_clips
    out.wall_contacts[:, t] = space.wall_contacts
    counts.makespan[t] = int(counts.steps[:, t].max())


class _Crew:
    """What lasts across a team's trials for its robots on the robot: each robot's noise
    (simulation ``i``'s streams), the free space its estimate may lie in and, when the
    robots localise from their lidars (``localises``: ``[estimator] measurement =
    "lidar"``), each robot's lidar and the map its particle filter matches (simulation
    ``i``'s `apf_robot.robot.particle.lidar_map`: its own localisation stream, the world's
    one likelihood field)."""

    def __init__(self, world: World, team: _Team, seed: int, cw: Any, lidars: list[Lidar] | None):
        self.world, self.team = world, team
        noise = world.table("noise")
        n = len(team.robots)
        self.noises = [Noise(noise, seed, i) for i in range(n)]
        self.free = FreeSpace(build(world, world.param("continuous", "cell_size")).frame,
                              world.walls, world.door_mask)  # fmt: skip
        est, params = world.table("estimator"), world.lidar
        self.localises = est.measurement == "lidar" and lidars is not None and params is not None
        self.lidars: list[Lidar | None] = [None] * n
        self.wheres: list[LidarMap | None] = [None] * n
        if self.localises and lidars is not None and params is not None:
            self.lidars = list(lidars)
            self.wheres = [lidar_map(cw, est, params, seed, i, world.source) for i in range(n)]

    def members(self, space: _Space, cw: Any) -> list[Member]:
        """Every robot's `apf_robot.robot.team_member.Member` for a new trial."""
        return [
            Member(
                i,
                self.noises[i],
                space,
                cw,
                self.world,
                self.team.space,
                self.free,
                r.start,
                self.lidars[i],
                self.wheres[i],
            )  # fmt: skip
            for i, r in enumerate(self.team.robots)
        ]


def _reported(team, bots, i: int, m: Member, plane: int, held: dict, transit) -> None:
    """Robot ``i``'s reported cell changed. To a cell other than the one it holds and the one
    it was sent to (a push, a recovery's back-up, its wheels' noise: a deviation, counted),
    the robot is sent on to that cell's centre when it is free and no other robot holds it
    (the cell it was sent to is freed, the one it leaves stays held until it arrives);
    otherwise the follower drives it back to the cell it was sent to."""
    b, cell = bots[i], m.report.cell
    prev = transit[i]
    if cell == b.cell or cell == prev:
        return
    m.deviations += 1
    if not _free(team, cell, plane) or held.get(cell, i) != i:
        return
    keep = prev if prev is not None else b.cell
    if held.get(b.cell) == i and b.cell != keep:
        del held[b.cell]
    held[keep] = i
    held[cell] = i
    b.cell = cell
    transit[i] = keep
    if b.yields_to >= 0:
        b.path = []  # its walk began elsewhere: it holds where it is, then goes on


def _recover(bots, i: int, m: Member, held: dict, transit, time_s: float) -> None:
    """The lone robot's recovery ladder (`apf_robot.robot.recovery`) for robot ``i``: due
    when it is pressed against a wall, the door or another robot for ``contact_s``, or when
    it has been on its way to a cell for ``after_s`` without arriving. A robot waiting at its
    cell's centre by the team's rules (on a robot, or holding off another's path) is not
    stalled. A re-plan gives up a cell the robot has not entered, and the robot decides
    again from the cell it is in. A spent budget ends the robot's trial ``stuck``: it stops
    where it is and keeps its cells."""
    rec = m.rec
    if transit[i] is None and m.pressed_since is None and not rec.active:
        rec.progress(time_s)  # waiting by the team's rule is not a lack of progress
    if rec.spent(time_s):
        m.stuck = True
        m.disc.set(0.0, 0.0)
        return
    why = rec.due(time_s, m.pressed_since)
    if why is None:
        return
    x, y, _ = m.seen
    if rec.start(time_s, x, y) != "re-plan":
        return
    m.replans += 1
    b, prev = bots[i], transit[i]
    if prev is None or m.report.cell != prev:
        return  # waiting robots decide again every tick; one in its new cell goes on
    m.gave_up += 1
    target = b.cell
    if held.get(target) == i:
        del held[target]
    b.cell = prev
    held[prev] = i
    transit[i] = None
    if b.yields_to >= 0:
        b.path.insert(0, target)  # the step of its walk it gave up


def _through_orca(
    orca: Orca, space: _Space, wanted: list[tuple[int, float, float]], robot, ctl
) -> list[tuple[int, float, float]]:
    """The followers' commands ``wanted`` after ORCA (`apf_robot.robot.orca`): each active
    disc's preferred velocity is its follower's forward speed along its heading."""
    states, preferred = [], []
    for i, fwd, _ in wanted:
        body = space.bodies[i]
        a = body.angle
        states.append((body.position.x, body.position.y, body.velocity.x, body.velocity.y))
        preferred.append((fwd * math.cos(a), fwd * math.sin(a)))
    new = orca.filter(states, preferred)
    return [
        (i, *command(u, p, (fwd, omega), space.bodies[i].angle, robot, ctl))
        for (i, fwd, omega), u, p in zip(wanted, new, preferred, strict=True)
    ]
