"""Field files: a learned potential stored as ``.npz``, with the world it was learned on.

Format version 3 (written by ``--save-field`` since issue 25) holds seven arrays: version 2's
six (``version`` is ``3``) and

- ``known``: uint8, one entry per cell of the map (row-major), the cells the agent knows
  (1) in a world it did not know (``[knowledge] map = "unknown"``, docs/unknown-worlds.md):
  what it sensed is memory, as its raised potentials are; ``(0,)`` for a field learned
  with the map known.

Version 2 (0.3) holds six arrays:

- ``version``: int64 ``(1,)``, ``2``;
- ``mantissa``: float64 ``(n,)`` and ``exponent``: int64 ``(n,)``, the overflow-free
  potentials ``mantissa x 2^(512 exponent)`` in canonical form
  (`apf_robot.method.potentials`; a field that fits float64 has exponents 0, 1, 2);
- ``shape``: int64 ``(3,)``, the state space's ``(planes, rows, cols)``;
- ``world``: the world's name (for messages);
- ``identity``: the SHA-256 of the world's map (`world_identity`), so that a field
  learned on another world of the same shape is refused; empty for a bare model.

Versions 2 and 1 still load, as fields that remember no map. Version 1 (0.2.x: ``field``
float64, ``shape``, ``world``) loads: its float64 field
is converted exactly at load time; it carries no identity, so only its shape is checked.

A file is read defensively: only a regular file of at most `MAX_FILE_BYTES`; an
archive of at most a handful of members, stored or deflated, none encrypted, holding exactly
one version's arrays; each array's ``.npy`` header (dtype and shape) read and checked
against what the world needs before anything else of it is decompressed; a field of the
right length with no NaN and at least one finite value. Anything else is one
[`FieldFileError`][apf_robot.errors.FieldFileError] (an [`InputError`][apf_robot.errors.InputError]:
the CLI exits 2)."""

from __future__ import annotations

import hashlib
import io
import math
import os
import stat
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.errors import FieldFileError
from apf_robot.files.results import write_atomic
from apf_robot.messages import cut, cut_path, size
from apf_robot.messages import limit as size_limit
from apf_robot.method.potentials import MAX_EXPONENT, Potentials
from apf_robot.method.space import StateSpace

MAX_FILE_BYTES = 1 << 30  # 1 GiB: a 2-million-state field is 32 MB
VERSION = 3
MEMBERS = {
    3: (
        "version.npy",
        "mantissa.npy",
        "exponent.npy",
        "shape.npy",
        "world.npy",
        "identity.npy",
        "known.npy",
    ),  # fmt: skip
    2: ("version.npy", "mantissa.npy", "exponent.npy", "shape.npy", "world.npy", "identity.npy"),
    1: ("field.npy", "shape.npy", "world.npy"),
}
HEADER = 4096  # room for an .npy header
NAME_BYTES = 4 * 1024  # a world's name, as numpy stores it (4 bytes a character)
NAME_CHARS = 256  # the most of a world's name a file keeps (for messages; the identity decides)


def world_identity(cells: np.ndarray) -> str:
    """The SHA-256 (hex) of a world's map: its ``(rows, cols)`` cells, so walls, start,
    goal, key and doors. Two worlds share it only when their maps are the same."""
    rows = ["".join(str(c) for c in row) for row in np.asarray(cells)]
    text = f"{len(rows)}x{len(rows[0]) if rows else 0}\n" + "\n".join(rows)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def save_field(
    path: str | Path,
    name: str,
    space: StateSpace,
    field: Potentials | np.ndarray,
    identity: str = "",
    known: np.ndarray | None = None,
) -> None:
    """Store a learned potential ``(n_states,)`` (float64 or `Potentials`) with its
    world's name, shape and identity, and the known cells ``(rows, cols)`` bool of a world
    the agent did not know (None: the map was known), in format `VERSION`."""
    pots = field if isinstance(field, Potentials) else Potentials.from_float(field)
    cells = np.zeros(0, dtype=np.uint8)
    if known is not None:
        cells = np.asarray(known, dtype=bool).reshape(-1).astype(np.uint8)
        if cells.size != space.rows * space.cols:
            raise ValueError(f"known: {cells.size} cells, the space has {space.rows}x{space.cols}")
    buf = io.BytesIO()
    np.savez(
        buf,
        version=np.array([VERSION], dtype=np.int64),
        mantissa=np.asarray(pots.mantissa, dtype=np.float64),
        exponent=np.asarray(pots.exponent, dtype=np.int64),
        shape=np.array(space.shape, dtype=np.int64),
        world=np.array(str(name)[:NAME_CHARS]),  # any name: what is written can be read
        identity=np.array(identity),
        known=cells,
    )
    write_atomic(path, buf.getvalue())


