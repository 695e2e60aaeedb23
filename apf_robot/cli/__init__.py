"""The ``apf-robot`` command line: :func:`main` runs it.

Exit codes: 0 success; 2 bad input or usage (one line naming the file or option, the place
and the fix; no traceback; nothing written); 1 a fault after the start (a full disk, a lost
cluster: one line naming what failed) or an internal error; 130 on Ctrl-C, 143 on SIGTERM,
129 on SIGHUP (a recording is closed with its footer first, and no output is half-written).
Once one of those signals has arrived, further ones are noted and ignored, so a second
Ctrl-C or SIGTERM cannot interrupt the cleanup the first one started. A SIGINT that the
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

from apf_robot.cli.parser import PROG, build_parser
from apf_robot.errors import Fault, InputError, memory_budget
from apf_robot.maze.world import shown
from apf_robot.report import progress_period

__all__ = ["main"]


class Terminated(BaseException):
    """A SIGTERM or SIGHUP, raised in the main thread so that every ``with`` block (a
    recording, a worker pool) closes as it does on Ctrl-C."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_stopping = False  # a stopping signal has arrived: later ones must not cut the cleanup short


def _raise_terminated(signum, frame):
    global _stopping
    if _stopping:
        return
    _stopping = True
    raise Terminated(signum)


def _raise_interrupt(signum, frame):
    global _stopping
    if _stopping:
        return
    _stopping = True
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    global _stopping
    _stopping = False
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
        return int(args.func(args) or 0)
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
        for sig, handler in previous.items():
            signal.signal(sig, handler)
