"""Reading a ROS ``map_server`` map (YAML + PGM/PNG) or a bare image into an obstacle array:
its settings (resolution, origin, thresholds, mode), checked, and its pixels.

**Reading the image** follows ROS 1 ``map_server`` (``image_loader.cpp``) exactly: the mean of
the channels (with an alpha channel, trinary mode averages it in too, scale and raw leave it
out), ``255 - mean`` if ``negate``, then ``occ = (255 - mean) / 255``: occupied if
``occ > occupied_thresh``, free if ``occ < free_thresh``, else unknown (trinary) or a scaled
cost (scale; a fully transparent pixel is unknown). In ``raw`` mode the mean is the value.
The method's world is binary: only pixels map_server calls free (value 0) are free; occupied,
unknown and scaled-cost pixels are obstacles, and so is everything outside the image.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.budget import memory_budget
from apf_robot.errors import BudgetError, MapError
from apf_robot.extras import require
from apf_robot.messages import cut, cut_path, size

MODES = ("trinary", "scale", "raw")
MAP_KEYS = ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh", "mode")
# map_server's documented defaults (the wiki's example), for the bare-image form only
IMAGE_DEFAULTS = {"negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
MAX_YAML_BYTES = 1_000_000
BYTES_PER_PIXEL = 48  # peak bytes per pixel while reading (decoded image, float mean, masks)


def _regular_file(path: Path, what: str, where: str, fix: str, limit: int | None = None) -> None:
    try:
        st = os.stat(path)
    except OSError as exc:
        raise MapError(
            f"{cut_path(path)}: cannot read the {what} named by {where} "
            f"({exc.strerror or exc}); {fix}"
        ) from None
    if not stat.S_ISREG(st.st_mode):
        kind = "a folder" if stat.S_ISDIR(st.st_mode) else "not a regular file"
        raise MapError(f"{cut_path(path)}: the {what} named by {where} is {kind}; {fix}")
    if limit is not None and st.st_size > limit:
        raise MapError(
            f"{cut_path(path)}: the {what} named by {where} is {size(st.st_size)}, "
            f"more than {size(limit)}; {fix}"
        )


# YAML 1.2's floats (1e-2, .5, -.inf, .nan), which PyYAML's YAML 1.1 reads as strings
_FLOAT = re.compile(
    r"^(?:[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?"
    r"|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"
)
MAX_YAML_DEPTH = 4  # a map YAML is a mapping of scalars and one list (origin): 2 levels


def _strict_loader():
    """A ``yaml.SafeLoader`` that refuses what no map YAML needs and an attacker would use:
    aliases (a "billion laughs" bomb expands a few lines into gigabytes), nesting deeper
    than `MAX_YAML_DEPTH` (a 20,000-deep list exhausts the recursion), and a key given
    twice (PyYAML silently keeps the last one)."""
    import yaml

    class StrictLoader(yaml.SafeLoader):
        depth = 0
        yaml_implicit_resolvers = {  # 1e-2 is a float, as yaml-cpp (map_server) reads it
            k: [r for r in v if r[0] != "tag:yaml.org,2002:float"]
            for k, v in yaml.SafeLoader.yaml_implicit_resolvers.items()
        }

        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                event = self.peek_event()
                raise yaml.composer.ComposerError(
                    None, None, "an alias (*name) is not allowed in a map YAML", event.start_mark
                )
            event = self.peek_event()
            if getattr(event, "anchor", None) is not None:
                raise yaml.composer.ComposerError(
                    None, None, "an anchor (&name) is not allowed in a map YAML", event.start_mark
                )
            self.depth += 1
            if self.depth > MAX_YAML_DEPTH:
                raise yaml.composer.ComposerError(
                    None,
                    None,
                    f"nested more than {MAX_YAML_DEPTH} levels deep; a map YAML needs 2",
                    event.start_mark,
                )
            try:
                return super().compose_node(parent, index)
            finally:
                self.depth -= 1

        def construct_mapping(self, node, deep=False):
            seen = set()
            for key_node, _ in node.value:
                key = self.construct_object(key_node, deep=deep)
                if isinstance(key, list | dict):
                    raise yaml.constructor.ConstructorError(
                        None, None, "a key must be a name", key_node.start_mark
                    )
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"the key {cut(key)} is given twice", key_node.start_mark
                    )
                seen.add(key)
            return super().construct_mapping(node, deep=deep)

    StrictLoader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT, list("-+0123456789."))
    return StrictLoader


def read_yaml(path: Path, where: str) -> dict[str, Any]:
    """A map_server YAML file as a dict, read by a strict safe loader (no aliases, no
    duplicate keys, at most `MAX_YAML_DEPTH` levels, at most `MAX_YAML_BYTES`); MapError
    if unreadable."""
    require("yaml", "maps", f"{where}: reading a map's YAML")
    import yaml

    fix = "give a ROS map_server YAML file"
    _regular_file(path, "map YAML", where, fix, MAX_YAML_BYTES)
    shown = cut_path(path)
    try:
        with open(path, encoding="utf-8") as fh:
            text = fh.read(MAX_YAML_BYTES + 1)
        data = yaml.load(text, Loader=_strict_loader())  # noqa: S506 (a SafeLoader)
    except (OSError, UnicodeDecodeError) as exc:
        raise MapError(
            f"{shown}: cannot read the map YAML ({cut(str(exc), quote=False)}); {fix}"
        ) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or "cannot be parsed"
        raise MapError(
            f"{shown}: not valid YAML{at}: {cut(problem, quote=False)}; fix the file"
        ) from None
    except (ValueError, RecursionError):  # an int past Python's 4,300-digit limit
        raise MapError(
            f"{shown}: a value cannot be read (a number too long?); fix the file"
        ) from None
    if not isinstance(data, dict):
        raise MapError(
            f"{shown}: a map YAML must be a mapping of keys (image, resolution, origin, ...), "
            f"not {type(data).__name__}"
        )
    return data


MAX_WHOLE = 10**15  # a whole number beyond this is refused before it is converted to float
MAX_COORD = 1e6  # m: the largest coordinate (origin, start, goal, key, door) a map may use
RESOLUTION_RANGE = (1e-6, 100.0)  # m per pixel


def checked_number(source: str, key: str, value: Any, lo: float, hi: float, open_lo=False) -> float:
    """``value`` as a float in ``[lo, hi]`` (``(lo, hi]`` if ``open_lo``); MapError naming
    ``key`` in ``source`` otherwise. A whole number is bounded before it is converted (a
    401-digit one would overflow float)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise MapError(f"{source}: '{key}' must be a number, not {type(value).__name__}")
    ok = not isinstance(value, int) or abs(value) <= MAX_WHOLE
    x = float(value) if ok else math.nan
    ok = ok and (x > lo if open_lo else x >= lo) and x <= hi and math.isfinite(x)
    if not ok:
        left = "(" if open_lo else "["
        raise MapError(f"{source}: '{key}' must be in {left}{lo:g}, {hi:g}], got {cut(value)}")
    return x


