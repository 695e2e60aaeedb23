"""Occupancy maps as worlds: a ROS ``map_server`` map (YAML + PGM/PNG) or a bare image.

A world file with an ``[occupancy]`` table instead of ``map``::

    [occupancy]
    yaml = "office.yaml"           # a ROS map_server file, relative to this TOML's folder
    # or: image = "cave.png", resolution = 0.1, origin = [0.0, 0.0, 0.0]
    start = [1.0, 2.0]             # metres, in the map frame
    goal = [8.5, 3.0]
    key = [4.0, 4.0]               # optional
    door = [6.0, 2.0, 6.3, 4.0]    # optional: x0, y0, x1, y1 of the rectangle the key opens
    cell = 0.4                     # optional: the planning cell (m); default from the robot
    inflation = 0.05               # optional: clearance beyond the robot's radius (m)

**Frames.** The map frame is ROS's: metres, y up, ``origin = [x, y, yaw]`` the pose of the
image's lower-left corner. Internally (`apf_robot.robot.frame`) x runs along image
columns and y down the image rows from its top-left corner; the planning lattice starts at
that corner, so lattice cell ``(row, col)`` covers pixels ``row*k .. row*k+k-1`` (``k`` pixels
per cell: ``cell`` must be a whole number of pixels).

The map is read by `apf_robot.maze.map_read` and inflated by
`apf_robot.maze.inflate`; this module checks the table and assembles the lattice.

**The continuous world** is the obstacle pixels themselves: each image row's runs of obstacle
pixels are boxes, merged with ``shapely.coverage_union_all`` (GEOS) and simplified with
``shapely.simplify(..., preserve_topology=True)`` within `SIMPLIFY_PIXELS` of a pixel.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.budget import memory_budget
from apf_robot.errors import BudgetError, MapError
from apf_robot.maze.inflate import inflate
from apf_robot.maze.map_read import (
    MAP_KEYS,
    checked_number,
    checked_point,
    image_size,
    map_settings,
    read_image,
    read_yaml,
)
from apf_robot.messages import cut, cut_path, size, suggest

TABLE_KEYS = ("yaml", *MAP_KEYS, "start", "goal", "key", "door", "cell", "inflation")
DEFAULT_INFLATION = 0.05  # m beyond the robot's radius
SIMPLIFY_PIXELS = 0.5  # the walls may move by at most half a pixel when simplified
BYTES_PER_BOX = 400  # peak bytes per obstacle box while polygonising
MAX_LATTICE_CELLS = 20_000_000
# inflation steps (offsets x lattice cells, `inflation_cost`): the office map takes 4e6; 0.8 to
# 1.7e9 a second were measured (2 cores, load 2), so the limit is a few seconds
MAX_INFLATE_WORK = 5 * 10**9
PASS_STEPS = 2000  # the fixed cost of one strided pass, in steps of one cell


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy map read as map_server reads it, and its planning lattice.

    Attributes:
        image: the path of the image file.
        pixels: ``(H, W)`` uint8, the picture as shown (a mean of the channels).
        obstacle: ``(H, W)`` bool, True on every pixel that is not free.
        resolution: metres per pixel.
        origin: ``(x, y, yaw)`` of the image's lower-left corner in the map frame (m, rad).
        cell: the planning cell, metres (``k * resolution``).
        k: pixels per planning cell.
        clearance: ``R``, the robot's radius plus the inflation margin (m).
        cuts_closed: ``(cut_right, cut_down)`` bool lattices: moves that lose the clearance
            with the door shut (``cut_right[r, c]``: between ``(r, c)`` and ``(r, c + 1)``).
        cuts_open: the same with the door open.
        walls: shapely geometry of the obstacle pixels, internal frame (m).
        door: the door rectangle, internal frame, or None.
        mode, negate, occupied_thresh, free_thresh: as read.
        files: the files the map was read from (the YAML, if any, and the image): inputs a
            command must never overwrite, and part of a sweep task's identity.
        digest: SHA-256 of those files' bytes, so that an edited map is a different world.
    """

    image: str
    pixels: np.ndarray
    obstacle: np.ndarray
    resolution: float
    origin: tuple[float, float, float]
    cell: float
    k: int
    clearance: float
    inflation: float
    cuts_closed: tuple[np.ndarray, np.ndarray]
    cuts_open: tuple[np.ndarray, np.ndarray]
    walls: Any
    door: Any
    mode: str
    negate: bool
    occupied_thresh: float
    free_thresh: float
    files: tuple[str, ...] = ()
    digest: str = ""

    @property
    def size(self) -> tuple[float, float]:
        """``(width, height)`` of the image, metres."""
        h, w = self.obstacle.shape
        return (w * self.resolution, h * self.resolution)

    def to_internal(self, x: float, y: float) -> tuple[float, float]:
        """A map-frame point (m) in the internal frame (x along columns, y down the rows)."""
        ox, oy, yaw = self.origin
        dx, dy = x - ox, y - oy
        c, s = math.cos(yaw), math.sin(yaw)
        u, v = c * dx + s * dy, -s * dx + c * dy
        return u, self.size[1] - v

    def to_map(self, x: float, y: float) -> tuple[float, float]:
        """An internal-frame point in the map frame (m)."""
        ox, oy, yaw = self.origin
        u, v = x, self.size[1] - y
        c, s = math.cos(yaw), math.sin(yaw)
        return ox + c * u - s * v, oy + s * u + c * v


