"""The build's one extra step: compile the grid's kernels ahead of time
(:mod:`apf_robot.grid.aot`) so that short runs need not start numba.

A wheel gets the extension module inside it (and becomes a platform wheel); an editable
install (``pip install -e .``) gets it in the source tree, beside ``apf_robot/grid/aot.py``,
where builds from other source are removed. When the compilation fails (no C compiler, a
platform numba does not support), the build goes on without it and says so: every run
then uses numba's just-in-time kernels or plain Python, with the same results.
"""

from __future__ import annotations

import importlib
import sys
import tempfile
import types
from pathlib import Path
from typing import Any

from hatchling.builders.hooks.plugin.interface import BuildHookInterface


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

    def initialize(self, version: str, build_data: dict[str, Any]) -> None:
        if self.target_name != "wheel":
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
            self.app.display_warning(
                f"apf-robot: the kernels were not compiled ahead of time "
                f"({type(exc).__name__}: {exc}); runs will use numba's just-in-time kernels "
                "or plain Python (same results; a short run starts slower)"
            )
        finally:
            for k in [k for k in sys.modules if k.split(".")[0] == "apf_robot"]:
                del sys.modules[k]
            sys.modules.update(saved)
