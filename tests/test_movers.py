"""``[[movers]]`` (issue 26, item 2): discs moving back and forth on the robot, kinematic
pymunk bodies seen by the lidar, their contacts with the robot counted."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from apf_robot.errors import WorldError
from apf_robot.maze.movers import Mover
from apf_robot.maze.world import parse_world
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import disc_ranges
from apf_robot.robot.physics import Physics

CORRIDOR = 'map = """\n#########\n#S.....G#\n#########\n"""\n'  # cells of 0.5 m


def test_a_mover_goes_back_and_forth_along_its_path():
    m = Mover(1, 0.1, 0.5, ((0.0, 0.0), (1.0, 0.0), (1.0, 1.0)))  # 2 m of path at 0.5 m/s
    # by hand: 0.5 m along at 1 s, 1.5 m (up the second leg) at 3 s, the end at 4 s, and
    # 0.5 m back from it at 5 s; 8 s is a full round trip
    for t, want in ((1, (0.5, 0.0)), (3, (1.0, 0.5)), (4, (1.0, 1.0)), (5, (1.0, 0.5)),
                    (8, (0.0, 0.0))):  # fmt: skip
        assert np.allclose(m.position(t), want, atol=1e-9)


@pytest.mark.parametrize(
    ("entry", "match"),
    [
        ("radius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75]]", "2 to"),
        ("radius_m = 0.0\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]", "radius_m"),
        ("radius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [9.0, 0.75]]", "off the map"),
        ("radius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [1.0, 0.75]]", "length 0"),
        ("radius_m = 0.1\nspeed = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]", "unknown key"),
    ],
)
def test_a_bad_mover_is_one_line_naming_it(entry, match):
    with pytest.raises(WorldError, match=match) as e:
        parse_world(CORRIDOR + "[[movers]]\n" + entry + "\n")
    assert "[[movers]] 1" in str(e.value) and "\n" not in str(e.value)


def test_the_grid_runs_movers_rather_than_refuse_them():
    """The grid refused movers; it models them now (tests/test_grid_movers.py): the disc
    standing on the corridor's cells [1, 1] to [1, 4] holds the agent up."""
    from apf_robot.runs import run_grid

    world = parse_world(
        CORRIDOR
        + "[[movers]]\nradius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]\n"
    )
    trial = run_grid(world, trials=1).to_dict()["trials"][0]
    assert trial["outcome"] == "reached" and trial["mover_waits"] > 0


def test_a_path_off_the_map_after_cell_size_is_changed_is_refused():
    """The path is in metres, checked against the extent the file's cell_size gives (the
    corridor: 4.5 x 1.5 m). An override to 0.2 m cells makes it 1.8 x 0.6 m, and the disc's
    path at x = 2.25 m lies off it: the disc would never meet the map (a run as if nothing
    moved, exit 0, before this was checked). Refused in one line, on the grid and the robot."""
    from apf_robot.runs import run_robot

    text = (
        CORRIDOR
        + "[[movers]]\nradius_m = 0.1\nspeed_mps = 0.1\npath = [[2.25, 0.0], [2.25, 1.5]]\n"
    )
    world = parse_world(text)
    small = {"cell_size": 0.2, "hysteresis": 0.02}
    with pytest.raises(
        WorldError, match=r"\[\[movers\]\] 1: path point 1, \[2.25, 0\] m, is off"
    ) as e:
        world.with_params(continuous=small, robot={"radius": 0.08})
    assert "cell_size = 0.2 m" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(WorldError, match="is off the map"):
        run_robot(world, trials=1, cell_size=0.2, hysteresis=0.02, radius=0.08)
    # a larger cell keeps the path on the map: allowed, and the same parameters otherwise
    assert world.with_params(continuous={"cell_size": 0.6}).movers == world.movers


