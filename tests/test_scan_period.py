"""One home for how many lidar scans are kept (`apf_robot.params.SCAN_PERIOD_S`): the
robot team keeps each robot's first scan after each period of the trial's clock, as a
recording keeps a lone robot's, and both read the value from params."""

from __future__ import annotations

import math

from apf_robot import params as P
from apf_robot.files import recording
from apf_robot.maze.world import parse_world
from apf_robot.robot.team import run_team_robot
from tests.test_team_lidar import CORRIDOR


def test_the_team_keeps_one_scan_per_robot_per_period():
    assert recording.SCAN_PERIOD_S is P.SCAN_PERIOD_S  # the recording's is params' own
    world = parse_world(CORRIDOR)
    limit = 6.0
    run = run_team_robot(world, trials=1, seed=0, time_limit_s=limit, record_poses=True)
    hz = world.param("lidar", "rate_hz")
    for i in (0, 1):
        times = [k.scan.t for k in run.scans[0] if k.robot == i]
        periods = [math.floor(t / P.SCAN_PERIOD_S + 1e-9) for t in times]
        # one kept per period of the 6 s trial (0-5, and 6 for a scan at its last tick),
        # each the period's first scan
        assert periods == list(range(len(periods))) and len(periods) >= limit / P.SCAN_PERIOD_S
        assert all(
            t - p * P.SCAN_PERIOD_S < 1 / hz + 1e-9 for t, p in zip(times, periods, strict=True)
        )
    assert run.scans_taken[0] > 2 * len(run.scans[0])  # the lidar took more than it kept
