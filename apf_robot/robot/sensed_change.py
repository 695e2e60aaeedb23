"""A robot on a map it does not know, in a world that changes (issue 26,
docs/changing-worlds.md): the change is made in what the robot drives in and senses, and the
robot learns of it only by sensing it.

At an event (``at_trial`` between trials, ``at_time_s`` within one, and the undoing of the
latter at the trial's end) the physics, the lidar's geometry and the truth the robot senses
become the new world's (`apf_robot.robot.changing`), and, as the grid's unknown map does
(`apf_robot.grid.changing`), every changed cell becomes *unknown again* in the robot's
belief, so that it must be sensed again (`untold`). The robot is not told what the cell
became: its believed field is left as it was (a wall it knew stays ``+inf``, a cell it
believed free stays finite, the water memory untouched) until it senses the cell:

- **without a lidar** it senses from each reported cell as the grid does
  (`apf_robot.grid.belief.Belief.sense`): a newly blocked cell is discovered like any wall,
  a freed cell believed to be a wall is re-sensed as free
  (`apf_robot.grid.belief.remove_source`), a door that shut or opened likewise;
- **with a lidar** its occupancy map (`apf_robot.robot.mapping`) forgets the changed cells
  too: their log-odds go back to 0 (p = 0.5, the prior) and their obstacle flag down. A
  blocked cell then becomes an obstacle as any cell does (its occupied probability above
  ``occupied_thresh``, one hit with octomap's numbers) and enters the field
  (`apf_robot.grid.belief.Belief.add_obstacles`); a freed cell is **sensed free** once its
  log-odds fall below ``-|logit(occupied_thresh)|`` (p < 0.35 with the defaults: the
  threshold mirrored, two misses with octomap's numbers), and a cell believed a wall is
  then freed in the field (`remove_source`, `sensed_free`); it stays unknown, as every free
  cell of the lidar's map does, so a later hit can still make it an obstacle. Door events
  are refused with a lidar: the lidar sees a door shut without the key whatever the event
  made of it, and the field's key plane cannot be judged from the scans.

A world without events never calls this module (`untold` is reached only from an event),
so its runs are unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from apf_robot.grid.belief import believed_model, opaque_cells
from apf_robot.maze.events import changed_cells
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import World
from apf_robot.method.planner import WaterFlowPlanner


def untold(loop: Any, world: World) -> None:
    """Move an unknown-map robot loop (`apf_robot.robot.loop._Loop`, with a ``belief``) to
    ``world`` without telling its planner (the module docstring): the true world and its
    model, the belief's truth, and every changed cell unknown again (in the belief, the
    occupancy map and the known cells the planner's moves were built from). The physics
    and the lidar's caster are the caller's (`apf_robot.robot.changing.retarget`)."""
    changed = changed_cells(loop.world, world)
    truth = maze_model(world)
    loop.world, loop.model = world, truth
    belief = dataclasses.replace(
        loop.belief,
        world=world,
        truth=truth,
        opaque=opaque_cells(world),
        sources=truth.reward < 0,
    )
    belief.known[changed] = False
    loop.belief = belief
    if loop.omap is not None:
        loop.omap.logodds[changed] = 0.0
        loop.omap.obstacle[changed] = False
        if loop.resense is None:
            loop.resense = np.zeros(world.shape, dtype=bool)
        loop.resense |= changed
    # the planner's moves come from the believed world it was built on; a changed cell it
    # knew (a wall, a door) is believed free now, so its moves are rebuilt (never otherwise)
    if (loop.planning_known & changed).any():
        loop.planning_known &= ~changed
        model = believed_model(world, loop.planning_known)
        loop.planner = WaterFlowPlanner.from_model(model, world.param("planner", "fill_speed"))


def sensed_free(loop: Any) -> int:
    """After a scan went into the occupancy map: for the changed cells still to be sensed
    again (``loop.resense``) that the map now finds free (log-odds below the mirrored
    threshold), every state believed a wall is freed in the field
    (`apf_robot.grid.belief.remove_source`), and they leave the set; those that became
    obstacles (and so known, `apf_robot.robot.loop._Loop._discover_scan`) leave it too.

    A cell sensed free stays *unknown*, as every free cell of the lidar's map does: a later
    hit can still make it an obstacle (on a map world a planning cell that is a wall by the
    clearance has free space in it, which beams cross before any ends within the clearance
    of its centre; made known here, such a cell was never found and the robot pressed on
    the new wall until its recovery budget ran out).

    Returns:
        How many cells were sensed free.
    """
    omap, belief, pending = loop.omap, loop.belief, loop.resense
    pending &= ~belief.known
    free = pending & (omap.logodds < -abs(omap.threshold))
    if not free.any():
        return 0
    pending &= ~free
    cells = np.flatnonzero(free).astype(np.int64)
    nothing = np.zeros(belief.sources.shape, dtype=bool)  # the scan says free: no source
    belief._reveal_with(nothing, cells, len(cells))
    return len(cells)
