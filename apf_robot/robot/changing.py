"""Robot runs in a world that changes between trials (issue 26, docs/changing-worlds.md): an
``at_trial`` event rebuilds what the robot drives and plans in before the trial.

What the physics collides with is built anew each trial from the continuous world
(`apf_robot.robot.geometry.build`), so replacing that world puts the new walls in the
pymunk space of the next trial; the lidar casts against the same world (its caster is
rebuilt, its noise streams go on). The planner moves to the new world's model and its
learned field carries the water memory as the grid's does
([`carry_memory`][apf_robot.grid.changing.carry_memory]: the map is known, so the robot is
told at the event).

An ``at_time_s`` event is applied within every trial (`change_now`): the same move of the
planner and the lidar, and the trial's pymunk space rebuilt in place
(`apf_robot.robot.physics.Physics.rebuild`); a change that would make a wall of a cell the
disc overlaps waits until it is clear (`blocked_by_robot`), and the trial ends in the world
it began in (`restore`). On an unknown map the planner is not told: the robot senses the
change (`apf_robot.robot.sensed_change`). Not done here: the lidar localisation's
likelihood field (``[estimator] measurement = "lidar"``), and door events on an unknown map
with a lidar: a robot run refuses a world with events in those cases.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import shapely

from apf_robot.errors import WorldError
from apf_robot.grid.changing import carry_memory
from apf_robot.maze.events import DOOR, FREE, Change, Event, apply_change
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method.field import potential
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.method.potentials import Potentials
from apf_robot.robot.discretize import FreeSpace
from apf_robot.robot.frame import Frame
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import caster_of
from apf_robot.robot.particle import likelihood_field


def check_robot_events(world: World) -> None:
    """Refuse the events a robot run does not apply yet (the module docstring)."""
    if not world.events:
        return
    why = None
    unknown = world.table("knowledge").map == "unknown"
    if unknown and world.has_lidar and any(e.change.kind == DOOR for e in world.events):
        # the lidar sees a door shut without the key whatever the event made of it, so the
        # key plane of the field cannot be judged from scans (apf_robot.robot.sensed_change)
        why = 'door events with a [lidar] on an unknown map (map = "unknown") are not applied '
        why += "by robot runs: scans cannot tell a door the key opens from a shut one"
    elif unknown and world.table("estimator").measurement == "lidar":
        # it matches scans against the map: rebuilt at the event, it would tell the robot of
        # the change; kept, its walls would not be the ones the scans meet
        why = 'events on an unknown map with the lidar localisation (measurement = "lidar") '
        why += "are not applied: it matches scans against the map, which would tell the change"
    if why is not None:
        raise WorldError(f"{world.source}: {why}; run the world on the grid (run --mode grid)")


def change_world(loop: Any, events: list[Event]) -> None:
    """Apply ``events`` to a robot loop (`apf_robot.robot.loop._Loop`) between trials: its
    world, model, planner, continuous world (the next trial's physics), the lidar's caster,
    the free space, and its learned field (in place: the planner reads the same arrays)."""
    world = loop.world
    for e in events:
        world = robot_change(world, e.change)
    retarget(loop, world)


def rect_polygons(world: World, change: Change) -> shapely.Geometry:
    """An occupancy map's ``block``/``free`` rectangles (map frame) as one geometry in the
    internal frame the robot drives in (`apf_robot.maze.map_world.OccupancyMap.
    to_internal`: each corner moved, so a map with a yaw gives a turned rectangle)."""
    occ = world.occupancy
    assert occ is not None
    corners = [((x0, y0), (x1, y0), (x1, y1), (x0, y1)) for x0, y0, x1, y1 in change.rects]
    polys = [shapely.Polygon([occ.to_internal(x, y) for x, y in ring]) for ring in corners]
    return shapely.union_all(polys)


def robot_change(world: World, change: Change) -> World:
    """The world after ``change`` as a robot drives in it: `apf_robot.maze.events.
    apply_change` (the planning cells, as the grid applies it), and on an occupancy map the
    polygons the robot drives in too: a ``block`` rectangle is added to the map's obstacle
    geometry, a ``free`` one cut out of it, so that the physics, the lidar and the
    penetration (all built from it, `apf_robot.robot.geometry.build`) see the change."""
    out = apply_change(world, change)
    if world.occupancy is None or not change.rects:
        return out
    occ = world.occupancy
    rects = rect_polygons(world, change)
    walls = occ.walls.union(rects) if change.kind != FREE else occ.walls.difference(rects)
    return dataclasses.replace(out, occupancy=dataclasses.replace(occ, walls=walls))


def blocked_by_robot(
    change: Change, frame: Frame, x: float, y: float, radius: float, world: World | None = None
) -> bool:
    """Whether a disc of ``radius`` at ``(x, y)`` (m) overlaps a cell ``change`` makes a wall
    (a ``block``, or a door that shuts), or on an occupancy map ``world`` one of its
    rectangles: such a change waits until the disc is clear."""
    if change.kind == FREE or (change.kind == DOOR and change.door == "open"):
        return False
    if world is not None and world.occupancy is not None and change.rects:
        if shapely.distance(shapely.Point(x, y), rect_polygons(world, change)) < radius:
            return True
    for r, c in change.cells:
        x0, y0, x1, y1 = frame.bounds(r, c)
        dx = max(x0 - x, 0.0, x - x1)
        dy = max(y0 - y, 0.0, y - y1)
        if dx * dx + dy * dy < radius * radius:
            return True
    return False


def change_now(loop: Any, phys: Any, event: Event, pf: Any = None) -> None:
    """Apply an ``at_time_s`` event within a trial: the loop's world, model, planner and
    field as `change_world` does (the planner learns now), and the trial's pymunk space
    (`apf_robot.robot.physics.Physics.rebuild`), and the likelihood field of the trial's
    particle filter ``pf`` (the lidar localisation's, None without one). The world before the
    first such event of the trial is kept in ``loop.base`` for `restore`."""
    if loop.base is None:
        loop.base = loop.world
    retarget(loop, robot_change(loop.world, event.change))
    phys.rebuild(loop.cworld)
    if pf is not None:  # the trial's particle filter matches its next scan on the new map
        pf.field = loop.where.field


def restore(loop: Any) -> None:
    """After a trial in which ``at_time_s`` events were applied: the world is the one the
    trial began in again (the next trial starts as the file, and the ``at_trial`` events
    so far, draw it); the planner is told, its memory carried as at any change."""
    if loop.base is not None:
        retarget(loop, loop.base)
        loop.base = None


def retarget(loop: Any, world: World) -> None:
    """Move a robot loop to ``world``: model, planner, continuous world, lidar caster,
    free space, and the learned field with its memory carried (`carry_memory`). On an
    unknown map the planner is not told (`apf_robot.robot.sensed_change.untold`)."""
    if loop.belief is not None:
        from apf_robot.robot.sensed_change import untold

        untold(loop, world)
        _truth(loop, world)
        return
    f = world.table("field")
    model = maze_model(world)
    old = potential(loop.model, f.rho0, f.quadratic_radius)
    new = potential(model, f.rho0, f.quadratic_radius)
    pots = Potentials(loop.learned.mantissa[None], loop.learned.exponent[None])
    carried = carry_memory(pots, old, new)
    loop.learned.mantissa[:] = carried.mantissa[0]
    loop.learned.exponent[:] = carried.exponent[0]
    loop.world, loop.model = world, model
    loop.planner = WaterFlowPlanner.from_model(model, world.param("planner", "fill_speed"))
    _truth(loop, world)


def _truth(loop: Any, world: World) -> None:
    """What the robot drives in and senses, ``world``'s: the continuous world (the next
    trial's physics), the lidar's caster, the free space and the true free cells."""
    loop.cworld = build(world, loop.params.cell_size)
    if loop.lidar is not None:
        loop.lidar.caster = caster_of(loop.cworld)
    loop.free_truth = ~(world.walls | world.door_mask)
    loop.free = FreeSpace(loop.frame, world.walls, world.door_mask)
    if loop.where is not None:  # the lidar localisation matches scans against the new map
        field = likelihood_field(loop.cworld, loop.estimator, loop.where.range_max, world.source)
        loop.where = dataclasses.replace(loop.where, field=field)  # its stream goes on
    assert np.array_equal(loop.frame.cell_size, loop.cworld.frame.cell_size)