def test_a_mover_waits_short_of_the_robot_and_contacts_are_counted():
    world = parse_world(CORRIDOR)
    robot = world.table("robot")
    cw = build(world, 0.5)
    phys = Physics(cw, robot, (1.75, 0.75, 0.0))  # the robot stands in cell [1, 3]
    # a 0.1 m disc from x 3.75 m west along the corridor's axis at 0.2 m/s, to x 0.75 m
    m = Mover(1, 0.1, 0.2, ((3.75, 0.75), (0.75, 0.75)))
    phys.add_movers([m])
    for _ in range(60 * 12):  # 12 s: without the robot it would be at x 1.35 m
        phys.step(0.0, 0.0)
    x, y, _ = phys.pose
    mx, my = phys.mover_discs()[0][:2]
    # it waits where the two discs would touch (within one 1/60 s step of 0.2 m/s)
    assert abs(mx - (1.75 + robot.radius + 0.1)) < 0.2 / 60 + 1e-9
    assert math.isclose(x, 1.75, abs_tol=1e-6) and phys.mover_waits > 0
    assert phys.mover_contacts == 0
    for _ in range(60 * 2):  # the robot drives east into it: one contact
        phys.step(0.1, 0.1)
    assert phys.mover_contacts == 1 and phys.collisions == 0


def test_the_lidar_sees_a_disc_as_shapely_does():
    angles = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    discs = [(2.0, 0.5, 0.4), (-1.0, -1.0, 0.3)]
    got = disc_ranges(0.0, 0.0, angles, discs)
    circles = shapely.union_all([shapely.Point(cx, cy).buffer(r, 256) for cx, cy, r in discs])
    for a, g in zip(angles, got, strict=True):
        ray = shapely.LineString([(0, 0), (10 * math.cos(a), 10 * math.sin(a))])
        hit = ray.intersection(circles)
        want = math.inf if hit.is_empty else shapely.Point(0, 0).distance(hit)
        assert (math.isinf(want) and math.isinf(g)) or abs(g - want) < 1e-3
    assert np.isfinite(got).sum() >= 4  # both discs were hit by some beams


def test_the_robots_lidar_scans_the_movers_discs():
    from apf_robot.robot.lidar import Lidar

    world = parse_world(CORRIDOR + "[lidar]\nrange_noise = 0.0\n")
    lidar = Lidar(world.lidar, build(world, 0.5), 0, 0)
    # from x 0.75 m looking east (beam 0): the frame wall at x 4.0 m, or a disc at x 2.0 m
    plain = lidar.sense(1.0, 0.75, 0.75, 0.0, False)
    seen = lidar.sense(2.0, 0.75, 0.75, 0.0, False, lambda: [(2.0, 0.75, 0.25)])
    assert plain is not None and seen is not None
    assert math.isclose(plain.ranges[0], 4.0 - 0.75, abs_tol=1e-9)
    assert math.isclose(seen.ranges[0], 2.0 - 0.25 - 0.75, abs_tol=1e-9)


def test_a_robot_run_with_a_mover_records_its_contacts():
    from apf_robot.runs import run_robot

    # the disc sweeps the corridor against the robot, and the lidar is on
    text = (
        CORRIDOR
        + "[continuous]\ntime_limit_s = 20\n[lidar]\n[[movers]]\nradius_m = 0.1\nspeed_mps = 0.2\n"
    )
    world = parse_world(text + "path = [[3.75, 0.75], [0.75, 0.75]]\n")
    doc = run_robot(world, trials=1, seed=0, max_steps=30).to_dict()
    assert doc["trials"][0]["mover_contacts"] >= 1
    assert "mover_waits" not in doc["trials"][0]  # the robot never waits for a mover (docs)
    plain = run_robot(parse_world(CORRIDOR), trials=1, seed=0).to_dict()
    assert "mover_contacts" not in plain["trials"][0] and plain["trials"][0]["outcome"] == "reached"


