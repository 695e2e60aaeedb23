"""Localisation from the lidar: the particle filter's motion model, likelihood field and
resampling against Probabilistic Robotics' formulas and independent computations, and the
filter in the robot's loop."""

import math
import re

import numpy as np
import pytest
import shapely

from apf_robot.errors import InputError
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.outcomes import REACHED
from apf_robot.params import EstimatorParams, NoiseParams, RobotParams, noise_level
from apf_robot.robot import particle as pf
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import lidar_scan
from apf_robot.robot.loop import run_continuous

# ------------------------------------------------------------------ the odometry motion model


@pytest.mark.parametrize(
    "before, after, alphas",
    [
        ((1.0, 2.0, 0.3), (1.2, 2.1, 0.5), (0.1, 0.3, 0.02, 0.05)),  # forward, turning left
        # a longer move, turning the other way, the translation's noise mostly from alpha4
        ((0.0, 0.0, -2.0), (0.25, -1.0, -1.5), (0.3, 0.1, 0.005, 0.02)),
    ],
)
def test_motion_model_matches_table_5_6(before, after, alphas):
    """Table 5.6: each particle moves by rot1, trans, rot2 each less a zero-mean normal
    draw of variance alpha1 rot1^2 + alpha2 trans^2 (rotations) and alpha3 trans^2 +
    alpha4 (rot1^2 + rot2^2) (translation). The draws are seen from the output:
    the direction of the move from the heading is rot1 hat, its length trans hat, the
    heading change rot1 hat + rot2 hat (the translation's noise is kept small against it,
    so that no draw reverses the move)."""
    a1, a2, a3, a4 = alphas
    # the book's first three lines, written out here
    dx, dy = after[0] - before[0], after[1] - before[1]
    trans = math.hypot(dx, dy)
    rot1 = math.atan2(dy, dx) - before[2]
    rot2 = after[2] - before[2] - rot1
    var_r1 = a1 * rot1**2 + a2 * trans**2
    var_t = a3 * trans**2 + a4 * (rot1**2 + rot2**2)
    var_r2 = a1 * rot2**2 + a2 * trans**2
    n = 200_000
    rng = np.random.default_rng(5)
    px, py, ph = np.full(n, before[0]), np.full(n, before[1]), np.full(n, before[2])
    delta = pf.odometry_delta(before, after)
    assert delta == pytest.approx((rot1, trans, rot2), abs=1e-12)
    x, y, h = pf.sample_odometry(px, py, ph, delta, (a1, a2, a3, a4), rng.standard_normal((3, n)))
    r1_hat = np.arctan2(y - before[1], x - before[0]) - before[2]
    t_hat = np.hypot(x - before[0], y - before[1])
    turn = np.angle(np.exp(1j * (h - before[2])))
    assert r1_hat.mean() == pytest.approx(rot1, abs=4 * math.sqrt(var_r1 / n))
    assert r1_hat.var() == pytest.approx(var_r1, rel=0.02)
    assert t_hat.mean() == pytest.approx(trans, abs=4 * math.sqrt(var_t / n))
    assert t_hat.var() == pytest.approx(var_t, rel=0.02)
    assert turn.mean() == pytest.approx(rot1 + rot2, abs=4 * math.sqrt((var_r1 + var_r2) / n))
    assert turn.var() == pytest.approx(var_r1 + var_r2, rel=0.02)


def test_motion_model_backing_up_is_not_a_half_turn():
    """Backing up 0.1 m: rot1 is pi, but its noise is that of a 0 rad turn (Nav2's rule),
    so the heading's spread comes from the translation alone: 2 alpha2 trans^2."""
    a = (0.2, 0.2, 0.2, 0.2)
    before, after = (0.0, 0.0, 0.0), (-0.1, 0.0, 0.0)
    delta = pf.odometry_delta(before, after)
    assert abs(abs(delta[0]) - math.pi) < 1e-12
    n = 100_000
    g = np.random.default_rng(1).standard_normal((3, n))
    z = np.zeros(n)
    x, y, h = pf.sample_odometry(z, z, z, delta, a, g)
    assert x.mean() == pytest.approx(-0.1, abs=1e-3)
    assert h.var() == pytest.approx(2 * 0.2 * 0.1**2, rel=0.03)


# ------------------------------------------------------------------- the likelihood field


