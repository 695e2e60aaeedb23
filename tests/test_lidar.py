"""The 2D lidar: lidar_scan against shapely ray intersections written here, the sensor's
noise and dropouts against hand-computed bounds, its stream, and the [lidar] table."""

import math
from pathlib import Path

import numpy as np
import pytest
import shapely

import apf_robot
from apf_robot import params as P
from apf_robot.errors import InputError
from apf_robot.maze.world import WorldError, load_world
from apf_robot.method import seeding
from apf_robot.robot import lidar as L
from tests.helpers import world_from

ROOT = Path(__file__).resolve().parent.parent
MM = 1e-3

BOX = """
########
#S.....#
#......#
#......#
#.....G#
########
"""


# --------------------------------------------------------------- the independent reference


def solid_of(world, door_open: bool):
    """What the robot collides with, as shapely solids built here from the world itself: a
    grid world's wall cells and the one-cell frame around the map (cells outside count as
    walls), a map world's own obstacle polygons inside the image's frame; the door when
    shut."""
    occ = world.occupancy
    if occ is None:
        s = world.param("continuous", "cell_size")
        rows, cols = world.shape
        w, h = cols * s, rows * s

        def cells(mask):
            r, c = np.nonzero(mask)
            return list(shapely.box(c * s, r * s, (c + 1) * s, (r + 1) * s))

        parts = cells(world.walls) + ([] if door_open else cells(world.door_mask))
        pad = s
    else:
        w, h = occ.size
        parts = [occ.walls] + ([] if door_open or occ.door is None else [occ.door])
        pad = max(world.param("continuous", "cell_size"), 1.0)
    frame = shapely.box(-pad, -pad, w + pad, h + pad).difference(shapely.box(0, 0, w, h))
    return shapely.union_all(parts + [frame])


def reference(solid, x, y, theta, beams, range_max):
    """Each beam's range by shapely: the ray as a segment of length range_max, intersected
    with the solids; the distance from the origin to that intersection is the nearest hit."""
    a = theta + 2 * math.pi * np.arange(beams) / beams
    ends = np.stack([x + range_max * np.cos(a), y + range_max * np.sin(a)], 1)
    rays = shapely.linestrings([[[x, y], list(e)] for e in ends])
    hit = shapely.intersection(rays, solid)
    d = shapely.distance(shapely.Point(x, y), hit)
    return np.where(shapely.is_empty(hit), range_max, d)


def agree(world, x, y, theta, *, beams=360, range_max=3.5, door_open=False):
    got = apf_robot.lidar_scan(
        world, x, y, theta, beams=beams, range_max_m=range_max, door_open=door_open
    )
    want = reference(solid_of(world, door_open), x, y, theta, beams, range_max)
    assert got.shape == (beams,) and got.dtype == np.float64
    worst = np.max(np.abs(got - want))
    assert worst <= MM, f"beam {int(np.argmax(np.abs(got - want)))} off by {worst:.4g} m"
    assert np.all(got <= range_max) and np.all(got >= 0)
    return got


# ------------------------------------------------------------------------------ lidar_scan


def test_a_box_room_agrees_with_shapely_and_with_the_box_by_hand():
    w = world_from(BOX)  # 6 x 8 cells of 0.5 m: the free room is [0.5, 3.5] x [0.5, 2.5]
    x, y, th = 1.3, 1.1, 0.4
    got = agree(w, x, y, th, range_max=10.0)
    # by hand: the nearest of the four walls of the room along each beam
    a = th + 2 * math.pi * np.arange(360) / 360
    c, s = np.cos(a), np.sin(a)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (3.5 - x) / c, np.where(c < 0, (0.5 - x) / c, np.inf))
        ty = np.where(s > 0, (2.5 - y) / s, np.where(s < 0, (0.5 - y) / s, np.inf))
    assert np.max(np.abs(got - np.minimum(tx, ty))) < 1e-9
    # beam 0 along theta, counter-clockwise (towards +y): beam 90 points at 0.4 + pi/2
    assert got[0] == pytest.approx((3.5 - x) / math.cos(th))
    assert got[90] == pytest.approx((2.5 - y) / math.cos(th))


