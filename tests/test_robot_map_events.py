"""``block`` / ``free`` events on an occupancy map, on the robot (issue 26 item 2,
docs/changing-worlds.md): the rectangle (metres, map frame) becomes a wall, or stops being
one, in the physics, the lidar's geometry, the penetration geometry and the planning cells."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.robot.changing import change_world, restore
from apf_robot.robot.physics import Physics
from apf_robot.runs import run_grid, run_robot
from tests.test_robot_time_events import make_loop

pytest.importorskip("PIL")
pytest.importorskip("yaml")

H, W, RES = 60, 100, 0.05  # a 3 m x 5 m room of 0.05 m pixels, walls one pixel thick
RECT = [2.2, 0.7, 2.8, 2.3]  # x0, y0, x1, y1 (map frame, y up): across the room's middle


def room_world(tmp_path, events: str, lidar: bool = False, origin=(0.0, 0.0)):
    a = np.full((H, W), 254, np.uint8)
    a[[0, -1], :] = 0
    a[:, [0, -1]] = 0
    (tmp_path / "r.pgm").write_bytes(f"P5\n{W} {H}\n255\n".encode() + a.tobytes())
    (tmp_path / "r.yaml").write_text(
        f"image: r.pgm\nresolution: 0.05\norigin: [{origin[0]}, {origin[1]}, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    ox, oy = origin
    text = f'[occupancy]\nyaml = "r.yaml"\nstart = [{0.75 + ox}, {1.5 + oy}]\n'
    text += f"goal = [{4.25 + ox}, {1.5 + oy}]\n"
    path = tmp_path / "r.toml"
    path.write_text(text + ("[lidar]\n" if lidar else "") + events)
    return load_world(path)


def internal(x: float, y: float) -> tuple[float, float]:
    """Map frame to the robot's internal frame, written here for origin (0, 0, 0): x
    along the columns, y down the rows from the image's top edge (3 m)."""
    return x, H * RES - y


def rect_internal() -> shapely.Geometry:
    x0, y0, x1, y1 = RECT
    (a, b), (c, d) = internal(x0, y0), internal(x1, y1)
    return shapely.box(min(a, c), min(b, d), max(a, c), max(b, d))


def test_a_block_rectangle_is_a_wall_for_the_lidar_the_penetration_and_the_cells(tmp_path):
    world = room_world(tmp_path, f"[[events]]\nat_trial = 2\nblock = [{RECT}]\n", lidar=True)
    loop = make_loop(world, maze_model(world).reward * 0.0)
    x, y = internal(0.75, 1.5)  # the start, looking east (beam 0)

    def east() -> float:
        return float(loop.lidar.caster.scan(x, y, 0.0, 8, 10.0, False)[0])

    # shapely here: the ray east against the room's walls (the pixel column at 4.95 m), and
    # with the block against the rectangle too
    ray = shapely.LineString([(x, y), (x + 10.0, y)])
    room_walls = shapely.box(0, 0, W * RES, H * RES).difference(
        shapely.box(RES, RES, (W - 1) * RES, (H - 1) * RES)
    )

    def expected(solid: shapely.Geometry) -> float:
        return float(shapely.Point(x, y).distance(ray.intersection(solid)))

    assert math.isclose(expected(room_walls), 4.2, abs_tol=1e-9)
    assert math.isclose(east(), expected(room_walls), abs_tol=1e-9)
    r = world.table("robot").radius
    inside = internal(2.5, 1.5)  # the rectangle's centre: 0.3 m from its nearest side
    assert loop.cworld.penetration(*inside, r) == 0.0
    change_world(loop, list(world.events))
    assert math.isclose(expected(room_walls | rect_internal()), 1.45, abs_tol=1e-9)
    assert math.isclose(east(), 1.45, abs_tol=1e-9)
    assert math.isclose(loop.cworld.penetration(*inside, r), r + 0.3, abs_tol=1e-9)
    # the planning cells whose centres lie in the rectangle are walls, as the grid applies
    # it: with the lattice's 0.35 m cells, columns 6-7 (centres x 2.275, 2.625 m) and rows
    # 2-6 (map y 3 - (r + 0.5) 0.35: 2.125 ... 0.725 m)
    s = world.occupancy.cell
    assert s == 0.35
    want = {
        (r, c)
        for r in range(world.shape[0])
        for c in range(world.shape[1])
        if RECT[0] <= (c + 0.5) * s <= RECT[2] and RECT[1] <= H * RES - (r + 0.5) * s <= RECT[3]
    }
    assert want == {(r, c) for r in range(2, 7) for c in (6, 7)}
    walls = {tuple(int(v) for v in rc) for rc in np.argwhere(loop.world.walls)}
    was = {tuple(int(v) for v in rc) for rc in np.argwhere(world.walls)}
    assert walls - was == want
    restore_to = make_loop(world, maze_model(world).reward * 0.0)
    assert math.isclose(float(restore_to.lidar.caster.scan(x, y, 0.0, 8, 10.0, False)[0]), 4.2)