@pytest.mark.parametrize("name", ["key_door", "worlds/maps/office.toml"])
def test_likelihood_field_against_shapely_distances(name):
    """At 300 raster cells, the distance to the nearest obstacle surface by brute force: the
    minimum over every edge of the walls, the frame and (shut) the door, each edge a shapely
    LineString."""
    world = load_world(name)
    cw = build(world, world.param("continuous", "cell_size"))
    params = EstimatorParams()
    field = pf.likelihood_field(cw, params, 3.5)
    rng = np.random.default_rng(0)
    i = rng.integers(0, field.rows, 300)
    j = rng.integers(0, field.cols, 300)
    xs = field.x0 + (j + 0.5) * field.res
    ys = field.y0 + (i + 0.5) * field.res
    walls = [shapely.LineString(s) for s in cw.wall_segments()]
    door = [shapely.LineString(s) for s in cw.door_segments()]
    for door_open, edges in ((False, walls + door), (True, walls)):
        points = [shapely.Point(x, y) for x, y in zip(xs, ys, strict=True)]
        d = np.array([min(p.distance(e) for e in edges) for p in points])
        dd = np.minimum(d, 2.0)
        expect = np.log(0.5 * np.exp(-(dd**2) / (2 * 0.2**2)) + 0.5 / 3.5)
        assert np.allclose(field.log_p[door_open][i, j], expect, atol=1e-9)
    assert field.far == pytest.approx(math.log(0.5 * math.exp(-4 / 0.08) + 0.5 / 3.5))
    if cw.door.is_empty:
        return
    # inside the doorway: near the shut door's surface, farther from any surface once open
    c = cw.door.centroid
    k = int((c.y - field.y0) / field.res), int((c.x - field.x0) / field.res)
    assert field.log_p[0][k] > field.log_p[1][k] + 0.1


def test_scan_weights_are_the_sum_of_the_field_at_the_end_points():
    """Two beams, hand-placed: each end point's cell is looked up; off the raster it is
    ``far``."""
    raster = np.arange(12, dtype=float).reshape(3, 4)
    field = pf.LikelihoodField(0.0, 0.0, 1.0, 3, 4, (raster, -raster), -100.0)
    # a particle at (0.5, 0.5) facing +y: beam 0 (along the heading) of 1.0 m ends at
    # (0.5, 1.5): cell row 1, col 0 = 4; beam at -pi/2 (to its right, +x) of 2.0 m ends at
    # (2.5, 0.5): row 0, col 2 = 2; a beam of 9 m ends off the raster
    px, py, ph = np.array([0.5]), np.array([0.5]), np.array([math.pi / 2])
    ranges = np.array([1.0, 2.0, 9.0])
    bearings = np.array([0.0, -math.pi / 2, 0.0])
    w = pf.scan_log_weights(px, py, ph, ranges, bearings, field, False)
    assert w == pytest.approx([4.0 + 2.0 - 100.0])
    w = pf.scan_log_weights(px, py, ph, ranges, bearings, field, True)
    assert w == pytest.approx([-4.0 - 2.0 - 100.0])


# ------------------------------------------------------------------------------ resampling


