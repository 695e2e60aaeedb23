"""The build's one extra step: compile the grid's kernels ahead of time
(:mod:`apf_robot.grid.aot`) so that short runs need not start numba.

A wheel gets the extension module inside it (and becomes a platform wheel); an editable
install (``pip install -e .``) gets it in the source tree, beside ``apf_robot/grid/aot.py``,
where builds from other source are removed.

The compilation needs numba (and setuptools, for ``numba.pycc``) in the build environment:
:meth:`AheadOfTimeKernels.dependencies` asks pip for them only on an interpreter numba
publishes wheels for (:func:`numba_has_wheels`), since elsewhere pip would try to build
numba from source and fail the whole install. ``APF_ROBOT_AOT=0`` skips the step (``1``,
the default, compiles where numba has wheels). When it is skipped or fails (no C compiler),
the build goes on without it, with a one-line warning that pip shows only with ``-v``:
every run then uses numba's just-in-time kernels or plain Python, with the same results,
and ``python -m apf_robot.grid.aot --check`` says so.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import platform
import sys
import tempfile
import types
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

BUILD_REQUIRES = ["numba>=0.60", "numpy>=1.26", "setuptools>=61"]


def wanted() -> bool:
    """``APF_ROBOT_AOT``: ``1`` (or unset) compiles the kernels ahead of time where numba
    has wheels, ``0`` never. Any other value stops the build with one line (SystemExit:
    pip shows its message alone, where an exception showed a traceback)."""
    text = os.environ.get("APF_ROBOT_AOT", "1").strip()
    if text not in ("0", "1"):
        raise SystemExit(
            f"APF_ROBOT_AOT={text[:40]!r}: must be 1 (compile the grid's kernels ahead of "
            "time, the default) or 0 (do not), e.g. APF_ROBOT_AOT=0 pip install -e ."
        )
    return text == "1"


def numba_has_wheels() -> bool:
    """Whether this interpreter is one numba publishes wheels for: 64-bit CPython 3.10 to
    3.15 on glibc Linux (x86_64, aarch64), macOS on arm64, or Windows on AMD64. A newer
    Python, musl Linux (Alpine), PyPy, 32-bit builds and Intel macOS (numba's last wheels
    there are 0.62's) are left out: there the build goes on without the kernels."""
    if platform.python_implementation() != "CPython" or sys.maxsize < 2**32:
        return False
    if not (3, 10) <= sys.version_info[:2] <= (3, 15):
        return False
    machine = platform.machine().lower()
    if sys.platform.startswith("linux"):
        return machine in ("x86_64", "aarch64") and platform.libc_ver()[0] == "glibc"
    if sys.platform == "darwin":
        return machine == "arm64"
    if sys.platform == "win32":
        return machine == "amd64"
    return False


def _import_aot(root: Path) -> types.ModuleType:
    """apf_robot.grid.aot from the source tree, without running ``apf_robot/__init__.py``
    (it imports the whole package, whose dependencies the build environment lacks). An
    apf_robot imported in this process already (an installed one) is dropped first, or its
    modules would stand in for the tree's; the caller puts it back."""
    for name in [n for n in sys.modules if n.split(".")[0] == "apf_robot"]:
        del sys.modules[name]
    package = types.ModuleType("apf_robot")
    package.__path__ = [str(root / "apf_robot")]
    sys.modules["apf_robot"] = package
    return importlib.import_module("apf_robot.grid.aot")


class AheadOfTimeKernels(BuildHookInterface):
    PLUGIN_NAME = "custom"

    def dependencies(self) -> list[str]:
        """What the build environment needs for the compilation (none where it is skipped)."""
        return BUILD_REQUIRES if wanted() and numba_has_wheels() else []

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel":
            return
        if not wanted():
            self.app.display_info("apf-robot: APF_ROBOT_AOT=0: kernels not compiled ahead of time")
            return
        if not numba_has_wheels() and importlib.util.find_spec("numba") is None:
            self.app.display_warning(
                "apf-robot: kernels not compiled ahead of time: numba publishes no wheels for "
                f"this interpreter ({platform.python_implementation()} "
                f"{platform.python_version()}, {sys.platform} {platform.machine()}); runs "
                "will use plain Python, or numba's just-in-time kernels if you install numba"
            )
            return
        root = Path(self.root)
        grid = root / "apf_robot" / "grid"
        saved = {k: m for k, m in sys.modules.items() if k.split(".")[0] == "apf_robot"}
        try:
            aot = _import_aot(root)
            name = aot.module_name()
            if version == "editable":
                aot.refresh(grid)
            else:
                built = aot.build(tempfile.mkdtemp(prefix="apf-robot-aot-"))
                build_data["force_include"][str(built)] = f"apf_robot/grid/{built.name}"
                build_data["pure_python"] = False
                build_data["infer_tag"] = True
            self.app.display_info(f"apf-robot: kernels compiled ahead of time ({name})")
        except Exception as exc:  # the package works without them: say so and go on
            why = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]  # one line
            self.app.display_warning(
                f"apf-robot: the kernels were not compiled ahead of time ({why}); runs will "
                "use numba's just-in-time kernels or plain Python (same results; a short run "
                "starts slower)"
            )
        finally:
            for k in [k for k in sys.modules if k.split(".")[0] == "apf_robot"]:
                del sys.modules[k]
            sys.modules.update(saved)
