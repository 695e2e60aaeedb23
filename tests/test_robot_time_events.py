"""``at_time_s`` events on the robot (issue 26, docs/changing-worlds.md): applied within
every trial to the pymunk space, the lidar and the planner; a block waits for the robot to
leave the cell; the next trial begins in the file's world again."""

from __future__ import annotations

import math

import numpy as np
import shapely

from apf_robot.maze.events import Change, apply_change
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import parse_world
from apf_robot.method.field import potential
from apf_robot.robot.geometry import build
from apf_robot.robot.loop import run_continuous
from apf_robot.robot.physics import Physics
from apf_robot.runs import run_robot

ROUTES = "worlds/changing/two_routes.toml"
TOP, BOTTOM = 1, 6  # the rows of two_routes' two corridors (10 and 12 steps)


def routes(t: float) -> object:
    text = open(ROUTES).read().replace("at_trial = 100", f"at_time_s = {t}")
    return parse_world(text)


def untouched(world) -> np.ndarray:
    f = world.table("field")
    return potential(maze_model(world), f.rho0, f.quadratic_radius)


def box(world, r: int, c: int) -> shapely.Geometry:
    """Cell (r, c)'s square in metres, written here: column c spans [c s, (c + 1) s]."""
    s = world.table("continuous").cell_size
    return shapely.box(c * s, r * s, (c + 1) * s, (r + 1) * s)


def test_a_block_at_time_t_turns_the_robot_back_and_every_trial_begins_unchanged():
    world = routes(3.0)  # cell [1, 4], the top corridor's middle, blocks at 3 s
    run = run_continuous(world, untouched(world), trials=2, max_steps=200, seed=0,
                         record_poses=True)  # fmt: skip
    first, second = run.trials
    cells = [maze_model(world).space.cell(s)[:2] for s, _ in first.decisions]
    # before 3 s the robot takes the top (shorter) route, as in the world without the event;
    # it learns of the block at 3 s, fills the dead end and goes round by the bottom
    assert cells[:4] == [(3, 1), (2, 1), (1, 1), (1, 2)]
    assert (1, 4) not in cells and (BOTTOM, 4) in cells
    assert first.outcome == second.outcome == "reached"
    # the event's record: applied at the first control tick at or after 3 s, no wait
    ((index, applied, waited),) = first.time_events
    assert index == 1 and 3.0 <= applied < 3.0 + 0.1 and waited == 0.0
    # the disc never entered the blocked cell after it became a wall, and never touched a
    # wall (its closest approach, measured on shapely cells written here, exceeds its radius)
    radius = world.table("robot").radius
    after = first.poses[first.poses[:, 0] >= applied]
    walls = shapely.union_all([box(world, r, c) for r, c in np.argwhere(world.walls)])
    blocked = box(world, 1, 4)
    gap = min(float(shapely.distance(shapely.Point(x, y), walls | blocked)) for _, x, y, _ in after)
    assert gap > radius and first.collisions == 0
    # the next trial begins in the file's world (the memory of the block kept): the event is
    # applied again at 3 s, and the raised potentials send it along the bottom at once
    assert second.time_events[0][0] == 1 and second.steps == 12
    doc = run_robot(world, trials=1, seed=0).to_dict()
    assert doc["trials"][0]["time_events"] == [
        {"event": 1, "applied_s": round(applied, 4), "waited_s": 0.0}
    ]


def test_a_block_on_the_robots_cell_waits_until_the_disc_is_clear():
    # without the event the disc overlaps cell [1, 4] from about 10.4 s to 13.4 s (seed 0)
    world = routes(11.5)
    run = run_continuous(world, untouched(world), trials=1, max_steps=200, seed=0,
                         record_poses=True)  # fmt: skip
    (trial,) = run.trials
    ((_, applied, waited),) = trial.time_events
    assert applied > 11.5 and math.isclose(waited, applied - 11.5, abs_tol=0.05)
    radius = world.table("robot").radius
    blocked = box(world, 1, 4)
    p = trial.poses
    at_t = p[np.argmin(abs(p[:, 0] - 11.5))]
    at_applied = p[np.argmin(abs(p[:, 0] - applied))]
    # at 11.5 s the disc lay on the cell; when the block was applied, it was clear of it
    assert shapely.distance(shapely.Point(at_t[1], at_t[2]), blocked) < radius
    assert shapely.distance(shapely.Point(at_applied[1], at_applied[2]), blocked) >= radius - 0.02
    assert trial.outcome == "reached" and trial.collisions == 0


def test_the_pymunk_space_gains_and_loses_the_changed_cells_walls():
    world = parse_world('map = """\n#######\n#S...G#\n#######\n"""')
    cw = build(world, world.table("continuous").cell_size)
    robot = world.table("robot")
    x0, y0 = cw.frame.centre(1, 1)
    phys = Physics(cw, robot, (x0, y0, 0.0))
    blocked = apply_change(world, Change("block", ((1, 3),)))
    ahead = box(world, 1, 3)
    for _ in range(60):  # 1 s straight east at 0.1 m/s: still short of cell [1, 3]
        phys.step(0.1, 0.1)
    assert phys.collisions == 0
    phys.rebuild(build(blocked, world.table("continuous").cell_size))
    for _ in range(600):  # 10 s more: it would cross the cell, but presses on its new wall
        phys.step(0.1, 0.1)
    x, y, _ = phys.pose
    assert phys.collisions == 1 and phys.in_contact
    assert abs(shapely.distance(shapely.Point(x, y), ahead) - robot.radius) < 0.005
    phys.rebuild(cw)  # freed again: the contact ends and the robot drives on through
    for _ in range(120):
        phys.step(0.1, 0.1)
    x, y, _ = phys.pose  # 2 s at 0.1 m/s from the wall face: its centre is in the cell
    assert not phys.in_contact and ahead.contains(shapely.Point(x, y))
    assert phys.collisions == 1


