"""The robot's occupancy map (robot/mapping.py): log-odds computed by hand for a few beams, and
the cells a noiseless scan marks against ray-square intersections written here (no shapely)."""

import math

import numpy as np
import pytest

from apf_robot.errors import InputError
from apf_robot.maze.world import load_world
from apf_robot.params import KnowledgeParams
from apf_robot.robot.frame import Frame
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import Scan, lidar_scan
from apf_robot.robot.mapping import OccupancyGrid
from tests.helpers import world_from

HIT = math.log(0.7 / 0.3)  # logit(prob_hit), octomap's 0.7
MISS = math.log(0.4 / 0.6)  # logit(prob_miss)
LO, HI = math.log(0.12 / 0.88), math.log(0.97 / 0.03)  # the clamps


def grid(shape=(5, 5), cell=1.0, noise=0.0) -> OccupancyGrid:
    return OccupancyGrid(shape, Frame(cell), KnowledgeParams(), noise)


def scan(ranges, increment=math.pi / 2, range_max=1.7) -> Scan:
    return Scan(0.0, np.array(ranges, dtype=np.float64), 0.0, increment, 0.12, range_max)


def test_four_beams_by_hand():
    """The robot at the centre of cell (2, 0) of 1 m cells, heading +x. Beam 0 (+x) returns at
    3 m: its end, x = 3.5 (pushed 1 mm), lies in column 3; it leaves columns 0, 1, 2 before.
    Beam 1 (+y, down the rows) returns nothing within 3.5 m: it leaves (2, 0) at 0.5 m, (3, 0)
    at 1.5 m and (4, 0) at 2.5 m. Beam 2 is a dropout, beam 3 closer than range_min: they say
    nothing."""
    g = grid()
    new = g.update(scan([3.0, math.inf, math.nan, -math.inf], range_max=3.5), (0.5, 2.5, 0.0))
    expect = np.zeros((5, 5))
    expect[2, 0:3] = MISS
    expect[3, 0], expect[4, 0] = MISS, MISS  # beam 1 at range_max 3.5: leaves (4, 0) at 2.5
    expect[2, 3] = HIT
    assert g.logodds == pytest.approx(expect, abs=1e-12)
    assert new.tolist() == [[2, 3]]  # 0.7 > 0.65: one hit makes an obstacle
    # at range_max 1.7 the no-return beam does not leave (4, 0) before it: (4, 0) is untouched
    g = grid()
    g.update(scan([math.nan, math.inf, math.nan, -math.inf], range_max=1.7), (0.5, 2.5, 0.0))
    assert g.logodds[2, 0] == pytest.approx(MISS) and g.logodds[3, 0] == pytest.approx(MISS)
    assert g.logodds[4, 0] == 0.0 and np.count_nonzero(g.logodds) == 2


def test_log_odds_add_up_and_clamp():
    g = grid()
    beams = scan([3.0, math.inf, math.nan, -math.inf], range_max=3.5)
    firsts = [g.update(beams, (0.5, 2.5, 0.0)).tolist() for _ in range(10)]
    assert firsts[0] == [[2, 3]] and all(f == [] for f in firsts[1:])  # reported once
    assert g.logodds[2, 3] == pytest.approx(HI)  # 10 x 0.847 clamped at logit(0.97)
    assert g.logodds[2, 1] == pytest.approx(LO)  # 10 x -0.405 clamped at logit(0.12)
    g2 = grid()
    for _ in range(2):
        g2.update(beams, (0.5, 2.5, 0.0))
    assert g2.logodds[2, 3] == pytest.approx(2 * HIT) and g2.logodds[2, 1] == pytest.approx(
        2 * MISS
    )
    assert g2.probability[2, 3] == pytest.approx(1 / (1 + math.exp(-2 * HIT)))


