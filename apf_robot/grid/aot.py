"""The grid's kernels compiled ahead of time, at install, into an extension module that
runs without importing numba.

A fresh process that imports numba and loads its cached kernels pays about 0.6 s before
its first decision (measured on this project's 2-core machine), several times what a
short batch such as ``apf-robot table1 key_door`` spends learning. This module compiles
the same kernels (:data:`apf_robot.grid.kernels.MANY`, from the same source, by numba's
ahead-of-time compiler ``numba.pycc``) once, when the package is built
(``hatch_build.py``), into ``apf_robot/grid/_aot_<tag>``, a module that needs only
numpy at run time. ``<tag>`` is a hash of the kernels' source
(:func:`apf_robot.grid.kernels.source_tag`) and of the argument types each kernel is
built for (:data:`SIGNATURES`): a module built from other source or for other types is
never found, so a stale build can never run (the runs then use numba's just-in-time
copies, or plain Python).

The ahead-of-time copies run on one core (``numba.pycc`` has no ``prange``); each
kernel exists for both index widths a model's ``next_state`` may have (int32, int64),
named ``<kernel>_i4`` and ``<kernel>_i8``. :func:`kernel` checks every argument's type
against :data:`SIGNATURES` before a call, and answers None when they do not match, so a
call never fails inside the extension.

Build it by hand with ``python -m apf_robot.grid.aot DIR`` (it needs numba and a C
compiler); ``pip install`` does it when both are there, and goes on without it when not.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.machinery
import importlib.util
import inspect
import sys
import types
from pathlib import Path
from typing import Any

import numpy as np

from apf_robot.grid import kernels as K

HERE = Path(__file__).parent  # where an install puts the module

# Every kernel's leading arguments (a learner's Tables.before), in order: "X" the model's
# index array (next_state, flat), a dtype code with ":1" or ":2" a C-contiguous array of that
# many dimensions, a bare dtype code a scalar. run_kernel adds the tail (rows, us, st, out,
# path, used) and, for a kernel that takes one, a scratch row (codes()).
SIGNATURES: dict[str, tuple[str, ...]] = {
    # nxt, blk, terminal, mant, expo, n_actions, start, limits, v
    "waterflow_many": ("X", "b1:1", "i1:1", "f8:2", "i8:2", "i8", "i8", "i8:1", "f8"),
    # nxt, blk, terminal, n_actions, start, limits
    "random_walk_many": ("X", "b1:1", "i1:1", "i8", "i8", "i8:1"),
    # nxt, terminal, nbr_u, low, pit, n_actions, start, limits
    "plain_descent_many": ("X", "i1:1", "f8:1", "f8:1", "b1:1", "i8", "i8", "i8:1"),
    # nxt, cost, terminal, h, n_actions, start, limits
    "lrta_many": ("X", "f8:1", "i1:1", "f8:2", "i8", "i8", "i8:1"),
    # nxt, blk, terminal, q, reward_of, cont, n_actions, start, limits, alpha, eps,
    # greedy_trial
    "q_many": ("X", "b1:1", "i1:1", "f8:2", "f8:1", "f8:1", "i8", "i8", "i8:1", "f8", "f8", "i8"),
}
_TAIL = ("i8:1", "f8:2", "i8:2", "i8:2", "i8:2", "i8:1")
INDEX_WIDTHS = ("i4", "i8")
_DTYPES = {"b1": "bool", "i1": "int8", "i4": "int32", "i8": "int64", "f8": "float64"}


def module_name() -> str:
    """The extension module's name for this source and these signatures: ``_aot_`` and 12
    hex digits of a hash of :func:`~apf_robot.grid.kernels.source_tag` and
    :func:`exports` (an edit of :data:`SIGNATURES` alone must not find the former build,
    whose functions unbox other types)."""
    key = K.source_tag() + repr(sorted(exports().items()))
    return f"_aot_{hashlib.sha1(key.encode()).hexdigest()[:12]}"


def codes(name: str) -> tuple[str, ...]:
    """All of kernel ``name``'s arguments: :data:`SIGNATURES`, the tail run_kernel adds,
    and a scratch row for a kernel whose last parameter is ``scratch`` (the kernel's own
    signature says so, as its learner's ``Tables(scratch=...)`` does)."""
    params = list(inspect.signature(getattr(K, name)).parameters)
    return (*SIGNATURES[name], *_TAIL, *(("f8:2",) if params[-1] == "scratch" else ()))


def exports() -> dict[str, str]:
    """Every function the module holds, ``<kernel>_<index width>``, with its numba
    signature (:func:`codes`)."""
    return {
        f"{name}_{index}": _numba_signature(codes(name), index)
        for name in SIGNATURES
        for index in INDEX_WIDTHS
    }


def built_in(directory: str | Path) -> Path | None:
    """The module built from this source for this interpreter in ``directory``, or None.
    Only this interpreter's extension suffixes count: a source tree shared by several
    Pythons holds one build for each (``_aot_<tag>.cpython-312-…so`` beside ``-311-``)."""
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        path = Path(directory) / (module_name() + suffix)
        if path.is_file():
            return path
    return None


def _numba_signature(codes: tuple[str, ...], index: str) -> str:
    def one(code: str) -> str:
        dtype, _, ndim = code.replace("X", f"{index}:1").partition(":")
        if not ndim:
            return dtype
        return f"{dtype}[{', '.join([':'] * (int(ndim) - 1) + ['::1'])}]"

    return f"void({', '.join(one(c) for c in codes)})"


def build(out_dir: str | Path) -> Path:
    """Compile every kernel ahead of time into ``out_dir/<module_name()><suffix>`` and
    return its path. Needs numba (``numba.pycc``) and a C compiler; about half a minute."""
    import warnings

    with warnings.catch_warnings():  # numba.pycc is "pending deprecation" since 0.57
        warnings.simplefilter("ignore")
        from numba.pycc import CC

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cc = CC(module_name())
    cc.output_dir = str(out_dir)
    cc.verbose = False
    copies = K.numba_copies(parallel=False, cache=False)
    for export, signature in exports().items():
        cc.export(export, signature)(copies[export.rsplit("_", 1)[0]].py_func)
    cc.compile()
    built = built_in(out_dir)
    if built is None:
        raise RuntimeError(f"numba.pycc wrote no module {module_name()} in {out_dir}")
    return built


def refresh(directory: str | Path = HERE) -> Path:
    """Make sure ``directory`` holds the module built from this source, as an editable
    install does (``hatch_build.py``): build it unless it is there for this interpreter
    (:func:`built_in`), and remove builds of other source. Returns its path."""
    directory = Path(directory)
    for old in directory.glob("_aot_*"):
        if not old.name.startswith(module_name() + "."):
            old.unlink()
    built = built_in(directory) or build(directory)
    _LOADED.clear()
    importlib.invalidate_caches()
    return built


_LOADED: dict[str, types.ModuleType | None] = {}


def load(directory: str | Path | None = None) -> types.ModuleType | None:
    """The extension module built from this source, or None when there is none: in
    ``directory`` when given, else in this package (where an install puts it)."""
    key = str(directory)
    if key in _LOADED:
        return _LOADED[key]
    module: types.ModuleType | None = None
    if directory is None:
        try:
            module = importlib.import_module(f"apf_robot.grid.{module_name()}")
        except ImportError:
            module = None
    else:
        found = built_in(directory)
        if found is not None:
            spec = importlib.util.spec_from_file_location(module_name(), found)
            if spec is not None and spec.loader is not None:
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
    _LOADED[key] = module
    return module


def _matches(code: str, arg: Any, index: str) -> bool:
    """Whether ``arg`` is what the extension's argument ``code`` unboxes without a copy or a
    conversion: a number of exactly that type (a Python int within int64 or an
    ``np.int64``; a Python float or an ``np.float64``), or a C-contiguous array of that
    dtype and dimension. A float32 or int32 scalar is refused: the extension would widen
    it, where the plain-Python copy computes in its own width; a Python int beyond int64
    would fail inside the call."""
    dtype, _, ndim = code.replace("X", f"{index}:1").partition(":")
    if not ndim:
        if dtype == "i8":
            if isinstance(arg, bool) or not isinstance(arg, int | np.int64):
                return False
            return -(2**63) <= int(arg) < 2**63
        return isinstance(arg, float)  # np.float64 is a float; float32 is not
    return (
        isinstance(arg, np.ndarray)
        and arg.dtype == _DTYPES[dtype]
        and arg.ndim == int(ndim)
        and arg.flags.c_contiguous
    )


def _index_width(nxt: Any) -> str | None:
    dtype = getattr(nxt, "dtype", None)
    return next((w for w in INDEX_WIDTHS if dtype == _DTYPES[w]), None)


def _mismatch(want: tuple[str, ...], args: tuple) -> str | None:
    """None when ``args`` are exactly what the codes ``want`` describe (:func:`_matches`,
    index width from ``args[0]``), else what differs first, as a phrase."""
    index = _index_width(args[0]) if args else None
    if index is None or len(args) != len(want):
        return f"{len(args)} arguments, built ahead of time for {len(want)}"
    for k, (c, a) in enumerate(zip(want, args, strict=True)):
        if not _matches(c, a, index):
            got = f"{a.dtype} {a.ndim}-D" if isinstance(a, np.ndarray) else type(a).__name__
            return f"argument {k} is {got}, not {c} as built ahead of time"
    return None


def kernel(name: str, before: tuple, module: types.ModuleType | None = None):
    """The ahead-of-time copy of kernel ``name`` for leading arguments ``before`` (a
    learner's :attr:`Tables.before <apf_robot.grid.runner.Tables>`), or None when there is
    no module or an argument's type or layout differs from :data:`SIGNATURES` (the caller
    then runs another copy). ``module`` defaults to :func:`load` ``()``. Each call's whole
    argument list is checked again by :func:`check_call`."""
    module = module if module is not None else load()
    if module is None or _mismatch(SIGNATURES[name], before) is not None:
        return None
    return getattr(module, f"{name}_{_index_width(before[0])}")


def check_call(name: str, args: tuple) -> None:
    """Refuse a call of kernel ``name``'s ahead-of-time copy whose arguments (all of them,
    the tail run_kernel builds included) are not what it was built for: numba's unboxing
    checks an array's item size only, so a wrong dimension or layout would read memory
    wrongly, silently. RuntimeError: a bug in the caller, never a user's input."""
    why = _mismatch(codes(name), args)
    if why is not None:
        raise RuntimeError(f"{name}: {why}")


# how to get the module, said once for --version, --check and jit="aot"
BUILD_HINT = (
    "reinstall the package (pip install -e . in a clone) without APF_ROBOT_AOT=0, or run "
    "python -m apf_robot.grid.aot with numba installed"
)


def status() -> str:
    """One line: whether the kernels were compiled ahead of time for this source, and
    which copy runs when they were not (``apf-robot --version`` prints it)."""
    if load() is not None:
        return "grid kernels compiled ahead of time"
    other = "numba's" if K.have_numba() else "plain Python's (numba is not installed)"
    return (
        f"grid kernels not compiled ahead of time: runs use {other}; to compile them, {BUILD_HINT}"
    )


def main(argv: list[str] | None = None) -> int:
    """``python -m apf_robot.grid.aot [DIR | --check]``: build the module into DIR (default:
    this package, as an editable install does); ``--check`` exits 1 when the package has
    no module built from this source (CI runs it after the install)."""
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) > 1 or argv[:1] in (["-h"], ["--help"]):
        print("usage: python -m apf_robot.grid.aot [DIR | --check]", file=sys.stderr)
        return 2
    if argv == ["--check"]:
        module = load()
        if module is None:
            print(f"apf_robot.grid.aot: no {module_name()} in {HERE}: {status()}", file=sys.stderr)
            return 1
        print(module.__file__)
        return 0
    try:
        import numba.pycc  # noqa: F401
    except ImportError as exc:
        print(
            f"apf_robot.grid.aot: cannot compile: {exc} (pip install numba setuptools, with a "
            "C compiler, then run this again)",
            file=sys.stderr,
        )
        return 2
    print(refresh(argv[0]) if argv else refresh())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
