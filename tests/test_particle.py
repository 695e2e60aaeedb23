"""Localisation from the lidar: the particle filter's motion model, likelihood field and
resampling against Probabilistic Robotics' formulas and independent computations, and the
filter in the robot's loop."""

import math

import numpy as np
import pytest
import shapely

from apf_robot.maze.world import load_world
from apf_robot.params import EstimatorParams
from apf_robot.robot import particle as pf
from apf_robot.robot.geometry import build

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
    cells = rng.integers(0, field.rows * field.cols, 300)
    i, j = np.divmod(cells, field.cols)
    xs = field.x0 + (j + 0.5) * field.res
    ys = field.y0 + (i + 0.5) * field.res
    walls = [shapely.LineString(s) for s in cw.wall_segments()]
    door = [shapely.LineString(s) for s in cw.door_segments()]
    for door_open, edges in ((False, walls + door), (True, walls)):
        points = [shapely.Point(x, y) for x, y in zip(xs, ys, strict=True)]
        d = np.array([min(p.distance(e) for e in edges) for p in points])
        dd = np.minimum(d, 2.0)
        expect = np.log(0.5 * np.exp(-(dd**2) / (2 * 0.2**2)) + 0.5 / 3.5)
        assert np.allclose(field.log_p[door_open][cells], expect, atol=1e-9)
    assert field.far == pytest.approx(math.log(0.5 * math.exp(-4 / 0.08) + 0.5 / 3.5))
    if cw.door.is_empty:
        return
    # inside the doorway: near the shut door's surface, farther from any surface once open
    c = cw.door.centroid
    k = int((c.y - field.y0) / field.res) * field.cols + int((c.x - field.x0) / field.res)
    assert field.log_p[0][k] > field.log_p[1][k] + 0.1


def test_scan_weights_are_the_sum_of_the_field_at_the_end_points():
    """Two beams, hand-placed: each end point's cell is looked up; off the raster it is
    ``far``."""
    raster = np.arange(12, dtype=float).reshape(3, 4)
    field = pf.LikelihoodField(0.0, 0.0, 1.0, 3, 4, (raster.ravel(), -raster.ravel()), -100.0)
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