def _bad(path: object, why: str) -> FieldFileError:
    return FieldFileError(f"{cut_path(path)}: not a field file written by --save-field ({why})")


def _expected(n: int) -> dict[str, tuple[str, tuple[int, ...] | None, int]]:
    """Each member's dtype kind(s), shape (None: checked later) and byte limit."""
    return {
        "version.npy": ("iu", (1,), 8),
        "mantissa.npy": ("f", None, n * 8),
        "exponent.npy": ("iu", None, n * 8),
        "field.npy": ("f", None, n * 8),
        "shape.npy": ("iu", None, 3 * 8),
        "world.npy": ("U", None, NAME_BYTES),
        "identity.npy": ("U", None, NAME_BYTES),
        "known.npy": ("iub", None, n),
    }


def load_field(
    path: str | Path, name: str, space: StateSpace, identity: str | None = None
) -> Potentials:
    """A field saved by `save_field` (any version), checked against ``space`` and,
    when both the file and the caller give one, the world's ``identity``
    (`world_identity`). Returns its `Potentials`, with ``source`` the path."""
    return _load(path, name, space, identity)[0]


def load_known(
    path: str | Path, name: str, space: StateSpace, identity: str | None = None
) -> np.ndarray | None:
    """The known cells ``(rows, cols)`` bool a field file remembers (`save_field`), checked
    as `load_field` checks the file; None when it remembers no map (a field learned with
    the map known, or a file of version 1 or 2)."""
    return _load(path, name, space, identity)[1]


def read_field(
    path: str | Path, name: str, space: StateSpace, identity: str | None = None
) -> tuple[Potentials, np.ndarray | None]:
    """`load_field` and `load_known` in one reading of the file: ``(potentials, known)``."""
    return _load(path, name, space, identity)


