"""Events with the lidar localisation (issue 26 item 3, docs/changing-worlds.md): the
particle filter's likelihood field is rebuilt from the changed map at the event, so a beam
ending on the new wall scores as a hit; on an unknown map the pair is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from apf_robot.errors import WorldError
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.robot.changing import change_now, change_world, restore
from apf_robot.robot.particle import scan_log_weights
from apf_robot.robot.physics import Physics
from apf_robot.runs import run_robot
from tests.test_robot_time_events import make_loop, untouched

LOCALISED = "[lidar]\n[estimator]\nkind = 'particle'\nmeasurement = 'lidar'\n"
CORRIDOR = 'map = """\n#######\n#S...G#\n#######\n"""\n' + LOCALISED


def hand_log_p(d: float, world) -> float:
    """Table 6.3's factor (Nav2's unnormalised Gaussian), written here."""
    e, rmax = world.table("estimator"), world.table("lidar").range_max_m
    d = min(d, e.laser_likelihood_max_dist)
    return math.log(e.z_hit * math.exp(-d * d / (2 * e.sigma_hit**2)) + e.z_rand / rmax)


def score(loop, x: float, y: float, z: float) -> float:
    """The log weight of one particle at (x, y) looking east, for one beam of range z."""
    one = np.array([x]), np.array([y]), np.array([0.0])
    return float(scan_log_weights(*one, np.array([z]), np.array([0.0]), loop.where.field, False)[0])


def test_a_beam_ending_on_the_new_wall_scores_as_a_hit_after_the_event():
    world = parse_world(CORRIDOR + "[[events]]\nat_trial = 2\nblock = [[1, 3]]\n")
    loop = make_loop(world, untouched(world))
    s = world.table("continuous").cell_size
    x, y = 1.5 * s, 1.5 * s  # the start cell's centre
    z = 3 * s - x - 0.001  # a beam ending 1 mm short of cell [1, 3]'s west face (1.5 m)
    # the end point (1.499, 0.75) lies in the raster cell (0.025 m, from -0.5 m) centred at
    # (1.4875, 0.7625): before the event its nearest surface is the corridor's north wall
    # (y = 1.0 m, 0.2375 m away), after it the new face (x = 1.5 m, 0.0125 m away)
    assert math.isclose(score(loop, x, y, z), hand_log_p(0.2375, world), rel_tol=1e-12)
    change_world(loop, list(world.events))
    hit = hand_log_p(0.0125, world)
    assert math.isclose(score(loop, x, y, z), hit, rel_tol=1e-12)
    # a hit: within 0.01 of the best a beam can score (an end point on a surface, d = 0)
    assert hand_log_p(0.0, world) - 0.01 < hit and hit > hand_log_p(0.2375, world)
    # within a trial (at_time_s): the running filter's field too, and back at the trial's end
    timed = parse_world(CORRIDOR + "[[events]]\nat_time_s = 1.0\nblock = [[1, 3]]\n")
    loop = make_loop(timed, untouched(timed))
    phys = Physics(loop.cworld, timed.table("robot"), (x, y, 0.0))

    class Filter:  # the one attribute change_now sets on the trial's particle filter
        field = loop.where.field

    pf = Filter()
    change_now(loop, phys, timed.events[0], pf)
    assert pf.field is loop.where.field
    assert math.isclose(score(loop, x, y, z), hit, rel_tol=1e-12)
    restore(loop)
    assert math.isclose(score(loop, x, y, z), hand_log_p(0.2375, world), rel_tol=1e-12)


def test_a_localised_robot_run_across_a_block_reaches_the_goal():
    world = parse_world(
        open("worlds/changing/two_routes.toml").read().replace("at_trial = 100", "at_trial = 2")
        + LOCALISED
    )
    run = run_robot(world, trials=3, seed=0)
    assert all(t.outcome == "reached" for t in run.run.trials)
    assert sum(t.collisions for t in run.run.trials) == 0
    space = maze_model(world).space
    after = [space.cell(s)[:2] for t in run.run.trials[1:] for s, _ in t.decisions]
    assert (1, 4) not in after


def test_an_unknown_map_with_the_lidar_localisation_and_events_is_refused_in_one_line():
    world = parse_world(
        CORRIDOR + "[knowledge]\nmap = 'unknown'\n[[events]]\nat_trial = 2\nblock = [[1, 3]]\n"
    )
    with pytest.raises(WorldError, match="unknown map with the lidar localisation") as e:
        run_robot(world, trials=1)
    assert "\n" not in str(e.value)
