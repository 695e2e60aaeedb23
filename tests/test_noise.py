"""An imperfect robot: the noise model against its definitions, the estimate against theory,
pushes in pymunk, recovery, determinism, and the planner's stream left alone."""

import gc
import json
import math

import numpy as np
import pytest

from apf_robot.cli import main
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.outcomes import OUTCOMES, REACHED, STUCK
from apf_robot.params import NOISE_LEVELS, NoiseParams, RecoveryParams, RobotParams
from apf_robot.robot import loop, noise
from apf_robot.robot.estimate import PoseEstimate
from apf_robot.robot.frame import Frame
from apf_robot.robot.geometry import build
from apf_robot.robot.noise import Noise
from apf_robot.robot.physics import Physics
from apf_robot.runs import run_robot

# ------------------------------------------------------------- the noise model's definitions


def test_wheel_noise_is_multiplicative_with_the_given_std():
    n = Noise(NoiseParams(wheel_speed=0.05), seed=1, simulation=0)
    n.start_trial()
    draws = np.array([n.wheels(0.2, -0.1) for _ in range(20000)])
    # actual = commanded * (1 + e), e ~ N(0, 0.05^2), independently per wheel
    rel = draws / np.array([0.2, -0.1]) - 1
    assert np.allclose(rel.mean(axis=0), 0, atol=0.002)
    assert np.allclose(rel.std(axis=0), 0.05, rtol=0.03)
    assert abs(np.corrcoef(rel.T)[0, 1]) < 0.03
    assert n.wheels(0.0, 0.0) == (0.0, 0.0)  # a wheel at rest stays at rest


def test_wheel_bias_is_fixed_within_a_trial_and_varies_across_trials():
    n = Noise(NoiseParams(wheel_bias=0.02), seed=2, simulation=0)
    biases = []
    for _ in range(4000):
        n.start_trial()
        a, b = n.wheels(0.1, 0.1), n.wheels(0.1, 0.1)
        assert a == b  # no per-tick noise: the same bias all trial long
        left, right = a
        biases.append(right / left)
    # right/left = (1 + b/2) / (1 - b/2) ~ 1 + b with b ~ N(0, 0.02^2)
    b = np.log(np.array(biases))
    assert abs(b.mean()) < 0.002 and b.std() == pytest.approx(0.02, rel=0.05)


