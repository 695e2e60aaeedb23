"""Result documents: JSON-ready values, the common header, and atomic writes.

Files are written atomically (a uniquely named temporary file beside the target, then a
rename), so an interrupted or failed run never leaves half a file behind, and only to paths
that are regular files or absent: a device node, a FIFO or a folder is refused before any
work starts, and never renamed over.
"""

from __future__ import annotations

import json
import math
import os
import stat
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot._version import __version__
from apf_robot.errors import InputError


class OutputError(InputError):
    """An output path cannot be written; ``str(err)`` is a one-line, user-facing message."""


def default_mode() -> int:
    """The mode a new file gets from ``open()``: 0666 less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _regular_or_absent(p: Path) -> None:
    """Refuse a path that exists and is not a regular file (a device, a FIFO, a folder)."""
    try:
        st = os.stat(p)  # follows a symbolic link to its target
    except FileNotFoundError:
        return
    except OSError as exc:
        raise OutputError(f"{p}: cannot use this path ({exc.strerror})") from None
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{p}: is a folder; give a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{p}: exists and is not a regular file (a device, pipe or socket); give the "
            "name of a new or ordinary file"
        )


def check_writable(path: str | Path, *, force: bool = True, create_parent: bool = False) -> Path:
    """Fail early, before any work, if ``path`` cannot be written: it must be a regular file
    or absent, in a folder where a file can really be created (tried, then removed). With
    ``create_parent``, a missing folder is fine when its own parent exists (the run creates
    it)."""
    if str(path) == "":
        raise OutputError("an output path is empty; give a file name")
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    if create_parent and not parent.exists():
        grand = parent.parent if str(parent.parent) else Path(".")
        if grand.is_dir() and os.access(grand, os.W_OK):
            _probe(grand, p)
            return p
        raise OutputError(
            f"{parent}: cannot create this folder: {grand} does not exist or is not writable"
        )
    if not parent.is_dir():
        raise OutputError(f"{p}: the folder {parent} does not exist; create it or pick another")
    _regular_or_absent(p)
    if p.exists() and not force:
        raise OutputError(f"{p}: exists already; pass --force to overwrite it")
    _probe(parent, p)
    return p


def _probe(folder: Path, target: Path) -> None:
    """Create and remove a file in ``folder``: the only sure test that writing will work."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=".apf-robot-probe-")
    except OSError as exc:
        raise OutputError(
            f"{target}: cannot write in {folder} ({exc.strerror or exc}); pick another place"
        ) from None
    os.close(fd)
    os.unlink(tmp)


def check_distinct(*paths: str | Path | None) -> None:
    """Refuse two outputs that name the same file (one would silently replace the other)."""
    seen: dict[str, str] = {}
    for p in paths:
        if p is None or str(p) == "":
            continue
        key = os.path.realpath(p)
        if key in seen:
            raise OutputError(
                f"{p}: named twice as an output (also as {seen[key]}); give each "
                "output its own file"
            )
        seen[key] = str(p)


def plain(value: Any) -> Any:
    """JSON-ready copies: numpy scalars to Python, infinities to the strings "inf"/"-inf"."""
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return plain(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return value


def write_json(path: str | Path, document: dict[str, Any]) -> None:
    """Write ``document`` as JSON at ``path``, atomically."""
    write_atomic(path, (json.dumps(plain(document), indent=2) + "\n").encode())


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a uniquely named temporary file beside it, then
    rename: readers never see half a file, and the file gets the usual mode (0666 less the
    umask). A path that is not a regular file is never renamed over."""
    p = Path(os.path.realpath(path))
    _regular_or_absent(p)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, default_mode())
        _regular_or_absent(p)  # nothing has appeared there since
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def header(
    name: str, source: str | None, mode: str, seed: int, parameters: dict[str, Any]
) -> dict[str, Any]:
    """The fields every result document starts with: what ran (a world's name and file, or a
    model's name and None), how, with which seed and parameters."""
    return {
        "world": name,
        "world_file": source,
        "mode": mode,
        "seed": seed,
        "parameters": parameters,
        "apf_robot_version": __version__,
    }