def test_movers_in_a_team_are_refused_before_any_entry_is_read():
    """A team runs without moving obstacles: the file is refused in one line, before its
    entries are read (the mover here is bad too, and the combination is what is said)."""
    mover = "[[movers]]\nradius_m = 0.0\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]\n"
    robot = "[[robots]]\nstart = [1, 2]\ngoal = [1, 6]\n"
    for text in (CORRIDOR + mover + robot, CORRIDOR + robot + mover):
        with pytest.raises(WorldError, match=r"\[\[robots\]\] and \[\[movers\]\] together") as e:
            parse_world(text)
        assert "\n" not in str(e.value)


def test_a_grid_run_refuses_movers_before_it_writes_anything(tmp_path, capsys):
    """The refusal came inside run_grid, after the CLI had opened the recording: exit 2 with
    a recording left behind. Refused before any output now (the grid models movers on a
    known map only)."""
    from apf_robot.cli import main

    world = tmp_path / "w.toml"
    world.write_text(
        CORRIDOR
        + "[[movers]]\nradius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]\n"
    )
    out = ["--map", "unknown", "--out", str(tmp_path / "x.json")]
    assert main(["run", str(world), "--trials", "1", *out]) == 2
    assert "with [[movers]] takes a known map" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["w.toml"]


@pytest.mark.parametrize(
    ("mover", "small", "least", "match"),
    [
        # by hand: the corridor is 9 x 3 cells; path point 2 at x = 4 m needs 9 cells of at
        # least 4 / 9 = 0.4444 m (0.445 rounded up to the mm); 0.4 m gives 3.6 m
        ("radius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [4.0, 0.75]]", 0.4, 0.445,
         r"\[\[movers\]\] 1: path point 2, \[4, 0.75\] m, is off the map \(x in \[0, 3.6\]"),
        # a 0.7 m disc needs the 3 rows to be 1.4 m: cells of 1.4 / 3 = 0.4667 m (0.467)
        ("radius_m = 0.7\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]", 0.45, 0.467,
         r"\[\[movers\]\] 1: radius_m must be above 0 and at most 0.675, got 0.7"),
    ],
)  # fmt: skip
def test_with_params_rechecks_the_movers_on_a_new_cell_size(mover, small, least, match):
    """The paths are in metres: another cell size changes the map's extent under them, so
    `with_params` checks them again as the file's load does, in one line naming the mover,
    the cell size and the least one that fits."""
    world = parse_world(CORRIDOR + "[[movers]]\n" + mover + "\n")
    with pytest.raises(WorldError, match=match) as e:
        world.with_params(continuous={"cell_size": small})
    text = str(e.value)
    assert "\n" not in text and f"cell_size = {small:g} m" in text
    assert f"at least {least:g} m or move the path" in text
    fits = world.with_params(continuous={"cell_size": least})  # the least one given fits
    assert fits.movers == world.movers and fits.param("continuous", "cell_size") == least
    with pytest.raises(WorldError, match=match.split(":")[0]):
        world.with_params(continuous={"cell_size": least - 0.002})


@pytest.mark.parametrize("entry", ["movers", "events"])
def test_the_environments_refuse_movers_and_events_alike(entry):
    """`refuse_events_and_movers` (its name says both): the PettingZoo environment refuses a
    world with either, in one line, rather than run it unchanged; the single-agent
    Gymnasium ones run both (tests/test_gym_changing.py)."""
    pytest.importorskip("gymnasium")
    from apf_robot.gym.envs import MazeEnv, RobotEnv

    extra = (
        "[[movers]]\nradius_m = 0.1\nspeed_mps = 0.2\npath = [[1.0, 0.75], [2.0, 0.75]]\n"
        if entry == "movers"
        else "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"
    )
    world = parse_world(CORRIDOR + extra)
    words = "does not model \\[\\[movers\\]\\]" if entry == "movers" else "does not apply"
    for accepts in (MazeEnv, RobotEnv):
        accepts(world).reset(seed=0)
    pytest.importorskip("pettingzoo")
    from apf_robot.gym.multi import MultiRobotEnv

    with pytest.raises(WorldError, match=words) as e:
        MultiRobotEnv(world)
    assert "\n" not in str(e.value)