def test_the_pymunk_space_gains_the_rectangle_and_a_free_event_takes_it_out(tmp_path):
    world = room_world(tmp_path, f"[[events]]\nat_time_s = 0.5\nblock = [{RECT}]\n")
    loop = make_loop(world, maze_model(world).reward * 0.0)
    robot = world.table("robot")
    x, y = internal(0.75, 1.5)
    phys = Physics(loop.cworld, robot, (x, y, 0.0))
    from apf_robot.robot.changing import change_now

    change_now(loop, phys, world.events[0])
    for _ in range(60 * 20):  # 20 s east at 0.1 m/s: it presses on the rectangle's face
        phys.step(0.1, 0.1)
    px, py, _ = phys.pose
    assert phys.collisions == 1 and phys.in_contact
    assert abs(shapely.distance(shapely.Point(px, py), rect_internal()) - robot.radius) < 0.005
    restore(loop)  # the trial's end: the room as drawn again
    phys.rebuild(loop.cworld)
    for _ in range(60 * 5):
        phys.step(0.1, 0.1)
    assert not phys.in_contact and phys.pose[0] > px + 0.4
    # a free event on a rectangle drawn as a wall cuts it out of the map's polygons
    free = room_world(tmp_path, f"[[events]]\nat_trial = 2\nfree = [{RECT}]\n")
    loop = make_loop(free, maze_model(free).reward * 0.0)
    change_world(loop, list(free.events))
    assert loop.cworld.walls.equals(free.occupancy.walls.difference(rect_internal()))


def test_a_robot_run_with_a_block_rectangle_goes_round_it_as_the_grid_does(tmp_path):
    world = room_world(tmp_path, f"[[events]]\nat_trial = 2\nblock = [{RECT}]\n")
    run = run_robot(world, trials=3, seed=0, max_steps=200, record_poses=True)
    grid = run_grid(world, trials=3, seed=0, max_steps=200)
    assert [t.steps for t in run.run.trials] == grid.steps[0].tolist()
    assert all(t.outcome == "reached" for t in run.run.trials)
    # after the block, the disc never overlaps the rectangle (shapely here)
    r = world.table("robot").radius
    for t in run.run.trials[1:]:
        gap = min(
            shapely.distance(shapely.Point(px, py), rect_internal()) for _, px, py, _ in t.poses
        )
        assert gap > r and t.collisions == 0


def test_an_unknown_occupancy_map_finds_the_block_with_its_lidar(tmp_path):
    """Map unknown, lidar: the block is found by the scans, as a wall drawn in the image
    would be. A changed cell sensed free was made known at first: a planning cell walled by
    the clearance has free space that beams cross, so the block's west column was judged
    free, never found, and the robot pressed on the rectangle in trials 2-4 (96 contacts
    each, recovery budget spent): red."""
    unknown = "[knowledge]\nmap = 'unknown'\n"
    world = room_world(tmp_path, unknown + f"[[events]]\nat_trial = 2\nblock = [{RECT}]\n", True)
    run = run_robot(world, trials=3, seed=0, max_steps=300)
    assert all(t.outcome == "reached" for t in run.run.trials)
    assert sum(t.collisions for t in run.run.trials) == 0
    # the rectangle's west face lies 0.075 m from the centres of column 6 (x 2.275 m), rows
    # 2-6, within the clearance: those cells are the occupancy map's obstacles
    assert run.run.obstacles[2:7, 6].all()


def test_a_rectangle_off_the_maps_centre_line_with_an_origin_lands_where_shapely_puts_it(tmp_path):
    """The map frame by hand: origin (1.0, 0.5), no yaw, so the internal frame is
    ``(x - 1.0, 3 - (y - 0.5))``; a rectangle not symmetric about the room's middle row (the
    one above is, so a frame that skipped the map's y flip and origin passed it)."""
    world = room_world(tmp_path, "[[events]]\nat_trial = 2\nblock = [[3.2, 1.0, 3.8, 2.0]]\n",
                       origin=(1.0, 0.5))  # fmt: skip
    loop = make_loop(world, maze_model(world).reward * 0.0)
    change_world(loop, list(world.events))
    box = shapely.box(3.2 - 1.0, 3 - (2.0 - 0.5), 3.8 - 1.0, 3 - (1.0 - 0.5))
    assert loop.cworld.walls.equals(world.occupancy.walls.union(box))


def test_a_disc_overlapping_a_rectangle_beyond_its_cells_holds_the_change_back(tmp_path):
    """A block rectangle reaching past its planning cells (x to 2.9 m; the cells' centres in
    it end at column 7, x 2.8 m): a disc half its radius east of the rectangle overlaps it
    (shapely here) though not its cells, and the change waits; one radius and a half off,
    it does not."""
    from apf_robot.robot.changing import blocked_by_robot

    world = room_world(tmp_path, "[[events]]\nat_time_s = 0.5\nblock = [[2.2, 0.7, 2.9, 2.3]]\n")
    loop = make_loop(world, maze_model(world).reward * 0.0)
    change, r = world.events[0].change, world.table("robot").radius
    rect = shapely.box(2.2, H * RES - 2.3, 2.9, H * RES - 0.7)
    near, far = (2.9 + 0.5 * r, 1.5), (2.9 + 1.5 * r, 1.5)
    assert (
        shapely.distance(shapely.Point(near), rect) < r < shapely.distance(shapely.Point(far), rect)
    )
    assert not blocked_by_robot(change, loop.frame, *near, r)  # its cells alone: clear
    assert blocked_by_robot(change, loop.frame, *near, r, world)
    assert not blocked_by_robot(change, loop.frame, *far, r, world)
