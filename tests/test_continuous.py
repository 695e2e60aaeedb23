"""The robot: geometry, physics, controller, discretizer, and the closed loop."""

import json
import math

import numpy as np
import pytest
import reference_grid
import shapely

from apf_robot.cli import main
from apf_robot.errors import PotentialError, RangeError
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.generate import serpentine_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method.field import potential
from apf_robot.method.potentials import Potentials
from apf_robot.method.space import StateSpace
from apf_robot.params import ControllerParams, RobotParams
from apf_robot.robot.control import wheel_speeds, wrap
from apf_robot.robot.discretize import Discretizer
from apf_robot.robot.frame import Frame
from apf_robot.robot.geometry import build
from apf_robot.robot.loop import run_continuous
from apf_robot.robot.physics import Physics

CELL = 0.5


@pytest.fixture(scope="module")
def key_door():
    return load_world("key_door")


def test_frame_round_trip():
    f = Frame(0.5)
    assert f.centre(2, 3) == (1.75, 1.25)  # x along columns, y along rows
    assert f.cell(1.75, 1.25) == (2, 3)
    assert f.cell(0.0, 0.0) == (0, 0) and f.cell(0.4999, 0.5) == (1, 0)


@pytest.mark.parametrize("name", ["key_door", "u_trap", "big_maze"])
def test_wall_geometry_covers_exactly_the_wall_cells(name):
    w = load_world(name)
    cw = build(w, CELL)
    assert cw.walls.area == pytest.approx(w.walls.sum() * CELL**2)
    rows, cols = np.indices(w.shape)
    xs, ys = (cols + 0.5) * CELL, (rows + 0.5) * CELL
    inside = shapely.contains_xy(cw.walls, xs.ravel(), ys.ravel()).reshape(w.shape)
    assert np.array_equal(inside, w.walls)
    door = shapely.contains_xy(cw.door, xs.ravel(), ys.ravel()).reshape(w.shape)
    assert np.array_equal(door, w.door_mask)


def drive(physics, left, right, seconds):
    for _ in range(int(seconds * 60)):
        physics.step(left, right)


def test_driving_into_a_wall_stops_at_it_and_counts_a_hit():
    w = load_world("u_trap")
    robot = RobotParams()
    # start at S (row 7, col 1), drive +x into the back of the cup (wall column 17)
    p = Physics(build(w, CELL), robot, (*Frame(CELL).centre(7, 1), 0.0))
    drive(p, 0.22, 0.22, 60)
    face = 17 * CELL
    x = p.pose[0]
    assert x + robot.radius <= face + 0.015  # never inside the wall (pymunk's slop ~1 cm)
    assert x + robot.radius >= face - 0.02  # but right at it
    assert p.collisions == 1


def test_door_blocks_without_the_key_and_opens_with_it(key_door):
    cw = build(key_door, CELL)
    robot = RobotParams()
    r, c = key_door.doors[1]
    p = Physics(cw, robot, (*Frame(CELL).centre(r, c - 2), 0.0))
    drive(p, 0.22, 0.22, 10)
    assert p.pose[0] + robot.radius <= c * CELL + 0.015  # stopped at the closed door
    assert p.collisions >= 1
    p.open_door()
    drive(p, 0.22, 0.22, 10)
    assert p.pose[0] > (c + 1) * CELL + robot.radius  # through the open door


@pytest.mark.parametrize("heading", [0.0, math.pi / 2, math.pi, -math.pi / 2, 2.5, -2.0])
def test_controller_reaches_waypoint_without_circling(heading):
    w = load_world("open_room")
    robot, ctl = RobotParams(), ControllerParams()
    start = Frame(CELL).centre(1, 2)
    goal = Frame(CELL).centre(2, 5)
    p = Physics(build(w, CELL), robot, (*start, heading))
    turned, prev, length = 0.0, heading, 0.0
    x, y, _ = p.pose
    for _ in range(20 * 30):
        left, right = wheel_speeds(p.pose, goal, robot, ctl)
        p.step(left, right, 3)
        nx, ny, a = p.pose
        turned += abs(wrap(a - prev))
        length += math.hypot(nx - x, ny - y)
        prev, x, y = a, nx, ny
        if math.hypot(goal[0] - x, goal[1] - y) < ctl.tolerance:
            break
    straight = math.hypot(goal[0] - start[0], goal[1] - start[1])
    assert math.hypot(goal[0] - x, goal[1] - y) < ctl.tolerance
    assert turned < math.pi + 0.5  # at most one half turn plus small corrections: no orbit
    assert length < 1.2 * straight
    assert p.collisions == 0


def test_discretizer_hysteresis_at_a_cell_border():
    f = Frame(0.5)
    d = Discretizer(f, StateSpace(5, 5, 2), key=(1, 3), margin=0.05, x=0.75, y=0.75)
    assert d.cell == (1, 1)
    assert not d.update(1.02, 0.75)  # 2 cm into (1, 2): not yet
    assert d.cell == (1, 1)
    assert d.update(1.06, 0.75) and d.cell == (1, 2)  # 6 cm in: switch
    assert not d.update(0.98, 0.75)  # back across the border by 2 cm: stays
    assert not d.update(1.01, 0.75) and not d.update(0.97, 0.75)  # jitter on the border
    assert d.cell == (1, 2)
    assert d.update(0.94, 0.75) and d.cell == (1, 1)
    assert not d.has_key
    d.update(1.75, 0.75)
    assert d.cell == (1, 3) and d.has_key
    assert d.state == 1 * 25 + 1 * 5 + 3


