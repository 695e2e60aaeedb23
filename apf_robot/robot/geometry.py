"""The continuous world built from a map (shapely): walls, door, key, goal and start.

Walls are the union of their cells (``shapely.union_all``), simplified so that collinear
vertices go; door cells form a separate geometry so the door can open; the key, goal and
start cells are regions. A one-cell frame of walls surrounds the map, because cells outside
the map count as walls. Coordinates follow `apf_robot.frame`.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import shapely

from apf_robot.maze.world import World
from apf_robot.robot.frame import Frame

Segment = tuple[tuple[float, float], tuple[float, float]]


@dataclass(frozen=True, eq=False)
class ContinuousWorld:
    """Shapely geometry of a world, in metres."""

    frame: Frame
    walls: shapely.Geometry  # the wall cells, merged
    outside: shapely.Geometry  # the frame of walls around the map
    door: shapely.Geometry  # the door cells, merged (empty without doors)
    start: shapely.Geometry
    goal: shapely.Geometry
    key: shapely.Geometry | None
    size: tuple[float, float]  # (width, height) of the map

    def wall_segments(self) -> list[Segment]:
        """Every edge of the walls' and the frame's rings, in a fixed order."""
        return _segments(shapely.union_all([self.walls, self.outside]))

    def door_segments(self) -> list[Segment]:
        return _segments(self.door)

    @cached_property
    def _solid(self) -> tuple[shapely.Geometry, shapely.Geometry]:
        """What the disc collides with, prepared for point queries: ``(door shut, door
        open)``; the walls and the frame, with the door's cells while it is shut."""
        shut = shapely.union_all([self.walls, self.outside, self.door])
        open_ = shapely.union_all([self.walls, self.outside])
        for g in (shut, open_):
            shapely.prepare(g)
        return shut, open_

    def penetration(self, x: float, y: float, radius: float, door_open: bool = False) -> float:
        """How deep a disc of ``radius`` centred at ``(x, y)`` overlaps what it collides
        with (m): ``radius`` less its centre's distance to the walls, the frame and a shut
        door, or ``radius`` plus the centre's distance to their boundary when the centre
        lies inside them; 0 when the disc is clear. Measured on this world's own polygons
        (a map's obstacle polygons, not the planning cells)."""
        solid = self._solid[1 if door_open else 0]
        point = shapely.Point(x, y)
        if solid.contains(point):  # tunnelled: the centre is inside
            return radius + float(solid.boundary.distance(point))
        return max(0.0, radius - float(solid.distance(point)))


def _cells(frame: Frame, mask: np.ndarray) -> shapely.Geometry:
    rows, cols = np.nonzero(mask)
    s = frame.cell_size
    boxes = shapely.box(cols * s, rows * s, (cols + 1) * s, (rows + 1) * s)
    return shapely.union_all(boxes).simplify(0) if len(boxes) else shapely.Polygon()


def _segments(geom: shapely.Geometry) -> list[Segment]:
    out: list[Segment] = []
    polys = getattr(geom, "geoms", [geom])
    for poly in polys:
        if poly.is_empty:
            continue
        poly = shapely.orient_polygons(poly)  # a fixed orientation, so a fixed order
        for ring in (poly.exterior, *poly.interiors):
            pts = np.asarray(ring.coords)
            out += [
                ((float(a[0]), float(a[1])), (float(b[0]), float(b[1])))
                for a, b in zip(pts[:-1], pts[1:], strict=True)
            ]
    return out


def build(world: World, cell_size: float) -> ContinuousWorld:
    """The continuous world of ``world`` with square cells of ``cell_size`` metres.

    A world made from an occupancy map drives in the map's own obstacle polygons (see
    `apf_robot.maze.map_world`), framed by the image's edges, with its door rectangle.
    """
    frame = Frame(cell_size)
    if world.occupancy is not None:
        return _from_map(world, frame)
    w, h = world.size_m(cell_size)
    outside = shapely.box(-cell_size, -cell_size, w + cell_size, h + cell_size).difference(
        shapely.box(0, 0, w, h)
    )

    def region(cell):
        return shapely.box(*frame.bounds(*cell)) if cell is not None else None

    return ContinuousWorld(
        frame,
        _cells(frame, world.walls),
        outside,
        _cells(frame, world.door_mask),
        region(world.start),
        region(world.goal),
        region(world.key),
        (w, h),
    )


def _from_map(world: World, frame: Frame) -> ContinuousWorld:
    occ = world.occupancy
    assert occ is not None
    w, h = world.size_m(frame.cell_size)
    pad = max(frame.cell_size, 1.0)
    outside = shapely.box(-pad, -pad, w + pad, h + pad).difference(shapely.box(0, 0, w, h))

    def region(cell):
        return shapely.box(*frame.bounds(*cell)) if cell is not None else None

    door = occ.door if occ.door is not None else shapely.Polygon()
    return ContinuousWorld(
        frame,
        occ.walls,
        outside,
        door,
        region(world.start),
        region(world.goal),
        region(world.key),
        (w, h),
    )
