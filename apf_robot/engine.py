"""The engine: which copy of the package's plain kernels runs, numba's or plain Python's,
chosen here and nowhere else.

Every kernel (the grid's learners in `apf_robot.grid.kernels`, and any plain scalar
function wrapped by `jit`) is written once, as plain Python on scalars and arrays.
It runs either as it is (``"python"``) or compiled by numba (``"numba"``); both copies make
the same decisions, bit for bit (tested). Every public function that runs kernels takes
the same parameter, ``engine``:

- ``"auto"`` (the default): numba's copy where numba can be imported, plain Python where
  it cannot. A grid run starts in plain Python and moves to numba's copy after
  `JIT_AFTER` decisions (unless numba is loaded in the process already), so a short
  run never pays numba's start-up;
- ``"python"``: plain Python throughout;
- ``"numba"``: numba's copy from the first decision; an [`InputError`][apf_robot.errors.InputError]
  when numba cannot be used here.

The environment variable ``APF_ROBOT_JIT`` is ``1`` (the default: as above) or ``0``:
numba is never imported, ``"auto"`` means plain Python and ``"numba"`` is refused. A grid
run reads it when it chooses its copy; a `jit` kernel called outside a `using` block
reads it at its first call and keeps that copy for the process. Any other value is an
[`InputError`][apf_robot.errors.InputError].

numba keeps each compilation in its own disk cache (``cache=True``): in ``__pycache__``
beside the source when that is writable, else in numba's user cache directory;
``NUMBA_CACHE_DIR`` overrides both. Where no cache can be written (a read-only install
with an unwritable ``NUMBA_CACHE_DIR``) the kernels are compiled in memory for the process
and `describe` says so.
"""

from __future__ import annotations

import contextlib
import contextvars
import functools
import hashlib
import importlib.util
import os
import sys
import types
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal, ParamSpec, TypeVar, cast

from apf_robot.errors import InputError

Engine = Literal["auto", "python", "numba"]
ENGINES: tuple[str, ...] = ("auto", "python", "numba")
ENV = "APF_ROBOT_JIT"

# "auto" runs a grid run's first decisions in plain Python and moves to numba's copy after
# this many: a fresh process pays numba's import and cache load once it does (docs/speed.md
# has the break-even measured), so a demo or a test never starts numba.
JIT_AFTER = 200_000

# the old names of `engine` and what their values meant, for the error that replaces them
_OLD = {
    "single": {None: "auto", False: "auto", "python": "python", "jit": "numba", "aot": "numba"},
    "jit": {None: "auto", False: "python", True: "numba", "aot": "numba"},
}


def check(engine: object, where: str = "engine") -> Engine:
    """``engine`` if it is one of `ENGINES`.

    Args:
        engine: the value given.
        where: the function or option it was given to, for the message.

    Returns:
        The engine, typed.

    Raises:
        InputError: any other value (a bool, a misspelling), in one line.
    """
    if isinstance(engine, str) and engine in ENGINES:
        return cast(Engine, engine)
    raise InputError(
        f"{where}: engine={engine!r} is not one of 'auto', 'python', 'numba' "
        "(auto: numba where it imports, else plain Python)"
    )


def jit_allowed() -> bool:
    """``APF_ROBOT_JIT``: True for ``1`` or unset, False for ``0``.

    Raises:
        InputError: any other value, naming the variable and its two values.
    """
    text = os.environ.get(ENV, "1")
    if text not in ("0", "1"):
        raise InputError(
            f"{ENV}={text[:40]!r}: must be 1 (compile the kernels with numba where it "
            "imports, the default) or 0 (plain Python only)"
        )
    return text == "1"


@functools.cache
def _numba_problem() -> str | None:
    """Why numba cannot be used in this process (None when it can): asked once, since a
    failed import is not cached by Python. Imports numba (its start-up) when installed."""
    if importlib.util.find_spec("numba") is None:
        return "numba is not installed (pip install numba)"
    try:
        import numba  # noqa: F401
    except Exception as exc:  # a broken install: an ImportError, or numba's own check
        return f"numba cannot be imported ({' '.join(str(exc).split())[:200]})"
    return None


def numba_usable() -> bool:
    """Whether numba's copies can run here: ``APF_ROBOT_JIT`` allows it and numba imports
    (imported by this call when it is not yet)."""
    return jit_allowed() and _numba_problem() is None


def numba_loaded() -> bool:
    """Whether numba is imported in this process already (its start-up is then paid)."""
    return "numba" in sys.modules


