"""A robot that survives (issue 16): no crash at any value in range, no tunnelling, the EKF
and its gating, the escalating recovery with its caps and budget, scaled noise levels, and
the one home of the trial record (issue 14)."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
from types import SimpleNamespace

import numpy as np
import pytest
from helpers import world_from

from apf_robot import params as P
from apf_robot.cli import main
from apf_robot.maze.world import load_world
from apf_robot.outcomes import REACHED, STUCK
from apf_robot.params import EstimatorParams, NoiseParams, RecoveryParams, RobotParams
from apf_robot.robot import estimate
from apf_robot.robot import recovery as R
from apf_robot.robot.discretize import Discretizer, FreeSpace, Relocaliser
from apf_robot.robot.estimate import EKF, PoseEstimate
from apf_robot.robot.frame import Frame
from apf_robot.robot.trial import COUNTS, FIELDS, ContinuousTrial, robot_counts
from apf_robot.runs import run_robot, with_noise

ROOM = """
#######
#S....#
#.....#
#.....#
#....G#
#######
"""

# ------------------------------------------------------------------ scaled noise levels


def test_a_scaled_level_multiplies_every_key_and_clips_it_to_its_range():
    # high: wheel_speed 0.17, wheel_bias 0.02, pose 0.10, heading 0.05, push 2/min, 1.5 N s
    four = P.noise_level("high*4")
    assert dataclasses.astuple(four) == pytest.approx((0.68, 0.08, 0.4, 0.2, 8.0, 6.0))
    sixteen = P.noise_level("high*16")  # wheel_speed 2.72 -> 1, pose 1.6 -> 1 (their tops)
    assert dataclasses.astuple(sixteen) == pytest.approx((1.0, 0.32, 1.0, 0.8, 32.0, 24.0))
    assert P.noise_level("high") is P.NOISE_LEVELS["high"]
    assert P.noise_level("medium*0") == NoiseParams()


@pytest.mark.parametrize(
    "name, words",
    [
        ("hgh*2", "unknown noise level 'hgh'; did you mean 'high'?"),
        ("high*x", "the factor after '*' must be a finite number >= 0, got 'x'"),
        ("high*-1", "got '-1'"),
        ("high*inf", "got 'inf'"),
        ("high*nan", "got 'nan'"),
    ],
)
def test_a_bad_scaled_level_is_one_line(name, words):
    with pytest.raises(ValueError, match=words.replace("*", r"\*").replace("?", r"\?")):
        P.noise_level(name)


def test_study_levels_accept_scaled_levels_and_refuse_repeats(capsys):
    assert P.parse_levels("none, high*2,high*4") == ["none", "high*2", "high*4"]
    with pytest.raises(ValueError, match="distinct"):
        P.parse_levels("high*2,high*2")
    assert main(["study", "u_trap", "--levels", "high*zz"]) == 2
    err = capsys.readouterr().err
    assert "got 'zz'" in err and len(err.strip().splitlines()) == 1


def test_a_level_replaces_the_world_table_and_single_keys_override_it(make_world):
    w = load_world(make_world(ROOM, "[noise]\npose = 0.5\npush_rate = 3\n"))
    low, level = with_noise(w, "low")
    assert level == "low" and low.table("noise") == P.NOISE_LEVELS["low"]  # push_rate gone
    swept, _ = with_noise(w, "high*2", {"pose": 0.05})
    assert swept.table("noise").pose == 0.05 and swept.table("noise").heading == 0.1
    assert with_noise(w, None)[0].table("noise").pose == 0.5  # the world's own


def test_a_sweep_task_applies_noise_the_same_way(make_world):
    from apf_robot.sweep.spec import Task, WorldSource
    from apf_robot.sweep.tasks import task_world

    path = make_world(ROOM, "[noise]\npose = 0.5\n")
    task = Task(
        world=WorldSource(name="room", source=str(path), text=path.read_text()),
        mode="continuous",
        params=(("noise.pose", 0.05),),
        seed=0,
        simulations=1,
        trials=1,
        max_steps=100,
        noise="low",
    )
    got = task_world(task).table("noise")
    want, _ = with_noise(load_world(path), "low", {"pose": 0.05})
    assert got == want.table("noise") and got.push_rate == 0 and got.pose == 0.05


# ------------------------------------------------------------------ no crash, no tunnel

VIOLENT = "[noise]\nwheel_speed = 1\nwheel_bias = 0.5\npose = 1\nheading = 3.14\n"


def test_the_top_of_every_noise_range_never_crashes_and_counts_its_failures(make_world):
    # the crash: an estimate off the map became "(-1, 2, 0) is outside a space"
    w = load_world(make_world(ROOM, VIOLENT + "push_rate = 600\npush_impulse = 100\n")).with_params(
        continuous={"time_limit_s": 120}
    )
    for kind in ("ekf", "constant_gain"):
        ts = run_robot(w, trials=3, seed=3, max_steps=300, kind=kind).trials
        assert sum(t.localization_failures for t in ts) > 0, kind
        assert sum(t.pushes for t in ts) > 100, kind
        assert max(t.max_penetration_m for t in ts) <= 0.01, kind


def test_the_discretizer_never_reports_a_cell_off_the_map():
    from apf_robot.method.space import StateSpace

    d = Discretizer(Frame(0.5), StateSpace(3, 3, 2), None, 0.05, 0.75, 0.75)
    assert not d.update(-0.3, 0.75) and not d.update(0.75, 9.0) and d.cell == (1, 1)
    assert d.update(1.25, 0.75) and d.cell == (1, 2)


def test_an_estimate_in_a_shut_door_is_put_back_at_a_quarter_cell_inside_its_cell():
    # 0.5 m cells; row 1 is "#S.D.G#": the door at (1, 3) is x 1.5-2.0 m, y 0.5-1.0 m. The
    # reported cell (1, 2) is x 1.0-1.5 m; a margin of 0.3 m is more than a quarter cell, so
    # the put-back point lies 0.125 m inside the border: x = 1.5 - 0.125 = 1.375 m
    world = world_from("#######\n#S.D.G#\n#K#####\n#######")
    free = FreeSpace(Frame(0.5), world.walls, world.door_mask)
    door = (1.75, 0.75)
    assert not free.contains(*door, False) and free.contains(*door, True)
    assert not free.contains(1.25, 1.25, True)  # the wall below the reported cell
    assert not free.contains(-0.1, 0.75, True) and not free.contains(1.25, 9.0, True)  # off
    moved = []
    body = SimpleNamespace(seen=(*door, 0.0), relocate=lambda x, y: moved.append((x, y)))
    reloc = Relocaliser(free, 0.3)
    assert reloc.check(body, (1, 2), False) == (1.375, 0.75, True)
    assert reloc.check(body, (1, 2), False) == (1.375, 0.75, False)  # the same excursion
    assert moved == [(1.375, 0.75)] * 2
    assert reloc.check(body, (1, 2), True) is None  # the door open: free space
    assert reloc.check(body, (1, 2), False)[2]  # a new excursion


@pytest.mark.parametrize("mass", [1.0, 0.01])
def test_violent_pushes_never_sink_the_disc_more_than_a_centimetre(make_world, mass):
    # 600 pushes a minute of 100 N s, the tops of their ranges, and no pose noise
    w = load_world(
        make_world(
            ROOM,
            f"[robot]\nmass = {mass}\n[noise]\npush_rate = 600\npush_impulse = 100\n",
        )
    ).with_params(continuous={"time_limit_s": 60})
    # the pushes often fling the robot to the goal: many short trials
    trials = run_robot(w, trials=40, seed=0, max_steps=500, record_poses=True).trials
    assert sum(t.pushes for t in trials) > 400 and sum(t.speed_clips for t in trials) > 0
    assert 0 < max(t.max_penetration_m for t in trials) <= 0.01
    # the true centre never left the free cells (rows 1..4, cols 1..5) by more than 1 cm
    poses = np.concatenate([t.poses for t in trials])
    x, y = poses[:, 1], poses[:, 2]
    r = 0.105 - 0.01
    assert x.min() >= 0.5 + r and x.max() <= 3.0 - r
    assert y.min() >= 0.5 + r and y.max() <= 2.5 - r


# ------------------------------------------------------------------------------ the EKF


def test_ekf_standing_still_is_the_bayesian_mean_of_its_measurements():
    # no motion, no slip: the posterior of a Gaussian prior N(x0, s0^2) after n measurements
    # with variance R is (x0/s0^2 + sum z/R) / (1/s0^2 + n/R), variance 1/(1/s0^2 + n/R)
    noise = NoiseParams(pose=0.2, heading=0.1)
    ekf = EKF(1.0, 2.0, 0.0, RobotParams(), noise, slip=0.0)
    s0 = 0.3
    ekf.pxx = ekf.pyy = s0**2
    ekf.phh = 0.05**2
    rng = np.random.default_rng(0)
    zs = rng.normal(0, 1, (25, 3)) * (0.2, 0.2, 0.1) + (1.0, 2.0, 0.0)
    for z in zs:
        ekf.update(0.0, 0.0, 0.05, tuple(z))
    n, rxy = len(zs), 0.2**2
    want_x = (1.0 / s0**2 + zs[:, 0].sum() / rxy) / (1 / s0**2 + n / rxy)
    want_y = (2.0 / s0**2 + zs[:, 1].sum() / rxy) / (1 / s0**2 + n / rxy)
    assert ekf.x == pytest.approx(want_x, abs=1e-9) and ekf.y == pytest.approx(want_y, abs=1e-9)
    assert ekf.std_m == pytest.approx(math.sqrt(1 / (1 / s0**2 + n / rxy)), rel=1e-9)


@pytest.mark.parametrize("v, w", [(0.2, 0.5), (0.2, -1.3), (0.2, 0.0)])
def test_ekf_predicts_with_the_velocity_motion_model(v, w):
    # an exact arc (or a line): x' = x - v/w sin h + v/w sin(h + w dt), ...; a measurement
    # equal to it leaves the prediction alone, so the estimate is exactly the arc's end
    x, y, h, dt = 1.0, 2.0, 0.7, 0.8
    if w:
        want = (
            x - v / w * math.sin(h) + v / w * math.sin(h + w * dt),
            y + v / w * math.cos(h) - v / w * math.cos(h + w * dt),
            h + w * dt,
        )
    else:
        want = (x + v * dt * math.cos(h), y + v * dt * math.sin(h), h)
    ekf = EKF(x, y, h, RobotParams(), NoiseParams(pose=0.1, heading=0.1), slip=0.05)
    got = ekf.update(v, w, dt, want)
    assert got == pytest.approx(want, abs=1e-12)
    assert ekf.std_m > 0  # the slip widened the covariance


def _arc(state, u, dt):
    """The velocity motion model, written again here: the pose after ``u = (v, w)``."""
    x, y, h = state
    v, w = u
    if abs(w) < 1e-9:
        return np.array([x + v * dt * math.cos(h), y + v * dt * math.sin(h), h])
    return np.array(
        [
            x - v / w * math.sin(h) + v / w * math.sin(h + w * dt),
            y + v / w * math.cos(h) - v / w * math.cos(h + w * dt),
            h + w * dt,
        ]
    )


def _jacobian(f, at, eps=1e-4):
    at = np.asarray(at, dtype=float)
    cols = []
    for i in range(len(at)):
        d = np.zeros_like(at)
        d[i] = eps
        cols.append((f(at + d) - f(at - d)) / (2 * eps))
    return np.array(cols).T


@pytest.mark.parametrize("v, w", [(0.2, 0.8), (0.15, -2.0), (0.2, 0.0)])
def test_ekf_covariance_is_propagated_with_the_models_jacobians(v, w):
    # P' = G P G^T + V M V^T with G, V the motion model's Jacobians (finite differences
    # here) and M the wheel-slip variances of v = (l + r)/2, w = (r - l)/b
    robot = RobotParams()
    slip, dt, pose = 0.1, 0.5, (1.0, 2.0, 0.4)
    ekf = EKF(*pose, robot, NoiseParams(pose=0.1), slip=slip)
    p0 = np.array([[0.01, 0.002, 0.001], [0.002, 0.02, -0.003], [0.001, -0.003, 0.05]])
    ekf.pxx, ekf.pxy, ekf.pxh, ekf.pyy, ekf.pyh, ekf.phh = p0[
        [0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]
    ]
    ekf.predict(v, w, dt)
    g = _jacobian(lambda s: _arc(s, (v, w), dt), pose)
    vj = _jacobian(lambda u: _arc(pose, u, dt), (v, w))
    b = robot.wheel_separation
    left, right = v - b * w / 2, v + b * w / 2
    var_v = slip**2 * (left**2 + right**2) / 4
    var_w = slip**2 * (left**2 + right**2) / b**2
    want = g @ p0 @ g.T + vj @ np.diag([var_v, var_w]) @ vj.T
    got = np.array(
        [
            [ekf.pxx, ekf.pxy, ekf.pxh],
            [ekf.pxy, ekf.pyy, ekf.pyh],
            [ekf.pxh, ekf.pyh, ekf.phh],
        ]
    )
    assert got == pytest.approx(want, abs=1e-7)


def test_the_ekf_predicts_from_the_wheels_odometry(make_world):
    # wheels 40 % off their commands, a 2 cm position measurement: the EKF follows what the
    # wheels did (odometry), so its estimate stays within about 8 mm (rms) of the truth;
    # predicting from the commands instead, it would be 3.4 cm off (measured), the
    # constant-gain filter 1 cm
    path = make_world(ROOM, "[noise]\nwheel_speed = 0.4\npose = 0.02\nheading = 0.01\n")
    errs = {}
    for kind in ("ekf", "constant_gain"):
        t = run_robot(path, trials=1, seed=0, record_poses=True, kind=kind).trials[0]
        d = t.poses[:, 1:3] - t.estimates[:, 1:3]
        errs[kind] = float(np.sqrt(np.mean(np.sum(d * d, axis=1))))
    assert errs["ekf"] < 0.015 and errs["ekf"] < 0.8 * errs["constant_gain"]


def test_ekf_beats_the_constant_gain_filter_on_a_driving_robot():
    # exact odometry, noisy measurements (0.1 m): the constant-gain filter's error is
    # 0.1 sqrt(0.3 / 1.7) = 0.042 m (its formula); the EKF, trusting odometry, does far better
    rng = np.random.default_rng(1)
    noise = NoiseParams(pose=0.1, heading=0.05)
    ekf = EKF(0.0, 0.0, 0.0, RobotParams(), noise, slip=0.02)
    cg = PoseEstimate(0.0, 0.0, 0.0, 0.3)
    x = y = h = 0.0
    errs: dict[str, list[float]] = {"ekf": [], "cg": []}
    for k in range(4000):
        v, w = 0.2, 0.3 * math.sin(k / 200)
        x, y, h = x + v * 0.05 * math.cos(h), y + v * 0.05 * math.sin(h), h + w * 0.05
        z = (x + 0.1 * rng.normal(), y + 0.1 * rng.normal(), h + 0.05 * rng.normal())
        for name, est in (("ekf", ekf), ("cg", cg)):
            ex, ey, _ = est.update(v, w, 0.05, z)
            if k > 200:
                errs[name].append(math.hypot(ex - x, ey - y) / math.sqrt(2))
    rms = {k: math.sqrt(np.mean(np.square(v))) for k, v in errs.items()}
    assert rms["cg"] == pytest.approx(0.1 * math.sqrt(0.3 / 1.7), rel=0.15)
    assert rms["ekf"] < 0.5 * rms["cg"]


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
def test_the_ekfs_compiled_step_equals_its_plain_python_step_bit_for_bit():
    # the EKF's step runs compiled by numba (a state array) or as plain Python (a list):
    # the same IEEE operations, so every estimate and covariance entry is the same double,
    # over turns, straight runs (|w| <= TINY_TURN), wall contact, pushes and predict-only
    from apf_robot.engine import numba_copy

    rng = np.random.default_rng(3)
    noise = NoiseParams(pose=0.03, heading=0.0175)
    plain = EKF(0.5, 1.5, 0.2, RobotParams(), noise, slip=0.05)
    jit = EKF(0.5, 1.5, 0.2, RobotParams(), noise, slip=0.05)
    plain.st, plain.step = [float(v) for v in plain.st], estimate.ekf_step
    jit.st, jit.step = np.array(jit.st, dtype=np.float64), numba_copy(estimate.ekf_step)
    for k in range(3000):
        v = 0.2 * rng.random()
        w = float(rng.choice([0.0, 1e-7, rng.normal()]))
        z = tuple(float(c) for c in rng.normal([0.5, 1.5, 0.2], 0.05))
        pressed = bool(rng.random() < 0.1)
        if k % 500 == 7:
            plain.pushed(0.5)
            jit.pushed(0.5)
        if k % 3:
            got = [est.update(v, w, 0.05, z, pressed) for est in (plain, jit)]
            assert got[0] == got[1]
        else:
            plain.predict(v, w, 0.05, pressed)
            jit.predict(v, w, 0.05, pressed)
        assert [float(c) for c in plain.st] == [float(c) for c in jit.st]


def test_a_cell_change_counts_only_while_the_ekf_is_confident(make_world):
    path = make_world(ROOM, "[noise]\npose = 0.05\n")
    w = load_world(path).with_params(recovery={"budget_s": 20})
    assert run_robot(w, trials=1, seed=0).trials[0].outcome == REACHED
    unsure = w.with_params(estimator={"confidence_m": 1e-6})  # never confident enough
    t = run_robot(unsure, trials=1, seed=0).trials[0]
    assert (t.outcome, t.steps) == (STUCK, 1)  # the start's decision, never another
    old = unsure.with_params(estimator={"kind": "constant_gain"})  # no covariance, no gate
    assert run_robot(old, trials=1, seed=0).trials[0].outcome == REACHED


def test_the_estimator_is_chosen_in_the_world_file(make_world):
    path = make_world(ROOM, '[noise]\npose = 0.05\n[estimator]\nkind = "constant_gain"\n')
    w = load_world(path)
    assert w.table("estimator") == EstimatorParams(kind="constant_gain")
    a = run_robot(w, trials=1, seed=0, record_poses=True).trials[0]
    b = run_robot(w, trials=1, seed=0, record_poses=True, kind="ekf").trials[0]
    assert not np.array_equal(a.estimates, b.estimates)


# ------------------------------------------------------------------------- recovery


def test_recovery_is_due_exactly_at_its_thresholds():
    rec = R.Recovery(RecoveryParams(), RobotParams())  # after_s 10, contact_s 2
    assert rec.due(10.0, None) and rec.due(9.999, None) is None
    assert rec.due(3.0, pressed_since=1.0) == "pressed against a wall"  # exactly 2 s
    assert rec.due(2.999, pressed_since=1.0) is None
    off = R.Recovery(RecoveryParams(enabled=0), RobotParams())
    assert off.due(100.0, 0.0) is None


def test_recovery_climbs_the_ladder_with_each_phase_capped():
    robot = RobotParams()  # 0.22 m/s, 2.84 rad/s
    rec = R.Recovery(RecoveryParams(), robot)
    still, behind = (1.0, 1.0, 0.0), (0.0, 1.0)  # a robot that never moves; waypoint behind
    # 1. wait 2 s
    assert rec.start(10.0, 1.0, 1.0) == "wait"
    assert rec.command(11.99, still, behind) == (0.0, 0.0) and rec.active
    rec.command(12.0, still, behind)
    assert not rec.active
    # 2. back up: at most 2 x 0.15 m / 0.11 m/s = 2.727 s, when it cannot back
    assert rec.start(22.0, 1.0, 1.0) == "back up"
    cap = 2 * 0.15 / (0.5 * 0.22)
    assert rec.command(22.0 + cap - 0.01, still, behind) == (-0.11, -0.11)
    rec.command(22.0 + cap + 0.01, still, behind)
    assert not rec.active
    # 3. rotate: at most pi / 2.84 + 1 = 2.106 s, when it cannot turn
    assert rec.start(40.0, 1.0, 1.0) == "rotate"
    turn = math.pi / 2.84 + 1.0
    left, right = rec.command(40.0 + turn - 0.01, still, behind)
    assert left == -right != 0 and rec.active
    rec.command(40.0 + turn + 0.01, still, behind)
    assert not rec.active
    # 4. re-plan: no phase, at once; then round again
    assert rec.start(50.0, 1.0, 1.0) == "re-plan" and not rec.active
    assert rec.start(60.0, 1.0, 1.0) == "wait" and rec.count == 5
    rec.command(62.0, still, behind)
    rec.progress(63.0)  # a cell change starts the ladder again
    assert rec.start(73.0, 1.0, 1.0) == "wait"


def test_backing_up_stops_once_far_enough():
    rec = R.Recovery(RecoveryParams(), RobotParams())
    rec.rung = 1
    assert rec.start(0.0, 1.0, 1.0) == "back up"
    assert rec.command(0.5, (0.86, 1.0, 0.0), (3.0, 1.0)) == (-0.11, -0.11)  # 0.14 m
    rec.command(0.6, (0.849, 1.0, 0.0), (3.0, 1.0))  # 0.151 m: done
    assert not rec.active


def test_the_recovery_budget_counts_stalled_time_across_cell_changes():
    rec = R.Recovery(RecoveryParams(after_s=10, budget_s=5), RobotParams())
    rec.progress(12.0)  # stalled 0..12 beyond after_s: 2 s
    assert rec.stalled(12.0) == 2.0
    assert not rec.spent(24.999) and rec.spent(25.0)  # 2 + (25 - 12 - 10) = 5: exactly
    rec.progress(30.0)
    assert rec.stalled(30.0) == 2.0 + 8.0


# ----------------------------------------------------------- one home of the trial record


def test_the_trial_record_is_derived_everywhere_from_its_fields(tmp_path):
    from apf_robot.sweep.tasks import COLUMNS

    t = ContinuousTrial(steps=3, outcome="reached", max_penetration_m=0.0012345678)
    d = t.to_dict()
    assert tuple(d) == FIELDS and d["max_penetration_m"] == 0.001235
    assert "decisions" not in d and "poses" not in d
    cols = dict(COLUMNS)
    assert all(k in cols for k in FIELDS) and cols["localization_failures"] == "int64"
    assert cols["max_penetration_m"] == "float64"
    assert {"localization_failures", "speed_clips", "recoveries"} <= set(COUNTS)
    two = [t, ContinuousTrial(recoveries=2, max_penetration_m=0.004)]
    sums = robot_counts(two)
    assert sums["recoveries"] == 2 and sums["max_penetration_m"] == 0.004  # a maximum
    run = run_robot("u_trap", trials=1)
    doc = run.to_dict()
    assert doc["trials"][0] == {"trial": 1, **run.trials[0].to_dict()}


# ------------------------------------------- penetration on the geometry (issue 24, item 4)

OFFICE = "worlds/maps/office.toml"


def _office_solid(world, door_open=False):
    """What the disc collides with, built here from the map's own polygons: the obstacle
    pixels' polygons, the frame around the image and the door rectangle while shut."""
    import shapely

    occ = world.occupancy
    w, h = occ.size
    frame = shapely.box(-1, -1, w + 1, h + 1).difference(shapely.box(0, 0, w, h))
    parts = [occ.walls, frame] + ([] if door_open or occ.door is None else [occ.door])
    return shapely.union_all(parts)


