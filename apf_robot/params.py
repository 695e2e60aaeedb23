"""Every tunable parameter, its default, unit and allowed range: the one home of defaults.

Each world-file table (``[rewards]``, ``[field]``, ...) is a frozen dataclass here; its fields
that carry [`setting`][apf_robot.params.setting] metadata are the table's keys. The world-file
schema (`TABLES`), the validation messages, the README's parameter table and the objects the code
runs with are all derived from these classes, so they cannot disagree.

Bounds are deliberately generous but finite: a value outside them is a typo or an attack,
never a useful experiment (for example ``rho0`` larger than any world, or a robot mass that
overflows pymunk's solver).
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from typing import Any, cast

from apf_robot.messages import cut, suggest


@dataclass(frozen=True)
class Setting:
    """What a world-file key may hold. ``lo``/``hi`` bound it; ``*_open`` excludes the end."""

    lo: float
    hi: float
    lo_open: bool = False
    hi_open: bool = False
    unit: str = ""
    doc: str = ""
    allow_inf: bool = False
    integer: bool = False
    choices: tuple[str, ...] = ()  # a word-valued key: one of these (lo, hi unused)

    def admits(self, x: Any) -> bool:
        if self.choices:
            return isinstance(x, str) and x in self.choices
        if math.isinf(x):
            return self.allow_inf and x > 0 and self.hi == math.inf
        if self.integer and not float(x).is_integer():
            return False
        above = x > self.lo if self.lo_open else x >= self.lo
        below = x < self.hi if self.hi_open else x <= self.hi
        return above and below

    @property
    def rule(self) -> str:
        """The range in words, for messages and the README."""
        if self.choices:
            return "one of " + ", ".join(f'"{c}"' for c in self.choices)
        left = "(" if self.lo_open else "["
        closed = self.allow_inf if self.hi == math.inf else not self.hi_open
        hi = "inf" if self.hi == math.inf else _num(self.hi)
        whole = "a whole number " if self.integer else ""
        return f"{whole}in {left}{_num(self.lo)}, {hi}{']' if closed else ')'}"


def _num(x: float) -> str:
    return f"{x:g}"


def setting(
    default: float,
    lo: float,
    hi: float,
    *,
    lo_open: bool = False,
    hi_open: bool = False,
    unit: str = "",
    doc: str = "",
    allow_inf: bool = False,
    integer: bool = False,
) -> Any:
    """A dataclass field that is also a world-file key."""
    meta = Setting(lo, hi, lo_open, hi_open, unit, doc, allow_inf, integer)
    return field(default=default, metadata={"setting": meta})


def choice(default: str, choices: tuple[str, ...], *, doc: str = "") -> Any:
    """A dataclass field that is also a word-valued world-file key (``kind = "ekf"``)."""
    meta = Setting(0.0, 0.0, doc=doc, choices=choices)
    return field(default=default, metadata={"setting": meta})


@dataclass(frozen=True)
class Rewards:
    """The RL model's rewards (the paper's section 3.1)."""

    goal: float = setting(10.0, 0, 1e6, lo_open=True, doc="reward at the goal (attracts)")
    obstacle: float = setting(
        -1.0, -1e6, 0, hi_open=True, doc="reward for hitting an obstacle (repels)"
    )


@dataclass(frozen=True)
class FieldParams:
    """The reward-to-potential transform (eqs. 5-7)."""

    rho0: float = setting(
        3.0,
        0,
        100,
        lo_open=True,
        unit="cells",
        doc="influence distance of repulsive sources (eq. 6)",
    )
    quadratic_radius: float = setting(
        math.inf,
        0,
        math.inf,
        lo_open=True,
        unit="cells",
        doc="d in eq. 5; the paper uses +infinity",
        allow_inf=True,
    )


@dataclass(frozen=True)
class PlannerParams:
    """Virtual water flow (eq. 8)."""

    fill_speed: float = setting(
        2.0, 0, 1000, lo_open=True, doc="v in eq. 8 (> 1 fills, < 1 releases)"
    )


@dataclass(frozen=True)
class ContinuousParams:
    """How the continuous world is simulated. Times in seconds, lengths in metres.

    The last three fields are not world-file keys: they fix the simulation's clock.
    """

    cell_size: float = setting(0.5, 0.05, 100, unit="m", doc="metres per map cell")
    hysteresis: float = setting(
        0.05, 0, 10, unit="m", doc="how far inside a new cell the state changes (< cell/2)"
    )
    time_limit_s: float = setting(
        20000.0, 0, 1e6, lo_open=True, unit="s", doc="simulated time per trial"
    )
    physics_dt: float = 1 / 60  # the fixed physics step
    control_substeps: int = 3  # physics steps per control step: control at 20 Hz
    pose_period_s: float = 0.2  # recorded poses are decimated to this period (5 Hz)


@dataclass(frozen=True)
class RobotParams:
    """A differential-drive robot. Defaults: a TurtleBot3 Burger (ROBOTIS data sheet)."""

    # Lower bounds keep what pymunk derives valid: the moment of inertia m r^2 / 2, the
    # drive's force caps (20 m N, 5 m N m) and the anti-tunnelling substeps (r / 2 per step).
    radius: float = setting(0.105, 0.005, 10, unit="m", doc="the robot's disc (below half a cell)")
    wheel_separation: float = setting(0.160, 0.005, 10, unit="m", doc="distance between the wheels")
    max_speed: float = setting(0.22, 0, 10, unit="m/s", doc="fastest a wheel's rim moves")
    max_turn_rate: float = setting(2.84, 0, 100, unit="rad/s", doc="fastest turn")
    mass: float = setting(1.0, 0.01, 1e4, unit="kg", doc="the robot's mass")


@dataclass(frozen=True)
class ControllerParams:
    """Waypoint following (`apf_robot.robot.control`)."""

    heading_gain: float = setting(
        4.0, 0, 100, lo_open=True, unit="1/s", doc="rad/s of turn per rad of heading error"
    )
    speed_gain: float = setting(
        1.0, 0, 100, lo_open=True, unit="1/s", doc="m/s of speed per m of distance to the waypoint"
    )
    turn_in_place: float = setting(
        0.6,
        0,
        math.pi,
        lo_open=True,
        unit="rad",
        doc="beyond this heading error, no forward motion",
    )
    tolerance: float = setting(
        0.03, 0, 10, lo_open=True, unit="m", doc="closer than this counts as at the waypoint"
    )


MAX_STILL_S = 3600.0  # s: a robot trial this long without a cell change ends stuck, always


@dataclass(frozen=True)
class RecoveryParams:
    """What the robot does when it makes no progress (`apf_robot.robot.recovery`).

    After ``after_s`` without a cell change, or ``contact_s`` pressed against a wall, a
    recovery runs; each one escalates: wait, back up, rotate towards the waypoint, re-plan from
    the believed cell, then round again. Time beyond ``after_s`` without a cell change is
    *stalled*; a trial ends ``stuck`` only when its stalled time reaches ``budget_s``.
    """

    enabled: int = setting(
        1, 0, 1, integer=True, doc="1 runs recoveries; 0 only waits (until the budget is spent)"
    )
    after_s: float = setting(
        10.0, 0, 3600, lo_open=True, unit="s", doc="no cell change for this long starts a recovery"
    )
    contact_s: float = setting(
        2.0,
        0,
        3600,
        lo_open=True,
        unit="s",
        doc="pressed against a wall this long starts a recovery",
    )
    wait_s: float = setting(2.0, 0, 60, unit="s", doc="how long the wait phase stands still")
    backup_m: float = setting(0.15, 0, 10, unit="m", doc="how far the back-up phase backs up")
    budget_s: float = setting(
        600.0,
        0,
        1e6,
        lo_open=True,
        unit="s",
        doc="stalled time (beyond after_s without a cell change) per trial before it is stuck",
    )


@dataclass(frozen=True)
class EstimatorParams:
    """How the robot estimates its pose from its odometry and what corrects it
    (`apf_robot.robot.estimate`, `apf_robot.robot.particle`). With ``measurement =
    "pose"`` it is used only when ``[noise] pose`` or ``heading`` is on; with ``"lidar"``
    always (the robot localises from its scan)."""

    kind: str = choice(
        "ekf",
        ("ekf", "constant_gain", "particle"),
        doc="an EKF on (x, y, heading) with the velocity motion model, the constant-gain "
        'filter, or a particle filter (AMCL\'s models; needs measurement = "lidar")',
    )
    measurement: str = choice(
        "pose",
        ("pose", "lidar"),
        doc="what corrects the odometry: noisy pose measurements, or the [lidar] scan matched "
        'against the map (kind = "particle")',
    )
    gain: float = setting(
        0.3,
        0,
        1,
        lo_open=True,
        doc="constant_gain only: weight of each pose measurement (1 trusts it alone)",
    )
    confidence_m: float = setting(
        0.2,
        0,
        100,
        lo_open=True,
        unit="m",
        doc="ekf and particle: a cell change (so the key, the goal) counts only while the "
        "position std is at most this",
    )
    slip: float = setting(
        0.05,
        0,
        1,
        doc="ekf only: relative std of the true motion against the odometry's (wheel slip)",
    )
    # The particle filter (apf_robot.robot.particle); names and defaults are Nav2 AMCL's.
    particles: int = setting(
        200,
        10,
        100_000,
        integer=True,
        doc="particle only: the cloud's size (fixed: the start is known, no global search)",
    )
    # Nav2 AMCL's names; not its 0.2 default, which is for real wheels on real floors: here
    # the odometry is the wheels' own encoders, and at 0.2 the cloud outgrows the
    # confidence gate along corridors longer than the lidar's range (docs/robot.md measures
    # both: 0 % of key_door's trials reached at 0.2 at medium noise, the only level measured
    # with it; 100 % at 0.01, at medium and at high)
    alpha1: float = setting(
        0.01, 0, 10, doc="particle only: rotation noise from rotation (odometry motion model)"
    )
    alpha2: float = setting(0.01, 0, 10, doc="particle only: rotation noise from translation")
    alpha3: float = setting(0.01, 0, 10, doc="particle only: translation noise from translation")
    alpha4: float = setting(0.01, 0, 10, doc="particle only: translation noise from rotation")
    sigma_hit: float = setting(
        0.2,
        0,
        10,
        lo_open=True,
        unit="m",
        doc="particle only: std of a beam's end point about the nearest obstacle",
    )
    z_hit: float = setting(
        0.5, 0, 1, doc="particle only: weight of the hit part of the likelihood field"
    )
    z_rand: float = setting(
        0.5,
        0,
        1,
        lo_open=True,
        doc="particle only: weight of random readings (uniform over the lidar's range)",
    )
    laser_likelihood_max_dist: float = setting(
        2.0,
        0,
        100,
        lo_open=True,
        unit="m",
        doc="particle only: distances to the nearest obstacle are capped at this",
    )
    max_beams: int = setting(
        60,
        1,
        100_000,
        integer=True,
        doc="particle only: beams of each scan the filter uses (at most [lidar] beams)",
    )
    update_min_d: float = setting(
        0.25,
        0,
        100,
        unit="m",
        doc="particle only: a scan updates the filter once the odometry moved this far",
    )
    update_min_a: float = setting(
        0.2,
        0,
        2 * math.pi,
        unit="rad",
        doc="particle only: ... or turned this much (whichever comes first)",
    )


@dataclass(frozen=True)
class NoiseParams:
    """An imperfect robot (`apf_robot.robot.noise`). Every key 0 is the ideal robot.

    All draws come from the simulation's physics stream (`PHYSICS`),
    never from the planner's.
    """

    wheel_speed: float = setting(
        0.0, 0, 1, doc="relative std of each wheel's actual speed, drawn per control tick"
    )
    wheel_bias: float = setting(
        0.0,
        0,
        0.5,
        doc="std of a per-trial relative bias of the "
        "right wheel against the left (the robot curves)",
    )
    pose: float = setting(
        0.0,
        0,
        1,
        unit="m",
        doc="std of the position measurement the robot's estimate is built from",
    )
    heading: float = setting(0.0, 0, math.pi, unit="rad", doc="std of the heading measurement")
    push_rate: float = setting(
        0.0, 0, 600, unit="1/min", doc="pushes per simulated minute (a Poisson process)"
    )
    push_impulse: float = setting(
        0.0, 0, 100, unit="N s", doc="size of each push, in a uniformly random direction"
    )

    @property
    def any(self) -> bool:
        """True when some noise is on."""
        return any(getattr(self, k) > 0 for k in settings(NoiseParams))


@dataclass(frozen=True)
class LidarParams:
    """A 2D lidar at the robot's centre (`apf_robot.robot.lidar`). A world has one only
    when its file has a ``[lidar]`` table (or a run sets one of these keys); without it the
    robot has no lidar and runs exactly as before.

    The defaults are the TurtleBot3's LDS-01 (HLS-LFCD2), from its datasheet in the ROBOTIS
    e-Manual (https://emanual.robotis.com/docs/en/platform/turtlebot3/appendix_lds_01/):
    distance range 120-3,500 mm, distance accuracy +-15 mm at 120-499 mm and +-5.0 % at
    500-3,500 mm, 1 degree angular resolution (360 samples per turn) at 300 rpm (5 Hz). ROBOTIS'
    own Gazebo model of the Burger (``turtlebot3_simulations``, ``model.sdf``) uses the same
    360 samples, 0.12 m, 3.5 m and 5 Hz.

    How ``range_noise`` is modelled: a hit at true range ``r`` is reported as ``r + e``,
    ``e ~ N(0, (range_noise * max(r, 0.3 m))^2)``. The datasheet's accuracy bound is taken as
    one standard deviation (conservative: a bound taken as one std is exceeded by a third of
    the beams), so the default 0.05 is its 5 %; below 0.3 m the std stays at
    ``0.3 * range_noise`` (15 mm at the default, the datasheet's short-range figure). No
    dropout figure is published: ``dropout`` defaults to 0.
    """

    beams: int = setting(
        360,
        1,
        3600,
        integer=True,
        doc="beams per scan over a full turn; beam 0 along the heading, counter-clockwise",
    )
    range_min_m: float = setting(
        0.12, 0, 100, hi_open=True, unit="m", doc="returns closer than this are reported as -inf"
    )
    range_max_m: float = setting(
        3.5, 0, 100, lo_open=True, unit="m", doc="beams that hit nothing this close are +inf"
    )
    rate_hz: float = setting(
        5.0,
        0,
        20,
        lo_open=True,
        unit="Hz",
        doc="scans per simulated second (at most the 20 Hz control rate)",
    )
    range_noise: float = setting(
        0.05,
        0,
        1,
        doc="relative std of a range: N(0, (range_noise * max(r, 0.3 m))^2)",
    )
    dropout: float = setting(
        0.0, 0, 1, doc="probability that a beam returns nothing (reported as NaN)"
    )


@dataclass(frozen=True)
class KnowledgeParams:
    """What the agent knows of the map before it moves (issue 25; docs/unknown-worlds.md).

    ``map = "known"`` (the default) hands every learner the whole map, as before.
    ``"unknown"`` starts from the free-space assumption: the map's extent (its border) is
    known, every cell inside is believed free until sensed; the goal, the key and their
    rewards are known; interior walls and doors are discovered. On the grid the agent senses
    the cells within ``sense_radius`` in line of sight (`apf_robot.grid.sensing`).

    The last five keys are the robot's occupancy grid (log-odds, Probabilistic Robotics
    ch. 9), under the names and with the defaults of OctoMap (``prob_hit``, ``prob_miss``,
    ``clamping_thres_min``/``max``) and ROS map_server (``occupied_thresh``).
    """

    map: str = choice(
        "known",
        ("known", "unknown"),
        doc="known: the whole map from the start; unknown: free-space assumption, walls and "
        "doors discovered by sensing",
    )
    sense_radius: int = setting(
        1,
        1,
        1000,
        integer=True,
        unit="cells",
        doc="unknown only: 1 senses the four neighbours; r > 1 every cell within Euclidean "
        "distance r in line of sight (Bresenham)",
    )
    prob_hit: float = setting(
        0.7,
        0.5,
        1,
        lo_open=True,
        hi_open=True,
        doc="occupancy probability of a cell a lidar beam ends in (inverse sensor model)",
    )
    prob_miss: float = setting(
        0.4,
        0,
        0.5,
        lo_open=True,
        hi_open=True,
        doc="occupancy probability of a cell a lidar beam passes through",
    )
    clamp_min: float = setting(
        0.12,
        0,
        0.5,
        lo_open=True,
        hi_open=True,
        doc="the occupancy probability is clamped at or above this (it can still change)",
    )
    clamp_max: float = setting(
        0.97,
        0.5,
        1,
        lo_open=True,
        hi_open=True,
        doc="the occupancy probability is clamped at or below this (it can still change)",
    )
    occupied_thresh: float = setting(
        0.65,
        0,
        1,
        lo_open=True,
        hi_open=True,
        doc="a cell whose occupancy probability exceeds this is an obstacle (map_server's meaning)",
    )


# The step limit of a trial (planner decisions) when a run does not say: the one home of the
# default that run_grid, run_robot, compare, study, the sweep, the CLI and Maze-v0 share. The
# paper's random walk is held to 10,000 steps too; Table 1 keeps that constant as the paper's.
TRIAL_STEPS = 10_000
TRIAL_STEPS_MAX = 10**9  # the largest step limit a command or a spec accepts
# The most states from_minigrid(env, actions="minigrid") enumerates (MiniGrid's own MDP: cell,
# direction, carrying, items' cells, doors' states). About 1 s per 100,000 here, and the model
# keeps a few hundred bytes per state; a layout above it is refused with one line.
MINIGRID_STATES = 300_000

# The whole-number arguments every entry point shares, each with its range: the command
# line's options (--trials, --seed, ...) and the Python API's keywords (trials=, seed=, ...)
# are checked against these, with one message (`whole_problem`).
COUNTS: dict[str, tuple[int, int]] = {
    "trials": (1, 10**6),
    "simulations": (1, 10**6),
    "seed": (0, 2**63 - 1),
    "max_steps": (1, TRIAL_STEPS_MAX),
    "workers": (1, 256),
    "simulation": (0, 10**6 - 1),
}


def whole_problem(value: Any, minimum: int, maximum: int) -> str | None:
    """What is wrong with ``value`` as a whole number in ``[minimum, maximum]``, in the
    words the command line and the Python API both use (``must be between 1 and 1,000,000,
    got -1``), or None if nothing is. A bool, a float (even ``3.0``) and a string are not
    whole numbers; a numpy integer is."""
    import numbers

    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        got = repr(value) if len(repr(value)) <= 30 else type(value).__name__
        return f"expected a whole number, got {got}"
    if not minimum <= int(value) <= maximum:
        return f"must be between {minimum} and {maximum:,}, got {str(int(value))[:30]}"
    return None


def count(name: str, value: Any, keyword: str | None = None) -> int:
    """``value`` as an int if it is in `COUNTS`'s range for ``name``; otherwise an
    `apf_robot.errors.ArgumentError` naming the keyword (``trials=-1: must be
    between 1 and 1,000,000, got -1``); ``keyword``, when the argument has another name
    (``noise_seed`` is a seed)."""
    from apf_robot.errors import ArgumentError

    problem = whole_problem(value, *COUNTS[name])
    if problem is not None:
        shown = repr(value) if len(repr(value)) <= 30 else type(value).__name__
        raise ArgumentError(f"{keyword or name}={shown}: {problem}")
    return int(value)


# Named noise levels for a TurtleBot3-class robot. The README says where each number comes
# from; they were fixed before anything was measured with them and are not tuned.
NOISE_LEVELS: dict[str, NoiseParams] = {
    "none": NoiseParams(),
    "low": NoiseParams(wheel_speed=0.02, wheel_bias=0.002, pose=0.01, heading=0.0087),
    "medium": NoiseParams(
        wheel_speed=0.05,
        wheel_bias=0.005,
        pose=0.03,
        heading=0.0175,
        push_rate=0.5,
        push_impulse=0.5,
    ),
    "high": NoiseParams(
        wheel_speed=0.17, wheel_bias=0.02, pose=0.10, heading=0.05, push_rate=2.0, push_impulse=1.5
    ),
}


def parse_levels(text: str) -> list[str]:
    """Comma-separated noise levels (``"none,high,high*2"``), each checked by
    [`noise_level`][apf_robot.params.noise_level]; ``ValueError`` (one line) if one is bad or
    repeated."""
    names = [n.strip().replace(" ", "") for n in text.split(",") if n.strip()]
    for n in names:
        noise_level(n)
    if not names or len(set(names)) != len(names):
        raise ValueError(f"give distinct levels, e.g. {','.join(NOISE_LEVELS)},high*2,high*4")
    return names


@dataclass(frozen=True)
class TeamParams:
    """Several robots in one world (issue 26; docs/teams.md): what they share and how long
    one waits on another before the wait counts as a deadlock."""

    memory: str = choice(
        "private",
        ("private", "shared"),
        doc="private: each robot raises its own field; shared: robots with one goal raise "
        "one field (robots with different goals have different fields)",
    )
    patience: int = setting(
        2,
        1,
        1000,
        integer=True,
        unit="steps",
        doc="grid: steps a robot waits on a robot that waits too before the lower-priority "
        "one yields (a deadlock)",
    )
    orca: str = choice(
        "off",
        ("off", "on"),
        doc="robot team only: on filters each robot's velocity through ORCA (pyrvo, the orca "
        "extra) against the other discs; the grid's lockstep has no velocities and ignores it",
    )


# s: ORCA's time horizon for the robot team (apf_robot.robot.orca): the velocities it picks
# are collision-free for this long. 2 s is about one 0.5 m cell at two robots' closing
# speed (2 x 0.22 m/s): long enough to start passing a cell ahead, short enough not to
# brake for a robot two cells away.
ORCA_TIME_HORIZON_S = 2.0

# s of simulated time: a recording keeps the first lidar scan (its point cloud, its map)
# after each period, and the robot team keeps each robot's likewise for its recording. A
# scan is 360 points: all of the sensor's 5 a second made a key_door recording about 40 MB
# per simulated hour instead of about 8 MB (measured), and 4 robots' about 58 MB per
# 1000 s trial in memory.
SCAN_PERIOD_S = 1.0


# The world-file tables, in the order they are documented and written.
TABLES: dict[str, type] = {
    "rewards": Rewards,
    "field": FieldParams,
    "planner": PlannerParams,
    "continuous": ContinuousParams,
    "robot": RobotParams,
    "controller": ControllerParams,
    "recovery": RecoveryParams,
    "estimator": EstimatorParams,
    "noise": NoiseParams,
    "lidar": LidarParams,
    "knowledge": KnowledgeParams,
    "team": TeamParams,
}


def settings(cls: type) -> dict[str, tuple[float, Setting]]:
    """``{key: (default, setting)}`` of a table's world-file keys, in field order."""
    return {
        f.name: (cast(float, f.default), f.metadata["setting"])
        for f in dataclasses.fields(cls)
        if "setting" in f.metadata
    }


def defaults(table: str) -> dict[str, float]:
    """The default values of a world-file table."""
    return {k: d for k, (d, _) in settings(TABLES[table]).items()}


def build(cls: type, values: dict[str, Any]) -> Any:
    """An instance of ``cls`` from a world-file table's (validated) values."""
    keys = settings(cls)
    return cls(**{k: int(v) if keys[k][1].integer else v for k, v in values.items() if k in keys})


def estimator_problem(
    kind: str,
    measurement: str,
    has_lidar: bool,
    *,
    max_beams: int = 1,
    beams: int = 1,
    dropout: float = 0.0,
) -> str | None:
    """Why ``[estimator] kind`` and ``measurement`` cannot run together (a world with a
    lidar or without; with lidar measurements, the filter's ``max_beams`` against the
    lidar's ``beams`` and its ``dropout``), as a clause naming the fix; None when they can."""
    if measurement == "lidar" and not has_lidar:
        return (
            '[estimator] measurement = "lidar" needs a [lidar] table; add one (its '
            "defaults are a TurtleBot3's LDS-01)"
        )
    if measurement == "lidar" and kind != "particle":
        return (
            f'[estimator] measurement = "lidar" needs kind = "particle" (kind "{kind}" '
            'corrects with pose measurements only); set kind = "particle"'
        )
    if kind == "particle" and measurement != "lidar":
        return (
            '[estimator] kind = "particle" matches lidar scans against the map; '
            'set measurement = "lidar" (and give the world a [lidar] table)'
        )
    # the filter takes at most the scan's beams, and a lidar that never returns leaves it
    # on odometry alone: both would run, silently, as something other than what was asked
    if measurement == "lidar" and max_beams > beams:
        return (
            f"[estimator] max_beams ({max_beams}) exceeds the [lidar]'s {beams} beams; "
            f"lower max_beams to {beams} or less, or raise [lidar] beams"
        )
    if measurement == "lidar" and dropout >= 1:
        return (
            '[lidar] dropout = 1 returns no beam, so measurement = "lidar" never corrects '
            'the pose; lower dropout below 1, or use measurement = "pose"'
        )
    return None


def noise_level(name: str) -> NoiseParams:
    """A named noise level, or a scaled one: ``"high"``, ``"high*4"``, ``"medium*0.5"``.

    ``LEVEL*K`` multiplies every key of ``LEVEL`` by ``K`` (a finite number >= 0) and clips
    each to its range (``high*16`` has ``pose = 1``, the top of ``[noise] pose``).

    Raises:
        ValueError: one line, for an unknown level or a bad factor.
    """
    base, star, factor = name.partition("*")
    base = base.strip()
    if base not in NOISE_LEVELS:
        hint = suggest(base, NOISE_LEVELS, "levels are " + ", ".join(NOISE_LEVELS))
        raise ValueError(f"unknown noise level '{base}'; {hint}; scale one as 'high*4'")
    level = NOISE_LEVELS[base]
    if not star:
        return level
    try:
        k = float(factor)
    except ValueError:
        k = math.nan
    if not math.isfinite(k) or k < 0:
        raise ValueError(
            f"noise level {cut(name)}: the factor after '*' must be a finite number >= 0, "
            f"got '{factor.strip()}'"
        )
    values = {}
    for key, (_, rule) in settings(NoiseParams).items():
        values[key] = float(min(max(getattr(level, key) * k, rule.lo), rule.hi))
    return NoiseParams(**values)


def check(table: str, key: str, value: Any) -> float:
    """``value`` as a float if ``[table] key`` admits it; ``ValueError`` (one line) if not.

    The message starts with ``[table] key``; callers prefix where the value came from.
    """
    schema = settings(TABLES[table])
    if key not in schema:
        hint = suggest(key, schema, f"valid keys are: {', '.join(schema)}")
        raise ValueError(f"unknown key {cut(key)} in [{table}]; {hint}")
    _, rule = schema[key]
    where = f"[{table}] {key}"
    if rule.choices:
        if not isinstance(value, str) or value not in rule.choices:
            # the value itself, cut to one short line: a long word is still shown (and a
            # near miss suggested), another type is named with its value
            got = cut(value) if isinstance(value, str) else f"{type(value).__name__} {cut(value)}"
            word = isinstance(value, str) and len(value) <= 100  # difflib is quadratic
            hint = suggest(value, rule.choices, "") if word else ""
            raise ValueError(f"{where} must be {rule.rule}, got {got}{'; ' + hint if hint else ''}")
        return value  # type: ignore[return-value]
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number, not {type(value).__name__} ({cut(value)})")
    try:
        x = float(value)
    except OverflowError:
        # str() of an integer past 4,300 digits is itself an error: count those by log10
        big = abs(int(value))
        digits = len(str(big)) if big.bit_length() <= 14_000 else math.floor(math.log10(big)) + 1
        raise ValueError(f"{where} must be {rule.rule}, got a {digits:,}-digit integer") from None
    if math.isnan(x) or (math.isinf(x) and not rule.allow_inf):
        raise ValueError(f"{where} must be a finite number, got {cut(value)}")
    if not rule.admits(x):
        shown = value if len(repr(value)) <= 30 else f"{x:g}"
        raise ValueError(f"{where} must be {rule.rule}, got {shown!r}")
    return x


def argument(table: str, key: str, value: Any) -> float:
    """`check` for a Python keyword argument: ``value`` as a float, or an
    `apf_robot.errors.ArgumentError` naming the keyword
    (``fill_speed=-1: [planner] fill_speed must be > 0, got -1``)."""
    from apf_robot.errors import ArgumentError

    try:
        return check(table, key, value)
    except ValueError as exc:
        shown = repr(value) if len(repr(value)) <= 30 else type(value).__name__
        raise ArgumentError(f"{key}={shown}: {exc}") from None


def key_table() -> dict[str, str]:
    """Which table each key belongs to, for flat overrides such as ``fill_speed=3``.

    Keys that occur in more than one table are left out (they must be qualified).
    """
    seen: dict[str, list[str]] = {}
    for table, cls in TABLES.items():
        for key in settings(cls):
            seen.setdefault(key, []).append(table)
    return {k: v[0] for k, v in seen.items() if len(v) == 1}


_PLAIN = re.compile(r"[0-9]+(?:\.[0-9]*)?|\.[0-9]+")


def plain_number(text: str) -> float:
    """``text`` as a number if it is a plain ASCII decimal (``4``, ``0.5``, ``.5``; at most 30
    characters), else NaN: an environment variable is read as strictly as a world file, where
    ``float()`` would also take ``" 4 "``, ``"1_000"``, ``"+4e0"`` and other scripts' digits."""
    return float(text) if len(text) <= 30 and _PLAIN.fullmatch(text) else math.nan