def test_an_obstacle_is_a_probability_above_the_threshold_not_at_it():
    """map_server's meaning: occupied when the probability *exceeds* ``occupied_thresh``. With
    the threshold at prob_hit (0.7), one hit leaves the cell at exactly 0.7 (logit(0.7) added
    to 0): not an obstacle; a second hit (p = 0.7^2 / (0.7^2 + 0.3^2) = 0.845) makes it one."""
    g = OccupancyGrid((5, 5), Frame(1.0), KnowledgeParams(occupied_thresh=0.7), 0.0)
    beams = scan([3.0, math.inf, math.nan, -math.inf], range_max=3.5)
    assert g.update(beams, (0.5, 2.5, 0.0)).tolist() == []
    assert g.logodds[2, 3] == pytest.approx(HIT) and not g.obstacle[2, 3]
    assert g.update(beams, (0.5, 2.5, 0.0)).tolist() == [[2, 3]]


def test_a_cell_ended_in_and_crossed_takes_the_majority():
    """Three beams 1 mrad apart from (0.5, 2.5): one ending at x = 1.7 (cell (2, 1)), two at
    x = 3.5 (cell (2, 3)), crossing (2, 1): it is crossed twice, ended in once: free. With two
    short and one long it is occupied; one each is a tie: free."""
    for ranges, verdict in (([1.2, 3.0, 3.0], MISS), ([1.2, 1.2, 3.0], HIT), ([1.2, 3.0], MISS)):
        g = grid()
        g.update(scan(ranges + [math.nan] * 10, increment=1e-3, range_max=3.5), (0.5, 2.5, 0.0))
        assert g.logodds[2, 1] == pytest.approx(verdict), ranges
        assert g.logodds[2, 3] == pytest.approx(HIT)


def test_a_short_return_is_pushed_three_sigma_into_the_wall_behind_it():
    """range_noise 0.05: a return at 0.45 m from x = 0.5 ends at x = 0.95, inside cell (2, 0);
    sigma = 0.05 * max(0.45, 0.3) = 0.0225 m, so it is put 0.0675 m on, at x = 1.0175: the wall
    cell (2, 1) is occupied and (2, 0), the robot's own, stays free."""
    g = grid(noise=0.05)
    g.update(scan([0.45, math.nan, math.nan, math.nan], range_max=3.5), (0.5, 2.5, 0.0))
    assert g.logodds[2, 1] == pytest.approx(HIT) and g.logodds[2, 0] == pytest.approx(MISS)
    g0 = grid(noise=0.0)  # noiseless: pushed only 1 mm, the return marks the robot's cell
    g0.update(scan([0.45, math.nan, math.nan, math.nan], range_max=3.5), (0.5, 2.5, 0.0))
    assert g0.logodds[2, 0] == pytest.approx(HIT)


def test_a_return_beyond_the_marking_range_only_frees():
    """1 m cells at range_noise 0.05: returns mark within 1 / (6 * 0.05) = 3.33 m. A return at
    3.4 m from x = 0.5 (x = 3.9) marks nothing; it frees the cells it leaves before
    3.4 - min(3 * 0.05 * 3.4, 0.5) = 2.9 m (x = 3.4): columns 0, 1, 2."""
    g = grid(noise=0.05)
    g.update(scan([3.4, math.nan, math.nan, math.nan], range_max=3.5), (0.5, 2.5, 0.0))
    assert g.logodds[2].tolist() == pytest.approx([MISS, MISS, MISS, 0.0, 0.0])
    # 3 m marks: x = 3.5 + min(3 * 0.05 * 3, 0.5) = 3.95, column 3
    g.update(scan([3.0, math.nan, math.nan, math.nan], range_max=3.5), (0.5, 2.5, 0.0))
    assert g.logodds[2].tolist() == pytest.approx([2 * MISS, 2 * MISS, 2 * MISS, HIT, 0.0])


ROOM = """
#######
#S....#
#..#..#
#....G#
#######
"""


def first_squares(walls: np.ndarray, s: float, x: float, y: float, angles) -> set:
    """The wall cell each ray from ``(x, y)`` meets first, by the slab method on each wall
    square, written here."""
    out = set()
    for a in angles:
        dx, dy = math.cos(a), math.sin(a)
        best, cell = math.inf, None
        for r, c in np.argwhere(walls):
            lo, hi = 0.0, math.inf
            for o, d, a0, a1 in ((x, dx, c * s, (c + 1) * s), (y, dy, r * s, (r + 1) * s)):
                if abs(d) < 1e-15:
                    if not a0 <= o <= a1:
                        lo, hi = 1.0, 0.0
                    continue
                t0, t1 = sorted(((a0 - o) / d, (a1 - o) / d))
                lo, hi = max(lo, t0), min(hi, t1)
            if lo <= hi and lo < best:
                best, cell = lo, (int(r), int(c))
        out.add(cell)
    return out


