"""The team on the continuous robot (issue 26, docs/teams.md): every disc in one pymunk
space; pymunk itself reports any contact of two discs or of a disc with a wall."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import numpy as np
import pytest

pytest.importorskip("pymunk")

from apf_robot.errors import InputError  # noqa: E402
from apf_robot.grid.team import run_team_grid  # noqa: E402
from apf_robot.maze.world import load_world  # noqa: E402
from apf_robot.robot.team import run_team_robot  # noqa: E402

# sha256 (first 16 hex digits) of every array a robot team run returns (`_digest`), computed
# at main 632a410, the tree before ORCA: with [team] orca = "off" the runs must be the same
# bit for bit
BEFORE_ORCA = {
    "room_corners": "4323db2a33764265",
    "corridor_swap": "8664914cc27fdfb8",
    "key_door_team": "518cb914ba2c3631",
}


def _digest(run) -> str:
    h = hashlib.sha256()
    c = run.counts
    for a in (c.steps, c.reached, c.raised, c.waits, c.makespan, c.deadlocks, c.unresolved,
              c.robot_contacts, *c.fields, *c.exponents,
              run.time_s, run.makespan_s, run.robot_contacts, run.wall_contacts):  # fmt: skip
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def _orca(world, value="on"):
    params = {t: dict(v) for t, v in world.params.items()}
    params.setdefault("team", {})["orca"] = value
    return dataclasses.replace(world, params=params)


@pytest.mark.parametrize("name", ["room_corners", "corridor_swap"])
def test_robots_swap_without_touching(name):
    world = load_world(f"worlds/teams/{name}.toml")
    assert world.param("team", "orca") == "off"
    run = run_team_robot(world, trials=2, seed=0, time_limit_s=600)
    assert _digest(run) == BEFORE_ORCA[name]
    assert (run.orca_changes == 0).all()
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
    assert _digest(run) == BEFORE_ORCA["key_door_team"]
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


# ---------------------------------------------------------------------------- ORCA (pyrvo)


@pytest.mark.parametrize("name", ["room_corners", "corridor_swap"])
def test_with_orca_the_teams_still_reach_every_goal_without_touching(name):
    pytest.importorskip("pyrvo")
    world = load_world(f"worlds/teams/{name}.toml")
    run = run_team_robot(_orca(world), trials=2, seed=0, time_limit_s=600)
    assert run.counts.reached.all()
    assert (run.robot_contacts == 0).all()
    # ORCA was consulted and changed some robot's command on some tick
    assert run.orca_changes.sum() > 0


def test_orca_without_pyrvo_is_refused_before_any_work(monkeypatch):
    import importlib.util

    find = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda m, *a: None if m == "pyrvo" else find(m, *a)
    )
    world = _orca(load_world("worlds/teams/room_corners.toml"))
    with pytest.raises(InputError, match=r"pip install 'apf-robot\[orca\]'"):
        run_team_robot(world, trials=1, seed=0)


def test_orca_passes_two_discs_head_on_and_leaves_a_lone_disc_alone():
    pyrvo = pytest.importorskip("pyrvo")
    from apf_robot.params import RobotParams
    from apf_robot.robot.orca import Orca

    robot = RobotParams()
    orca = Orca(pyrvo, robot, 0.05)
    v = robot.max_speed
    # head on, 0.5 m apart on the x axis, each wanting the other's place: on a collision
    # course (they would touch within 0.5 / (2 v) = 1.1 s < the 2 s horizon)
    new = orca.filter([(0.0, 0.0, v, 0.0), (0.5, 0.0, -v, 0.0)], [(v, 0.0), (-v, 0.0)])
    (ax, ay), (bx, by) = new
    assert abs(ay) > 1e-3 and ay == pytest.approx(-by, abs=1e-5)  # each turns half (reciprocal)
    assert ax == pytest.approx(-bx, abs=1e-5) and ax < v
    # 3 m apart, beyond 2 v tau + 2 r = 1.09 m: each keeps its preferred velocity
    far = orca.filter([(0.0, 0.0, v, 0.0), (3.0, 0.0, -v, 0.0)], [(v, 0.0), (-v, 0.0)])
    assert far[0] == pytest.approx((v, 0.0), abs=1e-6)
    assert far[1] == pytest.approx((-v, 0.0), abs=1e-6)


def test_the_command_follows_orcas_velocity_as_a_differential_drive_can():
    from apf_robot.params import ControllerParams, RobotParams
    from apf_robot.robot.orca import command

    robot, ctl = RobotParams(), ControllerParams()
    follower = (0.1, 0.3)
    # unchanged by ORCA (pyrvo hands back float32): the follower's own command
    same = (float(np.float32(0.1)), 0.0)
    assert command(same, (0.1, 0.0), follower, 0.0, robot, ctl) == follower
    # heading 0, ORCA asks for 0.1 m/s at 45 degrees: forward 0.1 cos 45 = 0.0707 m/s, turn
    # 4 x pi/4 = 3.14 rad/s clipped to 2.84; wheels 0.0707 -+ 0.08 x 2.84 = 0.157 / 0.298 m/s,
    # below 0.22? no: 0.298 > 0.22, so both scale by 0.22 / 0.2979
    s = 0.1 / math.sqrt(2)
    k = 0.22 / (s + 0.08 * 2.84)
    v, w = command((s, s), (0.1, 0.0), follower, 0.0, robot, ctl)
    assert (v, w) == pytest.approx((s * k, 2.84 * k))
    # ORCA asks to go backwards: the drive does not reverse, it turns in place, as fast as
    # the wheels allow (0.08 m x 2.84 rad/s = 0.227 m/s > 0.22: 0.22 / 0.08 = 2.75 rad/s)
    v, w = command((-0.1, 0.0), (0.1, 0.0), follower, 0.0, robot, ctl)
    assert v == 0.0 and abs(w) == pytest.approx(2.75)


def test_orcas_velocity_is_what_drives_the_discs(monkeypatch):
    pytest.importorskip("pyrvo")
    import apf_robot.robot.team as team

    # an ORCA that stops every disc: if its velocity is the command, no robot moves
    monkeypatch.setattr(team, "command", lambda *a: (0.0, 0.0))
    world = load_world("worlds/teams/room_corners.toml")
    # without ORCA every robot is home within 70 s (61.1 s in the test above)
    assert run_team_robot(world, trials=1, seed=0, time_limit_s=70).counts.reached.all()
    run = run_team_robot(_orca(world), trials=1, seed=0, time_limit_s=70)
    assert not run.counts.reached.any()
    assert run.orca_changes[0] > 0