def test_a_short_range_is_never_exceeded():
    w = world_from(BOX)
    got = agree(w, 2.0, 2.2, 0.0, range_max=0.8)  # 0.3 m above the room's lower wall
    assert got.max() == 0.8 and np.count_nonzero(got == 0.8) > 180
    assert got[90] == pytest.approx(0.3) and got.min() == got[90]


@pytest.mark.parametrize("theta", [0.0, 0.7853981633974483, 2.0, -1.0])
def test_at_a_corner(theta):
    w = world_from(BOX)
    agree(w, 0.62, 0.61, theta)  # 12 and 11 cm from the walls of the top-left corner
    agree(w, 3.5 - 0.106, 2.5 - 0.106, theta, beams=720)


def test_key_door_through_the_door_opening_and_with_the_door_shut():
    w = load_world("key_door")
    s = w.param("continuous", "cell_size")
    r, c = w.doors[1]  # the middle door cell; stand two cells left of it, face it
    x, y = (c - 1.5) * s, (r + 0.5) * s
    shut = agree(w, x, y, 0.0)
    opened = agree(w, x, y, 0.0, door_open=True)
    assert shut[0] == pytest.approx(c * s - x)  # the door's face
    assert opened[0] > shut[0] + 1.0  # through the opening, into the goal room
    assert np.count_nonzero(opened > shut + 1e-9) > 10


def test_many_poses_in_key_door_and_u_trap():
    rng = np.random.default_rng(7)
    for name in ("key_door", "u_trap"):
        w = load_world(name)
        s = w.param("continuous", "cell_size")
        free = np.argwhere(~w.walls & ~w.door_mask)
        for r, c in free[rng.choice(len(free), 60, replace=False)]:
            x, y = (c + rng.uniform(0.25, 0.75)) * s, (r + rng.uniform(0.25, 0.75)) * s
            th = rng.uniform(-math.pi, math.pi)
            agree(w, x, y, th, door_open=bool(rng.integers(2)))


def test_the_office_map_with_its_own_polygons_and_door():
    pytest.importorskip("PIL")
    pytest.importorskip("yaml")
    w = load_world(ROOT / "worlds" / "maps" / "office.toml")
    s = w.param("continuous", "cell_size")
    rng = np.random.default_rng(3)
    free = np.argwhere(np.isin(w.cells, list(".SGK")))  # the door cells may be shut
    for r, c in free[rng.choice(len(free), 60, replace=False)]:
        x, y = (c + rng.uniform(0.2, 0.8)) * s, (r + rng.uniform(0.2, 0.8)) * s
        agree(w, x, y, rng.uniform(-3, 3), door_open=bool(rng.integers(2)))
    # the door: stand in front of it, the beams through it change when it opens
    x0, y0, x1, y1 = w.occupancy.door.bounds
    x, y = (x0 + x1) / 2, y1 + 0.4  # below the doorway (internal frame, y down)
    shut = agree(w, x, y, -math.pi / 2)
    opened = agree(w, x, y, -math.pi / 2, door_open=True)
    assert shut[0] == pytest.approx(y - y1, abs=MM)
    assert opened[0] > shut[0] + 0.5