def test_pushes_are_a_poisson_process_in_random_directions():
    rate = 3.0  # per minute
    n = Noise(NoiseParams(push_rate=rate, push_impulse=0.8), seed=3, simulation=0)
    n.start_trial()
    minutes = 2000
    pushes, per_minute = [], np.zeros(minutes)
    for t in np.arange(0.05, minutes * 60, 0.05):
        due = n.pushes(float(t))
        pushes += due
        per_minute[int(t // 60)] += len(due)
    j = np.array(pushes)
    expected = rate * minutes
    assert abs(len(j) - expected) < 4 * math.sqrt(expected)
    # Poisson counts: variance equals the mean (regular intervals would give almost none)
    assert 0.85 < per_minute.var() / per_minute.mean() < 1.15
    assert np.allclose(np.hypot(j[:, 0], j[:, 1]), 0.8)
    angles = np.arctan2(j[:, 1], j[:, 0])
    assert abs(np.mean(np.cos(angles))) < 0.05 and abs(np.mean(np.sin(angles))) < 0.05


def test_measurements_have_the_given_std():
    n = Noise(NoiseParams(pose=0.03, heading=0.02), seed=4, simulation=0)
    z = np.array([n.measure(1.0, 2.0, 0.5) for _ in range(20000)])
    assert np.allclose(z.mean(axis=0), [1.0, 2.0, 0.5], atol=0.002)
    assert np.allclose(z.std(axis=0), [0.03, 0.03, 0.02], rtol=0.03)


def test_zero_noise_draws_nothing_and_changes_nothing():
    n = Noise(NoiseParams(), seed=5, simulation=0)
    n.start_trial()
    assert not (n.wheels_on or n.sensing_on or n.pushes_on)
    assert n.wheels(0.13, 0.2) == (0.13, 0.2) and n.pushes(1e9) == []


def test_one_component_does_not_shift_another():
    # switching pushes on must not change the wheel draws (separate sub-streams)
    a = Noise(NoiseParams(wheel_speed=0.1), seed=6, simulation=2)
    b = Noise(NoiseParams(wheel_speed=0.1, push_rate=5, push_impulse=1), seed=6, simulation=2)
    for n in (a, b):
        n.start_trial()
    b.pushes(100.0)
    assert [a.wheels(0.1, 0.1) for _ in range(50)] == [b.wheels(0.1, 0.1) for _ in range(50)]


def test_draws_across_blocks_are_the_streams_numbers_one_at_a_time():
    """Past the first block the wheels and the measurements still take the stream's next
    numbers in order, replayed here one draw at a time from the documented sub-streams."""
    seed, sim = 3, 1
    n = Noise(NoiseParams(wheel_speed=0.1, pose=0.03, heading=0.01), seed, sim)
    n.start_trial()

    def part(k):
        ss = np.random.SeedSequence(seed, spawn_key=(sim, 2, k))
        return np.random.Generator(np.random.PCG64(ss))

    wheels, sense = part(0), part(2)
    for _ in range(2 * noise.BLOCK + 5):
        el, er = (float(wheels.standard_normal()) for _ in range(2))
        assert n.wheels(0.2, 0.1) == (0.2 * (1 + 0.1 * el), 0.1 * (1 + 0.1 * er))
        ex, ey, eh = (float(sense.standard_normal()) for _ in range(3))
        assert n.measure(1.0, 2.0, 0.5) == (1.0 + 0.03 * ex, 2.0 + 0.03 * ey, 0.5 + 0.01 * eh)


def test_noise_draws_leave_the_garbage_collector_idle():
    """A control tick's draws allocate no object the garbage collector tracks for long: the
    blocks of small lists they replaced made the noisy robot's runs collect about 100 times
    per 40,000 ticks (once the whole heap), where the noiseless robot's collected about
    once (docs/speed.md)."""
    n = Noise(NoiseParams(wheel_speed=0.1, pose=0.03, heading=0.01), seed=2, simulation=0)
    n.start_trial()
    runs = []

    def count(phase, info):
        if phase == "stop":
            runs.append(info["generation"])

    gc.collect()
    gc.callbacks.append(count)
    try:
        for _ in range(3 * noise.BLOCK):  # three blocks of each stream
            n.wheels(0.2, 0.1)
            n.measure(1.0, 2.0, 0.5)
    finally:
        gc.callbacks.remove(count)
    # the 2 x 3 x 4,096 small lists of the former blocks made 31 collections here
    assert len(runs) <= 2, runs


# --------------------------------------------------------------------------- the estimate


def test_estimate_error_matches_the_constant_gain_filter_theory():
    # a robot standing still, white measurement noise s: the filter's error has standard
    # deviation s * sqrt(k / (2 - k)) (an AR(1) process x <- (1-k) x + k e)
    s, k = 0.05, 0.3
    rng = np.random.default_rng(0)
    est = PoseEstimate(0.0, 0.0, 0.0, k)
    errs = []
    for _ in range(40000):
        zx, zy = rng.normal(0, s, 2)
        x, y, _ = est.update(0.0, 0.0, 0.05, (zx, zy, 0.0))
        errs.append(x)
    assert np.std(errs[100:]) == pytest.approx(s * math.sqrt(k / (2 - k)), rel=0.03)


def test_estimate_follows_commanded_motion_between_measurements():
    est = PoseEstimate(0.0, 0.0, 0.0, 0.3)
    # measurements agree with the commanded motion: the estimate tracks it exactly
    for i in range(1, 41):
        t = 0.05 * i
        x, y, h = est.update(0.2, 0.0, 0.05, (0.2 * t, 0.0, 0.0))
    assert (x, y, h) == pytest.approx((0.4, 0.0, 0.0), abs=1e-12)


# ----------------------------------------------------------------------------- pushes


def test_a_push_changes_the_robots_velocity_in_pymunk():
    w = load_world("open_room")
    start = Frame(0.5).centre(5, 5)
    quiet = Physics(build(w, 0.5), RobotParams(), (*start, 0.0))
    pushed = Physics(build(w, 0.5), RobotParams(), (*start, 0.0))
    pushed.push(0.0, 1.5)  # N s, along +y, on a 1 kg robot: +1.5 m/s at once
    assert pushed.body.velocity.y == pytest.approx(1.5 / RobotParams().mass)
    for _ in range(30):
        quiet.step(0.0, 0.0)
        pushed.step(0.0, 0.0)
    dy = pushed.pose[1] - quiet.pose[1]
    assert 0.02 < dy < 0.2  # it slid, and the drive's friction cap stopped it
    assert pushed.pose[0] == pytest.approx(quiet.pose[0], abs=1e-6)


def test_pushes_are_counted_and_move_the_robot_off_its_line():
    w = load_world("u_trap")
    u = potential(maze_model(w))
    base = run_robot(w, trials=1, seed=0, field=u, record_poses=True)
    kicked = run_robot(
        w,
        trials=1,
        seed=0,
        field=u,
        record_poses=True,
        noise={"push_rate": 30, "push_impulse": 2.0},
    )
    t = kicked.trials[0]
    assert t.pushes > 0 and base.trials[0].pushes == 0
    assert not np.array_equal(t.poses[:50], base.trials[0].poses[:50])


# ------------------------------------------------------------------------------ recovery


def test_recovery_fires_on_a_robot_pinned_against_a_wall(monkeypatch, make_world):
    # a faulty controller that always drives straight ahead pins the robot to the wall in
    # front of it; the recoveries climb the ladder (wait, back up, rotate, re-plan) and
    # round again, until the trial's recovery budget is spent
    path = make_world(
        """
    #####
    #S..#
    #...#
    #..G#
    #####
    """,
        "[recovery]\nbudget_s = 40\n",
    )
    w = load_world(path)
    steer = loop.wheel_speeds  # the faulty controller always heads for a point due east
    monkeypatch.setattr(
        loop, "wheel_speeds", lambda pose, wp, robot, ctl: steer(pose, (99.0, pose[1]), robot, ctl)
    )
    r = run_robot(w, trials=1, seed=0, record_poses=True)
    t = r.trials[0]
    p = RecoveryParams(budget_s=40)
    assert t.outcome == STUCK and t.recoveries >= 4 and t.collisions >= 1
    # stuck once the stalled time (beyond after_s since the last cell change) reaches 40 s:
    # the last cell change comes within the first few seconds
    assert p.after_s + p.budget_s <= t.sim_time_s < p.after_s + p.budget_s + 10
    # pressed against the wall, the disc overlaps it by pymunk's slop, not more than 1 cm
    assert 0 < t.max_penetration_m <= 0.01
    # and it really backed off the wall: x fell by about backup_m after the first contact
    x = t.poses[:, 1]
    face = 4 * 0.5 - 0.105  # the wall at column 4, minus the radius
    first = int(np.argmax(x > face - 0.02))
    assert x[first:].min() < face - 0.8 * p.backup_m


def test_recovery_rescues_a_robot_that_only_drives_straight(monkeypatch, make_world):
    # a controller that cannot steer drives into the wall; the recovery's turn towards the
    # waypoint is what gets it going again, so the trial ends at the goal
    path = make_world("""
    #####
    #S..#
    #...#
    #..G#
    #####
    """)
    w = load_world(path)
    monkeypatch.setattr(loop, "wheel_speeds", lambda pose, wp, robot, ctl: (0.22, 0.22))
    t = run_robot(w, trials=1, seed=0).trials[0]
    assert t.recoveries >= 1 and t.outcome == REACHED
    monkeypatch.setattr(loop.Recovery, "start", lambda self, t, x, y: None)  # no recovery
    t = run_robot(w, trials=1, seed=0).trials[0]
    assert t.recoveries == 0 and t.outcome == STUCK


def test_a_robot_that_cannot_move_spends_its_budget_then_ends_stuck(make_world):
    path = make_world(
        """
    ######
    #S..G#
    ######
    """,
        "[robot]\nmax_speed = 0\n[recovery]\nafter_s = 4\nbudget_s = 10\n",
    )
    w = load_world(path)
    t = run_robot(w, trials=1, seed=0).trials[0]
    # at 4 s a wait (2 s, to 6 s), at 10 s a back-up (capped at 0 s: it cannot move); the
    # stalled time (from 4 s on) reaches the 10 s budget at 14 s, within one 0.05 s tick
    assert (t.outcome, t.recoveries) == (STUCK, 2)
    assert 14 - 1e-6 <= t.sim_time_s < 14.06
    # with recoveries off the robot only waits: stuck at the same time, no recovery
    off = load_world(path).with_params(recovery={"enabled": 0})
    t = run_robot(off, trials=1, seed=0).trials[0]
    assert (t.outcome, t.recoveries) == (STUCK, 0) and 14 - 1e-6 <= t.sim_time_s < 14.06


# ------------------------------------------------------------------ zero noise, determinism


def test_zero_noise_is_the_ideal_robot():
    w = load_world("u_trap")
    u = potential(maze_model(w))
    ideal = run_robot(w, trials=3, seed=5, field=u, record_poses=True)
    zeros = run_robot(w, trials=3, seed=5, field=u, record_poses=True, noise=NoiseParams())
    none = run_robot(w, trials=3, seed=5, field=u, record_poses=True, noise="none")
    grid = run_waterflow(
        maze_model(w),
        u,
        simulations=1,
        trials=3,
        max_steps=10000,
        seed=5,
        fill_speed=2.0,
        record_paths=True,
    )
    for i in range(3):
        a, b, c = ideal.trials[i], zeros.trials[i], none.trials[i]
        assert np.array_equal(a.poses, b.poses) and np.array_equal(a.poses, c.poses)
        path = grid.paths[0][i]
        assert a.decisions == list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
        assert (a.deviations, a.misreports, a.pushes, a.recoveries) == (0, 0, 0, 0)


def test_a_table_of_zeros_gives_the_same_json_as_no_table(make_world, tmp_path, capsys):
    picture = """
    ########
    #S.....#
    #..##..#
    #.....G#
    ########
    """
    plain = make_world(picture, name="plain")
    zeros = make_world(
        picture, "[noise]\nwheel_speed = 0\npose = 0.0\npush_rate = 0\n", name="zeros"
    )
    docs = []
    for w in (plain, zeros):
        out = tmp_path / f"{w.stem}.json"
        assert (
            main(
                [
                    "run",
                    str(w),
                    "--mode",
                    "continuous",
                    "--trials",
                    "2",
                    "--out",
                    str(out),
                    "--quiet",
                ]
            )
            == 0
        )
        doc = json.loads(out.read_text())
        for k in ("world", "world_file", "wall_time_s", "real_time_factor"):
            doc.pop(k)
        docs.append(doc)
    assert docs[0] == docs[1]


def test_same_seed_same_json_under_noise(tmp_path, capsys):
    outs = []
    for name in ("a", "b"):
        out = tmp_path / f"{name}.json"
        assert (
            main(
                [
                    "run",
                    "u_trap",
                    "--mode",
                    "continuous",
                    "--noise",
                    "high",
                    "--trials",
                    "3",
                    "--seed",
                    "4",
                    "--out",
                    str(out),
                    "--quiet",
                ]
            )
            == 0
        )
        doc = json.loads(out.read_text())
        doc.pop("wall_time_s")
        doc.pop("real_time_factor")
        outs.append(doc)
    assert outs[0] == outs[1]
    assert outs[0]["parameters"]["noise_level"] == "high"
    assert sum(t["misreports"] for t in outs[0]["trials"]) > 0  # the noise did something


def test_noise_never_touches_the_planners_stream():
    # two noise seeds, one planner seed: where the robot lands where it was sent, both make
    # exactly the grid's decisions, although their noise (and so their poses) differ
    w = load_world("u_trap")
    m = maze_model(w)
    u = potential(m)
    grid = run_waterflow(
        m, u, simulations=1, trials=3, max_steps=10000, seed=8, fill_speed=2.0, record_paths=True
    )
    runs = [
        run_robot(
            w, trials=3, seed=8, field=u, noise="low", noise_seed=s, record_poses=True, model=m
        )
        for s in (1, 2)
    ]
    for i in range(3):
        a, b = runs[0].trials[i], runs[1].trials[i]
        assert a.deviations == b.deviations == 0
        path = grid.paths[0][i]
        expect = list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
        assert a.decisions == b.decisions == expect
        assert not np.array_equal(a.poses, b.poses)


# ----------------------------------------------------------------- what it does to the method


@pytest.fixture(scope="module")
def key_door_learned():
    w = load_world("key_door")
    m = maze_model(w)
    g = run_waterflow(
        m, potential(m), simulations=1, trials=70, max_steps=10000, seed=0, fill_speed=2.0
    )
    return w, m, g.fields[0]


def test_medium_noise_transfer_reaches_the_goal_in_95_percent(key_door_learned):
    w, m, field = key_door_learned
    r = run_robot(w, trials=50, seed=0, field=field, noise="medium", model=m)
    reached = [t.outcome == REACHED for t in r.trials]
    assert sum(reached) >= 0.95 * 50
    assert {t.outcome for t in r.trials} <= set(OUTCOMES)
    assert sum(t.pushes for t in r.trials) > 0  # the medium level does push


def test_high_noise_trials_stay_bounded(key_door_learned):
    w, m, field = key_door_learned
    r = run_robot(w, trials=8, seed=1, field=field, noise="high", model=m, max_steps=400)
    limit = w.param("continuous", "time_limit_s")
    for t in r.trials:
        assert t.outcome in OUTCOMES and t.steps <= 400 and t.sim_time_s <= limit + 0.1
    assert sum(t.misreports for t in r.trials) > 0


def test_levels_grow_in_every_component():
    names = ["none", "low", "medium", "high"]
    for key in ("wheel_speed", "wheel_bias", "pose", "heading", "push_rate", "push_impulse"):
        values = [getattr(NOISE_LEVELS[n], key) for n in names]
        assert values == sorted(values) and values[0] == 0 and values[-1] > 0, key


# ------------------------------------------------------------------- the command line


def test_noise_is_for_the_robot_only(capsys):
    assert main(["run", "u_trap", "--noise", "low", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--noise is for the robot" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "u_trap", "--mode", "continuous", "--noise", "loud"]) == 2
    err = capsys.readouterr().err
    assert "unknown noise level 'loud'" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "u_trap", "--mode", "continuous", "--noise", "high*x"]) == 2
    err = capsys.readouterr().err
    assert "the factor after '*' must be a finite number >= 0, got 'x'" in err


def test_compare_under_noise_adds_its_counts(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert (
        main(
            [
                "compare",
                "u_trap",
                "--trials",
                "2",
                "--seed",
                "1",
                "--noise",
                "high*4",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    n = doc["noise"]
    assert n["level"] == "high*4" and n["parameters"]["pose"] == 4 * NOISE_LEVELS["high"].pose
    trials = doc["continuous"]["trials"]
    for key in ("deviations", "misreports", "collisions", "pushes", "recoveries"):
        assert n["learning"][key] == sum(t[key] for t in trials), key
    assert n["transfer"]["misreports"] == doc["transfer"]["misreports"]
    assert doc["agreement"]["fraction"] < 1.0  # high noise parts robot from grid
    out2 = tmp_path / "c2.json"
    assert main(["compare", "u_trap", "--trials", "2", "--out", str(out2), "--quiet"]) == 0
    assert "noise" not in json.loads(out2.read_text())


def test_study_writes_its_json_and_figure_and_ignores_the_worker_count(tmp_path, capsys):
    docs = []
    for workers in ("1", "2"):
        out = tmp_path / f"w{workers}"
        assert (
            main(
                [
                    "study",
                    "u_trap",
                    "--levels",
                    "none,high*4",
                    "--trials",
                    "4",
                    "--simulations",
                    "2",
                    "--transfer-trials",
                    "3",
                    "--workers",
                    workers,
                    "--out-dir",
                    str(out),
                ]
            )
            == 0
        )
        assert (out / "study.png").stat().st_size > 10000
        doc = json.loads((out / "study.json").read_text())
        doc.pop("wall_time_s")
        docs.append(doc)
    assert docs[0] == docs[1]
    captured = capsys.readouterr()
    assert captured.err.count("study: level") == 4  # one line per level when not a terminal
    assert "none" in captured.out and "transfer" in captured.out
    doc = docs[0]
    assert [lv["level"] for lv in doc["levels"]] == ["none", "high*4"]
    none, high = doc["levels"]
    assert none["learning"]["agreement"]["fraction"] == 1.0  # the ideal robot is the grid
    assert none["learning"]["counts"]["misreports"] == 0 < high["learning"]["counts"]["misreports"]
    assert len(none["learning"]["steps"]["median"]) == 4
    assert len(none["transfer"]["steps"]["median"]) == 3


def test_study_refuses_bad_output_before_any_work(tmp_path, capsys):
    afile = tmp_path / "f"
    afile.write_text("x")
    assert main(["study", "u_trap", "--out-dir", str(afile)]) == 2
    assert "is not a folder" in capsys.readouterr().err
    assert main(["study", "u_trap", "--out-dir", str(tmp_path / "a" / "b")]) == 2
    assert "cannot create this folder" in capsys.readouterr().err
    assert main(["study", "u_trap", "--levels", "low,meduim"]) == 2
    assert "did you mean 'medium'?" in capsys.readouterr().err