def test_a_noiseless_scan_marks_exactly_the_wall_cells_its_beams_meet_first():
    """A room with one interior wall cell, the robot off-centre in cell (1, 1), 90 beams:
    the obstacles are the wall cells the beams meet first (slab intersections written here),
    every cell a beam crossed is free, and no free cell is an obstacle."""
    w = world_from(ROOM)
    s = 0.5
    cw = build(w, s)
    x, y, heading = 0.81, 0.69, 0.3
    ranges = lidar_scan(cw, x, y, heading, beams=90, range_max_m=10.0)
    g = OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.0)
    new = g.update(Scan(0.0, ranges, 0.0, 2 * math.pi / 90, 0.12, 10.0), (x, y, heading))
    expect = first_squares(w.walls, s, x, y, heading + 2 * math.pi * np.arange(90) / 90)
    assert {tuple(c) for c in new.tolist()} == expect
    assert (2, 3) in expect  # the interior wall is seen
    assert not (g.obstacle & ~w.walls).any()
    assert (g.logodds[~w.walls] <= 0).all()


def test_key_door_random_scans_make_no_free_cell_an_obstacle():
    """2,000 noisy scans (the LDS-01's 5 %) from random poses in key_door's free cells: no free
    cell is ever an obstacle, and at least the wall cells next to a free cell are found."""
    from apf_robot.params import LidarParams
    from apf_robot.robot.lidar import Lidar

    w = load_world("key_door")
    cw = build(w, 0.5)
    lid = Lidar(LidarParams(), cw, 3, 0)
    g = OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.05)
    truth = w.walls | w.door_mask
    rng = np.random.default_rng(3)
    free = np.argwhere(~truth)
    for i in range(2000):
        r, c = free[rng.integers(len(free))]
        cx, cy = cw.frame.centre(int(r), int(c))
        pose = (cx + rng.uniform(-0.2, 0.2), cy + rng.uniform(-0.2, 0.2), rng.uniform(-3, 3))
        found = lid.sense(0.2 * (i + 1), *pose, False)
        assert found is not None
        g.update(found, pose)
    assert not (g.obstacle & ~truth).any()
    near = truth.copy()  # wall cells with a free 4-neighbour
    pad = np.pad(~truth, 1)
    near &= pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    assert (g.obstacle | ~near).all()


def test_bad_tables_are_refused():
    with pytest.raises(InputError, match="occupied_thresh"):
        OccupancyGrid((3, 3), Frame(1.0), KnowledgeParams(occupied_thresh=0.99), 0.0)
    with pytest.raises(InputError, match="range_noise"):
        OccupancyGrid((3, 3), Frame(1.0), KnowledgeParams(), 2.0)


def test_the_compiled_and_the_plain_kernel_agree():
    """One key_door scan judged by numba's copy and by plain Python: the same cells."""
    from apf_robot import engine as E

    if not E.numba_usable():
        pytest.skip("numba is not installed")
    w = load_world("key_door")
    cw = build(w, 0.5)
    pose = (3.3, 4.1, 0.7)
    ranges = lidar_scan(cw, *pose)
    ranges[::7] = np.nan  # dropouts and no-returns too
    ranges[::11] = np.inf
    found = Scan(0.0, ranges, 0.0, 2 * math.pi / 360, 0.12, 3.5)
    out = {}
    for engine in ("python", "numba"):
        with E.using(engine):
            g = OccupancyGrid(w.shape, cw.frame, KnowledgeParams(), 0.05)
            out[engine] = g.judge(found, pose)
    (o1, f1, c1), (o2, f2, c2) = out["python"], out["numba"]
    assert o1 == o2 and (f1 == f2).all() and (c1 == c2).all() and c1.sum() > 5 and f1.sum() > 20


# ------------------------------------------------------------- the robot on an unknown map


