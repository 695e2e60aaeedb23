"""The two kinds of error a user sees, each told in one line.

- :class:`InputError`: bad input, found before any work. Every error that a user's input
  causes (a world file, a field file, a sweep spec, an output path, a command-line value, an
  environment variable, a run too large for the memory budget) is one, whose ``str()`` is one
  line naming the file or option, the place and the fix. The command line prints it and
  exits with status 2.
- :class:`Fault`: something failed after the work started (a full disk, a lost cluster):
  one line naming what failed, and nothing left that could be mistaken for a result. The
  command line prints it and exits with status 1.

Anything else is an internal error (status 1, "internal error: ...").
"""

from __future__ import annotations

import re


def one_line(text: str) -> str:
    """``text`` with control characters, line breaks and other unprintable characters
    escaped (``\\n``, ``\\x1b``, ``\\u2028``), so that it prints as one line and sends
    nothing to the terminal but text."""
    text = str(text)
    if text.isprintable():
        return text
    return "".join(c if c.isprintable() else c.encode("unicode_escape").decode() for c in text)


def closest(word: str, valid) -> str | None:
    """The valid name most like ``word`` (a misspelling's likely intent), or None."""
    import difflib

    found = difflib.get_close_matches(str(word), [str(v) for v in valid], n=1, cutoff=0.6)
    return found[0] if found else None


def suggest(word: str, valid, otherwise: str = "") -> str:
    """``did you mean 'x'?`` for the closest valid name, else ``otherwise``."""
    close = closest(word, valid)
    return f"did you mean '{close}'?" if close else otherwise


_QUOTED_CHAR = re.compile(r"'([^\x00-\x7f])'")


def code_points(text: str) -> str:
    """A single quoted character outside ASCII followed by its code point: ``'\u0405'`` is
    shown ``'Ѕ' (U+0405)``, so a look-alike (a Cyrillic Ѕ, a fullwidth Ｇ, a lone
    combining accent) can be told from the letter it imitates."""
    return _QUOTED_CHAR.sub(lambda m: f"'{m.group(1)}' (U+{ord(m.group(1)):04X})", text)


class InputError(ValueError):
    """Bad input; ``str(err)`` is a one-line, user-facing message: whatever the message
    quotes (a key, a file name from the input) is escaped to keep it one line, and a quoted
    non-ASCII character is followed by its code point (:func:`code_points`)."""

    def __init__(self, message: str = ""):
        super().__init__(code_points(one_line(message)))


class Fault(RuntimeError):
    """A failure after the work started (a full disk, a lost cluster); ``str(err)`` is one
    line naming what failed. Nothing half-written is left behind."""

    def __init__(self, message: str = ""):
        super().__init__(one_line(message))


class BudgetError(InputError):
    """A run would need more memory than the budget allows (see :func:`memory_budget`)."""


MEMORY_GB_DEFAULT = 8.0
MEMORY_GB_RANGE = (0.001, 1e6)  # 1 MB to 1 PB


def memory_budget() -> int:
    """Bytes a run may allocate: ``APF_ROBOT_MEMORY_GB`` (a number of gigabytes, 10^9
    bytes; default 8). A value that is not a finite number in
    :data:`MEMORY_GB_RANGE` (``nan``, ``inf``, ``16GB``, ``0``) is an :class:`InputError`."""
    import math
    import os

    text = os.environ.get("APF_ROBOT_MEMORY_GB")
    if text is None:
        return int(MEMORY_GB_DEFAULT * 1e9)
    lo, hi = MEMORY_GB_RANGE
    try:
        gb = float(text)
    except ValueError:
        gb = math.nan
    if not (math.isfinite(gb) and lo <= gb <= hi):
        raise InputError(
            f"APF_ROBOT_MEMORY_GB={text[:40]!r}: must be a number of gigabytes between {lo:g} "
            f"and {hi:g}, e.g. APF_ROBOT_MEMORY_GB=4 (no unit)"
        )
    return int(gb * 1e9)


def limit(n: int) -> str:
    """A size limit as the docs state it: binary units for the power-of-two limits
    (``64 MiB``, ``1 GiB``), decimal ones otherwise (``1 MB``), so that a message and the
    docs never round the same limit differently."""
    for unit, scale in (("GiB", 1 << 30), ("MiB", 1 << 20)):
        if n >= scale and n % scale == 0:
            return f"{n // scale} {unit}"
    return size(n)


def require(module: str, extra: str, what: str) -> None:
    """Refuse, as bad input (exit 2), a use of an optional library that is not installed:
    ``what`` needs ``module``, which the ``extra`` brings."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise InputError(
            f"{what} needs {module}, which is not installed: pip install 'apf-robot[{extra}]'"
        )


def size(n: float) -> str:
    """A byte count for people: ``3.2 GB``, ``41 MB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{int(n)} bytes"


# ------------------------------------------------------------------- signals and cleanup

_shield = {"depth": 0, "held": None, "pending": None}


def shielded():
    """A block that a stopping signal must not cut short (closing a recording, renaming a
    set of outputs into place): a signal handler that calls :func:`held_signal` inside it
    holds the signal instead of raising; when the block ends the held signal is raised
    again, unless an exception (the first signal's, say) is already on its way out."""
    import contextlib
    import signal
    import sys

    @contextlib.contextmanager
    def block():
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
    """For a signal handler: True (and the signal held) inside a :func:`shielded` block."""
    _shield["pending"] = signum
    if _shield["depth"]:
        _shield["held"] = _shield["held"] or signum
        return True
    return False


def pending_signal() -> int | None:
    """A stopping signal that arrived and was raised but never reached the top (an
    exception raised inside a callback that swallows exceptions, such as a garbage-collector
    hook); None once the command has handled it."""
    return _shield["pending"]


def signal_handled() -> None:
    _shield["pending"] = None