def _wall_point_beside_a_wall_cell(world, solid, radius, cell_size):
    """A point whose planning cell is a wall (the inflated cells) while the disc of
    ``radius`` there overlaps the polygons by 3 cm: the first such one along the map's rows."""
    import shapely

    rows, cols = world.shape
    for r in range(rows):
        for c in range(cols):
            if not world.walls[r, c]:
                continue
            x, y = (c + 0.5) * cell_size, (r + 0.5) * cell_size
            p = shapely.Point(x, y)
            if solid.contains(p):
                continue
            d = solid.distance(p)
            if 0.06 < d < radius + 0.05:  # clear of the polygons by a few cm
                # move towards the nearest wall point until the overlap is 3 cm
                q = shapely.ops.nearest_points(p, solid)[1]
                ux, uy = (q.x - x) / d, (q.y - y) / d
                step = d - (radius - 0.03)
                return x + ux * step, y + uy * step
    raise AssertionError("no wall cell beside a polygon")


def test_penetration_is_the_disc_against_the_maps_polygons_not_its_cells():
    import shapely
    import shapely.ops  # noqa: F401

    from apf_robot.robot.geometry import build

    world = load_world(OFFICE)
    cell = world.table("continuous").cell_size
    cw = build(world, cell)
    radius = RobotParams().radius
    solid = _office_solid(world)
    # a disc clear of the polygons by 1 cm whose centre lies in a wall cell (the planning
    # cells are inflated): 0, where the cells said radius + its depth in the cell
    rows, cols = np.nonzero(world.walls)
    f = np.linspace(0.1, 0.9, 9)
    xs = ((cols[:, None, None] + f[None, :, None]) * cell + 0 * f[None, None, :]).ravel()
    ys = ((rows[:, None, None] + 0 * f[None, :, None]) + f[None, None, :]).ravel() * cell
    gap = shapely.distance(shapely.points(xs, ys), solid)
    k = int(np.argmax(gap > radius + 0.01))
    assert gap[k] > radius + 0.01
    clear = (float(xs[k]), float(ys[k]))
    assert not FreeSpace(cw.frame, world.walls, world.door_mask).contains(*clear, False)
    assert cw.penetration(*clear, radius) == 0.0
    # a disc overlapping a wall by 3 cm (placed so, shapely measures it here)
    x, y = _wall_point_beside_a_wall_cell(world, solid, radius, cell)
    want = radius - solid.distance(shapely.Point(x, y))
    assert want == pytest.approx(0.03, abs=1e-9)
    assert cw.penetration(x, y, radius) == pytest.approx(want, abs=1e-9)
    # a centre inside a wall polygon: the radius plus its depth below the polygon's edge
    inside = solid.representative_point()
    deep = radius + solid.boundary.distance(inside)
    assert cw.penetration(inside.x, inside.y, radius) == pytest.approx(deep, abs=1e-9)


