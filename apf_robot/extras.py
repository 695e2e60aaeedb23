"""Optional libraries (the extras): a use of one that is not installed is refused."""

from __future__ import annotations

from apf_robot.errors import InputError


def require(module: str, extra: str, what: str) -> None:
    """Refuse, as bad input (exit 2), a use of an optional library that is not installed:
    ``what`` needs ``module``, which the ``extra`` brings."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise InputError(
            f"{what} needs {module}, which is not installed: pip install 'apf-robot[{extra}]'"
        )
