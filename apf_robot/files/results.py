"""Result documents: JSON-ready values, the common header, and safe writes.

The rules every output of apf-robot follows (docs/promises.md):

- **Checked before any work** (`check_writable`): the path is a regular file or
  absent (never a device, a FIFO or a folder), in a folder that exists, where a file of that
  name and its temporary neighbour can really be created (tried, then removed); a symbolic
  link is followed to its target, which must pass the same checks (a dangling link into a
  missing folder, a link onto a read-only mount, an immutable file and a symbolic link loop
  are refused); and no output is one of the run's inputs (`check_not_input`: the same
  path, a symbolic link or a hard link to it).
- **Overwriting:** an output that exists is replaced (the one rule for every output; a
  sweep's ``--out`` is the exception, as it is resumed). The replaced file keeps its
  permission bits (a 0600 file stays 0600); a new file gets 0666 less the umask. Through
  a symbolic link, the link's target is replaced and the link stays.
- **Atomic** (`write_atomic`): written to a uniquely named temporary file beside the
  target, then renamed, so an interrupted or failed run never leaves half a file behind. A
  write that fails (a full disk) is a [`Fault`][apf_robot.errors.Fault] naming the output.
- **Sets whole or absent** (`output_set`): the outputs of one command (study.json and
  study.png, say) are all written to temporary files first and renamed together only when
  every one was written.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import stat
import tempfile
import threading
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot._version import __version__
from apf_robot.errors import OutputError, WriteError
from apf_robot.messages import cut_path, one_line
from apf_robot.signals import shielded

TEMP_NAME_BYTES = 100  # at most this much of the target's name goes into a temporary name


def default_mode() -> int:
    """The mode a new file gets from ``open()``: 0666 less the process's umask."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def temp_prefix(name: str) -> str:
    """The prefix of a temporary file beside an output called ``name``: a dot, then the
    name cut to `TEMP_NAME_BYTES` bytes (so a long but legal name never makes an
    illegal temporary one), then a dot."""
    raw = os.fsencode(name)[:TEMP_NAME_BYTES]
    return "." + os.fsdecode(raw) + "."


def _name_max(folder: Path) -> int:
    try:
        return os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        return 255