def test_the_loop_reports_the_depth_of_a_disc_driven_into_a_map_wall():
    # the robot placed overlapping a wall of the office map by 3 cm and driven one control
    # tick into it: the trial's max_penetration_m is its depth against the map's polygons
    # (shapely, here) after the tick, or pymunk's contact depth, whichever is deeper; at most
    # the placed 3 cm plus a tick's travel, and not the radius a wall cell would give
    import shapely
    import shapely.ops  # noqa: F401

    from apf_robot.maze.model import maze_model
    from apf_robot.robot import loop as L
    from apf_robot.robot.body import Body
    from apf_robot.robot.noise import Noise
    from apf_robot.robot.recovery import Recovery

    world = load_world(OFFICE)
    model = maze_model(world)
    params = world.table("continuous")
    radius = RobotParams().radius
    solid = _office_solid(world)
    x, y = _wall_point_beside_a_wall_cell(world, solid, radius, params.cell_size)
    q = shapely.ops.nearest_points(shapely.Point(x, y), solid)[1]
    heading = math.atan2(q.y - y, q.x - x)  # facing the wall
    run = L._Loop(
        world,
        np.zeros(model.n_states),
        max_steps=10,
        seed=0,
        simulation=0,
        params=params,
        robot=RobotParams(),
        controller=world.table("controller"),
        recovery=world.table("recovery"),
        noise=NoiseParams(),
        estimator=EstimatorParams(),
        lidar=None,
        noise_seed=0,
        model=model,
        record_poses=False,
        observer=None,
    )
    body = Body(run.cworld, RobotParams(), params, Noise(NoiseParams(), 0, 0), (x, y, heading))
    disc = Discretizer(run.frame, model.space, world.key, params.hysteresis, *world_start(run))
    tr = L._Trial(body, disc, Recovery(world.table("recovery"), RobotParams()), None)
    tr.waypoint = (q.x + 2 * (q.x - x), q.y + 2 * (q.y - y))  # beyond the wall
    tr.reloc = SimpleNamespace(check=lambda *a: None)
    run._tick(tr)
    bx, by, _ = body.true
    after = max(0.0, radius - solid.distance(shapely.Point(bx, by)))
    assert 0.02 < after < 0.05
    assert tr.max_penetration_m == pytest.approx(after, abs=1e-9)
    assert max(tr.max_penetration_m, body.phys.max_penetration_m) < 0.05


