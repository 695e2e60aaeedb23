"""Robot runs in a world that changes between trials (issue 26, docs/changing-worlds.md): an
``at_trial`` event rebuilds what the robot drives and plans in before the trial.

What the physics collides with is built anew each trial from the continuous world
(`apf_robot.robot.geometry.build`), so replacing that world puts the new walls in the
pymunk space of the next trial; the lidar casts against the same world (its caster is
rebuilt, its noise streams go on). The planner moves to the new world's model and its
learned field carries the water memory as the grid's does
([`carry_memory`][apf_robot.grid.changing.carry_memory]: the map is known, so the robot is
told at the event). Not done here: ``at_time_s`` events (within a trial), an unknown map, and
the lidar localisation's likelihood field (``[estimator] measurement = "lidar"``): a robot run
refuses a world with events in those cases.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from apf_robot.errors import WorldError
from apf_robot.grid.changing import carry_memory
from apf_robot.maze.events import AT_TIME, Event, apply_change
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method.field import potential
from apf_robot.method.planner import WaterFlowPlanner
from apf_robot.method.potentials import Potentials
from apf_robot.robot.discretize import FreeSpace
from apf_robot.robot.geometry import build
from apf_robot.robot.lidar import caster_of


def check_robot_events(world: World) -> None:
    """Refuse the events a robot run does not apply yet (the module docstring)."""
    if not world.events:
        return
    why = None
    if any(e.trigger.kind == AT_TIME for e in world.events):
        why = "at_time_s events (within a trial) are not applied by robot runs yet"
    elif world.table("knowledge").map == "unknown":
        why = 'events on a map the robot does not know ([knowledge] map = "unknown") are not '
        why += "applied by robot runs yet"
    elif world.table("estimator").measurement == "lidar":
        why = 'events with the lidar localisation ([estimator] measurement = "lidar") are '
        why += "not applied by robot runs yet"
    if why is not None:
        raise WorldError(f"{world.source}: {why}; run the world on the grid (run --mode grid)")


def change_world(loop: Any, events: list[Event]) -> None:
    """Apply ``events`` to a robot loop (`apf_robot.robot.loop._Loop`) between trials: its
    world, model, planner, continuous world (the next trial's physics), the lidar's caster,
    the free space, and its learned field (in place: the planner reads the same arrays)."""
    world = loop.world
    for e in events:
        world = apply_change(world, e.change)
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
    loop.cworld = build(world, loop.params.cell_size)
    if loop.lidar is not None:
        loop.lidar.caster = caster_of(loop.cworld)
    loop.free_truth = ~(world.walls | world.door_mask)
    loop.free = FreeSpace(loop.frame, world.walls, world.door_mask)
    assert np.array_equal(loop.frame.cell_size, loop.cworld.frame.cell_size)