def start(engine: Engine, where: str = "engine") -> Literal["python", "numba"]:
    """The copy a run of kernels starts on.

    Args:
        engine: the caller's choice (`ENGINES`).
        where: the function it was given to, for messages.

    Returns:
        ``"numba"`` for ``engine="numba"``, and for ``"auto"`` when numba is loaded in the
        process already and usable; ``"python"`` otherwise (``"auto"`` may still move to
        numba's copy later: `moves_to_numba`).

    Raises:
        InputError: an unknown engine; ``"numba"`` where numba cannot be used (why, and
            the fix), or with ``APF_ROBOT_JIT=0``; a bad ``APF_ROBOT_JIT``.
    """
    engine = check(engine, where)
    allowed = jit_allowed()
    if engine == "numba":
        if not allowed:
            raise InputError(f"{where}: engine='numba' but {ENV}=0 forbids numba; unset {ENV}")
        problem = _numba_problem()
        if problem is not None:
            raise InputError(f"{where}: engine='numba': {problem}; or use engine='auto'")
        return "numba"
    if engine == "auto" and allowed and numba_loaded() and _numba_problem() is None:
        return "numba"
    return "python"


def moves_to_numba(engine: Engine, current: str, decisions: int) -> bool:
    """Whether a run chosen ``engine`` and on copy ``current`` moves to numba's copy now,
    after ``decisions`` decisions: ``"auto"`` does after `JIT_AFTER` where numba is
    usable."""
    return engine == "auto" and current == "python" and decisions >= JIT_AFTER and numba_usable()


def default() -> Literal["python", "numba"]:
    """The copy a kernel wrapped by `jit` runs: numba's where it is usable, else
    plain Python."""
    return "numba" if numba_usable() else "python"


P = ParamSpec("P")
R = TypeVar("R")


def takes_engine(fn: Callable[P, R]) -> Callable[P, R]:
    """Decorate a public function with an ``engine`` parameter: its value is checked before
    any work (`check`), and the old spellings ``single=`` and ``jit=`` are refused
    with an [`InputError`][apf_robot.errors.InputError] naming the new one."""

    @functools.wraps(fn)
    def call(*args: P.args, **kwargs: P.kwargs) -> R:
        for old, meaning in _OLD.items():
            if old in kwargs:
                value = kwargs[old]
                try:
                    new = meaning.get(value, None)  # type: ignore[call-overload]
                except TypeError:  # an unhashable value
                    new = None
                hint = f"engine={new!r}" if new else "engine='auto', 'python' or 'numba'"
                raise InputError(f"{fn.__name__}: {old}= is gone; use {hint}")
        if "engine" in kwargs:
            check(kwargs["engine"], fn.__name__)
        return fn(*args, **kwargs)

    return call


def describe() -> str:
    """One line: which engine runs and why (``apf-robot --version`` prints it). Imports
    numba to know whether it imports."""
    try:
        allowed = jit_allowed()
    except InputError as exc:
        return f"engine: unknown ({exc})"
    if not allowed:
        return f"engine: python ({ENV}=0)"
    problem = _numba_problem()
    if problem is not None:
        return f"engine: python ({problem})"
    import numba

    return f"engine: numba {numba.__version__} ({_cache_where()})"


def _cache_where() -> str:
    where = os.environ.get("NUMBA_CACHE_DIR")
    if _UNCACHED:
        return f"kernels compiled in memory, no disk cache ({_UNCACHED[0]})"
    if where:
        return f"cache in NUMBA_CACHE_DIR={where}"
    return "numba's disk cache beside the source, or its user cache directory"


# --------------------------------------------------------------------- numba's copies

_COPIES: dict[tuple[Callable[..., Any], bool, bool], Any] = {}
_UNCACHED: list[str] = []  # why numba's disk cache could not be used, once it could not


def _callees(fn: types.FunctionType) -> dict[str, types.FunctionType]:
    """The package's plain functions ``fn`` calls by a global name (its kernels' helpers),
    by that name; a `jit` wrapper counts as its function."""
    out: dict[str, types.FunctionType] = {}
    for name in fn.__code__.co_names:
        value = fn.__globals__.get(name)
        if isinstance(value, Jit):
            value = value.py_func
        if (
            isinstance(value, types.FunctionType)
            and value is not fn
            and (value.__module__ or "").split(".")[0] == "apf_robot"
        ):
            out[name] = value
    return out


def _sources(fn: types.FunctionType, seen: set[str] | None = None) -> set[str]:
    """The source files of ``fn`` and of every package function it calls, transitively."""
    seen = set() if seen is None else seen
    seen.add(fn.__code__.co_filename)
    for callee in _callees(fn).values():
        if callee.__code__.co_filename not in seen:
            _sources(callee, seen)
    return seen


@functools.cache
def _tag(files: frozenset[str]) -> str:
    """12 hex digits of a hash of ``files``' contents: part of every compiled copy's name,
    since numba's disk cache notices changes only in the file of the function it compiles,
    and a kernel has its helpers from other files compiled into it."""
    digest = hashlib.sha1()
    for f in sorted(files):
        digest.update(Path(f).read_bytes())
    return digest.hexdigest()[:12]