def test_the_compiled_and_the_plain_python_march_give_the_same_ranges(monkeypatch):
    from apf_robot import engine

    w = load_world("key_door")
    kernel = L._cast
    rng = np.random.default_rng(5)
    poses = [(rng.uniform(0.6, 13.4), rng.uniform(0.6, 12.0), rng.uniform(-3, 3)) for _ in range(8)]
    compiled = [apf_robot.lidar_scan(w, *p) for p in poses]
    assert (kernel.engine == "numba") == (
        engine.default() == "numba"
    )  # numba compiled it when it is installed
    keys = {"range_noise": 0.05, "dropout": 0.3}
    sensed = _sensor(w, **keys).measure(compiled[0])
    assert (L._mark.engine == "numba") == (engine.default() == "numba")
    monkeypatch.setattr(L, "_cast", kernel.py_func)
    monkeypatch.setattr(L, "_mark", L._mark.py_func)
    plain = [apf_robot.lidar_scan(w, *p) for p in poses]
    assert np.max(np.abs(np.array(compiled) - np.array(plain))) < 1e-12
    again = _sensor(w, **keys).measure(compiled[0])  # the same seed: the same draws
    assert np.allclose(sensed, again, rtol=0, atol=1e-12, equal_nan=True)
    assert np.isnan(again).any() and np.isfinite(again).any()


def test_lidar_scan_takes_the_engine_and_gives_the_same_ranges_on_either():
    """``engine="python"`` runs the plain march whatever the process's engine; the box room's
    ranges by hand are the same as ``"auto"``'s (and numba's, when installed)."""
    w = world_from(BOX)
    by_hand = [1.5, 1.0, 1.5, 1.0]  # from (2.0, 1.5) in the room [0.5, 3.5] x [0.5, 2.5]
    plain = apf_robot.lidar_scan(w, 2.0, 1.5, 0.0, beams=4, engine="python")
    assert plain.tolist() == pytest.approx(by_hand)
    assert np.array_equal(plain, apf_robot.lidar_scan(w, 2.0, 1.5, 0.0, beams=4))


def test_apf_robot_jit_0_runs_the_plain_function(monkeypatch):
    monkeypatch.setenv("APF_ROBOT_JIT", "0")
    k = L.jit(L._cast.py_func)
    c = L.caster_of(world_from(BOX))
    out = np.empty(4)
    args = (c.segs, c.door, False, c.start, c.index, c.ox, c.oy, c.size, c.nx, c.ny)
    k(*args, 2.0, 1.5, 0.0, 4, 3.5, out)
    assert k.engine == "python" and out.tolist() == pytest.approx([1.5, 1.0, 1.5, 1.0])


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"world": "key_door"}, "world must be a World"),
        ({"x": math.nan}, "x must be finite"),
        ({"theta": "0"}, "theta must be a number"),
        ({"beams": 0}, "[lidar] beams must be a whole number in [1, 3600]"),
        ({"beams": 2.5}, "[lidar] beams must be a whole number"),
        ({"beams": True}, "beams must be a number"),
        ({"range_max_m": 0.0}, "[lidar] range_max_m must be in (0, 100]"),
        ({"range_max_m": math.inf}, "must be a finite number"),
        ({"door_open": 1}, "door_open must be True or False"),
        ({"x": 100.0, "y": 100.0}, "(100, 100) m is outside the world's walls"),
        ({"y": -50.0}, "is outside the world's walls"),
        ({"engine": "jit"}, "engine='jit' is not one of 'auto', 'python', 'numba'"),
    ],
)
def test_bad_arguments_are_one_line_input_errors(kwargs, message):
    args = {"world": world_from(BOX), "x": 1.0, "y": 1.0, "theta": 0.0, **kwargs}
    pos = [args.pop(k) for k in ("world", "x", "y", "theta")]
    with pytest.raises(InputError) as err:
        apf_robot.lidar_scan(*pos, **args)
    assert message in str(err.value) and "\n" not in str(err.value)
    assert str(err.value).startswith("lidar_scan: ")


# ------------------------------------------------------------------------ the [lidar] table