def unknown(world):
    return world.with_params(knowledge={"map": "unknown"})


BARE = """
##########
#S.......#
#........#
#.......G#
##########
"""


def test_without_walls_inside_an_unknown_map_runs_as_the_known_one():
    """A room whose only walls are its border: the robot senses from its reported cells (no
    lidar) and finds nothing, so its trials are the known map's, decision for decision."""
    from apf_robot.robot.loop import run_continuous
    from apf_robot.runs import world_field

    w = world_from(BARE)
    from apf_robot.maze.model import maze_model

    m = maze_model(w)
    known = run_continuous(w, world_field(w, m), trials=3, max_steps=500, seed=4, model=m)
    u = unknown(w)
    blind = run_continuous(u, world_field(u, m), trials=3, max_steps=500, seed=4, model=m)
    assert [t.decisions for t in blind.trials] == [t.decisions for t in known.trials]
    assert [t.obstacles_discovered for t in blind.trials] == [0, 0, 0]
    assert blind.known is not None
    assert (blind.known == sensed_from(blind.trials, m.space, w.shape)).all()


def sensed_from(trials, space, shape) -> np.ndarray:
    """The border, and every reported cell with its four neighbours (sense_radius 1): the
    cells decided from and each trial's last."""
    cells = np.zeros(shape, dtype=bool)
    for t in trials:
        states = [s for s, _ in t.decisions] + [t.decisions[-1][1]]
        for s in states:
            r, c, _k = space.cell(s)
            cells[r, c] = True
    pad = np.pad(cells, 1)
    out = cells | pad[:-2, 1:-1] | pad[2:, 1:-1] | pad[1:-1, :-2] | pad[1:-1, 2:]
    out[0, :] = out[-1, :] = out[:, 0] = out[:, -1] = True
    return out


def test_the_true_maps_field_is_refused_on_an_unknown_map():
    from apf_robot.maze.model import maze_model
    from apf_robot.method.field import potential
    from apf_robot.robot.loop import run_continuous

    w = unknown(load_world("u_trap"))
    m = maze_model(w)
    with pytest.raises(InputError, match="has not sensed"):
        run_continuous(w, potential(m), trials=1, max_steps=10, seed=0, model=m)


def test_without_a_lidar_the_robot_senses_its_neighbours_as_the_grid_does():
    """u_trap without a lidar: the known cells are exactly the border and the reported cells
    with their four neighbours (sense_radius 1), and the discovered count is the wall cells
    among them inside the border."""
    from apf_robot.maze.model import maze_model
    from apf_robot.runs import run_robot

    w = unknown(load_world("u_trap"))
    run = run_robot(w, trials=2, seed=2).run
    assert all(t.outcome == "reached" for t in run.trials)
    assert run.known is not None and run.obstacles is None
    assert (run.known == sensed_from(run.trials, maze_model(w).space, w.shape)).all()
    walls = w.walls | w.door_mask
    walls[0, :] = walls[-1, :] = walls[:, 0] = walls[:, -1] = False
    assert sum(t.obstacles_discovered for t in run.trials) == (run.known & walls).sum() > 0
    assert all(t.false_obstacles == 0 for t in run.trials)
    inner = np.ones_like(walls)
    inner[0, :] = inner[-1, :] = inner[:, 0] = inner[:, -1] = False
    assert sum(t.discovered for t in run.trials) == (run.known & inner).sum()


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["none", "medium"])
def test_key_door_unknown_with_a_lidar_reaches_the_goal_in_5_trials(noise):
    """Issue 25's done-when: key_door, --map unknown, the lidar robot (overrides.with_lidar):
    the goal in every one of 5 trials, no wall contact at noise none. The counts are the truth's:
    the false obstacles are the occupancy map's obstacles on free cells, the discovered cells
    the known wall and door cells inside the border."""
    from apf_robot.overrides import with_lidar
    from apf_robot.runs import run_robot

    w = unknown(with_lidar(load_world("key_door")))
    run = run_robot(w, trials=5, seed=0, noise=noise).run
    assert [t.outcome for t in run.trials] == ["reached"] * 5
    if noise == "none":
        assert sum(t.collisions for t in run.trials) == 0
    assert run.known is not None and run.obstacles is not None
    truth = w.walls | w.door_mask
    inner = np.zeros_like(truth)
    inner[1:-1, 1:-1] = True
    assert sum(t.false_obstacles for t in run.trials) == (run.obstacles & ~truth).sum()
    assert sum(t.obstacles_discovered for t in run.trials) == (run.known & truth & inner).sum()
    # the lidar makes known only the cells its map made obstacles: true ones and false ones
    assert sum(t.discovered for t in run.trials) == (run.known & inner).sum()
    assert (run.known & inner).sum() == (run.obstacles & inner).sum()
    assert 0 < run.trials[0].obstacles_discovered <= (truth & inner).sum()  # 105 inside the border