def _why(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _stat_or_none(p: Path, shown_as: Path) -> os.stat_result | None:
    """``os.stat`` following links; None when absent; a loop or other fault is refused."""
    try:
        return os.stat(p)
    except FileNotFoundError:
        return None
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputError(
                f"{shown_as}: is a symbolic link loop; remove the link or give another name"
            ) from None
        raise OutputError(f"{shown_as}: cannot use this path ({_why(exc)})") from None


def _regular_or_absent(p: Path, shown_as: Path | None = None) -> None:
    """Refuse a path that exists and is not a regular file (a device, a FIFO, a folder)."""
    shown_as = shown_as or p
    st = _stat_or_none(p, shown_as)
    if st is None:
        return
    if stat.S_ISDIR(st.st_mode):
        raise OutputError(f"{shown_as}: is a folder; give a file name")
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(
            f"{shown_as}: exists and is not a regular file (a device, pipe or socket); give "
            "the name of a new or ordinary file"
        )


def target_of(path: str | Path) -> Path:
    """The file an output path really names: a symbolic link's final target."""
    return Path(os.path.realpath(path))


PATH_MAX = 4096  # Linux's limit on a path, with its final NUL


def check_writable(path: str | Path, *, force: bool = True, create_parent: bool = False) -> Path:
    """Fail early, before any work, if ``path`` cannot be written (see the module
    docstring). With ``create_parent``, a missing folder is fine when its own parent exists
    (the run creates it). ``force=False`` refuses an existing file. Returns ``path``."""
    if str(path) == "":
        raise OutputError("an output path is empty; give a file name")
    p = Path(path)
    if len(os.fsencode(str(p))) >= PATH_MAX:  # os.stat itself would fail (ENAMETOOLONG)
        raise OutputError(
            f"{cut_path(p)}: the path is {len(os.fsencode(str(p))):,} bytes; paths are at most "
            f"{PATH_MAX - 1} bytes; give a shorter one"
        )
    for name, folder in ((p.name, p.parent), (target_of(p).name, target_of(p).parent)):
        name_max = _name_max(folder if folder.is_dir() else Path("."))
        if len(os.fsencode(name)) > name_max:
            raise OutputError(
                f"{cut_path(p)}: the name is {len(os.fsencode(name))} bytes; file names are at "
                f"most {name_max} bytes here"
            )
    _stat_or_none(p, p)  # a symbolic link loop, an unreadable folder
    target = target_of(p)
    if p.is_symlink() and not target.parent.is_dir():
        raise OutputError(
            f"{p}: is a symbolic link to {target}, whose folder does not exist; fix the link "
            "or give another name"
        )
    parent = target.parent
    if create_parent and not parent.exists():
        grand = parent.parent
        if grand.is_dir():
            _probe(grand, p)
            return p
        raise OutputError(f"{parent}: cannot create this folder: {grand} does not exist")
    if not parent.is_dir():
        raise OutputError(f"{p}: the folder {p.parent} does not exist; create it or pick another")
    _regular_or_absent(target, p)
    if target.exists():
        if not force:
            raise OutputError(f"{p}: exists already; pass --force to overwrite it")
        _replaceable(target, p)
    _probe(parent, p)
    return p


def _replaceable(target: Path, shown_as: Path) -> None:
    """An existing file that cannot be replaced (immutable, append-only, on a read-only
    mount) is refused: opening it for writing (without truncating it) tells."""
    try:
        fd = os.open(target, os.O_WRONLY | os.O_NONBLOCK)
    except OSError as exc:
        if exc.errno in (errno.EPERM, errno.EROFS, errno.ETXTBSY):
            raise OutputError(
                f"{shown_as}: exists and cannot be replaced ({_why(exc)}; an immutable file or "
                "a read-only disk?); pick another name"
            ) from None
        return  # EACCES: a read-only file in a writable folder is still replaced by rename
    os.close(fd)


def _probe(folder: Path, target: Path) -> None:
    """Create and remove a temporary file named as the real write will name it, in
    ``folder``: the only sure test that writing will work."""
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=temp_prefix(target.name), suffix=".tmp")
    except OSError as exc:
        raise OutputError(
            f"{target}: cannot write in {folder} ({_why(exc)}); pick another place"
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


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether two paths name one file: the same path, a symbolic link to it or a hard
    link (the same device and inode)."""
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        sa, sb = os.stat(a), os.stat(b)
    except OSError:
        return False
    return (sa.st_dev, sa.st_ino) == (sb.st_dev, sb.st_ino)


def check_not_input(
    outputs: Mapping[str, str | Path | None], inputs: Mapping[str, str | Path | None]
) -> None:
    """Refuse an output that is one of the inputs (``{"--out": path}`` against
    ``{"the world": path}``): writing it would destroy the input."""
    for oname, out in outputs.items():
        if not out:
            continue
        for iname, inp in inputs.items():
            if inp and same_file(out, inp):
                raise OutputError(
                    f"{out}: {oname} names {iname} ({inp}); an output must never be an "
                    "input: give another name"
                )


# ------------------------------------------------------------------------------ writing

_staged = threading.local()


@contextlib.contextmanager
def output_set() -> Iterator[None]:
    """Within this block `write_atomic` writes each output to its temporary file
    only; at the end of the block all of them are renamed into place together. If any
    write fails (or the block raises), every temporary file is removed and no output of
    the set appears."""
    outer = getattr(_staged, "files", None)
    if outer is not None:  # nested: part of the enclosing set
        yield
        return
    _staged.files = []
    try:
        yield
        with shielded():  # renamed together: a signal waits until all are in place
            for tmp, target in _staged.files:
                os.replace(tmp, target)
                _fsync_dir(target.parent)
    finally:
        for tmp, _ in _staged.files:
            Path(tmp).unlink(missing_ok=True)
        _staged.files = None


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def write_atomic(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a uniquely named temporary file beside it, then
    rename: readers never see half a file. The file keeps the mode of the file it replaces,
    or gets the usual mode (0666 less the umask). A path that is not a regular file is never
    renamed over. A failed write (a full disk) raises [`WriteError`][apf_robot.errors.WriteError]
    naming ``path``, and leaves the old file, if any, as it was."""
    p = target_of(path)
    _regular_or_absent(p, Path(path))
    try:
        mode = stat.S_IMODE(os.stat(p).st_mode)
    except OSError:
        mode = default_mode()
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=temp_prefix(p.name), suffix=".tmp")
    except OSError as exc:
        raise WriteError(f"{path}: could not be written ({_why(exc)}); nothing was kept") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, mode)
        _regular_or_absent(p, Path(path))  # nothing has appeared there since
        files = getattr(_staged, "files", None)
        if files is not None:
            files.append((tmp, p))
            return
        os.replace(tmp, p)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise WriteError(
            f"{one_line(str(path))}: could not be written ({_why(exc)}); nothing was kept"
        ) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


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