def test_a_lidar_table_gives_the_world_a_lidar_with_the_datasheet_defaults():
    plain = world_from(BOX)
    assert plain.lidar is None and not plain.has_lidar
    w = world_from(BOX, "[lidar]\n")
    assert w.lidar == P.LidarParams()
    lp = w.lidar
    assert (lp.beams, lp.range_min_m, lp.range_max_m, lp.rate_hz) == (360, 0.12, 3.5, 5.0)
    assert isinstance(lp.beams, int)
    w2 = world_from(BOX, "[lidar]\nbeams = 180\ndropout = 0.1\n")
    assert (w2.lidar.beams, w2.lidar.dropout) == (180, 0.1)
    # setting a [lidar] key on a world without the table gives it a lidar
    assert plain.with_params(lidar={"beams": 90}).lidar.beams == 90
    assert plain.with_params(noise={"pose": 0.1}).lidar is None
    assert w2.with_params(noise={"pose": 0.1}).lidar == w2.lidar


@pytest.mark.parametrize(
    "table, message",
    [
        ("beams = 0", "[lidar] beams must be a whole number in [1, 3600], got 0"),
        ("rate_hz = 25", "[lidar] rate_hz must be in (0, 20], got 25"),
        ("dropout = 1.5", "[lidar] dropout must be in [0, 1]"),
        ("range_min_m = 4.0", "[lidar] range_min_m (4 m) must be below range_max_m (3.5 m)"),
        ("beems = 3", "unknown key 'beems' in [lidar]; did you mean 'beams'"),
    ],
)
def test_a_bad_lidar_table_is_refused_in_one_line(table, message):
    with pytest.raises(WorldError) as err:
        world_from(BOX, f"[lidar]\n{table}\n")
    assert message in str(err.value) and "\n" not in str(err.value)


# -------------------------------------------------------------------------------- sensing


def _sensor(world, **keys):
    from apf_robot.robot.geometry import build

    lp = P.LidarParams(**keys)
    return L.Lidar(lp, build(world, world.param("continuous", "cell_size")), 11, 2)


def test_the_noise_and_the_dropouts_have_the_datasheet_statistics():
    w = world_from(BOX)
    sensor = _sensor(w, range_noise=0.05, dropout=0.2, range_max_m=2.0, range_min_m=0.12)
    true = apf_robot.lidar_scan(w, 1.3, 1.1, 0.2, range_max_m=2.0)
    hit = true < 2.0
    scans = np.array([sensor.measure(true) for _ in range(400)])  # 144,000 beams
    n = scans.size
    # dropouts: a binomial count, p = 0.2; 5 standard deviations by hand
    drops = np.count_nonzero(np.isnan(scans)) / n
    assert abs(drops - 0.2) < 5 * math.sqrt(0.2 * 0.8 / n)
    # beams that hit nothing within range_max never return a range
    assert np.all(np.isnan(scans[:, ~hit]) | (scans[:, ~hit] == math.inf))
    # every finite return lies in [range_min, range_max]
    fin = np.isfinite(scans)
    assert np.all((scans[fin] >= 0.12) & (scans[fin] <= 2.0))
    # the range error of hits well inside the range, in units of its std
    # sigma = 0.05 * max(r, 0.3): mean 0 and variance 1 within 5 standard errors
    inner = hit & (true < 1.6) & (true > 0.3)  # beams whose clip is 8 sigma away
    err = (scans[:, inner] - true[inner]) / (0.05 * np.maximum(true[inner], 0.3))
    err = err[np.isfinite(err)]
    m = err.size
    assert m > 10_000
    assert abs(err.mean()) < 5 / math.sqrt(m)
    assert abs(err.var() - 1) < 5 * math.sqrt(2 / m)
    # the LDS-01's figures: std 5 % of the range above 0.3 m: at 1 m about 5 cm
    near = inner & (np.abs(true - 1.0) < 0.2)
    spread = np.nanstd((scans[:, near] - true[near]) / true[near])
    assert 0.045 < spread < 0.055


