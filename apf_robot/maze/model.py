"""A maze world as the paper's RL model (section 3.2.1).

- states are ``(row, col)`` cells, or ``(row, col, has_key)`` in a world with a key,
  numbered by [`maze_space`][apf_robot.maze.model.maze_space] (see
  [`StateSpace`][apf_robot.method.space.StateSpace]);
- actions in the paper's order: down, up, right, left (row +1, row -1, col +1, col -1);
- moving into a wall, off the map, or into a door without the key leaves the agent where it
  is (the action is *blocked*) and earns the obstacle reward;
- entering the key cell sets ``has_key``; the goal counts only with the key;
- rewards per state: the goal reward on goal states, the obstacle reward on wall states
  (and on door states without the key), 0 elsewhere;
- lava cells (``World.lava``, from MiniGrid; the world's ``cells`` keep them as walls, which
  is what a picture or the robot sees) are *failure* states on every plane: not blocked, a
  repulsive source with the obstacle reward, and a trial that enters one ends ``failed``
  (`failure`).
"""

from __future__ import annotations

import numpy as np

from apf_robot.errors import ArgumentError
from apf_robot.maze.world import World
from apf_robot.method.model import TabularModel
from apf_robot.method.space import StateSpace

ACTIONS = ("down", "up", "right", "left")
ACTION_DELTAS = np.array([(1, 0), (-1, 0), (0, 1), (0, -1)], dtype=np.int64)


def maze_space(world: World) -> StateSpace:
    """The state numbering of a world: its cells, times ``has_key`` when it has a key."""
    rows, cols = world.shape
    return StateSpace(rows, cols, 2 if world.has_key else 1, "has_key")


def maze_model(world: World) -> TabularModel:
    """The paper's RL model of a maze world (see the module docstring).

    Built one action at a time over ``(planes, rows, cols)`` arrays, in int32 when the
    states fit: a move's target is its own state plus the move's index step, and it is
    blocked by its own cell, the target cell or the map's edge, each read off a shifted
    slice of the obstacle array (no gather of targets); only the cell next to the key
    (whose move changes plane) is set apart, so a large world needs no per-state Python and
    only a few bytes per state beyond the model itself (docs/speed.md).

    Args:
        world: a validated world.

    Returns:
        The [`TabularModel`][apf_robot.method.model.TabularModel] on the world's
        [`StateSpace`][apf_robot.method.space.StateSpace] (two planes, key carried or not,
        when the world has a key).

    Raises:
        ArgumentError: ``world`` is not a [`World`][apf_robot.maze.world.World]
            ([`load_world`][apf_robot.maze.world.load_world] reads one).
    """
    if not isinstance(world, World):
        raise ArgumentError(
            f"world: must be a World (load_world('key_door') reads one), got {type(world).__name__}"
        )
    space = maze_space(world)
    planes, rows, cols = space.shape
    n = space.n
    itype = np.int32 if n < 2**31 else np.int64

    lava = world.lava_mask
    obstacle3 = np.empty(space.shape, dtype=bool)
    obstacle3[:] = world.walls & ~lava
    obstacle3[0] |= world.door_mask  # doors block only the keyless plane
    obstacle = obstacle3.reshape(-1)
    failure = np.repeat(lava[None], planes, axis=0).reshape(-1)
    own = np.arange(n, dtype=itype).reshape(space.shape)

    next_state = np.empty((n, len(ACTIONS)), dtype=itype)
    blocked = np.empty((n, len(ACTIONS)), dtype=bool)
    next4 = next_state.reshape(*space.shape, len(ACTIONS))
    blocked4 = blocked.reshape(*space.shape, len(ACTIONS))
    block = np.empty(space.shape, dtype=bool)  # buffers, reused by every action
    step = np.empty(space.shape, dtype=itype)
    for a, (dr, dc) in enumerate(ACTION_DELTAS.tolist()):
        # moves that stay on the map: from src cells to dst cells; the others are blocked
        src = (slice(max(-dr, 0), rows - max(dr, 0)), slice(max(-dc, 0), cols - max(dc, 0)))
        dst = (slice(max(dr, 0), rows + min(dr, 0)), slice(max(dc, 0), cols + min(dc, 0)))
        block.fill(True)
        np.logical_or(obstacle3[:, src[0], src[1]], obstacle3[:, dst[0], dst[1]],
                      out=block[:, src[0], src[1]])  # fmt: skip
        # the move into the key cell also changes plane: to the key plane's key cell
        into_key = False
        if world.key is not None:
            kr, kc = world.key
            fr, fc = kr - dr, kc - dc
            into_key = 0 <= fr < rows and 0 <= fc < cols
            if into_key:
                block[:, fr, fc] = obstacle3[:, fr, fc] | obstacle3[planes - 1, kr, kc]
        if world.occupancy is not None:  # moves that lose the inflated clearance
            block |= _cut(world, a, planes)
        np.logical_not(block, out=blocked4[..., a])
        np.multiply(blocked4[..., a], itype(space.step(dr, dc)), out=step)  # index steps
        if into_key:
            for p in range(planes):
                if not block[p, fr, fc]:
                    step[p, fr, fc] = space.index(kr, kc, planes - 1) - space.index(fr, fc, p)
        np.add(own, step, out=next4[..., a])
        blocked4[..., a] = block

    goal_plane = planes - 1
    terminal = np.zeros(n, dtype=bool)
    terminal[space.index(*world.goal, goal_plane)] = True
    reward = np.where(obstacle | failure, world.param("rewards", "obstacle"), 0.0)
    reward[terminal] = world.param("rewards", "goal")

    start = space.index(*world.start)
    return TabularModel.on_space(
        space, next_state, blocked, reward, obstacle, terminal, start, ACTIONS, world.name, failure
    )


