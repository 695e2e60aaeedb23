"""The team on the continuous robot (issue 26, docs/teams.md): every disc in one pymunk
space; pymunk itself reports any contact of two discs or of a disc with a wall."""

from __future__ import annotations

import pytest

pytest.importorskip("pymunk")

from apf_robot.grid.team import run_team_grid  # noqa: E402
from apf_robot.maze.world import load_world  # noqa: E402
from apf_robot.robot.team import run_team_robot  # noqa: E402


@pytest.mark.parametrize("name", ["room_corners", "corridor_swap"])
def test_robots_swap_without_touching(name):
    world = load_world(f"worlds/teams/{name}.toml")
    run = run_team_robot(world, trials=2, seed=0, time_limit_s=600)
    assert run.counts.reached.all()
    assert (run.robot_contacts == 0).all() and (run.wall_contacts == 0).all()
    # each robot needs at least its breadth-first cells at the robot's top speed
    cell, top = world.param("continuous", "cell_size"), world.param("robot", "max_speed")
    fewest = {"room_corners": 13, "corridor_swap": 10}[name]
    assert (run.time_s >= fewest * cell / top).all()


def test_four_robots_on_key_door_reach_their_goals_on_the_robot():
    world = load_world("worlds/teams/key_door_team.toml")
    learned = run_team_grid(world, trials=3, max_steps=5000, seed=0)
    run = run_team_robot(world, trials=2, seed=0, learned=learned)
    assert run.counts.reached.all()
    assert (run.robot_contacts == 0).all() and (run.wall_contacts == 0).all()


def test_two_discs_that_overlap_are_counted_as_one_contact():
    from apf_robot.robot.geometry import build
    from apf_robot.robot.team import _Space

    world = load_world("worlds/teams/room_corners.toml")
    r = world.param("robot", "radius")
    # centres 0.15 m apart, below two radii (0.21 m): the discs overlap; 1 m apart: they do not
    touching = _Space(build(world, 0.5), world.table("robot"), [(1.0, 1.0), (1.0 + 0.15, 1.0)])
    apart = _Space(build(world, 0.5), world.table("robot"), [(1.0, 1.0), (2.0, 1.0)])
    assert 0.15 < 2 * r
    for s in (touching, apart):
        s.space.step(1 / 60)
    assert (touching.robot_contacts, apart.robot_contacts) == (1, 0)
