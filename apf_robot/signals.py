"""Stopping signals: cleanup that a signal must not cut short, and a signal whose exception
was swallowed on its way (raised in a garbage-collector hook), raised again.

A signal handler calls `held_signal`: inside a `shielded` block (closing a
recording, renaming a set of outputs into place) the signal is held and raised when the block
ends. `check_signals`, called between trials, raises a signal that arrived but never
reached the top.
"""

from __future__ import annotations

import contextlib
import signal
import sys
from collections.abc import Iterator
from typing import Any

from apf_robot.errors import Terminated

_shield: dict[str, Any] = {"depth": 0, "held": None, "pending": None}


def shielded() -> contextlib.AbstractContextManager[None]:
    """A block that a stopping signal must not cut short (closing a recording, renaming a
    set of outputs into place): a signal handler that calls `held_signal` inside it
    holds the signal instead of raising; when the block ends the held signal is raised
    again, unless an exception (the first signal's, say) is already on its way out."""

    @contextlib.contextmanager
    def block() -> Iterator[None]:
        _shield["depth"] += 1
        try:
            yield
        finally:
            _shield["depth"] -= 1
            held, _shield["held"] = _shield["held"], None
            if held is not None and _shield["depth"] == 0 and sys.exc_info()[0] is None:
                signal.raise_signal(held)

    return block()


def held_signal(signum: int) -> bool:
    """For a signal handler: True (and the signal held) inside a `shielded` block."""
    _shield["pending"] = signum
    if _shield["depth"]:
        _shield["held"] = _shield["held"] or signum
        return True
    return False


def pending_signal() -> int | None:
    """A stopping signal that arrived and was raised but never reached the top (an
    exception raised inside a callback that swallows exceptions, such as a garbage-collector
    hook); None once the command has handled it."""
    pending: int | None = _shield["pending"]
    return pending


def signal_handled() -> None:
    _shield["pending"] = None


def stop_exception(signum: int) -> BaseException:
    """What a stopping signal raises: KeyboardInterrupt for SIGINT, else
    [`Terminated`][apf_robot.errors.Terminated]."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def check_signals() -> None:
    """Raise a stopping signal again if its exception was swallowed on the way (raised in a
    garbage-collector hook, say): called between trials by the progress callbacks."""
    signum = pending_signal()
    if signum is not None:
        raise stop_exception(signum)
