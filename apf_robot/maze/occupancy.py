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

**Reading the image** follows ROS 1 ``map_server`` (``image_loader.cpp``) exactly: the mean of
the channels (with an alpha channel, trinary mode averages it in too, scale and raw leave it
out), ``255 - mean`` if ``negate``, then ``occ = (255 - mean) / 255``: occupied if
``occ > occupied_thresh``, free if ``occ < free_thresh``, else unknown (trinary) or a scaled
cost (scale; a fully transparent pixel is unknown). In ``raw`` mode the mean is the value.
The method's world is binary: only pixels map_server calls free (value 0) are free; occupied,
unknown and scaled-cost pixels are obstacles, and so is everything outside the image.

**Frames.** The map frame is ROS's: metres, y up, ``origin = [x, y, yaw]`` the pose of the
image's lower-left corner. Internally (:mod:`apf_robot.robot.frame`) x runs along image
columns and y down the image rows from its top-left corner; the planning lattice starts at
that corner, so lattice cell ``(row, col)`` covers pixels ``row*k .. row*k+k-1`` (``k`` pixels
per cell: ``cell`` must be a whole number of pixels).

**Inflation** (configuration space, as Nav2's inflation layer): with ``R = radius +
inflation``, a lattice cell is free only if the disc of radius ``R`` at its centre touches no
obstacle pixel (the distance from the centre to every obstacle pixel's square exceeds ``R``),
and a move between two free neighbours is open only if the segment between their centres
keeps that clearance (a capsule of radius ``R``). Both are exact on the pixel squares.

**The continuous world** is the obstacle pixels themselves: each image row's runs of obstacle
pixels are boxes, merged with ``shapely.coverage_union_all`` (GEOS) and simplified with
``shapely.simplify(..., preserve_topology=True)`` within :data:`SIMPLIFY_PIXELS` of a pixel.
"""

from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.budget import memory_budget
from apf_robot.errors import BudgetError, MapError
from apf_robot.extras import require
from apf_robot.messages import one_line, size

MODES = ("trinary", "scale", "raw")
MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
TABLE_KEYS = ("yaml", *MAP_KEYS, "start", "goal", "key", "door", "cell", "inflation")
# map_server's documented defaults (the wiki's example), for the bare-image form only
IMAGE_DEFAULTS = {"negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
DEFAULT_INFLATION = 0.05  # m beyond the robot's radius
SIMPLIFY_PIXELS = 0.5  # the walls may move by at most half a pixel when simplified
MAX_YAML_BYTES = 1_000_000
# peak bytes per pixel while reading (decoded image, float mean, masks) and per obstacle box
BYTES_PER_PIXEL = 48
BYTES_PER_BOX = 400
MAX_LATTICE_CELLS = 20_000_000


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


# ----------------------------------------------------------------------------- reading


def _regular_file(path: Path, what: str, where: str, fix: str, limit: int | None = None) -> None:
    try:
        st = os.stat(path)
    except OSError as exc:
        raise MapError(
            f"{one_line(str(path))}: cannot read the {what} named by {where} "
            f"({exc.strerror or exc}); {fix}"
        ) from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise MapError(f"{one_line(str(path))}: the {what} named by {where} is {kind}; {fix}")
    if limit is not None and st.st_size > limit:
        raise MapError(
            f"{one_line(str(path))}: the {what} named by {where} is {size(st.st_size)}, "
            f"more than {size(limit)}; {fix}"
        )


def read_yaml(path: Path, where: str) -> dict[str, Any]:
    """A map_server YAML file as a dict (``yaml.safe_load``); MapError if unreadable."""
    require("yaml", "maps", f"{where}: reading a map's YAML")
    import yaml

    fix = "give a ROS map_server YAML file"
    _regular_file(path, "map YAML", where, fix, MAX_YAML_BYTES)
    shown = one_line(str(path))
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(f"{shown}: cannot read the map YAML ({exc}); {fix}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "cannot be parsed"
        raise MapError(f"{shown}: not valid YAML{at}: {problem}; fix the file") from None
    if not isinstance(data, dict):
        raise MapError(
            f"{shown}: a map YAML must be a mapping of keys (image, resolution, origin, ...), "
            f"not {type(data).__name__}"
        )
    return data


def _number(source: str, key: str, value: Any, lo: float, hi: float, open_lo=False) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{source}: '{key}' must be a number, not {type(value).__name__}")
    x = float(value)
    ok = (x > lo if open_lo else x >= lo) and x <= hi and math.isfinite(x)
    if not ok:
        left = "(" if open_lo else "["
        raise MapError(f"{source}: '{key}' must be in {left}{lo:g}, {hi:g}], got {value!r}")
    return x


def _point(source: str, key: str, value: Any, n: int) -> tuple[float, ...]:
    if (
        not isinstance(value, list | tuple)
        or len(value) != n
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        or not all(math.isfinite(float(v)) for v in value)
    ):
        shape = {2: "[x, y]", 3: "[x, y, yaw]", 4: "[x0, y0, x1, y1]"}[n]
        raise MapError(f"{source}: '{key}' must be {n} finite numbers {shape}, got {value!r}")
    return tuple(float(v) for v in value)


def map_settings(source: str, data: dict[str, Any], defaults: bool) -> dict[str, Any]:
    """The checked map_server keys of ``data`` (a YAML file, or the table's own keys)."""
    out: dict[str, Any] = {}
    for key in ("image", "resolution", "origin") + (() if defaults else MAP_KEYS[3:6]):
        if key not in data:
            raise MapError(f"{source}: missing the required key '{key}'; add {key}: ...")
    if not isinstance(data["image"], str) or not data["image"]:
        raise MapError(f"{source}: 'image' must be a file name, not {data['image']!r}")
    out["image"] = data["image"]
    out["resolution"] = _number(source, "resolution", data["resolution"], 0, 100, open_lo=True)
    out["origin"] = _point(source, "origin", data["origin"], 3)
    merged = {**IMAGE_DEFAULTS, **{k: data[k] for k in MAP_KEYS[3:] if k in data}}
    negate = merged["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{source}: 'negate' must be 0 or 1 (or false/true), got {negate!r}")
    out["negate"] = bool(negate)
    out["occupied_thresh"] = _number(source, "occupied_thresh", merged["occupied_thresh"], 0, 1)
    out["free_thresh"] = _number(source, "free_thresh", merged["free_thresh"], 0, 1)
    if out["free_thresh"] >= out["occupied_thresh"]:
        raise MapError(
            f"{source}: free_thresh ({out['free_thresh']:g}) must be below occupied_thresh "
            f"({out['occupied_thresh']:g}); map_server's usual values are 0.196 and 0.65"
        )
    mode = merged["mode"] if "mode" in data or defaults else "trinary"
    if mode not in MODES:
        raise MapError(f"{source}: 'mode' must be one of {', '.join(MODES)}, got {mode!r}")
    out["mode"] = mode
    return out


def image_size(path: Path, where: str) -> tuple[int, int]:
    """``(width, height)`` of an image from its header; MapError if it is not one."""
    require("PIL", "maps", f"{where}: reading a map image")
    from PIL import Image, UnidentifiedImageError

    fix = "give a PGM or PNG occupancy image"
    _regular_file(path, "map image", where, fix)
    try:
        with Image.open(path) as im:
            return im.size
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError) as exc:
        raise MapError(f"{one_line(str(path))}: cannot read the map image ({exc}); {fix}") from None


def read_image(path: Path, where: str, settings: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``(pixels, obstacle)`` of an image as map_server reads it (see the module docstring).

    The image's size is read from its header first and refused if reading it would pass the
    memory budget (:func:`apf_robot.budget.memory_budget`).
    """
    from PIL import Image, UnidentifiedImageError

    fix = "give a PGM or PNG occupancy image"
    _regular_file(path, "map image", where, fix)
    shown = one_line(str(path))
    try:
        with Image.open(path) as im:
            w, h = im.size
            need = w * h * BYTES_PER_PIXEL
            if need > memory_budget():
                raise BudgetError(
                    f"{shown}: a {w}x{h} map needs about {size(need)} to read, more than "
                    f"the memory budget of {size(memory_budget())}; crop or downsample it, "
                    "or raise APF_ROBOT_MEMORY_GB"
                )
            if w * h == 0:
                raise MapError(f"{shown}: the map image is empty ({w}x{h}); {fix}")
            Image.MAX_IMAGE_PIXELS = None  # our own budget above decides
            mode = im.mode
            if mode in ("I", "I;16", "I;16B", "I;16L", "F"):
                raise MapError(
                    f"{shown}: a {mode} image ({'float' if mode == 'F' else '16- or 32-bit'} "
                    "grey) is not an 8-bit map; save it with 8 bits per channel, as "
                    "map_saver does"
                )
            img: Image.Image = im
            if mode == "P":
                img = im.convert("RGBA" if "transparency" in im.info else "RGB")
            elif mode == "1":
                img = im.convert("L")
            elif mode not in ("L", "LA", "RGB", "RGBA"):
                img = im.convert("RGBA" if "A" in mode else "RGB")
            arr = np.asarray(img)
    except (BudgetError, MapError):
        raise
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError) as exc:
        raise MapError(f"{shown}: cannot read the map image ({exc}); {fix}") from None
    if arr.ndim == 2:
        arr = arr[:, :, None]
    n = arr.shape[2]
    has_alpha = n in (2, 4)
    mode = settings["mode"]
    avg = n if (mode == "trinary" or not has_alpha) else n - 1
    # color_sum is an int in map_server; the mean is a double
    mean = arr[:, :, :avg].sum(axis=2, dtype=np.int64) / float(avg)
    if settings["negate"]:
        mean = 255.0 - mean
    pixels = np.clip(np.rint(mean), 0, 255).astype(np.uint8)
    if mode == "raw":
        free = mean == 0
    else:
        occ = (255.0 - mean) / 255.0
        free = occ < settings["free_thresh"]  # occupied and unknown/cost pixels are not
        del occ
    del mean
    return pixels, ~free


# --------------------------------------------------------------------------- inflation


def _offsets(k: int, rp: float, span: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Pixel offsets ``(di, dj)`` from a cell's first pixel whose squares lie within ``rp``
    pixels of the axis-aligned segment ``x in span, y = k/2`` (pixel units)."""
    lo = int(math.floor(span[0] - rp)) - 1
    hi = int(math.ceil(span[1] + rp)) + 1
    ylo, yhi = int(math.floor(k / 2 - rp)) - 1, int(math.ceil(k / 2 + rp)) + 1
    di, dj = np.meshgrid(np.arange(ylo, yhi + 1), np.arange(lo, hi + 1), indexing="ij")
    dy = np.maximum(0.0, np.maximum(di - k / 2, k / 2 - di - 1))
    dx = np.maximum(0.0, np.maximum(dj - span[1], span[0] - dj - 1))
    near = dx * dx + dy * dy <= rp * rp
    return di[near], dj[near]


def _touched(pad: np.ndarray, p: int, k: int, shape, offs) -> np.ndarray:
    rows, cols = shape
    out = np.zeros(shape, dtype=bool)
    for di, dj in zip(*offs, strict=True):
        i0, j0 = p + int(di), p + int(dj)
        out |= pad[i0 : i0 + rows * k : k, j0 : j0 + cols * k : k][:rows, :cols]
    return out


def inflate(
    obstacle: np.ndarray, k: int, clearance_px: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(blocked, cut_right, cut_down)`` of the lattice of ``k``-pixel cells over
    ``obstacle`` (``(H, W)`` bool; outside the image counts as obstacle).

    ``blocked[r, c]``: the disc of ``clearance_px`` pixels at the cell's centre touches an
    obstacle pixel. ``cut_right[r, c]``: the segment from ``(r, c)``'s centre to
    ``(r, c + 1)``'s does (``cut_down`` likewise downwards); shapes ``(rows, cols - 1)`` and
    ``(rows - 1, cols)``.
    """
    h, w = obstacle.shape
    rows, cols = -(-h // k), -(-w // k)
    p = int(math.ceil(clearance_px)) + 2 * k + 2
    pad = np.ones((rows * k + 2 * p + k, cols * k + 2 * p + k), dtype=bool)
    pad[p : p + h, p : p + w] = obstacle
    half = (k / 2, k / 2)
    blocked = _touched(pad, p, k, (rows, cols), _offsets(k, clearance_px, half))
    di, dj = _offsets(k, clearance_px, (k / 2, 1.5 * k))
    cut_right = _touched(pad, p, k, (rows, cols), (di, dj))[:, :-1]
    cut_down = _touched(pad, p, k, (rows, cols), (dj, di))[:-1, :]  # the transpose
    return blocked, cut_right, cut_down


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
    """What :func:`load_occupancy` hands to :func:`apf_robot.maze.world.parse_world`."""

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
    :func:`apf_robot.maze.world.parse_world`)."""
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

    ``folder`` resolves relative paths; ``half_rule`` is the least half-cell the robot's other
    settings need (metres). Raises :class:`MapError` (or BudgetError) on any bad input,
    before any planning work.
    """
    where = f"{source}: [occupancy]"
    if not isinstance(table, dict):
        raise MapError(f"{source}: 'occupancy' must be a table, written [occupancy]")
    for key in table:
        if key not in TABLE_KEYS:
            from apf_robot.messages import suggest

            hint = suggest(key, TABLE_KEYS, f"valid keys are: {', '.join(TABLE_KEYS)}")
            raise MapError(f"{where} unknown key '{key}'; {hint}")
    if ("yaml" in table) == ("image" in table):
        raise MapError(
            f"{where} needs exactly one of 'yaml' (a ROS map_server file) or 'image' "
            "(with resolution and origin)"
        )
    ypath: Path | None = None
    if "yaml" in table:
        if not isinstance(table["yaml"], str) or not table["yaml"]:
            raise MapError(f"{where} 'yaml' must be a file name, not {table['yaml']!r}")
        for key in MAP_KEYS:
            if key in table:
                raise MapError(f"{where} '{key}' belongs in the YAML file, not beside 'yaml'")
        ypath = folder / table["yaml"]
        ysource = one_line(str(ypath))
        settings = map_settings(ysource, read_yaml(ypath, f"{source} [occupancy] yaml"), False)
        ipath = ypath.parent / settings["image"]
        iwhere = f"{ysource} 'image'"
    else:
        settings = map_settings(where, table, True)
        ipath = folder / settings["image"]
        iwhere = f"{source} [occupancy] image"
    for key in ("start", "goal"):
        if key not in table:
            raise MapError(f"{where} missing '{key}'; add {key} = [x, y] in metres (map frame)")
    points = {k: _point(where, k, table[k], 2) for k in ("start", "goal", "key") if k in table}
    door = _point(where, "door", table["door"], 4) if "door" in table else None
    if door is not None and "key" not in points:
        raise MapError(f"{where} a 'door' needs a 'key' that opens it; add key = [x, y]")
    if door is not None and not (door[0] < door[2] and door[1] < door[3]):
        raise MapError(f"{where} 'door' must be [x0, y0, x1, y1] with x0 < x1 and y0 < y1")
    inflation = DEFAULT_INFLATION
    if "inflation" in table:
        inflation = _number(where, "inflation", table["inflation"], 0, 100)
    res = settings["resolution"]
    if "cell" in table:
        cell = _number(where, "cell", table["cell"], 0, 1000, open_lo=True)
        k = round(cell / res)
        if k < 1 or abs(k * res - cell) > 1e-6 * cell:
            lo, hi = max(1, math.floor(cell / res)), math.ceil(cell / res)
            raise MapError(
                f"{where} 'cell' ({cell:g} m) must be a whole number of pixels of "
                f"{res:g} m; use {lo * res:g} or {hi * res:g}"
            )
    else:
        k = default_cell(res, robot_radius, inflation, half_rule)
    w, h = image_size(ipath, iwhere)  # the header only: refuse a huge lattice before reading
    rows, cols = -(-h // k), -(-w // k)
    n_cells = math.prod((rows, cols))
    if n_cells > MAX_LATTICE_CELLS:
        raise BudgetError(
            f"{where} a {w}x{h} map in cells of {k * res:g} m is {n_cells} planning "
            f"cells, more than {MAX_LATTICE_CELLS}; raise 'cell'"
        )
    pixels, obstacle = read_image(ipath, iwhere, settings)
    clearance = robot_radius + inflation
    om = _partial(ipath, pixels, obstacle, settings, k, clearance, inflation)
    door_rect = None
    if door is not None:
        # all four corners: with a rotated origin two diagonal ones do not bound the rectangle
        x0, y0, x1, y1 = door
        xs, ys = zip(*(om.to_internal(x, y) for x in (x0, x1) for y in (y0, y1)), strict=True)
        door_rect = (min(xs), min(ys), max(xs), max(ys))
    rp = clearance / res
    blocked_open, *cuts_open = inflate(obstacle, k, rp)
    if door_rect is not None:
        shut = obstacle | door_pixels(obstacle.shape, door_rect, res)
        blocked_shut, *cuts_shut = inflate(shut, k, rp)
        del shut
        closes = (blocked_shut & ~blocked_open).any() or any(
            (s & ~o).any() for s, o in zip(cuts_shut, cuts_open, strict=True)
        )
        if not closes:  # a key that opens nothing would be a silent no-op
            raise MapError(
                f"{where} 'door' {table['door']} shuts no free cell and cuts no move (is it "
                "off the map or inside a wall?); place it across a passage the key opens"
            )
    else:
        blocked_shut, cuts_shut = blocked_open, cuts_open
    cells = np.full((rows, cols), ".", dtype="<U1")
    cells[blocked_open] = "#"
    cells[blocked_shut & ~blocked_open] = "D"

    def place(name: str, free: np.ndarray) -> tuple[int, int]:
        x, y = points[name]
        xi, yi = om.to_internal(x, y)
        cell = om.cell
        r, c = math.floor(yi / cell), math.floor(xi / cell)
        if 0 <= r < rows and 0 <= c < cols and free[r, c]:
            return (r, c)
        why = (
            "lies outside the map"
            if not (0 <= r < rows and 0 <= c < cols)
            else (
                f"is not free after inflation (the robot's radius {robot_radius:g} m plus "
                f"inflation {inflation:g} m, in cells of {cell:g} m)"
            )
        )
        fr, fc = np.nonzero(free)
        if fr.size == 0:
            raise MapError(
                f"{where} {name} [{x:g}, {y:g}] {why}, and no cell is free; "
                "lower inflation or the robot's radius, or check the thresholds"
            )
        cx, cy = (fc + 0.5) * cell, (fr + 0.5) * cell
        i = int(np.argmin((cx - xi) ** 2 + (cy - yi) ** 2))
        nx, ny = om.to_map(float(cx[i]), float(cy[i]))
        raise MapError(
            f"{where} {name} [{x:g}, {y:g}] {why}; the nearest free point is "
            f"[{nx:.3f}, {ny:.3f}]: move it there or lower inflation"
        )

    start = place("start", ~blocked_shut)
    key = place("key", ~blocked_shut) if "key" in points else None
    goal = place("goal", ~blocked_open if key is not None else ~blocked_shut)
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