def checked_point(source: str, key: str, value: Any, n: int) -> tuple[float, ...]:
    """``value`` as ``n`` finite floats of at most `MAX_COORD` in size (a point, a pose, a
    rectangle); MapError otherwise."""
    if (
        not isinstance(value, list | tuple)
        or len(value) != n
        or any(isinstance(v, bool) or not isinstance(v, int | float) for v in value)
        or any(isinstance(v, int) and abs(v) > MAX_WHOLE for v in value)
        or not all(math.isfinite(float(v)) and abs(float(v)) <= MAX_COORD for v in value)
    ):
        shape = {2: "[x, y]", 3: "[x, y, yaw]", 4: "[x0, y0, x1, y1]"}[n]
        raise MapError(
            f"{source}: '{key}' must be {shape}, finite, at most {MAX_COORD:g} in size; "
            f"got {cut(value, 60)}"
        )
    return tuple(float(v) for v in value)


def map_settings(source: str, data: dict[str, Any], defaults: bool) -> dict[str, Any]:
    """The checked map_server keys of ``data`` (a YAML file, or the table's own keys)."""
    out: dict[str, Any] = {}
    for key in ("image", "resolution", "origin") + (() if defaults else MAP_KEYS[3:6]):
        if key not in data:
            raise MapError(f"{source}: missing the required key '{key}'; add {key}: ...")
    if not isinstance(data["image"], str) or not data["image"]:
        raise MapError(f"{source}: 'image' must be a file name, not {cut(data['image'])}")
    longest = max(len(part.encode("utf-8", "replace")) for part in data["image"].split("/"))
    if longest > 255:  # NAME_MAX of every common file system: refused before os.stat
        raise MapError(
            f"{source}: 'image' {cut(data['image'], 40)} has a name of {longest} bytes, more "
            "than a file system allows (255); give the image's file name"
        )
    out["image"] = data["image"]
    out["resolution"] = checked_number(source, "resolution", data["resolution"], *RESOLUTION_RANGE)
    out["origin"] = checked_point(source, "origin", data["origin"], 3)
    merged = {**IMAGE_DEFAULTS, **{k: data[k] for k in MAP_KEYS[3:] if k in data}}
    negate = merged["negate"]
    if negate not in (0, 1) or isinstance(negate, float):
        raise MapError(f"{source}: 'negate' must be 0 or 1 (or false/true), got {cut(negate)}")
    out["negate"] = bool(negate)
    out["occupied_thresh"] = checked_number(
        source, "occupied_thresh", merged["occupied_thresh"], 0, 1
    )
    out["free_thresh"] = checked_number(source, "free_thresh", merged["free_thresh"], 0, 1)
    if out["free_thresh"] >= out["occupied_thresh"]:
        raise MapError(
            f"{source}: free_thresh ({out['free_thresh']:g}) must be below occupied_thresh "
            f"({out['occupied_thresh']:g}); map_server's usual values are 0.196 and 0.65"
        )
    mode = merged["mode"] if "mode" in data or defaults else "trinary"
    if mode not in MODES:
        raise MapError(f"{source}: 'mode' must be one of {', '.join(MODES)}, got {cut(mode)}")
    out["mode"] = mode
    return out