def test_below_the_knee_the_std_is_fifteen_millimetres_and_too_close_is_minus_inf():
    w = world_from(BOX)
    sensor = _sensor(w, range_noise=0.05, range_min_m=0.12)
    true = np.full(20_000, 0.2)
    out = sensor.measure(true)
    # N(0.2, 0.015^2): below 0.12 (5.33 sigma) almost never; std 15 mm
    assert out.std() == pytest.approx(0.015, rel=0.05)
    close = sensor.measure(np.full(20_000, 0.13))  # P(r + e < 0.12) = Phi(-2/3) = 0.2525
    frac = np.count_nonzero(close == -math.inf) / close.size
    assert abs(frac - 0.2525) < 5 * math.sqrt(0.2525 * 0.7475 / close.size)


def test_the_sensor_draws_from_its_own_stream_and_dropouts_do_not_shift_the_noise():
    w = world_from(BOX)
    true = apf_robot.lidar_scan(w, 1.3, 1.1, 0.2)
    a = _sensor(w, range_noise=0.05).measure(true)
    b = _sensor(w, range_noise=0.05, dropout=0.5).measure(true)
    kept = ~np.isnan(b)
    assert 0 < np.count_nonzero(kept) < true.size
    assert np.array_equal(a[kept], b[kept])
    # the numbers are those of seeding.LIDAR's part 0 of (seed 11, simulation 2), by hand
    e = seeding.substream(11, 2, seeding.LIDAR, 0).standard_normal(true.size)
    assert np.allclose(a, true + 0.05 * np.maximum(true, 0.3) * e)
    # adding the stream changed no other: the purposes keep their numbers
    assert seeding.LIDAR not in (
        seeding.PLANNER,
        seeding.RANDOM_WALK,
        seeding.PHYSICS,
        seeding.Q_LEARNING,
        seeding.LRTA_STAR,
    )


def test_scans_come_at_rate_hz_of_the_trial_clock():
    w = world_from(BOX)
    sensor = _sensor(w, rate_hz=5.0)
    t, taken = 0.0, []
    for _ in range(40):  # two seconds of 20 Hz ticks, the clock summed as the loop sums it
        t += 1 / 60 * 3
        if sensor.sense(t, 1.3, 1.1, 0.0, False) is not None:
            taken.append(round(t, 9))
    assert taken == [0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0]
    sensor.start_trial()
    assert sensor.sense(0.05, 1.3, 1.1, 0.0, False) is None
    scan = sensor.sense(0.2, 1.3, 1.1, 0.0, False)
    assert scan.t == 0.2 and scan.angle_min == 0.0
    assert scan.angle_increment == pytest.approx(2 * math.pi / 360)
    assert (scan.range_min, scan.range_max) == (0.12, 3.5)
    pts = scan.points(1.3, 1.1, 0.0)  # the returns in the world frame lie on the room's walls
    on_wall = np.minimum.reduce(
        [abs(pts[:, 0] - 0.5), abs(pts[:, 0] - 3.5), abs(pts[:, 1] - 0.5), abs(pts[:, 1] - 2.5)]
    )
    assert np.all(on_wall < 6 * 0.05 * 3.5)


# ---------------------------------------------------------------------------- in the loop


def _records(world, **kw):
    return [t.to_dict() for t in apf_robot.run_robot(world, trials=2, seed=4, **kw).trials]


def test_without_a_lidar_table_runs_are_unchanged_and_a_lidar_changes_no_other_stream():
    """An absent table is today's run: the same world file with and without ``[lidar]``
    gives the same trial records (the lidar only senses: nothing consumes it yet, and its
    draws come from a stream of its own), noiseless and at medium noise."""
    picture = load_world("u_trap")
    text = (ROOT / "worlds" / "u_trap.toml").read_text()
    from apf_robot.maze.world import parse_world

    with_lidar = parse_world(text + "\n[lidar]\ndropout = 0.1\n", source="u_trap+lidar")
    assert with_lidar.has_lidar and not picture.has_lidar
    for noise in (None, "medium"):
        assert _records(picture, noise=noise) == _records(with_lidar, noise=noise)
    # the documents differ only by the lidar's table
    a = apf_robot.run_robot(picture, trials=1, seed=4).to_dict()["parameters"]
    b = apf_robot.run_robot(with_lidar, trials=1, seed=4).to_dict()["parameters"]
    assert "lidar" not in a and b.pop("lidar") == dict(with_lidar.params["lidar"])
    assert a == b