def test_small_world_reaches_goal_with_the_grid_decisions():
    w = load_world("u_trap")
    m = maze_model(w)
    u = potential(m)
    grid = run_waterflow(
        m, u, simulations=1, trials=3, max_steps=10000, seed=5, fill_speed=2.0, record_paths=True
    )
    robot = run_continuous(w, u, trials=3, max_steps=10000, seed=5, model=m)
    for t, trial in enumerate(robot.trials):
        assert trial.outcome == "reached"
        path = grid.paths[0][t]
        assert trial.decisions == list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
        assert trial.steps == grid.steps[0, t]
    assert np.array_equal(robot.field, grid.fields[0])


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_the_robot_plans_beyond_float64_with_the_grids_decisions():
    # a 20x7 serpentine with v = 1000 (every fill multiplies by about 2^10): after 50 grid
    # trials its field peaks at 2^1018, and the next trials' fills pass float64's end
    # (2^1024), where float64 turns states into +inf, that is, into obstacles. The robot,
    # started from that field, must make the grid's decisions there and learn its field
    world = parse_world(serpentine_text(20, 7) + "\n[planner]\nfill_speed = 1000.0\n", "s")
    m = maze_model(world)
    kw = dict(simulations=1, max_steps=400, seed=0, fill_speed=1000.0)
    start = run_waterflow(m, potential(m), trials=50, **kw).learned()[0]
    assert start.fits_float().all() and start.max_log2() < 1024
    grid = run_waterflow(m, start, trials=2, record_paths=True, **kw)
    float64 = reference_grid.run_waterflow(m, start.to_float(), trials=2, **kw).fields[0]
    assert np.isinf(float64[np.isfinite(start.to_float())]).any()  # float64 gives out here
    robot = run_continuous(world, start, trials=2, max_steps=400, seed=0, model=m)
    for t, trial in enumerate(robot.trials):
        assert trial.outcome == "reached"
        path = grid.paths[0][t]
        assert trial.decisions == list(zip(path[:-1].tolist(), path[1:].tolist(), strict=True))
    assert robot.potentials.equal(grid.potentials[0]) and robot.potentials.max_log2() > 1024
    with pytest.raises(RangeError):
        _ = robot.field  # asked for as float64, it is an error, never a silent inf


def test_grid_learned_field_drives_the_robot_optimally(key_door):
    m = maze_model(key_door)
    learn = run_waterflow(
        m, potential(m), simulations=1, trials=70, max_steps=10000, seed=0, fill_speed=2.0
    )
    run = run_continuous(key_door, learn.fields[0], trials=1, max_steps=100, seed=0, model=m)
    t = run.trials[0]
    assert (t.outcome, t.steps) == ("reached", 83)
    # it drove at least the distance between cell centres it skipped corners of
    assert 0.6 * 83 * CELL < t.path_length_m <= 83 * CELL


def test_same_seed_same_continuous_results():
    w = load_world("u_trap")
    u = potential(maze_model(w))
    a = run_continuous(w, u, trials=2, max_steps=10000, seed=9, record_poses=True)
    b = run_continuous(w, u, trials=2, max_steps=10000, seed=9, record_poses=True)
    for ta, tb in zip(a.trials, b.trials, strict=True):
        assert (ta.steps, ta.outcome, ta.sim_time_s, ta.path_length_m, ta.collisions) == (
            tb.steps,
            tb.outcome,
            tb.sim_time_s,
            tb.path_length_m,
            tb.collisions,
        )
        assert np.array_equal(ta.poses, tb.poses)


def test_a_robot_that_cannot_move_ends_stuck(make_world):
    path = make_world(
        """
    ######
    #S..G#
    ######
    """,
        "[robot]\nmax_speed = 0\n[recovery]\nafter_s = 1\nbudget_s = 4\n",
    )
    w = load_world(path)
    run = run_continuous(w, potential(maze_model(w)), trials=2, max_steps=1000, seed=0)
    assert [t.outcome for t in run.trials] == ["stuck", "stuck"]
    # stalled from after_s (1 s) on; the 4 s budget is spent at 5 s, within one 0.05 s tick
    assert all(5 <= t.sim_time_s < 5.06 for t in run.trials)


def test_time_limit(make_world):
    path = make_world(
        """
    ##########
    #S......G#
    ##########
    """,
        "[continuous]\ntime_limit_s = 4\n",
    )
    w = load_world(path)
    run = run_continuous(w, potential(maze_model(w)), trials=1, max_steps=1000, seed=0)
    assert run.trials[0].outcome == "time_limit"
    assert 4 <= run.trials[0].sim_time_s < 4.1