# ----------------------------------------------------------------------- polygonising


def obstacle_boxes(obstacle: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each row's runs of obstacle pixels: ``(row, first_col, end_col)`` arrays."""
    h, w = obstacle.shape
    edge = np.zeros((h, w + 2), dtype=np.int8)
    edge[:, 1:-1] = obstacle
    d = np.diff(edge, axis=1)
    r0, c0 = np.nonzero(d == 1)
    r1, c1 = np.nonzero(d == -1)
    return r0, c0, c1  # nonzero walks rows in order, so starts and ends pair up


def polygons(obstacle: np.ndarray, resolution: float, source: str = "<map>"):
    """The obstacle pixels as merged shapely polygons in the internal frame (metres),
    simplified within ``SIMPLIFY_PIXELS * resolution``. Refused (BudgetError) if the boxes
    would pass the memory budget."""
    import shapely

    r, c0, c1 = obstacle_boxes(obstacle)
    need = r.size * BYTES_PER_BOX
    if need > memory_budget():
        raise BudgetError(
            f"{source}: the map has {r.size} runs of obstacle pixels, about {size(need)} as "
            f"polygons, more than the memory budget of {size(memory_budget())}; "
            "downsample the map or raise APF_ROBOT_MEMORY_GB"
        )
    if r.size == 0:
        return shapely.Polygon()
    s = resolution
    boxes = shapely.box(c0 * s, r * s, c1 * s, (r + 1) * s)
    merged = shapely.coverage_union_all(boxes)
    return shapely.simplify(merged, SIMPLIFY_PIXELS * s, preserve_topology=True)


def door_pixels(shape: tuple[int, int], rect: tuple[float, ...], resolution: float) -> np.ndarray:
    """Pixels whose square overlaps the door rectangle (internal frame, metres)."""
    h, w = shape
    x0, y0, x1, y1 = (v / resolution for v in rect)
    out = np.zeros(shape, dtype=bool)
    j0, j1 = max(int(math.floor(x0)), 0), min(int(math.ceil(x1)), w)
    i0, i1 = max(int(math.floor(y0)), 0), min(int(math.ceil(y1)), h)
    out[i0:i1, j0:j1] = True
    return out


# ------------------------------------------------------------------------- the world


@dataclass(frozen=True)
class Lattice:
    """What `load_occupancy` hands to
    [`apf_robot.maze.world.parse_world`][apf_robot.maze.world.parse_world]."""

    cells: np.ndarray  # (rows, cols) <U1 in the map legend
    start: tuple[int, int]
    goal: tuple[int, int]
    key: tuple[int, int] | None
    doors: tuple[tuple[int, int], ...]
    occupancy: OccupancyMap


def default_cell(resolution: float, radius: float, inflation: float, half_rule: float) -> int:
    """Pixels per planning cell by default: the fewest whole pixels whose cell is at least
    ``2 * (radius + inflation)`` wide (a corridor one cell wide fits the inflated robot) and
    more than twice ``half_rule`` (the robot's half-cell rule, see
    [`apf_robot.maze.world.parse_world`][apf_robot.maze.world.parse_world])."""
    need = max(2 * (radius + inflation), 2 * half_rule * (1 + 1e-9))
    k = max(1, math.ceil(need / resolution - 1e-9))
    while k * resolution <= 2 * half_rule:
        k += 1
    return k


def load_occupancy(
    table: Any,
    source: str,
    folder: Path,
    robot_radius: float,
    half_rule: float,
) -> Lattice:
    """Read an ``[occupancy]`` table (see the module docstring) into a planning lattice.

    Args:
        table: the world file's ``[occupancy]`` table, as tomllib read it.
        source: the world file's name, for messages.
        folder: the folder relative paths are resolved in.
        robot_radius: the robot's radius (m).
        half_rule: the least half-cell the robot's other settings need (m).

    Returns:
        The lattice: cells in the map legend, start, goal, key, doors and the map.

    Raises:
        MapError: any bad table, YAML or image (BudgetError for one too large), before any
            planning work.
    """
    where = f"{source}: [occupancy]"
    _check_keys(table, source, where)
    settings, ypath, ipath, iwhere = _map_files(table, source, where, folder)
    points, door = _points(table, where)
    inflation = DEFAULT_INFLATION
    if "inflation" in table:
        inflation = checked_number(where, "inflation", table["inflation"], 0, 100)
    res = settings["resolution"]
    k = _cell_pixels(table, where, res, robot_radius, inflation, half_rule)
    clearance = robot_radius + inflation
    rows, cols = _lattice_shape(ipath, iwhere, where, k, res, clearance)
    pixels, obstacle = read_image(ipath, iwhere, settings)
    om = _partial(ipath, pixels, obstacle, settings, k, clearance, inflation)
    door_rect = _door_rect(om, door)
    rp = clearance / res
    blocked_open, *cuts_open = inflate(obstacle, k, rp)
    if door_rect is not None:
        shut = _shut(obstacle, door_rect, res, k, rp, blocked_open, cuts_open)
        if shut is None:  # a key that opens nothing would be a silent no-op
            raise MapError(
                f"{where} 'door' {table['door']} shuts no free cell and cuts no move (is it "
                "off the map or inside a wall?); place it across a passage the key opens"
            )
        blocked_shut, cuts_shut = shut
    else:
        blocked_shut, cuts_shut = blocked_open, cuts_open
    cells = np.full((rows, cols), ".", dtype="<U1")
    cells[blocked_open] = "#"
    cells[blocked_shut & ~blocked_open] = "D"
    why = f"radius {robot_radius:g} m + inflation {inflation:g} m"
    start = _place(where, om, "start", points["start"], ~blocked_shut, why)
    key = _place(where, om, "key", points["key"], ~blocked_shut, why) if "key" in points else None
    free_goal = ~blocked_open if key is not None else ~blocked_shut
    goal = _place(where, om, "goal", points["goal"], free_goal, why)
    for name, at in (("start", start), ("key", key)):
        if at == goal:
            raise MapError(
                f"{where} the {name} and the goal lie in the same planning cell {at} (cells of "
                f"{om.cell:g} m); move them apart or lower 'cell'"
            )
    if key is not None and key == start:
        raise MapError(
            f"{where} the start and the key lie in the same planning cell {key}; move the key"
        )
    files = tuple(str(p) for p in (ypath, ipath) if p is not None)
    om = OccupancyMap(
        **{
            **om.__dict__,
            "cuts_closed": tuple(cuts_shut),
            "cuts_open": tuple(cuts_open),
            "walls": polygons(obstacle, res, iwhere),
            "door": _box(door_rect),
            "files": files,
            "digest": _digest(files),
        },
    )
    cells[start], cells[goal] = "S", "G"
    if key is not None:
        cells[key] = "K"
    doors = tuple((int(r), int(c)) for r, c in np.argwhere(cells == "D"))
    return Lattice(cells, start, goal, key, doors, om)


def _check_keys(table: Any, source: str, where: str) -> None:
    """The table is a table of known keys, with exactly one of ``yaml`` and ``image``."""
    if not isinstance(table, dict):
        raise MapError(f"{source}: 'occupancy' must be a table, written [occupancy]")
    for key in table:
        if key not in TABLE_KEYS:
            hint = suggest(key, TABLE_KEYS, f"valid keys are: {', '.join(TABLE_KEYS)}")
            raise MapError(f"{where} unknown key {cut(key)}; {hint}")
    if ("yaml" in table) == ("image" in table):
        raise MapError(
            f"{where} needs exactly one of 'yaml' (a ROS map_server file) or 'image' "
            "(with resolution and origin)"
        )


def _map_files(
    table: dict[str, Any], source: str, where: str, folder: Path
) -> tuple[dict[str, Any], Path | None, Path, str]:
    """``(settings, yaml path or None, image path, how messages name the image)``: the map
    settings from the YAML file the table names, or from the table's own keys."""
    if "yaml" not in table:
        settings = map_settings(where, table, True)
        return settings, None, folder / settings["image"], f"{source} [occupancy] image"
    if not isinstance(table["yaml"], str) or not table["yaml"]:
        raise MapError(f"{where} 'yaml' must be a file name, not {cut(table['yaml'])}")
    for key in MAP_KEYS:
        if key in table:
            raise MapError(f"{where} '{key}' belongs in the YAML file, not beside 'yaml'")
    ypath = folder / table["yaml"]
    ysource = cut_path(ypath)
    settings = map_settings(ysource, read_yaml(ypath, f"{source} [occupancy] yaml"), False)
    return settings, ypath, ypath.parent / settings["image"], f"{ysource} 'image'"


def _points(
    table: dict[str, Any], where: str
) -> tuple[dict[str, tuple[float, ...]], tuple[float, ...] | None]:
    """The start, goal and key points (map frame, m) and the door rectangle, checked."""
    for key in ("start", "goal"):
        if key not in table:
            raise MapError(f"{where} missing '{key}'; add {key} = [x, y] in metres (map frame)")
    points: dict[str, tuple[float, ...]] = {
        k: checked_point(where, k, table[k], 2) for k in ("start", "goal", "key") if k in table
    }
    door = checked_point(where, "door", table["door"], 4) if "door" in table else None
    if door is not None and "key" not in points:
        raise MapError(f"{where} a 'door' needs a 'key' that opens it; add key = [x, y]")
    if door is not None and not (door[0] < door[2] and door[1] < door[3]):
        raise MapError(f"{where} 'door' must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
    return points, door


def _cell_pixels(
    table: dict[str, Any],
    where: str,
    res: float,
    robot_radius: float,
    inflation: float,
    half_rule: float,
) -> int:
    """Pixels per planning cell: the table's ``cell`` (a whole number of pixels), else the
    default (`default_cell`)."""
    if "cell" not in table:
        return default_cell(res, robot_radius, inflation, half_rule)
    cell = checked_number(where, "cell", table["cell"], 0, 1000, open_lo=True)
    k = round(cell / res)
    if k < 1 or abs(k * res - cell) > 1e-6 * cell:
        lo, hi = max(1, math.floor(cell / res)), math.ceil(cell / res)
        raise MapError(
            f"{where} 'cell' ({cell:g} m) must be a whole number of pixels of "
            f"{res:g} m; use {lo * res:g} or {hi * res:g}"
        )
    return k


def _lattice_shape(
    ipath: Path, iwhere: str, where: str, k: int, res: float, clearance: float
) -> tuple[int, int]:
    """``(rows, cols)`` of the lattice, from the image's header alone: a lattice too large,
    too small to hold a start and a goal, a clearance no cell could keep, or an inflation
    too costly to compute (`inflation_cost`) is refused before the image is read."""
    w, h = image_size(ipath, iwhere)
    rows, cols = -(-h // k), -(-w // k)
    n_cells = math.prod((rows, cols))
    if n_cells > MAX_LATTICE_CELLS:
        raise BudgetError(
            f"{where} a {w}x{h} map in cells of {k * res:g} m is {n_cells} planning "
            f"cells, more than {MAX_LATTICE_CELLS}; raise 'cell'"
        )
    if 2 * clearance >= min(w, h) * res:  # the disc at a free cell lies inside the map
        raise MapError(
            f"{where} a clearance of {clearance:g} m (radius plus inflation) leaves no free "
            f"cell on a {w * res:g} x {h * res:g} m map; lower 'inflation'"
        )
    if n_cells < 2:
        raise MapError(
            f"{where} a cell of {k * res:g} m covers the whole {w * res:g} x {h * res:g} m map "
            "(one planning cell, no room for a start and a goal); lower 'cell'"
        )
    need, work = inflation_cost(h, w, k, clearance / res)
    if need > memory_budget():
        raise BudgetError(
            f"{where} inflating a {w}x{h} map in cells of {k} pixels needs about {size(need)}, "
            f"more than the {size(memory_budget())} budget; lower 'cell' or 'inflation'"
        )
    if work > MAX_INFLATE_WORK:
        raise MapError(
            f"{where} inflating a {w}x{h} map by {clearance / res:.0f} pixels in cells of {k} "
            f"pixels takes {work:.2g} steps, more than {MAX_INFLATE_WORK:.0e}; lower "
            "'inflation' or 'cell', or downsample the map"
        )
    return rows, cols


def inflation_cost(h: int, w: int, k: int, rp: float) -> tuple[int, int]:
    """``(bytes, steps)`` of `apf_robot.maze.inflate.inflate` on an ``h`` x ``w`` map in
    cells of ``k`` pixels with a clearance of ``rp`` pixels, from the shapes it allocates:
    the padded map (one byte a pixel), the offset grids (about 48 bytes a candidate) and
    one pass over the lattice per offset (``steps``: offsets times cells, plus a fixed
    cost of `PASS_STEPS` a pass)."""
    rows, cols = -(-h // k), -(-w // k)
    p = math.ceil(rp) + 2 * k + 2
    pad = (rows * k + 2 * p + k) * (cols * k + 2 * p + k)
    side = math.ceil(2 * rp) + k + 4
    candidates = side * (side + k)  # the cut's offsets span 1.5 cells, the disc's one
    passes = 3 * candidates
    return pad + 48 * candidates, passes * (math.prod((rows, cols)) + PASS_STEPS)


def _door_rect(om: OccupancyMap, door: tuple[float, ...] | None) -> tuple[float, ...] | None:
    """The door rectangle in the internal frame: the bounds of all four corners (with a
    rotated origin two diagonal ones do not bound the rectangle)."""
    if door is None:
        return None
    x0, y0, x1, y1 = door
    xs, ys = zip(*(om.to_internal(x, y) for x in (x0, x1) for y in (y0, y1)), strict=True)
    return (min(xs), min(ys), max(xs), max(ys))


def _shut(
    obstacle: np.ndarray,
    door_rect: tuple[float, ...],
    res: float,
    k: int,
    rp: float,
    blocked_open: np.ndarray,
    cuts_open: list[np.ndarray],
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """``(blocked, cuts)`` of the lattice with the door shut (``rp``: the clearance in
    pixels), or None if shutting it closes no cell and cuts no move."""
    shut = obstacle | door_pixels(obstacle.shape, door_rect, res)
    blocked_shut, *cuts_shut = inflate(shut, k, rp)
    del shut
    closes = (blocked_shut & ~blocked_open).any() or any(
        (s & ~o).any() for s, o in zip(cuts_shut, cuts_open, strict=True)
    )
    return (blocked_shut, cuts_shut) if closes else None


def _place(
    where: str,
    om: OccupancyMap,
    name: str,
    point: tuple[float, ...],
    free: np.ndarray,
    why_blocked: str,
) -> tuple[int, int]:
    """The lattice cell of ``point`` (map frame, m), which must be free; else a MapError
    naming the nearest free point."""
    rows, cols = free.shape
    x, y = point
    xi, yi = om.to_internal(x, y)
    cell = om.cell
    r, c = math.floor(yi / cell), math.floor(xi / cell)
    if 0 <= r < rows and 0 <= c < cols and free[r, c]:
        return (r, c)
    why = (
        "lies outside the map"
        if not (0 <= r < rows and 0 <= c < cols)
        else f"is not free after inflation ({why_blocked}, cells of {cell:g} m)"
    )
    fr, fc = np.nonzero(free)
    if fr.size == 0:
        raise MapError(
            f"{where} no cell is free after inflation ({why_blocked}, cells of {cell:g} m); "
            "lower inflation or check the thresholds"
        )
    cx, cy = (fc + 0.5) * cell, (fr + 0.5) * cell
    i = int(np.argmin((cx - xi) ** 2 + (cy - yi) ** 2))
    nx, ny = om.to_map(float(cx[i]), float(cy[i]))
    raise MapError(
        f"{where} {name} [{x:g}, {y:g}] {why}; the nearest free point is "
        f"[{nx:.3f}, {ny:.3f}]: move it there or lower inflation"
    )


def _digest(files: tuple[str, ...]) -> str:
    """SHA-256 over the map's files, each prefixed by its length (read in blocks: the image
    was already read whole, within the memory budget, so this is bounded too)."""
    import hashlib

    h = hashlib.sha256()
    for name in files:
        with open(name, "rb") as fh:
            h.update(str(os.fstat(fh.fileno()).st_size).encode() + b":")
            for block in iter(lambda: fh.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()


def _box(rect):
    if rect is None:
        return None
    import shapely

    return shapely.box(*rect)


def _partial(ipath, pixels, obstacle, settings, k, clearance, inflation) -> OccupancyMap:
    empty = (np.zeros((0, 0), bool), np.zeros((0, 0), bool))
    return OccupancyMap(
        image=str(ipath),
        pixels=pixels,
        obstacle=obstacle,
        resolution=settings["resolution"],
        origin=settings["origin"],
        cell=round(k * settings["resolution"], 12),
        k=k,
        clearance=clearance,
        inflation=inflation,
        cuts_closed=empty,
        cuts_open=empty,
        walls=None,
        door=None,
        mode=settings["mode"],
        negate=settings["negate"],
        occupied_thresh=settings["occupied_thresh"],
        free_thresh=settings["free_thresh"],
    )