def numba_copy(fn: Callable[..., Any], parallel: bool = False, inline: bool = False) -> Any:
    """numba's compiled copy of plain function ``fn``, from numba's disk cache when it
    holds one.

    Every package function ``fn`` calls by a global name is compiled too and called in
    its place (transitively), so a kernel and its helpers stay plain Python in the source.
    Those callees are inlined into their caller at numba's IR level (``inline="always"``):
    numba compiles each function into a library of its own, and a call across libraries is
    not inlined by LLVM, which made the water-flow kernel's call of `decide_scaled` (and its
    helpers) cost about half as much again as the rule written out in its loop
    (docs/speed.md). Inlining changes no arithmetic: the copies' decisions stay equal to the
    plain functions', bit for bit (tested).

    Args:
        fn: a plain function (or a `jit` wrapper's).
        parallel: compile ``fn``'s ``prange`` (a global it names; ``range`` in plain
            Python) as numba's parallel loop, spreading it over the cores.
        inline: the copy a caller inlines (``fn`` is a callee), not one called on its own.

    Returns:
        A numba dispatcher, compiled for each argument type at its first call.

    Raises:
        ImportError: numba is not installed (callers ask `start` first).
    """
    key = (fn, parallel, inline)
    if key not in _COPIES:
        _COPIES[key] = _compile(cast(types.FunctionType, fn), parallel, inline)
    return _COPIES[key]


def _compile(fn: types.FunctionType, parallel: bool, inline: bool) -> Any:
    import numba

    glob = dict(fn.__globals__)
    for name, callee in _callees(fn).items():
        glob[name] = numba_copy(callee, inline=True)
    if parallel:
        glob["prange"] = numba.prange
    copy = types.FunctionType(fn.__code__, glob, fn.__name__, fn.__defaults__, fn.__closure__)
    tag = _tag(frozenset(_sources(fn) | {__file__}))  # this file: how they are compiled
    copy.__qualname__ = (
        f"{fn.__qualname__}_{tag}{'_par' if parallel else ''}{'_in' if inline else ''}"
    )
    copy.__module__ = fn.__module__
    copy.__doc__ = fn.__doc__
    how: Literal["always", "never"] = "always" if inline else "never"
    if not _UNCACHED:
        try:
            return numba.njit(cache=True, parallel=parallel, inline=how)(copy)
        except RuntimeError as exc:  # "cannot cache function ...: no locator available"
            _UNCACHED.append(" ".join(str(exc).split())[:200])
    return numba.njit(cache=False, parallel=parallel, inline=how)(copy)


# the copy `jit` kernels run inside `using` (None: the process's, `default`)
_USING: contextvars.ContextVar[str | None] = contextvars.ContextVar(
    "apf_robot_engine", default=None
)


@contextlib.contextmanager
def using(engine: Engine, where: str = "engine") -> Iterator[None]:
    """Run the `jit` kernels called inside on ``engine``'s copy: a public function's
    ``engine=`` for the kernels it does not run through `start` (the robot's lidar and
    particle filter).

    Args:
        engine: ``"auto"`` (the process's copy, `default`), ``"python"`` or ``"numba"``.
        where: the function it was given to, for messages.

    Raises:
        InputError: as `start`, before anything runs.
    """
    copy = None if check(engine, where) == "auto" else start(engine, where)
    token = _USING.set(copy)
    try:
        yield
    finally:
        _USING.reset(token)


class Jit:
    """A plain kernel that runs as numba's compiled copy when the engine is numba, as
    itself when it is plain Python (`jit`). The choice is made at its first call
    (`default`), so importing a module of such kernels never imports numba; inside
    `using` the caller's engine chooses instead."""

    def __init__(self, fn: Callable[..., Any]):
        self.py_func = fn
        self._run: Callable[..., Any] | None = None
        functools.update_wrapper(self, fn)

    def __call__(self, *args: Any) -> Any:
        forced = _USING.get()
        if forced is not None:
            return (self.py_func if forced == "python" else numba_copy(self.py_func))(*args)
        if self._run is None:
            self._run = numba_copy(self.py_func) if default() == "numba" else self.py_func
        return self._run(*args)

    @property
    def engine(self) -> str | None:
        """``"numba"`` or ``"python"`` once called, None before."""
        if self._run is None:
            return None
        return "python" if self._run is self.py_func else "numba"


def jit(fn: Callable[..., Any]) -> Jit:
    """Wrap a plain scalar kernel (numpy arrays, numbers, ``math``; no Python objects) so
    that it runs compiled by numba (``numba.njit(cache=True)``) when the engine is numba,
    and as itself when it is plain Python.

    Package functions it calls by a global name are compiled with it (`numba_copy`),
    `jit`-wrapped or not. Positional arguments only.

    Args:
        fn: the kernel.

    Returns:
        The wrapped kernel (`Jit`); ``.py_func`` is ``fn`` itself.
    """
    return Jit(fn)