def _cut(world: World, action: int, planes: int) -> np.ndarray:
    """``(planes, rows, cols)`` bool: action ``action`` from each cell crosses a cut of the
    occupancy lattice (the door shut on plane 0, open on the key plane)."""
    rows, cols = world.shape
    occ = world.occupancy
    assert occ is not None
    out = np.zeros((planes, rows, cols), dtype=bool)
    for p in range(planes):
        right, down = occ.cuts_open if p == planes - 1 and world.has_key else occ.cuts_closed
        dr, dc = ACTION_DELTAS[action]
        if dc == 1:
            out[p, :, :-1] = right
        elif dc == -1:
            out[p, :, 1:] = right
        elif dr == 1:
            out[p, :-1, :] = down
        else:
            out[p, 1:, :] = down
    return out


def figures(world: World, model: TabularModel | None = None) -> dict:
    """What ``apf-robot info`` reports about a world; positions are 0-based ``[row, col]``."""
    model = model or maze_model(world)
    rep = model.repulsive_sources
    out = {
        "world": world.name,
        "world_file": world.source,
        "description": world.description,
        "rows": world.shape[0],
        "cols": world.shape[1],
        "states": model.n_states,
        "has_key": world.has_key,
        "start": list(world.start),
        "goal": list(world.goal),
        "key": list(world.key) if world.key else None,
        "doors": [list(d) for d in world.doors],
        "attractive_sources": int(model.attractive_sources.size),
        "repulsive_sources": int(rep.size),
        "optimal_steps": model.optimal_steps,
        "parameters": world.params,
    }
    if world.occupancy is not None:
        import shapely  # only for a map's walls: the root import stays light

        occ = world.occupancy
        h, w = occ.obstacle.shape
        out["occupancy"] = {
            "image": occ.image,
            "pixels": [w, h],
            "resolution_m": occ.resolution,
            "origin": list(occ.origin),
            "mode": occ.mode,
            "obstacle_pixels": int(occ.obstacle.sum()),
            "cell_m": occ.cell,
            "inflation_m": occ.inflation,
            "clearance_m": occ.clearance,
            "cut_moves": int(occ.cuts_closed[0].sum() + occ.cuts_closed[1].sum()),
            "wall_vertices": int(shapely.get_num_coordinates(occ.walls)),
        }
    if world.has_key:
        _, _, keyed = model.grid_space.cell(rep)
        out["repulsive_sources_by_key"] = {
            "0": int((keyed == 0).sum()),
            "1": int((keyed == 1).sum()),
        }
    return out
