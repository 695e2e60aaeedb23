"""Tests that each name one behaviour and fail when it breaks.

Each of these behaviours could once be broken without any test going red (issue 11): the
strict local-minimum test, the deviation counter, the new-contact collision rule, the
controller's turn-in-place and saturation branches, mid-trial field snapshots in
recordings and the split between random streams; and a few more found the same way. The
expected numbers are worked out by hand or counted independently of the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import world_from

from apf_robot.errors import WorldError
from apf_robot.grid.baselines import run_random_walk
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.params import ControllerParams, NoiseParams, RobotParams
from apf_robot.robot import loop, noise
from apf_robot.robot.control import wheel_speeds
from apf_robot.robot.frame import Frame
from apf_robot.robot.geometry import build
from apf_robot.robot.physics import Physics
from apf_robot.runs import run_robot

# ------------------------------------------------ (a) the strict local-minimum test, eq. 8

# the paper's Fig. 2 chain I A B C D E G, forward / backward only
I, A, B, C, D, E, G = range(7)  # noqa: E741 - the figure's names


def chain() -> TabularModel:
    idx = np.arange(7)
    blocked = np.stack([idx == 6, idx == 0], axis=1)
    nxt = np.stack([np.minimum(idx + 1, 6), np.maximum(idx - 1, 0)], axis=1)
    reward = np.zeros(7)
    reward[G] = 10.0
    return TabularModel(
        idx[:, None].astype(float),
        nxt,
        blocked,
        reward,
        np.zeros(7, bool),
        idx == G,
        I,
        ("forward", "backward"),
        ("x",),
    )


def one_decision(field, state, v=2.0, u=0.0):
    p = WaterFlowPlanner.from_model(chain(), fill_speed=v)
    return p.decide(field, np.array([0]), np.array([state]), np.array([u]))


def test_a_state_level_with_its_lowest_neighbour_is_not_raised():
    # U(D) == U(E) == 3 < U(C): D is not *below* every neighbour, so eq. 8 leaves it alone
    # and the agent walks on to E (the strict test U(s) < min U(s'))
    field = np.array([[9.0, 8.0, 7.0, 5.0, 3.0, 3.0, 0.0]])
    before = field.copy()
    d = one_decision(field, D)
    assert not d.raised[0] and d.new_value[0] == 3.0
    assert np.array_equal(field, before)
    assert d.next_state[0] == E
    # a hair lower than E and it is a local minimum, raised to v * U(E)
    field[0, D] = math.nextafter(3.0, 0.0)
    d = one_decision(field, D)
    assert d.raised[0] and field[0, D] == 6.0


def test_a_plateau_with_the_goal_beyond_is_crossed_without_filling():
    # a flat stretch A..E (all 4.0) before the goal: no state on it is below all its
    # neighbours, so walking it raises nothing (each decision breaks the tie forward)
    field = np.array([[9.0, 4.0, 4.0, 4.0, 4.0, 4.0, 0.0]])
    raised = [bool(one_decision(field, s, u=0.0).raised[0]) for s in (A, B, C, D, E)]
    assert raised == [False] * 5
    assert field.tolist() == [[9.0, 4.0, 4.0, 4.0, 4.0, 4.0, 0.0]]


# ------------------------------------------------------------- (b) the deviation counter

ROOM = """
######
#S...#
#....#
#...G#
######
"""


def test_deviations_count_the_cells_entered_other_than_the_planned_one(monkeypatch):
    """A faulty controller refuses to go east when it can go south: each time the planner
    sends the robot east from a cell with a free cell below, the robot enters that cell
    instead (a deviation); in the bottom row it obeys. The count is checked against the
    controller's own tally and against the decisions as logged (the state each decision
    starts from is where the robot really got to)."""
    w = world_from(ROOM)
    frame = Frame(w.param("continuous", "cell_size"))
    free = ~w.walls
    steer = loop.wheel_speeds
    script = {"waypoint": None, "target": None, "swaps": 0}

    def faulty(pose, waypoint, robot, ctl):
        if waypoint != script["waypoint"]:  # a new decision: choose where to go, once
            script["waypoint"], script["target"] = waypoint, waypoint
            r, c = frame.cell(pose[0], pose[1])
            if frame.cell(*waypoint) == (r, c + 1) and free[r + 1, c]:
                script["target"] = frame.centre(r + 1, c)
                script["swaps"] += 1
        return steer(pose, script["target"], robot, ctl)

    monkeypatch.setattr(loop, "wheel_speeds", faulty)
    t = run_robot(w, trials=1, seed=0, record_poses=True).trials[0]
    assert t.outcome == "reached"
    space = maze_model(w).space
    planned = [p for _, p in t.decisions]
    landed = [s for s, _ in t.decisions[1:]] + [space.index(*w.goal)]
    assert t.deviations == sum(p != s for p, s in zip(planned, landed, strict=True))
    # and from the true poses alone: the cells the robot's centre passed through, in order
    visited = [frame.cell(x, y) for _, x, y, _ in t.poses]
    visited = [c for i, c in enumerate(visited) if i == 0 or c != visited[i - 1]]
    sent = [space.cell(p)[:2] for p in planned]
    assert len(visited) == len(sent) + 1
    assert t.deviations == sum(a != b for a, b in zip(sent, visited[1:], strict=True))
    assert t.deviations == script["swaps"]  # every swap, and nothing else, deviated
    # by hand: sent east twice from column 1 (rows 1 and 2), it went south both times;
    # in the bottom row it obeyed: 2 deviations in 5 decisions
    assert (t.deviations, t.steps) == (2, 5)


def test_an_ideal_robot_that_goes_where_it_is_sent_has_no_deviations():
    w = world_from(ROOM)
    t = run_robot(w, trials=1, seed=0).trials[0]
    assert t.outcome == "reached" and t.deviations == 0 and t.steps == 5


# ------------------------------------------------------ (c) the new-contact collision rule

BOX = """
#######
#S....#
#....G#
#.....#
#######
"""


def pressed(p: Physics, left: float, right: float, seconds: float) -> None:
    for _ in range(int(seconds * 60)):
        p.step(left, right)


def test_a_collision_counts_once_when_contact_begins_and_again_on_each_new_touch():
    w = world_from(BOX)
    robot = RobotParams()
    p = Physics(build(w, 0.5), robot, (*Frame(0.5).centre(2, 3), 0.0))
    pressed(p, 0.22, 0.22, 6)  # into the east wall, and keep pushing
    assert p.in_contact and p.collisions == 1
    pressed(p, 0.22, 0.22, 4)  # still pressed: still one
    assert p.collisions == 1
    pressed(p, -0.22, -0.22, 1)  # back off: contact ends, the count stays
    assert not p.in_contact and p.collisions == 1
    pressed(p, 0.22, 0.22, 3)  # touch again: a new collision
    assert p.in_contact and p.collisions == 2
    pressed(p, -0.22, -0.22, 1)
    pressed(p, 0.22, 0.22, 3)
    assert p.collisions == 3


def test_pressing_into_a_corner_is_one_collision():
    # two walls touched at once (two segments, two contacts) are still one contact event
    w = world_from(BOX)
    robot = RobotParams()
    p = Physics(build(w, 0.5), robot, (*Frame(0.5).centre(2, 3), -math.pi / 4))
    pressed(p, 0.22, 0.22, 8)  # north-east, into the corner at x = 3.0, y = 0.5
    x, y, _ = p.pose
    assert 3.0 - x == pytest.approx(robot.radius, abs=0.015)  # against the east wall
    assert y - 0.5 == pytest.approx(robot.radius, abs=0.015)  # and the north wall
    assert p.in_contact and p.collisions == 1


# ------------------------------------------------ (d), (e) the controller's two branches

ROBOT, CTL = RobotParams(), ControllerParams()  # 0.22 m/s, 2.84 rad/s, 0.16 m; gains 4, 1


def at(bearing: float, dist: float = 1.0) -> tuple[float, float]:
    return (dist * math.cos(bearing), dist * math.sin(bearing))


@pytest.mark.parametrize("bearing", [0.7, 1.5, 2.5, -0.7, -2.0])
def test_beyond_turn_in_place_the_robot_turns_on_the_spot(bearing):
    # heading error beyond 0.6 rad: no forward motion, the wheels turn opposite at equal
    # speed; with heading gain 1 and |err| < 2.75 nothing saturates: omega = err, each
    # wheel 0.08 * err
    ctl = ControllerParams(heading_gain=1.0)
    left, right = wheel_speeds((0.0, 0.0, 0.0), at(bearing), ROBOT, ctl)
    assert left == -right
    assert right == pytest.approx(0.5 * 0.16 * bearing, rel=1e-12)


def test_just_inside_turn_in_place_the_robot_drives_and_turns():
    # err 0.5 rad: v = min(0.22, 1 * 1) * cos 0.5 = 0.19307, omega = min(2.84, 4 * 0.5) = 2;
    # half = 0.08 * 2 = 0.16: wheels 0.03307 and 0.35307, scaled by 0.22 / 0.35307
    left, right = wheel_speeds((0.0, 0.0, 0.0), at(0.5), ROBOT, CTL)
    v = 0.22 * math.cos(0.5)
    scale = 0.22 / (v + 0.16)
    assert left == pytest.approx((v - 0.16) * scale, rel=1e-12)
    assert right == pytest.approx(0.22, rel=1e-12)


def test_at_exactly_turn_in_place_the_robot_still_drives():
    # "beyond this heading error, no forward motion": at the threshold itself it drives
    dx, dy = at(0.9)
    a = math.atan2(dy, dx)
    err = math.atan2(math.sin(a), math.cos(a))  # the wrapped heading error, by hand
    ctl = ControllerParams(turn_in_place=err, heading_gain=0.1)
    left, right = wheel_speeds((0.0, 0.0, 0.0), (dx, dy), ROBOT, ctl)
    v, half = 0.22 * math.cos(err), 0.5 * 0.16 * 0.1 * err
    assert (left, right) == pytest.approx((v - half, v + half), rel=1e-12)


@pytest.mark.parametrize("sign", [1, -1])
def test_a_saturated_wheel_scales_both_and_keeps_the_turn_ratio(sign):
    # err 0.3 rad, 2 m away: v = 0.22 cos 0.3 = 0.210173, omega = 4 * 0.3 = 1.2 rad/s,
    # half = 0.08 * 1.2 = 0.096: wheels 0.114173 and 0.306173; the fast one exceeds
    # 0.22, so both are multiplied by 0.22 / 0.306173 (the turn ratio stays)
    left, right = wheel_speeds((0.0, 0.0, 0.0), at(sign * 0.3, 2.0), ROBOT, CTL)
    v, half = 0.22 * math.cos(0.3), 0.096
    slow, fast = (v - half) * 0.22 / (v + half), 0.22
    expect = (slow, fast) if sign > 0 else (fast, slow)
    assert (left, right) == pytest.approx(expect, rel=1e-12)
    assert max(abs(left), abs(right)) == pytest.approx(0.22, rel=1e-12)
    assert min(left, right) / max(left, right) == pytest.approx((v - half) / (v + half))


def test_a_turn_in_place_faster_than_the_wheels_is_scaled_to_max_speed():
    # err 1.2 rad: omega = min(2.84, 4.8) = 2.84, half = 0.08 * 2.84 = 0.2272 > 0.22: both
    # wheels scaled to exactly -0.22 and +0.22
    left, right = wheel_speeds((0.0, 0.0, 0.0), at(1.2), ROBOT, CTL)
    assert (left, right) == pytest.approx((-0.22, 0.22), rel=1e-12)


def test_below_saturation_the_wheels_are_not_scaled():
    # err 0.1 rad, 0.1 m away: v = min(0.22, 0.1) cos 0.1 = 0.0995004, omega = 0.4,
    # half = 0.032: wheels 0.0675004, 0.1315004, both below 0.22
    left, right = wheel_speeds((0.0, 0.0, 0.0), at(0.1, 0.1), ROBOT, CTL)
    v = 0.1 * math.cos(0.1)
    assert (left, right) == pytest.approx((v - 0.032, v + 0.032), rel=1e-12)


# ----------------------------------------------- (f) mid-trial field snapshots, recordings


class Fills:
    """Counts, for a plain run, the decision number of every fill (a raised minimum)."""

    def __init__(self):
        self.decision_no = 0
        self.trial_fills: list[list[int]] = [[]]
        self.trial_last: list[int] = []

    def decision(self, state, planned, raised, old, new, field):
        self.decision_no += 1
        if raised:
            self.trial_fills[-1].append(self.decision_no)

    def trial_end(self, steps, outcome, collisions, raised, field):
        assert len(self.trial_fills[-1]) == raised
        self.trial_last.append(self.decision_no)
        self.trial_fills.append([])


def test_recordings_snapshot_the_field_every_250_fills_within_a_trial(tmp_path):
    rr = pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from apf_robot.files.recording import FIELD_EVERY, Recorder

    w = load_world("key_door")
    m = maze_model(w)
    u = potential(m)
    kw = dict(simulations=1, trials=3, max_steps=10000, seed=0, fill_speed=2.0)
    fills = Fills()
    run_waterflow(m, u, observer=fills, **kw)
    per_trial = fills.trial_fills[:-1]
    assert FIELD_EVERY == 250
    assert max(len(f) for f in per_trial) > FIELD_EVERY  # trial 1 fills 375 minima
    # expected snapshots (step timeline): the start, every 250th fill of a trial, each end
    expect = [0]
    for t, f in enumerate(per_trial):
        expect += f[FIELD_EVERY - 1 :: FIELD_EVERY] + [fills.trial_last[t]]

    path = tmp_path / "kd.rrd"
    rr.set_strict_mode(True)
    try:
        with Recorder(path, w, Frame(1.0), {"seed": 0}, u) as rec:
            run_waterflow(m, u, observer=rec, **kw)
    finally:
        rr.set_strict_mode(False)
    steps = {"/field/plane_0": [], "/field/plane_1": [], "/field/surface": []}
    for chunk in RrdReader(str(path)).stream():
        name = str(chunk.entity_path)
        if name in steps:
            steps[name] += chunk.to_record_batch().column("step").to_pylist()
    for name, got in steps.items():
        assert sorted(got) == expect, name
    assert len(expect) > 1 + 3 + 1  # at least one snapshot logged mid-trial


# ---------------------------------------------------- (g) the split between random streams


def draws(gen: np.random.Generator) -> tuple[float, ...]:
    return tuple(gen.random(6).tolist())


def test_the_streams_are_the_documented_spawn_keys():
    # (simulation, purpose) and (simulation, purpose, part) of SeedSequence(seed): the keys
    # are explicit so that a stream is the same whatever asks for it, in every version
    assert (seeding.PLANNER, seeding.RANDOM_WALK, seeding.PHYSICS) == (0, 1, 2)
    for seed, sim, purpose in ((0, 0, 0), (7, 3, 1), (123, 1, 2)):
        ss = np.random.SeedSequence(seed, spawn_key=(sim, purpose))
        assert draws(seeding.stream(seed, sim, purpose)) == draws(
            np.random.Generator(np.random.PCG64(ss))
        )
        for part in range(4):
            ss = np.random.SeedSequence(seed, spawn_key=(sim, purpose, part))
            assert draws(seeding.substream(seed, sim, purpose, part)) == draws(
                np.random.Generator(np.random.PCG64(ss))
            )


def test_streams_of_different_purposes_simulations_and_parts_differ():
    for seed in (0, 5):
        seen = {}
        for sim in range(3):
            for purpose in (seeding.PLANNER, seeding.RANDOM_WALK, seeding.PHYSICS):
                seen[(sim, purpose)] = draws(seeding.stream(seed, sim, purpose))
                for part in range(4):
                    seen[(sim, purpose, part)] = draws(seeding.substream(seed, sim, purpose, part))
        assert len(set(seen.values())) == len(seen)


def test_the_noise_draws_from_the_physics_parts_only():
    """Each noise component draws from its own part of the physics stream (wheels 0,
    bias 1, sensing 2, pushes 3), replayed here from the documented keys."""
    seed, sim = 4, 2

    def part(k):
        ss = np.random.SeedSequence(seed, spawn_key=(sim, 2, k))
        return np.random.Generator(np.random.PCG64(ss))

    p = NoiseParams(
        wheel_speed=0.1, wheel_bias=0.02, pose=0.03, heading=0.01, push_rate=6, push_impulse=1
    )
    n = noise.Noise(p, seed, sim)
    n.start_trial()
    b = 0.02 * float(part(1).standard_normal())
    assert (n.left_gain, n.right_gain) == (1 - b / 2, 1 + b / 2)
    e = part(0).standard_normal((noise.BLOCK, 2))[0]
    assert n.wheels(0.2, 0.1) == (
        0.2 * (1 + 0.1 * e[0]) * (1 - b / 2),
        0.1 * (1 + 0.1 * e[1]) * (1 + b / 2),
    )
    z = part(2).standard_normal((noise.BLOCK, 3))[0]
    assert n.measure(1.0, 2.0, 0.5) == (1.0 + 0.03 * z[0], 2.0 + 0.03 * z[1], 0.5 + 0.01 * z[2])
    pushes = part(3)
    first = float(pushes.exponential(10.0))  # 60 s / 6 pushes per minute
    assert n.next_push == first
    angle = float(pushes.uniform(0.0, 2.0 * math.pi))
    assert n.pushes(first) == [(math.cos(angle), math.sin(angle))]


def test_a_random_walk_draws_from_its_own_stream_not_the_planners():
    m = maze_model(load_world("u_trap"))
    walk = run_random_walk(m, simulations=2, max_steps=300, seed=3, record_paths=True)

    def replay(purpose, sim):
        rng = seeding.stream(3, sim, purpose)
        s, path = m.start, [m.start]
        for _ in range(300):
            a = min(int(rng.random() * m.n_actions), m.n_actions - 1)
            s = int(m.next_state[s, a])
            path.append(s)
            if m.terminal[s]:
                break
        return path

    for sim in range(2):
        got = walk.paths[sim][0].tolist()
        assert got == replay(seeding.RANDOM_WALK, sim)
        assert got != replay(seeding.PLANNER, sim)


def test_other_runs_with_the_same_seed_leave_a_grid_run_unchanged():
    w = load_world("u_trap")
    m = maze_model(w)
    u = potential(m)
    kw = dict(simulations=2, trials=3, max_steps=10000, seed=6, fill_speed=2.0)
    first = run_waterflow(m, u, **kw)
    run_random_walk(m, simulations=2, max_steps=500, seed=6)
    run_robot(w, trials=1, seed=6, noise="high", field=u, model=m)
    again = run_waterflow(m, u, **kw)
    assert np.array_equal(first.steps, again.steps)
    assert np.array_equal(first.fields, again.fields)


# ------------------------------------------------------------------ further behaviours


def test_an_agent_with_no_open_move_stays_put_and_raises_nothing():
    # a start whose every action is blocked: min U(s') is +inf, not a local minimum to
    # fill (raising it would write +inf into the field); the agent stays where it is
    model = TabularModel(
        np.array([[0.0], [1.0]]),
        np.array([[0, 0], [1, 0]]),
        np.array([[True, True], [True, False]]),
        np.array([0.0, 10.0]),
        np.zeros(2, bool),
        np.array([False, True]),
        0,
        ("a", "b"),
        ("x",),
    )
    field = np.array([[5.0, 0.0]])
    p = WaterFlowPlanner.from_model(model, 2.0)
    d = p.decide(field, np.array([0]), np.array([0]), np.array([0.5]))
    assert not d.raised[0] and d.next_state[0] == 0
    assert field.tolist() == [[5.0, 0.0]]


def test_the_reported_cell_changes_at_exactly_the_hysteresis_depth():
    # "inside the new cell by at least margin": 1/16 m is exact in binary, so the depth
    # 0.5625 - 0.5 equals the margin exactly
    from apf_robot.method.space import StateSpace
    from apf_robot.robot.discretize import Discretizer

    d = Discretizer(Frame(0.5), StateSpace(3, 3), None, 0.0625, 0.25, 0.25)
    assert not d.update(0.5624, 0.25) and d.cell == (0, 0)
    assert d.update(0.5625, 0.25) and d.cell == (0, 1)


@pytest.mark.parametrize(
    "limit, outcome, steps",
    [(1, "step_limit", 1), (3, "step_limit", 3), (5, "reached", 5), (6, "reached", 5)],
)
def test_a_robot_trial_stops_at_its_step_limit(limit, outcome, steps):
    # the room takes 5 decisions; with a limit of 1 or 3 the trial ends after exactly that
    # many, as a grid trial does; arriving at the goal on the last allowed step is reached
    t = run_robot(world_from(ROOM), trials=1, seed=0, max_steps=limit).trials[0]
    assert (t.outcome, t.steps, len(t.decisions)) == (outcome, steps, steps)


@pytest.mark.parametrize(
    "extra",
    [
        "[robot]\nradius = 0.25\n",
        "[continuous]\nhysteresis = 0.25\n",
        "[continuous]\ncell_size = 0.3\n[robot]\nradius = 0.15\n",
    ],
)
def test_a_robot_or_hysteresis_of_half_a_cell_does_not_fit(extra):
    # both must be *below* half a cell: at exactly half the robot touches both walls of a
    # corridor, and a hysteresis of half a cell never lets the reported cell change
    with pytest.raises(WorldError, match="half a cell|does not fit"):
        world_from(ROOM, extra)
    fits = extra.replace("0.25", "0.2499").replace("0.15", "0.1499")
    if "hysteresis" in fits:  # the controller's tolerance must fit beside it
        fits += "[controller]\ntolerance = 0.00001\n"
    assert world_from(ROOM, fits).shape == (5, 6)


def test_heading_noise_alone_is_sensed():
    # a noisy compass and a perfect position fix: the robot acts on an estimate all the same
    w = world_from(ROOM)
    t = run_robot(w, trials=1, seed=0, noise={"heading": 0.05}, record_poses=True).trials[0]
    assert t.estimates is not None and t.estimates.shape == t.poses.shape
    err = np.abs(t.estimates[:, 3] - t.poses[:, 3])
    assert 0 < err.max() < 0.5


def test_the_robot_counts_its_raised_minima_like_the_grid():
    # where the robot lands where it is sent it makes the grid's decisions, so it fills
    # the same minima, trial by trial
    w = load_world("u_trap")
    m = maze_model(w)
    u = potential(m)
    grid = run_waterflow(m, u, simulations=1, trials=1, max_steps=10000, seed=5, fill_speed=2.0)
    t = run_robot(w, trials=1, seed=5, field=u, model=m).trials[0]
    assert t.deviations == 0 and t.steps == grid.steps[0, 0]
    assert t.raised == grid.raised[0, 0] > 0


def test_the_estimate_corrects_its_heading_the_short_way_round():
    # believed 3.1 rad, measured -3.1 rad: the two are 2 pi - 6.2 = 0.0832 rad apart across
    # +-pi, not 6.2 rad; with gain 0.25 the estimate moves a quarter of that, to 3.1208
    from apf_robot.robot.estimate import PoseEstimate

    est = PoseEstimate(0.0, 0.0, 3.1, 0.25)
    _, _, h = est.update(0.0, 0.0, 0.05, (0.0, 0.0, -3.1))
    assert h == pytest.approx(3.1 + 0.25 * (2 * math.pi - 6.2), rel=1e-12)


def test_the_drive_clips_the_turn_rate_to_max_turn_rate():
    # wheels -0.2 and +0.2 m/s, 0.16 m apart: 2.5 rad/s, above a 1 rad/s limit
    from apf_robot.robot.physics import drive

    assert drive(-0.2, 0.2, RobotParams(max_turn_rate=1.0)) == (0.0, 1.0)
    assert drive(0.2, -0.2, RobotParams(max_turn_rate=1.0)) == (0.0, -1.0)
    assert drive(-0.2, 0.2, RobotParams()) == pytest.approx((0.0, 2.5))
    assert drive(0.5, 0.5, RobotParams()) == (0.22, 0.0)  # each wheel clipped to 0.22


def test_pushes_due_by_a_time_are_all_delivered_at_once():
    # a control tick that spans several push times delivers every one of them: one call at
    # t = 60 s gives exactly the pushes that many small steps give
    p = NoiseParams(push_rate=30, push_impulse=0.5)
    a, b = noise.Noise(p, 9, 0), noise.Noise(p, 9, 0)
    a.start_trial()
    b.start_trial()
    steps = [j for t in np.arange(0.01, 60.0, 0.01) for j in b.pushes(float(t))]
    steps += b.pushes(60.0)
    at_once = a.pushes(60.0)
    assert len(at_once) > 10 and at_once == steps
    assert a.next_push > 60.0


def test_a_brief_touch_does_not_count_as_pressed_later(monkeypatch):
    """A touch shorter than contact_s (2 s) starts no recovery, however long the trial
    runs after it: being pressed ends when the contact ends. The robot first backs into
    the west wall for 1.5 s (touching it after about 0.66 s), then drives normally."""
    w = world_from(BOX)
    steer = loop.wheel_speeds
    ticks = [0]

    def backs_first(pose, waypoint, robot, ctl):
        ticks[0] += 1
        return (-0.22, -0.22) if ticks[0] <= 30 else steer(pose, waypoint, robot, ctl)

    monkeypatch.setattr(loop, "wheel_speeds", backs_first)
    t = run_robot(w, trials=1, seed=0).trials[0]
    assert (t.outcome, t.collisions, t.recoveries) == ("reached", 1, 0)
    assert t.sim_time_s > 2 + 1.5  # the trial outlasted contact_s after the touch