@contextlib.contextmanager
def _opened(path: Path) -> Iterator[Any]:
    """``PIL.Image.open(path)`` with Pillow's own decompression-bomb check off and its
    warning silenced: the memory budget decides instead (`_check_pixels`), from the same
    header, so a bomb is refused with the budget's figure, and no two-line warning reaches
    the user before the one-line refusal."""
    import warnings

    from PIL import Image

    saved = Image.MAX_IMAGE_PIXELS
    Image.MAX_IMAGE_PIXELS = None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                yield im
    finally:
        Image.MAX_IMAGE_PIXELS = saved


def _check_pixels(shown: str, w: int, h: int) -> None:
    """Refuse an image whose reading would pass the memory budget, from its header."""
    need = w * h * BYTES_PER_PIXEL
    if need > memory_budget():
        raise BudgetError(
            f"{shown}: a {w}x{h} map needs about {size(need)} to read, more than "
            f"the memory budget of {size(memory_budget())}; crop or downsample it, "
            "or raise APF_ROBOT_MEMORY_GB"
        )


def image_size(path: Path, where: str) -> tuple[int, int]:
    """``(width, height)`` of an image from its header; MapError if it is not one,
    BudgetError if reading it would pass the memory budget."""
    require("PIL", "maps", f"{where}: reading a map image")
    from PIL import UnidentifiedImageError

    fix = "give a PGM or PNG occupancy image"
    _regular_file(path, "map image", where, fix)
    try:
        with _opened(path) as im:
            w, h = im.size
    except (OSError, UnidentifiedImageError, ValueError, SyntaxError) as exc:
        why = cut(str(exc), quote=False)
        raise MapError(f"{cut_path(path)}: cannot read the map image ({why}); {fix}") from None
    _check_pixels(cut_path(path), w, h)
    return w, h


def read_image(path: Path, where: str, settings: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``(pixels, obstacle)`` of an image as map_server reads it (see the module docstring).

    The image's size is read from its header first and refused if reading it would pass the
    memory budget (`apf_robot.budget.memory_budget`).
    """
    from PIL import Image, UnidentifiedImageError

    fix = "give a PGM or PNG occupancy image"
    _regular_file(path, "map image", where, fix)
    shown = cut_path(path)
    try:
        with _opened(path) as im:
            w, h = im.size
            _check_pixels(shown, w, h)
            if w * h == 0:
                raise MapError(f"{shown}: the map image is empty ({w}x{h}); {fix}")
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
        why = cut(str(exc), quote=False)
        raise MapError(f"{shown}: cannot read the map image ({why}); {fix}") from None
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
