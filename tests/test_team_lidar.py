"""The robot team's lidar sees the other robots (issue 26, docs/teams.md): each robot's
scan is cast against the walls and the other robots' discs. Checked beam by beam against
shapely, written out here from the map's cells and the robots' recorded poses; with pose
measurements (the team's own scan) and with each robot localising from its lidar (its
`Body`'s scan, the particle filter's input)."""

import math

import numpy as np
import pytest
import shapely

from apf_robot.maze.world import parse_world
from apf_robot.robot.team import run_team_robot
from tests.helpers import TEAM_ROOM as ROOM

# two robots at the ends of a one-cell corridor with no bay: they drive towards each other
# and stop a cell apart (an unresolved deadlock), facing each other
CORRIDOR = """name = "facing"
map = \"\"\"
#########
#S.....G#
#########
\"\"\"

[[robots]]
start = [1, 7]
goal = [1, 1]

[lidar]
range_noise = 0.0
"""


# each robot localises from its lidar: its Body scans, the particle filter matches the scans
PARTICLE = '\n[estimator]\nkind = "particle"\nmeasurement = "lidar"\n'
ESTIMATORS = pytest.mark.parametrize("estimator", ["", PARTICLE], ids=["pose", "particle"])


def _world(estimator=""):
    return parse_world(CORRIDOR + estimator)


def _first_hit(x, y, angle, obstacles, reach):
    """The distance from ``(x, y)`` along ``angle`` to the first point of ``obstacles``
    (shapely), or inf."""
    ray = shapely.LineString([(x, y), (x + reach * math.cos(angle), y + reach * math.sin(angle))])
    hit = ray.intersection(obstacles)
    return math.inf if hit.is_empty else shapely.Point(x, y).distance(hit)