def test_world_file_robot_parameters(make_world):
    path = make_world("#####\n#S.G#\n#####", "[robot]\nradius = 0.3\n")
    code = main(["info", str(path)])
    assert code == 2
    w = load_world(make_world("#####\n#S.G#\n#####", "[robot]\nmass = 2.5\n", name="ok"))
    assert w.param("robot", "mass") == 2.5
    assert w.table("continuous").cell_size == 0.5


def test_cli_continuous_run_and_field_files(tmp_path, capsys):
    out, field = tmp_path / "r.json", tmp_path / "f.npz"
    assert (
        main(
            [
                "run",
                "u_trap",
                "--mode",
                "grid",
                "--trials",
                "40",
                "--save-field",
                str(field),
                "--quiet",
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "run",
                "u_trap",
                "--mode",
                "continuous",
                "--trials",
                "1",
                "--load-field",
                str(field),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    doc = json.loads(out.read_text())
    assert doc["mode"] == "continuous"
    assert {"wall_time_s", "real_time_factor"} <= set(doc)
    trial = doc["trials"][0]
    assert {"sim_time_s", "path_length_m", "collisions", "deviations"} <= set(trial)
    assert (trial["steps"], trial["outcome"]) == (29, "reached")
    capsys.readouterr()
    # a field of another world is refused with one line and exit code 2
    assert main(["run", "key_door", "--load-field", str(field), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "f.npz" in err and "15x22" in err and len(err.strip().splitlines()) == 1
    assert main(["run", "u_trap", "--load-field", str(tmp_path / "none.npz")]) == 2


def test_cli_compare(tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["compare", "u_trap", "--trials", "3", "--seed", "2", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert {"grid", "continuous", "transfer", "agreement"} <= set(doc)
    assert doc["agreement"]["fraction"] == 1.0
    assert doc["transfer"]["outcome"] == "reached" and doc["transfer"]["steps"] == 29
    assert "same planner decisions" in capsys.readouterr().out


@pytest.mark.parametrize("bad", [math.nan, -math.inf])
@pytest.mark.parametrize("as_potentials", [False, True])
def test_the_robot_refuses_a_starting_field_no_decision_can_be_made_on(bad, as_potentials):
    world = load_world("u_trap")
    field = potential(maze_model(world))
    field[3] = bad
    given = Potentials.from_float(field) if as_potentials else field
    with pytest.raises(PotentialError, match=r"NaN or -inf at 1 place"):
        run_continuous(world, given, trials=1, max_steps=50, seed=0)


def test_the_robot_learns_on_its_own_copy_of_the_starting_field():
    world = load_world("u_trap")
    field = potential(maze_model(world))
    given = Potentials.from_float(field)
    kept = given.copy()
    run = run_continuous(world, given, trials=2, max_steps=400, seed=0)
    assert given.equal(kept)  # the caller's field is untouched
    assert not run.potentials.equal(kept)  # while the robot raised its own
    with pytest.raises(ValueError, match="one per state"):
        run_continuous(world, field[:-1], trials=1, max_steps=50, seed=0)


def test_a_continuous_run_prints_its_wall_contacts_penetration_and_lost_localisations(
    tmp_path, capsys
):
    # four times the "high" noise: the robot touches walls and its estimate leaves the free
    # space; the printed line holds the document's own sums and maximum
    out = tmp_path / "r.json"
    argv = ["run", "u_trap", "--mode", "continuous", "--trials", "2", "--noise", "high*4"]
    assert main([*argv, "--seed", "0", "--out", str(out)]) == 0
    printed = [line for line in capsys.readouterr().out.splitlines() if "walls" in line]
    trials = json.loads(out.read_text())["trials"]
    contacts = sum(t["collisions"] for t in trials)
    lost = sum(t["localization_failures"] for t in trials)
    deepest = max(t["max_penetration_m"] for t in trials)
    assert contacts > 0 and lost > 0 and deepest > 0  # the case exists
    touched = [str(t["trial"]) for t in trials if t["collisions"]]
    assert printed == [
        f"  walls           {contacts} contact(s) in {len(touched)} trial(s): "
        f"{', '.join(touched)}; deepest penetration {1000 * deepest:.1f} mm; "
        f"{lost} localisation failure(s)"
    ]


def test_the_wall_line_by_hand():
    from apf_robot.report import robot_events

    trials = [
        {"trial": 1, "collisions": 0, "max_penetration_m": 0.0, "localization_failures": 0},
        {"trial": 2, "collisions": 2, "max_penetration_m": 0.0042, "localization_failures": 1},
        {"trial": 3, "collisions": 1, "max_penetration_m": 0.001, "localization_failures": 0},
    ]
    assert robot_events({"trials": trials}) == (
        "  walls           3 contact(s) in 2 trial(s): 2, 3; deepest penetration 4.2 mm; "
        "1 localisation failure(s)"
    )
    none = [dict(t, collisions=0, max_penetration_m=0.0, localization_failures=0) for t in trials]
    assert robot_events({"trials": none}) == (
        "  walls           0 contact(s); deepest penetration 0.0 mm; 0 localisation failure(s)"
    )
