"""The ``apf-robot`` command line: :func:`main` runs it.

Exit codes: 0 success; 2 bad input or usage (one line naming the file or option, the place
and the fix; no traceback; nothing written); 1 a fault after the start (a full disk, a lost
cluster: one line naming what failed) or an internal error; 130 on Ctrl-C, 143 on SIGTERM,
129 on SIGHUP (a recording is closed with its footer first, and no output is half-written).
A signal that arrives while a recording is being closed or a set of outputs renamed into
place is held until that finishes (:func:`apf_robot.signals.shielded`), so a second Ctrl-C
or SIGTERM cannot cut the cleanup the first one started short; a signal whose exception was
swallowed on its way (raised inside a garbage-collector hook) is raised again between
trials. A SIGINT that the
parent process ignores (a background job) stays ignored.
Set ``APF_ROBOT_DEBUG=1`` to see the traceback of an internal error. The commands
(:mod:`apf_robot.cli.commands`) only read arguments, call :mod:`apf_robot.runs`, write files
and print (:mod:`apf_robot.report`).
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from collections.abc import Sequence
from typing import Any

from apf_robot.budget import memory_budget
from apf_robot.cli.parser import PROG, build_parser
from apf_robot.engine import jit_allowed
from apf_robot.errors import Fault, InputError, Terminated
from apf_robot.messages import one_line as shown
from apf_robot.report import progress_period
from apf_robot.signals import held_signal, signal_handled, stop_exception

__all__ = ["main"]


def _raise_terminated(signum, frame):
    # inside cleanup that must finish (a recording's close) the signal is held, and raised
    # when the cleanup ends, unless the first signal's exception is already on its way
    if not held_signal(signum):
        raise stop_exception(signum)


_raise_interrupt = _raise_terminated


def _quiet_unraisable(default: Any) -> Any:
    """An unraisable hook that says nothing of a stopping signal's exception swallowed in a
    garbage-collector callback (pymunk's space finaliser, say):
    :func:`apf_robot.signals.check_signals` raises it again between trials, so the run still
    stops with its one line; anything else goes to Python's own hook."""

    def hook(unraisable: Any) -> None:
        if not isinstance(unraisable.exc_value, Terminated | KeyboardInterrupt):
            default(unraisable)

    return hook


def main(argv: Sequence[str] | None = None) -> int:
    signal_handled()
    unraisable = sys.unraisablehook
    sys.unraisablehook = _quiet_unraisable(unraisable)
    previous: dict[signal.Signals, Any] = {}
    handlers = {signal.SIGTERM: _raise_terminated, signal.SIGHUP: _raise_terminated}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        handlers[signal.SIGINT] = _raise_interrupt  # not when the parent ignores SIGINT
    for sig, handler in handlers.items():
        try:
            previous[sig] = signal.signal(sig, handler)
        except ValueError:  # not the main thread: leave signals alone
            pass
    try:
        args = build_parser().parse_args(argv)
        memory_budget()  # a bad APF_ROBOT_MEMORY_GB is refused before any work
        progress_period()  # and a bad APF_ROBOT_PROGRESS_S
        jit_allowed()  # and a bad APF_ROBOT_JIT
        from apf_robot.cli import commands  # after parsing: --help loads no command

        return int(getattr(commands, f"cmd_{args.command}")(args) or 0)
    except InputError as exc:
        print(f"{PROG}: error: {shown(str(exc))}", file=sys.stderr)
        return 2
    except Fault as exc:
        print(f"{PROG}: error: {shown(str(exc))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    except Terminated as exc:
        print(f"{PROG}: stopped by {exc}", file=sys.stderr)
        return 128 + exc.signum
    except BrokenPipeError:
        return 0
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, exit 1
        if os.environ.get("APF_ROBOT_DEBUG"):
            traceback.print_exc()
        print(
            f"{PROG}: internal error: {type(exc).__name__}: {shown(str(exc))} "
            "(set APF_ROBOT_DEBUG=1 for the traceback)",
            file=sys.stderr,
        )
        return 1
    finally:
        sys.unraisablehook = unraisable
        signal_handled()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