def test_a_map_worlds_cell_is_occupied_by_a_return_within_the_clearance_of_its_centre():
    """Map worlds block a cell whose clearance disc (R = 0.3 m here, 1 m cells) touches an
    obstacle. From (0.5, 2.5): a return at 2.9 m ends at x = 3.4, 0.1 m from cell (2, 3)'s
    centre: occupied although two beams cross that cell (the cells' majority would say
    free); a return at 2.6 m ends at x = 3.1, 0.4 m from the centre: it says nothing there."""
    nan = [math.nan] * 10
    beams = scan([2.9, 4.0, 4.0, *nan], increment=1e-3, range_max=4.5)
    for clearance, verdict in ((0.3, HIT), (0.0, MISS)):
        g = OccupancyGrid((5, 5), Frame(1.0), KnowledgeParams(), 0.0, clearance)
        g.update(beams, (0.5, 2.5, 0.0))
        assert g.logodds[2, 3] == pytest.approx(verdict), clearance
    g = OccupancyGrid((5, 5), Frame(1.0), KnowledgeParams(), 0.0, 0.3)
    g.update(scan([2.6, *nan], increment=1e-3, range_max=4.5), (0.5, 2.5, 0.0))
    assert g.logodds[2, 3] == 0.0 and g.logodds[2, 2] == pytest.approx(MISS)
    with pytest.raises(InputError, match="clearance"):
        OccupancyGrid((5, 5), Frame(1.0), KnowledgeParams(), 0.0, 0.6)


def test_a_false_obstacle_of_the_lidar_becomes_a_wall_of_the_field():
    """A scan that claims a wall in a free cell (a return at 1 m from the start of a bare
    room, 0.5 m cells: x = 0.75 + 1.0 + 3 sigma = 1.9, cell (1, 3)): the cell becomes a wall of
    the believed field (+inf), and it is counted as a false obstacle."""
    from types import SimpleNamespace

    from apf_robot.maze.model import maze_model
    from apf_robot.overrides import with_lidar
    from apf_robot.robot.loop import _Loop
    from apf_robot.runs import world_field

    w = unknown(with_lidar(world_from(BARE)))
    m = maze_model(w)
    loop = _Loop(
        w,
        world_field(w, m),
        max_steps=10,
        seed=0,
        simulation=0,
        params=w.table("continuous"),
        robot=w.table("robot"),
        controller=w.table("controller"),
        recovery=w.table("recovery"),
        noise=w.table("noise"),
        estimator=w.table("estimator"),
        lidar=w.lidar,
        noise_seed=0,
        model=m,
        known=None,
        record_poses=False,
        observer=None,
    )
    x, y = 0.75, 0.75  # the start cell (1, 1)'s centre
    tr = SimpleNamespace(ex=x, ey=y, eh=0.0, t=0.0, counts=dict.fromkeys(
        ("discovered", "obstacles_discovered", "false_obstacles"), 0))  # fmt: skip
    fake = Scan(0.0, np.array([1.0, np.nan, np.nan, np.nan]), 0.0, math.pi / 2, 0.12, 3.5)
    loop._discover_scan(tr, fake)
    assert tr.counts == {"discovered": 1, "obstacles_discovered": 0, "false_obstacles": 1}
    u = loop.learned.to_float()
    assert u[m.space.index(1, 3)] == math.inf  # BARE has no key: one plane
    assert np.isfinite(u[m.space.index(1, 2, 0)])
