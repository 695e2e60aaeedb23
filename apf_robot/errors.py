"""Every exception of the package, and nothing else: the two kinds of error a user sees,
each told in one line, and their kinds.

- [`InputError`][apf_robot.errors.InputError]: bad input, found before any work. Every error that a
  user's input causes (a world file, a field file, a sweep spec, an output path, a command-line
  value, an environment variable, a run too large for the memory budget) is one, whose ``str()`` is
  one line naming the file or option, the place and the fix. The command line prints it and exits
  with status 2.
- [`Fault`][apf_robot.errors.Fault]: something failed after the work started (a full disk, a lost
  cluster): one line naming what failed, and nothing left that could be mistaken for a result. The
  command line prints it and exits with status 1.
- [`Terminated`][apf_robot.errors.Terminated]: a SIGTERM or SIGHUP (status 128 + the signal's
  number).

Anything else is an internal error (status 1, "internal error: ...").
"""

from __future__ import annotations

import signal

from apf_robot.messages import code_points, one_line


class InputError(ValueError):
    """Bad input; ``str(err)`` is a one-line, user-facing message: whatever the message
    quotes (a key, a file name from the input) is escaped to keep it one line, and a quoted
    non-ASCII character is followed by its code point
    (`apf_robot.messages.code_points`)."""

    def __init__(self, message: str = ""):
        super().__init__(code_points(one_line(message)))


class Fault(RuntimeError):
    """A failure after the work started (a full disk, a lost cluster); ``str(err)`` is one
    line naming what failed. Nothing half-written is left behind."""

    def __init__(self, message: str = ""):
        super().__init__(one_line(message))


class Terminated(BaseException):
    """A SIGTERM or SIGHUP, raised in the main thread so that every ``with`` block (a
    recording, a worker pool) closes as it does on Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


# ---------------------------------------------------------------------- bad input (exit 2)


class UsageError(InputError):
    """Bad command-line usage; the message is shown as one line."""


class BudgetError(InputError):
    """A run would need more memory than the budget allows
    (see `apf_robot.budget.memory_budget`)."""


class ArgumentError(InputError):
    """A bad argument of a Python function (a count, a seed, a field, a model's arrays): one
    line naming the keyword, what it must be and what it was, in the command line's words
    for the same mistake."""


class ParameterError(ArgumentError, TypeError):
    """An unknown parameter by key name (``fill_sped=3``), with the closest valid one; a
    ``TypeError`` too, as Python's own unexpected keyword is."""


class WorldError(InputError):
    """A world file is unreadable or invalid. ``str(err)`` is a one-line, user-facing message."""


class MapError(WorldError):
    """A bad occupancy map or ``[occupancy]`` table; one line naming file, place and fix."""


class FieldFileError(InputError):
    """A field file cannot be used: unreadable, damaged, crafted, or of another world."""


class OutputError(InputError):
    """An output path cannot be written; ``str(err)`` is a one-line, user-facing message."""


class SpecError(InputError):
    """A sweep specification is unreadable or invalid; ``str(err)`` is one line."""


class MinigridError(InputError):
    """A MiniGrid environment that
    [`apf_robot.gym.minigrid.from_minigrid`][apf_robot.gym.minigrid.from_minigrid] cannot express;
    one line."""


class PotentialError(InputError):
    """A potential is NaN (or became non-finite) during a run: the run stops here."""


class RangeError(InputError):
    """Potentials too large for float64 were asked for as float64."""


# ------------------------------------------------------------ faults after the start (exit 1)


class WriteError(Fault):
    """An output could not be written after the work was done (a full disk, say); nothing
    of it was kept."""


class PotentialFault(Fault):
    """A run met a NaN potential, or a raised potential passed its exponent's limit, after
    it started: it stops there (exit 1), naming the simulation, trial and state, and
    nothing of it is written."""


class SweepError(Fault):
    """The sweep could not run (no cluster, no workers): a fault after the start, one line."""