class _Scans:
    """An observer that keeps the scans and the poses they were taken from."""

    def __init__(self):
        self.scans, self.ends = [], []

    def decision(self, *a, **k):
        pass

    def pose(self, *a, **k):
        pass

    def note(self, *a, **k):
        pass

    def scan(self, scan, pose):
        self.scans.append((scan, pose))

    def trial_end(self, steps, outcome, collisions, raised, field, sim_time=0.0, counts=None):
        self.ends.append(sim_time)


def test_the_loop_scans_at_rate_hz_from_the_true_pose():
    w = world_from(BOX, "[lidar]\nrange_noise = 0\nrange_max_m = 10\n")
    seen = _Scans()
    run = apf_robot.run_robot(w, trials=1, seed=1, noise="high", observer=seen)
    t_end = run.trials[0].sim_time_s
    assert len(seen.scans) == math.floor(t_end * 5 + 1e-6)
    times = np.array([s.t for s, _ in seen.scans])
    assert np.allclose(np.diff(times), 0.2)
    solid = solid_of(w, False)
    for scan, pose in seen.scans:  # noiseless: every return lies on a wall, seen from the truth
        pts = scan.points(*pose)
        assert len(pts) == 360
        d = shapely.distance(shapely.points(pts), solid.boundary)
        assert d.max() < 1e-6


def test_a_recording_holds_each_scan_as_world_frame_points_on_the_walls(tmp_path):
    rr = pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    from apf_robot.cli import main

    world = tmp_path / "box.toml"
    world.write_text(f'map = """{BOX}"""\n[lidar]\nrange_noise = 0\nrange_max_m = 10\n')
    out = tmp_path / "box.rrd"
    rr.set_strict_mode(True)
    try:
        code = main(["run", str(world), "--mode", "continuous", "--trials", "2", "--quiet",
                     "--record", str(out)])  # fmt: skip
    finally:
        rr.set_strict_mode(False)
    assert code == 0
    scans, times, trials, timelines = [], [], [], set()
    for chunk in RrdReader(str(out)).stream():
        if str(chunk.entity_path) != "/world/robot/scan":
            continue
        batch = chunk.to_record_batch()
        timelines |= set(chunk.timeline_names)
        if "Points2D:positions" in batch.schema.names and "sim_time" in batch.schema.names:
            scans += batch.column("Points2D:positions").to_pylist()
            times += batch.column("sim_time").cast("int64").to_pylist()
            trials += batch.column("trial").cast("int64").to_pylist()
    assert {"sim_time", "trial"} <= timelines
    assert len(scans) > 10 and all(len(p) == 360 for p in scans)
    assert times == sorted(times)  # two trials, the second after the first on sim_time
    # one scan per simulated second is kept (of five): 0.2 s, 1.0 s, 2.0 s, ... of a trial
    assert sorted(set(trials)) == [1, 2]
    for k in (1, 2):
        gaps = np.diff([t for t, n in zip(times, trials, strict=True) if n == k])
        assert gaps.min() >= 0.8e9 - 1e3 and gaps.max() <= 1e9 + 1e3
    solid = solid_of(load_world(world), False)
    pts = np.array([xy for p in scans for xy in p], dtype=float)
    assert shapely.distance(shapely.points(pts), solid.boundary).max() < 1e-5


# -------------------------------------------------------- the keys where other keys are taken