def test_low_variance_resampling_by_hand():
    """Weights 1/2, 1/4, 1/8, 1/8 and 8 particles: the pointers r + m/8 fall 4, 2, 1 and 1
    times into the four cumulative intervals, whatever r in (0, 1/8) (table 4.4; at r = 0
    exactly a pointer falls on a boundary and stays left of it, the book's U > c)."""
    w = np.array([0.5, 0.25, 0.125, 0.125])
    w8 = np.repeat(w, 2) / 2  # 8 particles, pairs of equal weight
    for r in (1e-9, 0.03, 0.1249):
        idx = pf.low_variance(w8, r)
        counts = np.bincount(idx // 2, minlength=4)
        assert counts.tolist() == [4, 2, 1, 1]
    # uneven weights: each count is floor or ceil of n w, and its mean over r is n w
    w = np.array([0.1, 0.35, 0.05, 0.5])
    n = w.size
    rs = (np.arange(1000) + 0.5) / 1000 / n
    counts = np.array([np.bincount(pf.low_variance(w, r), minlength=n) for r in rs])
    assert np.all((counts == np.floor(n * w)) | (counts == np.ceil(n * w)))
    assert counts.mean(axis=0) == pytest.approx(n * w, abs=5e-3)
    # r = 0.05: the pointers 0.05, 0.3, 0.55, 0.8 against the cumulative weights 0.1, 0.45,
    # 0.5, 1 pick particles 0, 1, 3, 3
    assert pf.low_variance(w, 0.05).tolist() == [0, 1, 3, 3]


def test_beam_choice_is_navs_every_kth_beam():
    assert pf.beam_choice(360, 60).tolist() == list(range(0, 360, 6))[:60]
    assert pf.beam_choice(30, 60).tolist() == list(range(30))
    assert pf.beam_choice(360, 1).tolist() == [0]


# ------------------------------------------------------------------------------ the filter


def _lidar_world(name="key_door", **estimator):
    return load_world(name).with_params(
        lidar={"beams": 360},
        estimator={"kind": "particle", "measurement": "lidar", **estimator},
    )


def test_the_clouds_spread_is_std_m():
    """At the start the cloud is N(start, pose^2) per axis: its std_m is the larger axis of
    its covariance, computed here with numpy's eigenvalues."""
    w = _lidar_world()
    cw = build(w, 0.5)
    params = EstimatorParams(kind="particle", measurement="lidar", particles=4000)
    where = pf.lidar_map(cw, params, w.lidar, seed=0, simulation=0)
    f = pf.ParticleFilter((3.0, 2.0, 0.5), params, RobotParams(), NoiseParams(pose=0.1), where)
    cov = np.cov(f.cloud.T, ddof=0)
    assert f.std_m == pytest.approx(math.sqrt(np.linalg.eigvalsh(cov).max()), rel=1e-9)
    assert f.std_m == pytest.approx(0.1, rel=0.05)
    assert np.all(f.ph == 0.5)  # no heading noise asked: every particle has the start's


def test_the_plain_python_kernels_give_the_compiled_results():
    """Each kernel's plain Python function (what runs without numba or with
    APF_ROBOT_JIT=0) against its compiled copy, on the same inputs: equal to the last bit."""
    rng = np.random.default_rng(3)
    n = 50
    px, py, ph = rng.uniform(0, 5, n), rng.uniform(0, 5, n), rng.uniform(-3, 3, n)
    g = rng.standard_normal((3, n))
    outs = []
    for fn in (pf._motion.py_func, pf._motion):
        x, y, h = px.copy(), py.copy(), ph.copy()
        fn(x, y, h, g, 0.1, 0.3, -0.2, 0.05, 0.04, 0.03)
        outs.append((x, y, h))
    for a, b in zip(*outs, strict=True):
        assert np.array_equal(a, b)
    lp = rng.uniform(-3, 0, (200, 220))
    bx, by = rng.uniform(-3, 3, 40), rng.uniform(-3, 3, 40)
    o1, o2 = np.empty(n), np.empty(n)
    pf._log_weights.py_func(px, py, ph, bx, by, lp, -0.5, -0.5, 40.0, 200, 220, -9.0, o1)
    pf._log_weights(px, py, ph, bx, by, lp, -0.5, -0.5, 40.0, 200, 220, -9.0, o2)
    assert np.array_equal(o1, o2)
    w = rng.uniform(0, 1, n)
    w /= w.sum()
    m1, m2 = np.empty(4), np.empty(4)
    pf._moments.py_func(px, py, ph, w, m1)
    pf._moments(px, py, ph, w, m2)
    assert np.array_equal(m1, m2)
    from apf_robot import engine

    assert {k.engine for k in (pf._motion, pf._log_weights, pf._moments)} == {engine.default()}


def test_the_scan_corrects_a_wrong_odometry():
    """The odometry says the robot drove 0.3 m along +x; it drove 0.4 m. One scan from the
    true pose (noiseless, apf_robot.lidar_scan) pulls the estimate most of the way there,
    against the wall 0.85 m ahead. The motion model's alphas are Nav2's 0.2, wide enough to
    hold a third of the move in error (the defaults, 0.01, hold about a tenth)."""
    w = _lidar_world()
    cw = build(w, 0.5)
    wide = dict.fromkeys(("alpha1", "alpha2", "alpha3", "alpha4"), 0.2)
    params = EstimatorParams(kind="particle", measurement="lidar", particles=1000, **wide)
    where = pf.lidar_map(cw, params, w.lidar, seed=1, simulation=0)
    start = (12.0, 10.75, 0.0)
    f = pf.ParticleFilter(start, params, RobotParams(), NoiseParams(pose=0.02), where)
    assert f.scan(lidar_scan(w, *start), door_open=True)  # the first scan is always used
    for _ in range(15):  # 0.2 m/s for 1.5 s: 0.3 m by the odometry
        f.update(0.2, 0.0, 0.1)
    assert f.x == pytest.approx(12.3, abs=0.01)  # the first scan's mean, moved by the odometry
    assert f.scan(lidar_scan(w, 12.4, 10.75, 0.0), door_open=True)
    assert abs(f.x - 12.4) < 0.04 and abs(f.y - 10.75) < 0.04
    assert not f.scan(lidar_scan(w, 12.4, 10.75, 0.0), door_open=True)  # no motion since


def _learned(world):
    model = maze_model(world)
    field = run_waterflow(
        model, potential(model), simulations=1, trials=100, max_steps=10000, seed=0, fill_speed=2.0
    ).fields[0]
    return model, field


ALPHAS = {"alpha1": 0.01, "alpha2": 0.01, "alpha3": 0.01, "alpha4": 0.01}


def test_a_lidar_robot_on_key_door_reaches_the_goal_knowing_where_it_is():
    """Medium noise, told nothing of its pose: the grid-learned field takes it to the goal
    on the optimal 83 steps, and its estimate stays within centimetres of the truth (the
    recorded poses, 5 Hz, give the error independently of the loop's own figure)."""
    w = _lidar_world(**ALPHAS)
    model, field = _learned(w)
    run = run_continuous(
        w, field, trials=2, max_steps=10000, seed=0, model=model,
        noise=noise_level("medium"), record_poses=True,
    )  # fmt: skip
    for t in run.trials:
        assert t.outcome == REACHED and t.steps == 83
        assert t.localization_failures == 0
        err = np.hypot(*(t.poses[:, 1:3] - t.estimates[:, 1:3]).T)
        assert np.all(t.poses[:, 0] == t.estimates[:, 0])
        assert err.mean() < 0.05 and t.localization_error_mean_m < 0.05
        assert t.localization_error_mean_m == pytest.approx(err.mean(), rel=0.2)
        assert t.localization_error_max_m >= err.max()


def test_measurement_pose_runs_are_unchanged():
    """Setting measurement = "pose" and every filter key, or giving the world a lidar it does
    not localise with, leaves a noisy run's trial records exactly as they were."""
    plain = load_world("u_trap")
    keyed = plain.with_params(
        estimator={"measurement": "pose", "particles": 50, "sigma_hit": 0.1, **ALPHAS}
    )
    with_lidar = plain.with_params(lidar={"beams": 90})
    model = maze_model(plain)
    field = potential(model)
    runs = [
        run_continuous(
            w, field, trials=2, max_steps=3000, seed=4, model=model, noise=noise_level("high")
        )
        for w in (plain, keyed, with_lidar)
    ]
    base = [t.to_dict() for t in runs[0].trials]
    assert base[0]["localization_error_mean_m"] > 0  # the EKF's error, now reported
    for other in runs[1:]:
        assert [t.to_dict() for t in other.trials] == base


def test_a_noiseless_robot_reports_no_localisation_error():
    w = load_world("u_trap")
    model = maze_model(w)
    run = run_continuous(w, potential(model), trials=1, max_steps=3000, seed=0, model=model)
    t = run.trials[0]
    assert t.localization_error_mean_m == 0.0 and t.localization_error_max_m == 0.0


@pytest.mark.parametrize(
    "extra, says",
    [
        ('[estimator]\nmeasurement = "lidar"\nkind = "particle"\n', "needs a [lidar] table"),
        ('[lidar]\n[estimator]\nmeasurement = "lidar"\n', 'set kind = "particle"'),
        ('[lidar]\n[estimator]\nkind = "particle"\n', 'set measurement = "lidar"'),
        (
            '[lidar]\nbeams = 90\n[estimator]\nkind = "particle"\nmeasurement = "lidar"\n'
            "max_beams = 91\n",
            "max_beams (91) exceeds the [lidar]'s 90 beams",
        ),
        (
            '[lidar]\ndropout = 1\n[estimator]\nkind = "particle"\nmeasurement = "lidar"\n',
            "[lidar] dropout = 1 returns no beam",
        ),
    ],
)
def test_estimator_and_measurement_that_cannot_run_together_are_refused(make_world, extra, says):
    path = make_world("#####\n#S.G#\n#####", extra)
    with pytest.raises(InputError, match=re.escape(says)) as err:
        load_world(path)
    assert "\n" not in str(err.value)


def test_run_continuous_refuses_an_ekf_on_the_lidar_before_any_work():
    w = load_world("u_trap").with_params(lidar={"beams": 90})
    model = maze_model(w)
    with pytest.raises(InputError, match='set kind = "particle"'):
        run_continuous(
            w, potential(model), trials=1, max_steps=10, seed=0, model=model,
            estimator=EstimatorParams(measurement="lidar"),
        )  # fmt: skip


def test_run_continuous_refuses_more_filter_beams_than_the_lidar_has():
    w = load_world("u_trap").with_params(lidar={"beams": 90})
    model = maze_model(w)
    est = EstimatorParams(kind="particle", measurement="lidar", max_beams=91)
    with pytest.raises(InputError, match=re.escape("max_beams (91) exceeds the [lidar]'s 90")):
        run_continuous(w, potential(model), trials=1, max_steps=10, seed=0, model=model,
                       estimator=est)  # fmt: skip
    # 90 of 90 is allowed: the check is "more than", not "as many as"
    est = EstimatorParams(kind="particle", measurement="lidar", max_beams=90, particles=50)
    run_continuous(w, potential(model), trials=1, max_steps=10, seed=0, model=model, estimator=est)


def test_a_likelihood_field_beyond_the_memory_budget_is_refused_before_it_is_built(
    monkeypatch,
):
    """key_door's raster is (14 + 1) / 0.025 = 600 columns by (12.5 + 1) / 0.025 = 540 rows
    of 2.5 cm: 324,000 cells, about 97 MB at 300 bytes each, over a 10 MB budget. A map
    many times larger would otherwise run out of memory as an internal error."""
    from collections import OrderedDict

    from apf_robot.errors import BudgetError

    monkeypatch.setattr(pf, "_CACHE", OrderedDict())  # not built by an earlier test
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    w = load_world("key_door").with_params(
        lidar={"beams": 90}, estimator={"kind": "particle", "measurement": "lidar"}
    )
    model = maze_model(w)
    with pytest.raises(BudgetError) as err:
        run_continuous(w, potential(model), trials=1, max_steps=10, seed=0, model=model)
    said = str(err.value)
    assert "likelihood field (540 x 600 cells" in said and "97.2 MB" in said
    assert said.startswith(str(w.source)) and "\n" not in said


def test_compare_refuses_a_likelihood_field_beyond_the_budget_before_the_grid_runs(
    monkeypatch,
):
    """The same 97.2 MB field, asked for by ``compare``: refused before its grid run (which
    would otherwise learn for nothing first)."""
    from collections import OrderedDict

    from apf_robot.errors import BudgetError
    from apf_robot.runs import compare

    monkeypatch.setattr(pf, "_CACHE", OrderedDict())
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    w = load_world("key_door").with_params(
        lidar={"beams": 90}, estimator={"kind": "particle", "measurement": "lidar"}
    )
    ran = []
    monkeypatch.setattr("apf_robot.runs.run_grid", lambda *a, **k: ran.append(1))
    with pytest.raises(BudgetError, match=r"likelihood field \(540 x 600 cells.*97.2 MB") as e:
        compare(w, trials=1, max_steps=10)
    assert not ran and str(e.value).startswith(str(w.source))


def test_a_lidar_robots_recording_shows_the_cloud_and_the_error(tmp_path):
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from apf_robot.files.recording import Recorder
    from apf_robot.robot.frame import Frame

    w = _lidar_world("u_trap", **ALPHAS)
    model = maze_model(w)
    field = potential(model)
    path = tmp_path / "l.rrd"
    with Recorder(path, w, Frame(0.5), {"seed": 0}, field, continuous=True) as rec:
        run = run_continuous(
            w, field, trials=1, max_steps=3000, seed=0, model=model, observer=rec,
            noise=noise_level("medium"),
        )  # fmt: skip
    rows: dict[str, int] = {}
    errors: list[float] = []
    for chunk in RrdReader(str(path)).stream():
        name = str(chunk.entity_path)
        rows[name] = rows.get(name, 0) + chunk.num_rows
        if name == "/localization/error_m":
            batch = chunk.to_record_batch()
            errors += [v[0] for v in batch.column("Scalars:scalars").to_pylist()]
    assert rows["/world/robot/particles"] >= 10  # a cloud per simulated second
    assert rows["/localization/error_m"] == rows["/world/estimate"] == rows["/world/agent"]
    assert 0 < np.mean(errors) < 0.05
    assert np.mean(errors) == pytest.approx(run.trials[0].localization_error_mean_m, rel=0.3)
    assert rows["/stats/localization_error_mean_m"] == 1


def test_robot_v0_localises_from_the_lidar_like_the_loop():
    """Robot-v0 on a world with the lidar robot's tables: its observation is the particle
    filter's estimate, within centimetres of the truth after 10 s of driving, the same for
    the same seed."""
    gym = pytest.importorskip("gymnasium")
    import apf_robot.gym  # noqa: F401 - registers the environments

    env = gym.make("apf_robot/Robot-v0", world=_lidar_world("u_trap", **ALPHAS), noise="medium")
    runs = []
    for _ in range(2):
        env.reset(seed=5)
        gaps = []
        for _ in range(200):
            obs, _, _, _, info = env.step(np.array([0.15, 0.16], dtype=np.float32))
            gaps.append(math.hypot(obs[0] - info["true_pose"][0], obs[1] - info["true_pose"][1]))
        runs.append(gaps)
    assert runs[0] == runs[1]
    assert 0 < np.mean(runs[0]) < 0.05
    assert env.unwrapped.body.filter.updates > 3


def test_a_put_back_moves_the_cloud_and_widens_it():
    """The loop's repair of an estimate outside the free space (Relocaliser): the estimate
    goes to the point given, the cloud moves by the same step and is widened to at least the
    start's uncertainty, and the next scan is used whatever the motion."""
    w = _lidar_world()
    cw = build(w, 0.5)
    params = EstimatorParams(kind="particle", measurement="lidar", particles=2000)
    where = pf.lidar_map(cw, params, w.lidar, seed=2, simulation=0)
    f = pf.ParticleFilter((3.0, 2.0, 0.0), params, RobotParams(), NoiseParams(pose=0.05), where)
    f.px[:] = 3.0 + 0.001 * np.arange(2000) / 2000  # a cloud narrower than the start's
    f.py[:] = 2.0
    f.std_m = float(np.std(f.px))
    f.fresh = False
    before = f.cloud.mean(axis=0)
    f.relocate(3.2, 1.9)
    assert (f.x, f.y) == (3.2, 1.9)
    assert f.update(0.0, 0.0, 0.05)[:2] == pytest.approx((3.2, 1.9))
    assert f.cloud.mean(axis=0) == pytest.approx(before + [0.2, -0.1], abs=0.005)
    assert f.std_m == pytest.approx(0.05)
    assert np.sqrt(np.linalg.eigvalsh(np.cov(f.cloud.T)).max()) == pytest.approx(0.05, rel=0.1)
    assert f.due()


def test_a_beams_likelihood_stays_finite_where_it_underflows():
    """``z_hit exp(-d^2 / 2 sigma_hit^2) + z_rand / range_max`` underflows to 0 for a tiny
    ``sigma_hit`` and ``z_rand`` (both in their ranges): its logarithm is then
    ``log(z_rand / range_max)`` (the hit part is ``exp(-5e11)``), never ``-inf``, which
    made every weight NaN and the run an internal error. Where nothing underflows the
    value is the formula's."""
    params = EstimatorParams(sigma_hit=1e-6, z_rand=5e-324)
    got = pf.beam_log_p(np.array([1.0, 0.0]), params, 3.5)
    assert got[0] == pytest.approx(math.log(5e-324) - math.log(3.5))
    assert got[1] == pytest.approx(math.log(0.5))  # at the surface: z_hit, z_rand negligible
    normal = pf.beam_log_p(np.array([0.3]), EstimatorParams(), 3.5)
    assert normal[0] == pytest.approx(math.log(0.5 * math.exp(-0.09 / 0.08) + 0.5 / 3.5), rel=1e-14)