@ESTIMATORS
def test_each_robots_beam_ends_on_the_other_robot_as_shapely_finds(estimator):
    world = _world(estimator)
    cell = world.param("continuous", "cell_size")
    radius = world.param("robot", "radius")
    lidar = world.table("lidar")
    run = run_team_robot(world, trials=1, seed=0, time_limit_s=12.0, record_poses=True)
    # neither robot arrives (the deadlock): each scans every 1 / rate_hz s for the 12 s
    assert not run.counts.reached.any()
    assert run.scans_taken[0] == 2 * round(12.0 * lidar.rate_hz)
    # at noise none a robot with pose measurements acts on its true pose; one that localises
    # acts on its particle filter's estimate: off by something, and by less than 5 cm
    err = run.localization_error_mean_m[:, 0]
    assert (0 < err).all() and (err < 0.05).all() if estimator else (err == 0).all(), err
    walls = shapely.union_all(
        [
            shapely.box(c * cell, r * cell, (c + 1) * cell, (r + 1) * cell)
            for r, c in zip(*np.nonzero(world.walls), strict=True)
        ]  # fmt: skip
    )
    checked = 0
    for kept in run.scans[0]:
        i, scan, poses = kept.robot, kept.scan, kept.poses
        j = 1 - i
        (x, y, heading), (ox, oy, _) = poses[i], poses[j]
        if math.isnan(ox):
            continue
        # facing each other: the other robot within 20 degrees of the heading
        towards = math.atan2(oy - y, ox - x)
        if abs(math.remainder(towards - heading, 2 * math.pi)) > math.radians(20):
            continue
        # the beam pointing nearest the other robot's centre
        angles = heading + scan.angles
        k = int(np.argmin(np.abs(np.remainder(angles - towards + math.pi, 2 * math.pi) - math.pi)))
        disc = shapely.Point(ox, oy).buffer(radius, quad_segs=2048)
        both = _first_hit(x, y, angles[k], shapely.union(walls, disc), lidar.range_max_m)
        walls_only = _first_hit(x, y, angles[k], walls, lidar.range_max_m)
        assert both < walls_only - 0.2  # the robot stands well before the wall behind it
        assert scan.ranges[k] == pytest.approx(both, abs=1e-5)
        # and a beam at a right angle to it ends on the corridor's wall
        side = (k + scan.ranges.size // 4) % scan.ranges.size
        expected = _first_hit(x, y, angles[side], walls, lidar.range_max_m)
        assert scan.ranges[side] == pytest.approx(expected, abs=1e-5)
        checked += 1
    assert checked >= 4  # several seconds facing each other, robots 1 and 2 both
    assert {k.robot for k in run.scans[0]} == {0, 1}


@ESTIMATORS
def test_a_robot_that_has_reached_its_goal_is_not_seen(estimator):
    """Once robot 2 has arrived (left the world, its pose NaN), robot 1's beam towards robot
    2's goal ends on the wall behind it, as shapely finds with the walls alone (a disc on the
    goal would stop it a radius before the goal's centre)."""
    world = parse_world(ROOM + estimator)
    cell = world.param("continuous", "cell_size")
    radius = world.param("robot", "radius")
    lidar = world.table("lidar")
    run = run_team_robot(world, trials=1, seed=0, record_poses=True)
    walls = shapely.union_all(
        [
            shapely.box(c * cell, r * cell, (c + 1) * cell, (r + 1) * cell)
            for r, c in zip(*np.nonzero(world.walls), strict=True)
        ]  # fmt: skip
    )
    gx, gy = 4.5 * cell, 2.5 * cell  # robot 2's goal, [2, 4], its centre (m)
    checked = 0
    for kept in run.scans[0]:
        if kept.robot != 0 or not math.isnan(kept.poses[1][0]):
            continue  # robot 1's scans after robot 2 has left
        x, y, heading = kept.poses[0]
        towards = math.atan2(gy - y, gx - x)
        angles = heading + kept.scan.angles
        k = int(np.argmin(np.abs(np.remainder(angles - towards + math.pi, 2 * math.pi) - math.pi)))
        reach = _first_hit(x, y, angles[k], walls, lidar.range_max_m)
        if reach > lidar.range_max_m:
            continue  # no wall within range behind the goal: a beam with nothing to tell
        assert math.hypot(gx - x, gy - y) + radius < reach  # a disc there would be hit
        assert kept.scan.ranges[k] == pytest.approx(reach, abs=1e-5)
        checked += 1
    assert checked >= 3


def test_each_robots_localisation_error_is_its_ticks_distances(monkeypatch):
    """Each robot's ``localization_error_mean_m`` and ``_max_m`` are the mean and the
    largest, over its control ticks, of the distance from the position it acts on to its
    true one: both written here from the poses after every tick (`Member.sense`)."""
    from apf_robot.robot import team_member

    seen: dict[int, list[float]] = {0: [], 1: []}
    sense = team_member.Member.sense

    def spy(self, t):
        out = sense(self, t)
        (x, y, _), (tx, ty, _) = self.body.seen, self.body.true
        seen[self.disc.i].append(math.hypot(x - tx, y - ty))
        return out

    monkeypatch.setattr(team_member.Member, "sense", spy)
    run = run_team_robot(_world(PARTICLE), trials=1, seed=0, time_limit_s=6.0)
    for i, errs in seen.items():
        assert len(errs) >= 120 and max(errs) > 0  # 6 s of 0.05 s ticks, both robots
        assert run.localization_error_mean_m[i, 0] == pytest.approx(np.mean(errs), rel=1e-9)
        assert run.localization_error_max_m[i, 0] == pytest.approx(max(errs), rel=1e-9)


def test_a_localising_robot_scans_every_lidar_period_until_it_arrives():
    """With each robot's particle filter on, a robot scans every 1 / rate_hz s (5 Hz: 0.2
    s) while it is in the world, its arrival tick included (it senses, then arrives)."""
    world = parse_world(ROOM + PARTICLE)
    run = run_team_robot(world, trials=2, seed=0)
    assert run.counts.reached.all()
    rate = world.table("lidar").rate_hz
    for t in range(2):
        want = sum(math.floor(arrived * rate + 1e-6) for arrived in run.time_s[:, t])
        assert run.scans_taken[t] == want