def _load(
    path: str | Path, name: str, space: StateSpace, identity: str | None
) -> tuple[Potentials, np.ndarray | None]:
    if not isinstance(path, str | os.PathLike):
        raise FieldFileError(
            f"load_field: path must be a file name (str or Path), not {type(path).__name__}"
        )
    p = Path(path)
    name = cut(str(name), 40, quote=False)  # a world's name may be any length
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise FieldFileError(f"{cut_path(p)}: no such field file") from None
    except OSError as exc:
        raise FieldFileError(
            f"{cut_path(p)}: cannot read the field file ({exc.strerror})"
        ) from None
    if not stat.S_ISREG(st.st_mode):
        raise FieldFileError(
            f"{cut_path(p)}: is not a regular file; give a field file from --save-field"
        )
    if st.st_size > MAX_FILE_BYTES:
        raise FieldFileError(
            f"{cut_path(p)}: is {size(st.st_size)}; field files are at most "
            f"{size_limit(MAX_FILE_BYTES)}"
        )
    try:
        with zipfile.ZipFile(p) as zf:
            arrays = _read_members(zf, p, name, space)
    except FieldFileError:
        raise
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, OverflowError) as exc:
        why = (
            "an array it holds cannot be read"
            if isinstance(exc, ValueError | OverflowError)
            else "a damaged or truncated archive"
        )
        raise _bad(p, why) from None
    known = None
    if "field" in arrays:  # version 1 (0.2.x): float64, converted exactly
        values = arrays["field"]
        _check_values(p, values, name, space, "field")
        pots = Potentials.from_float(values.astype(np.float64))
    else:
        version = int(arrays["version"][0])
        if version != (3 if "known" in arrays else 2):
            raise FieldFileError(
                f"{cut_path(p)}: is a field file of format version {version}; this apf-robot "
                f"reads versions 1 to {VERSION} (upgrade apf-robot, or learn the field again)"
            )
        if "known" in arrays:
            known = _check_known(p, arrays["known"], space)
        mant, expo = arrays["mantissa"], arrays["exponent"]
        _check_values(p, mant, name, space, "mantissa")
        if expo.shape != mant.shape:
            raise _bad(p, f"its exponent holds {expo.size} values, its mantissa {mant.size}")
        pots = Potentials(mant.astype(np.float64), expo.astype(np.int64))
        if not _canonical(pots):
            raise _bad(p, "its mantissas and exponents are not in canonical form")
        if int(pots.exponent.max(initial=0)) > MAX_EXPONENT:
            raise _bad(p, f"an exponent passes the limit 2^{MAX_EXPONENT.bit_length() - 1}")
        for text in ("world", "identity"):
            if arrays[text].shape != ():
                raise _bad(
                    p, f"its {text} is an array of shape {_short(arrays[text].shape)}, not one text"
                )
        stored = str(arrays["identity"][()])
        if identity and stored and stored != identity:
            raise FieldFileError(
                f"{cut_path(p)}: the field was learned on another world of the same size "
                f"({cut(str(arrays['world'][()]), 40)}, another map); learn it on {name}"
            )
    return Potentials(pots.mantissa, pots.exponent, source=str(p)), known


def _check_known(p: Path, cells: np.ndarray, space: StateSpace) -> np.ndarray | None:
    if cells.size == 0:
        return None
    if cells.shape != (space.rows * space.cols,):
        raise _bad(p, f"its known cells are {cells.size}, the world has {space.rows * space.cols}")
    if not np.isin(cells, (0, 1)).all():
        raise _bad(p, "its known cells hold values other than 0 and 1")
    known: np.ndarray = cells.astype(bool).reshape(space.rows, space.cols)
    return known


def _read_members(zf: zipfile.ZipFile, p: Path, name: str, space: StateSpace) -> dict[str, Any]:
    infos = zf.infolist()
    if len(infos) > 2 * len(MEMBERS[3]):
        raise _bad(p, f"it holds {len(infos):,} members; a field file holds at most seven")
    by_name = {i.filename: i for i in infos}
    version = next((v for v, names in MEMBERS.items() if sorted(by_name) == sorted(names)), None)
    if version is None:
        held = ", ".join(sorted(by_name)) or "nothing"
        raise _bad(p, f"it holds {held}; a field file holds {', '.join(MEMBERS[VERSION])}")
    for info in infos:
        if info.flag_bits & 0x1:
            raise _bad(p, f"its {info.filename} is encrypted; field files are never encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise _bad(
                p,
                f"its {info.filename} uses compression method {info.compress_type}; "
                "field files are stored or deflated",
            )
    expected = _expected(space.n)
    arrays: dict[str, np.ndarray] = {}
    order = ["shape.npy"] + [m for m in MEMBERS[version] if m != "shape.npy"]
    for member in order:
        kinds, shape, limit = expected[member]
        try:
            dtype, declared = _header(zf, member, p)
        except (ValueError, OverflowError, EOFError, SyntaxError):
            if by_name[member].file_size > limit + HEADER:
                raise _bad(
                    p,
                    f"its {member} declares {by_name[member].file_size} bytes, "
                    f"more than a field of {name} can need",
                ) from None
            raise
        if dtype.hasobject:
            raise _bad(p, f"its {member} holds Python objects")
        if dtype.kind not in kinds and member == "shape.npy":
            raise _bad(p, "its shape is not three whole numbers (planes, rows, cols)")
        if dtype.kind not in kinds:
            what = "real numbers" if kinds == "f" else "whole numbers" if "i" in kinds else "text"
            raise _bad(
                p,
                f"its {member[:-4]} holds {dtype}, not a 1-D array of {what}"
                + (" (field files hold float64)" if kinds == "f" else ""),
            )
        if kinds == "f" and dtype.itemsize != 8:
            raise _bad(p, f"its {member[:-4]} is {dtype}; field files hold float64")
        if shape is not None and declared != shape:
            raise _bad(p, f"its {member} has shape {declared}, not {shape}")
        if math.prod(declared) * dtype.itemsize > limit + HEADER:
            raise _bad(
                p, f"its {member} declares a {_short(declared)} array, more than {name} can need"
            )
        if by_name[member].file_size > limit + HEADER:
            raise _bad(
                p,
                f"its {member} declares {by_name[member].file_size} bytes, "
                f"more than a field of {name} can need",
            )
        with zf.open(member) as fh:
            arrays[member[:-4]] = np.lib.format.read_array(fh, allow_pickle=False)
        if member == "shape.npy":  # a field of another world is named as such
            _check_shape(p, arrays["shape"], name, space)
    return arrays