def test_a_door_that_shuts_within_a_trial_is_a_wall_even_with_the_key():
    world = parse_world('map = """\n#######\n#SK.DG#\n#######\n"""')
    s = world.table("continuous").cell_size
    (door_cell,) = world.doors
    shut = apply_change(world, Change("door", tuple(world.doors), "shut"))
    phys = Physics(
        build(world, s), world.table("robot"), (*build(world, s).frame.centre(1, 3), 0.0)
    )
    phys.open_door()  # the key taken: the door's segments are out of the space
    phys.rebuild(build(shut, s))
    for _ in range(600):
        phys.step(0.1, 0.1)
    x, y, _ = phys.pose
    door = box(world, *door_cell)
    assert phys.collisions == 1 and x < door.bounds[0]
    assert abs(shapely.distance(shapely.Point(x, y), door) - world.table("robot").radius) < 0.005


def make_loop(world, field):
    from apf_robot.robot.loop import _Loop

    return _Loop(
        world, field, max_steps=200, seed=0, simulation=0,
        params=world.table("continuous"), robot=world.table("robot"),
        controller=world.table("controller"), recovery=world.table("recovery"),
        noise=world.table("noise"), estimator=world.table("estimator"), lidar=world.lidar,
        noise_seed=0, model=maze_model(world), record_poses=False, observer=None,
    )  # fmt: skip


def test_the_lidar_sees_the_change_and_the_world_is_restored_after_the_trial():
    from apf_robot.robot.changing import change_now, restore

    text = 'map = """\n#######\n#S...G#\n#######\n"""\n[lidar]\n'
    world = parse_world(text + "[[events]]\nat_time_s = 1.0\nblock = [[1, 3]]\n")
    loop = make_loop(world, untouched(world))
    s = world.table("continuous").cell_size
    x, y = (1.5 * s, 1.5 * s)  # the start cell's centre, looking east (beam 0)
    phys = Physics(loop.cworld, world.table("robot"), (x, y, 0.0))

    def east() -> float:
        return float(loop.lidar.caster.scan(x, y, 0.0, 8, 10.0, False)[0])

    assert math.isclose(east(), 6 * s - x, abs_tol=1e-9)  # the frame wall at column 6
    change_now(loop, phys, world.events[0])
    assert math.isclose(east(), 3 * s - x, abs_tol=1e-9)  # the new wall of cell [1, 3]
    assert loop.world.cells[1, 3] == "#" and loop.model.optimal_steps is None
    restore(loop)
    assert math.isclose(east(), 6 * s - x, abs_tol=1e-9)
    assert loop.world.cells[1, 3] == "." and loop.model.optimal_steps == 4
    # a whole trial ends in the world it began in (two_routes, blocked at 3 s)
    world = routes(3.0)
    loop = make_loop(world, untouched(world))
    assert loop.trial().time_events[0][0] == 1
    assert loop.world.cells[1, 4] == "." and loop.base is None
    assert not shapely.contains_xy(loop.cworld.walls, *loop.frame.centre(1, 4))


def test_an_estimate_in_a_cell_blocked_within_the_trial_is_put_back():
    """The trial's relocaliser checks estimates against the walls of now: after the block of
    cell [1, 3] at 1 s, an estimate at that cell's centre is off the free space and is put
    back into the reported cell, [1, 2] (its square by hand)."""
    from types import SimpleNamespace

    from apf_robot.robot.discretize import Relocaliser

    text = 'map = """\n#######\n#S...G#\n#######\n"""\n'
    world = parse_world(text + "[[events]]\nat_time_s = 1.0\nblock = [[1, 3]]\n")
    loop = make_loop(world, untouched(world))
    s = world.table("continuous").cell_size
    x, y = 1.5 * s, 1.5 * s  # the robot's true position: the start cell, clear of [1, 3]
    phys = Physics(loop.cworld, world.table("robot"), (x, y, 0.0))
    reloc = Relocaliser(loop.free, world.table("continuous").hysteresis)
    body = SimpleNamespace(phys=phys, filter=None, seen=(3.5 * s, 1.5 * s, 0.0))
    body.relocate = lambda bx, by: setattr(body, "seen", (bx, by, 0.0))
    assert reloc.check(body, (1, 2), False) is None  # before the event: free space
    tr = SimpleNamespace(pending=list(world.events), t=1.0, x=x, y=y, waited={}, applied=[],
                         body=body, reloc=reloc)  # fmt: skip
    loop._change_now(tr)
    assert tr.applied and loop.world.cells[1, 3] == "#"
    fix = reloc.check(body, (1, 2), False)
    assert fix is not None and fix[2]  # put back, a localisation failure
    assert 2 * s <= fix[0] <= 3 * s and s <= fix[1] <= 2 * s  # inside cell [1, 2]
