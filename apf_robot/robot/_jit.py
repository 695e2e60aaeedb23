"""Compiling the robot's scalar kernels with numba, when it is there (a shim: the lead folds
it into one engine module).

:func:`jit` wraps a plain, numba-compatible function. On its first call the wrapper compiles
it with ``numba.njit(cache=True)`` when numba can be imported and the environment variable
``APF_ROBOT_JIT`` is not ``"0"``; otherwise the plain Python function runs. Compiling on the
first call, not at import, keeps numba's start-up (about half a second) out of every run
that never calls a kernel (a robot without a lidar).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any


def enabled() -> bool:
    """Whether kernels are compiled: numba imports and ``APF_ROBOT_JIT`` is not ``"0"``."""
    if os.environ.get("APF_ROBOT_JIT") == "0":
        return False
    import importlib.util

    return importlib.util.find_spec("numba") is not None


class Kernel:
    """A plain function that becomes its numba-compiled copy on first call.

    ``py_func`` is the plain function (as on a numba dispatcher); ``compiled`` says, once
    called, whether numba compiled it.
    """

    def __init__(self, fn: Callable[..., Any]):
        self.py_func = fn
        self.__name__ = fn.__name__
        self.__doc__ = fn.__doc__
        self._run: Callable[..., Any] | None = None
        self.compiled = False

    def __call__(self, *args: Any) -> Any:
        run = self._run
        if run is None:
            run = self._run = self._resolve()
        return run(*args)

    def _resolve(self) -> Callable[..., Any]:
        if not enabled():
            return self.py_func
        from apf_robot.grid.kernels import _import_numba  # skips numba's BLAS probe in the CLI

        numba = _import_numba()
        self.compiled = True
        dispatcher: Callable[..., Any] = numba.njit(cache=True)(self.py_func)
        return dispatcher


def jit(fn: Callable[..., Any]) -> Kernel:
    """``fn`` compiled by numba on its first call when numba imports and ``APF_ROBOT_JIT !=
    "0"``, else ``fn`` itself (see the module docstring)."""
    return Kernel(fn)