def _short(shape: tuple[int, ...]) -> str:
    text = str(shape)
    return text if len(text) <= 60 else f"{text[:40]}... ({len(text)} characters)"


def _header(zf: zipfile.ZipFile, member: str, p: Path) -> tuple[np.dtype, tuple[int, ...]]:
    """An ``.npy`` member's dtype and shape, read from its header alone."""
    fmt = np.lib.format
    with zf.open(member) as fh:
        version = fmt.read_magic(fh)
        reader = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, _, dtype = reader(fh)
    if not all(isinstance(d, int) and d >= 0 for d in shape):
        raise _bad(p, f"its {member} declares the shape {_short(shape)}")
    if len(shape) != 1 and member not in ("world.npy", "identity.npy"):
        raise _bad(p, f"its {member[:-4]} is {dtype} of shape {_short(shape)}, not a 1-D array")
    return dtype, tuple(shape)


def _check_values(p: Path, values: np.ndarray, name: str, space: StateSpace, what: str) -> None:
    planes, rows, cols = space.shape
    if values.shape != (space.n,):
        raise FieldFileError(
            f"{cut_path(p)}: holds {values.size} values, but {name} has {space.n} states "
            f"({planes} plane(s) of {rows}x{cols}); the file is damaged"
        )
    nan = np.isnan(values)
    if nan.any():
        raise FieldFileError(
            f"{cut_path(p)}: the field holds NaN at {int(nan.sum())} state(s); learn it again"
        )
    if not np.isfinite(values).any():
        raise FieldFileError(f"{cut_path(p)}: the field has no finite value; learn it again")
    if (values == -np.inf).any():
        raise FieldFileError(f"{cut_path(p)}: the field holds -inf; learn it again")


def _canonical(pots: Potentials) -> bool:
    """Whether stored potentials are in the canonical form the planner relies on."""
    f, e = pots.mantissa, pots.exponent
    a = np.abs(f)
    finite = np.isfinite(f)
    low = (e == 0) & ((a < 2.0**256) | ~finite)
    high = (e > 0) & finite & (a >= 2.0**-256) & (a < 2.0**256)
    return bool((low | high).all())


def _check_shape(p: Path, shape: np.ndarray, name: str, space: StateSpace) -> None:
    if shape.dtype.kind not in "iu" or shape.shape != (3,):
        raise _bad(p, "its shape is not three whole numbers (planes, rows, cols)")
    s = tuple(int(v) for v in shape)
    planes, rows, cols = space.shape
    if s != space.shape:
        raise FieldFileError(
            f"{cut_path(p)}: the field is for a {s[1]}x{s[2]} world with {s[0]} key plane(s); "
            f"{name} is {rows}x{cols} with {planes}; learn it on this world"
        )