def world_start(run):
    return run.frame.centre(*run.world.start)


def test_a_pressed_disc_adds_its_speed_squared_to_the_forward_variance():
    # robot/estimate.py: against a wall the wheels' odometry says nothing of the motion, so
    # the forward speed's variance grows by v^2. Heading 0, w = 0: x moves by v dt, and
    # P_xx gains (dt cos 0)^2 (mv + v^2) against (dt)^2 mv: the difference is (v dt)^2
    from apf_robot.robot.estimate import EKF

    v, dt = 0.2, 0.05
    free = EKF(1.0, 2.0, 0.0, RobotParams(), NoiseParams(), slip=0.1)
    pressed = EKF(1.0, 2.0, 0.0, RobotParams(), NoiseParams(), slip=0.1)
    free.predict(v, 0.0, dt, pressed=False)
    pressed.predict(v, 0.0, dt, pressed=True)
    assert pressed.pxx - free.pxx == pytest.approx((v * dt) ** 2, rel=1e-12)
    assert pressed.pyy == free.pyy  # sideways: cos(pi/2)-weighted, nothing added


def test_confidence_holds_at_exactly_the_limit():
    # [estimator] confidence_m is "at most": a standard deviation equal to it counts
    from apf_robot.robot.estimate import confident

    class Estimate:
        std_m = 0.25  # exact in binary

    assert confident(Estimate(), 0.25)
    assert not confident(Estimate(), math.nextafter(0.25, 0.0))
    assert confident(None, 0.0)