def test_run_robot_takes_the_lidar_keys_by_name_and_they_give_the_robot_a_lidar():
    seen = _Scans()
    run = apf_robot.run_robot("u_trap", trials=1, seed=2, beams=90, rate_hz=2.0, observer=seen)
    assert run.to_dict()["parameters"]["lidar"]["beams"] == 90
    assert {s.ranges.size for s, _ in seen.scans} == {90}
    assert len(seen.scans) == math.floor(run.trials[0].sim_time_s * 2 + 1e-6)
    with pytest.raises(WorldError, match=r"\[lidar\] beams must be a whole number"):
        apf_robot.run_robot("u_trap", trials=1, beams=0.5)


def test_a_sweep_takes_lidar_keys_on_the_robot_and_refuses_them_on_the_grid():
    from apf_robot.sweep import parse_spec, run_task
    from apf_robot.sweep.spec import SpecError
    from apf_robot.sweep.tasks import task_world

    base = 'worlds = ["u_trap"]\nseeds = [3]\ntrials = 1\n'
    spec = parse_spec(base + 'modes = ["continuous"]\n[parameters]\n"lidar.dropout" = [0.0, 0.5]')
    worlds = [task_world(t) for t in spec.tasks]
    assert [w.lidar.dropout for w in worlds] == [0.0, 0.5]
    rows = run_task(spec.tasks[1])
    assert rows[0]["lidar.dropout"] == 0.5
    alone = apf_robot.run_robot("u_trap", trials=1, seed=3, dropout=0.5).trials[0].to_dict()
    assert all(rows[0][k] == v for k, v in alone.items())
    with pytest.raises(SpecError, match="'lidar.beams' has no effect in mode 'grid'"):
        parse_spec(base + '[parameters]\n"lidar.beams" = [90]')
    with pytest.raises(SpecError, match="range_min_m .* must be below range_max_m"):
        parse_spec(base + 'modes = ["continuous"]\n[parameters]\n"lidar.range_max_m" = [0.1]')


def test_the_command_line_takes_a_lidar_world_and_refuses_a_bad_table(tmp_path, capsys):
    import json

    from apf_robot.cli import main

    good, bad = tmp_path / "box.toml", tmp_path / "bad.toml"
    good.write_text(f'map = """{BOX}"""\n[lidar]\nbeams = 90\n')
    bad.write_text(f'map = """{BOX}"""\n[lidar]\nrate_hz = 0\n')
    out = tmp_path / "cmp.json"
    assert main(["compare", str(good), "--trials", "1", "--quiet", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert doc["continuous"]["parameters"]["lidar"]["beams"] == 90
    assert "lidar" not in doc["parameters"]  # the grid's parameters: no robot
    capsys.readouterr()
    assert main(["run", str(bad), "--mode", "continuous", "--trials", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "[lidar] rate_hz must be in (0, 20], got 0" in err and "\n" not in err


def test_robot_v0_scans_when_its_world_has_a_lidar():
    pytest.importorskip("gymnasium")
    from apf_robot.gym.envs import RobotEnv

    env = RobotEnv(world_from(BOX, "[lidar]\nrange_noise = 0\n"))
    env.reset(seed=1)
    scans = []
    for _ in range(12):
        env.step(np.array([0.1, 0.12], dtype=np.float32))
        if env.unwrapped.body.scan is not None:
            scans.append(env.unwrapped.body.scan)
    assert [round(s.t, 6) for s in scans] == [0.2, 0.4, 0.6]
    x, y, th = env.unwrapped.body.true
    pts = scans[-1].points(x, y, th)
    d = shapely.distance(shapely.points(pts), solid_of(world_from(BOX), False).boundary)
    assert d.max() < 1e-6
    plain = RobotEnv(world_from(BOX))
    plain.reset(seed=1)
    plain.step(np.array([0.1, 0.12], dtype=np.float32))
    assert plain.unwrapped.body.scan is None and plain.unwrapped.body.lidar is None
