"""Running a sweep's tasks on Dask distributed: a LocalCluster here, or an existing cluster.

This is the only module that imports dask. Tasks go to the scheduler as they are; their
rows are stored as each one finishes (`Store`), a task that
fails is reported with its parameters and error while the others go on, and a worker that
dies mid-task is the scheduler's business: it runs the task again elsewhere. Everything is
bounded: a scheduler address is checked (its form, exit 2) and tried (a refused or silent
port fails at once, before anything is written), starting workers times out, and a sweep
whose cluster has had no worker for ``no_worker_timeout`` seconds stops (what finished is
kept). The output is written only when every task has its rows
(`Store`); an interrupted sweep (Ctrl-C, SIGTERM) or one with
failed tasks keeps its parts for the next run and says how many tasks are stored.
"""

from __future__ import annotations

import logging
import os
import re
import signal
import socket
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from apf_robot.errors import InputError, SweepError
from apf_robot.messages import cut
from apf_robot.sweep.spec import Spec, Task
from apf_robot.sweep.store import Store
from apf_robot.sweep.tasks import run_task

POLL_S = 2.0  # how often a sweep that sees no task finish checks that workers remain


_ADDRESS = re.compile(r"^(?:(tcp|tls)://)?(\[[0-9a-fA-F:]+\]|[A-Za-z0-9._-]+):(\d{1,5})$")


def scheduler_host(address: str) -> tuple[str, int] | None:
    """``(host, port)`` of a scheduler address (``tcp://host:8786``, ``tls://...``,
    ``host:8786``; None for an in-process ``inproc://`` one that is listening in this
    process, as a test's ``LocalCluster(processes=False)``); anything else (an ``inproc://``
    address nothing here listens at, which no other process could reach, or another scheme)
    is an [`InputError`][apf_robot.errors.InputError]."""
    if address.startswith("inproc://") and _inproc_listening(address):
        return None
    m = _ADDRESS.match(address)
    host_ok = m is not None and (
        m.group(2).startswith("[")  # an IPv6 literal
        or (len(m.group(2)) <= 253 and all(0 < len(x) <= 63 for x in m.group(2).split(".")))
    )  # a DNS name: 253 characters, labels of 63
    if not m or not host_ok or not 0 < int(m.group(3)) < 65536:
        scheme = address.split("://", 1)[0] if "://" in address else ""
        why = (
            f"the scheme {cut(scheme + '://', 20)} is not supported (tcp:// or tls://)"
            if scheme and scheme not in ("tcp", "tls")
            else "not a scheduler address"
        )
        raise InputError(
            f"--scheduler {cut(address, 60)}: {why}; give tcp://HOST:PORT "
            "(what 'dask scheduler' prints)"
        )
    return m.group(2).strip("[]"), int(m.group(3))


def _inproc_listening(address: str) -> bool:
    """Whether an in-process Dask listener of this process is at ``address``."""
    if "distributed" not in sys.modules:  # nothing of Dask runs here, so nothing listens
        return False
    try:
        from distributed.comm.inproc import global_manager

        return global_manager.get_listener_for(address.removeprefix("inproc://")) is not None
    except (ImportError, AttributeError, ValueError):
        return False


HANDSHAKE_BYTES = 1 << 20  # a Dask handshake's first frame is tens of bytes


def _reachable(address: str, timeout: float) -> None:
    """Fail fast, before anything is written, when nothing listens at ``address``, when
    the peer accepts and says nothing for ``timeout`` seconds, or when what it says is not
    Dask's: a Dask scheduler sends its handshake at once, a frame whose first 8 bytes are
    its length (little-endian; Dask itself would try to allocate whatever a peer that is
    not Dask sends there: an HTTP server's ``HTTP/1.1`` is 3.5 EiB)."""
    where = scheduler_host(address)
    if where is None:  # in this process: nothing to reach
        return
    host, port = where
    tls = address.startswith("tls://")  # a TLS server waits for the client's hello
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            if tls:
                return
            sock.settimeout(timeout)
            head = b""
            while len(head) < 8:
                got = sock.recv(8 - len(head))
                if not got:
                    break
                head += got
    except TimeoutError:
        raise SweepError(
            f"the scheduler at {cut(address, quote=False)} accepts but sent nothing within "
            f"{timeout:g} s; is it a Dask scheduler? (nothing was written)"
        ) from None
    except OSError as exc:
        raise SweepError(
            f"cannot reach the scheduler at {cut(address, quote=False)} "
            f"({exc.strerror or type(exc).__name__}); "
            "start one with: dask scheduler (nothing was written)"
        ) from None
    if len(head) < 8 or int.from_bytes(head, "little") > HANDSHAKE_BYTES:
        raise SweepError(
            f"the peer at {cut(address, quote=False)} is not a Dask scheduler (it sent "
            f"{cut(head)}); give the address 'dask scheduler' prints (nothing was written)"
        )


@dataclass
class SweepReport:
    """What a sweep did: task counts, the failures (task, error text), the rows stored."""

    total: int
    skipped: int
    done: int = 0
    failed: list[tuple[Task, str]] = field(default_factory=list)
    rows: int = 0
    seconds: float = 0.0
    complete: bool = False  # every task has its rows, and they are in the output
    stored: int = 0  # tasks whose rows are stored (in the output or as parts)


def run_sweep(
    spec: Spec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    quiet: bool = False,
    stream=None,
    connect_timeout: float = 30.0,
    start_timeout: float = 120.0,
    no_worker_timeout: float = 60.0,
    on_task: Callable[[Task, str], None] | None = None,
) -> SweepReport:
    """Run every task of ``spec`` not already stored at ``out``; store and merge the rows.

    ``scheduler``: the address of a running scheduler (``tcp://host:8786``); otherwise a
    ``LocalCluster`` of ``workers`` processes (default: one per core), one thread each.
    Progress: a bar counting tasks on a terminal, else one line per task (``quiet``: only
    failures), on ``stream`` (stderr). ``on_task(task, status)`` is called as each task
    ends (for tests and tools).
    """
    stream = stream or sys.stderr
    t0 = time.perf_counter()
    if scheduler is not None:
        scheduler_host(scheduler)  # its form, before anything is read or written
    store = Store(out, spec)
    for note in store.notes:
        print(f"resuming: {note}", file=stream)
    done_ids = store.finished()
    todo = [t for t in spec.tasks if t.id not in done_ids]
    report = SweepReport(total=len(spec.tasks), skipped=len(spec.tasks) - len(todo))
    if not quiet and report.skipped:
        print(f"resuming: {report.skipped} of {report.total} tasks already done", file=stream)
    if todo and scheduler:
        _reachable(scheduler, min(connect_timeout, 10.0))
    stopped = False
    try:
        if todo:
            _run(
                todo, store, report, scheduler, workers, quiet, stream,
                connect_timeout, start_timeout, no_worker_timeout, on_task,
            )  # fmt: skip
    except BaseException:
        stopped = True
        raise
    finally:
        report.stored = len(store.finished())
        if store.complete():
            report.rows = store.consolidate()
            report.complete = True
        else:
            report.rows = store.rows()
            if (stopped or report.failed) and store.parts.is_dir():  # else nothing is stored
                print(
                    f"{report.stored} of {report.total} tasks are stored in {store.parts}; "
                    f"{store.out} is not written until every task is done: rerun the same "
                    "command to resume",
                    file=stream,
                )
        report.seconds = time.perf_counter() - t0
    return report


def _run(todo, store, report, scheduler, workers, quiet, stream, connect_timeout,
         start_timeout, no_worker_timeout, on_task) -> None:  # fmt: skip
    import dask
    from distributed import Client, wait

    settings = {
        "distributed.comm.timeouts.connect": f"{connect_timeout}s",
        # local workers are forked from one server process that ignores Ctrl-C (see
        # _quiet_forkserver); a remote cluster's workers are not ours to start
        "distributed.worker.multiprocessing-method": "forkserver",
        "distributed.scheduler.allowed-failures": 3,  # a task that kills 4 workers fails
    }
    with dask.config.set(settings):
        cluster = None
        client = None
        try:
            if scheduler:
                try:
                    client = Client(scheduler, timeout=connect_timeout)
                except (OSError, TimeoutError) as exc:
                    raise SweepError(
                        f"cannot reach the scheduler at {cut(scheduler, quote=False)} within "
                        f"{connect_timeout:g} s ({type(exc).__name__}: "
                        f"{cut(str(exc), quote=False)}); start one with: dask scheduler"
                    ) from None
            else:
                _quiet_forkserver()
                cluster = _local_cluster(workers or os.cpu_count() or 1, start_timeout)
                client = Client(cluster, timeout=connect_timeout)
            bar = _bar(report.total, report.skipped, quiet, stream)
            pending = {
                client.submit(_timed, t, key=f"apf-robot-sweep-{t.id}", pure=False): t for t in todo
            }
            last_worker = time.monotonic()
            from apf_robot.report import progress_period

            period, last_line = progress_period(), time.monotonic()
            try:
                while pending:
                    now = time.monotonic()
                    if bar is None and not quiet and now - last_line >= period:
                        n = report.skipped + report.done + len(report.failed)
                        print(f"[{n}/{report.total}] {len(pending)} task(s) to go", file=stream)
                        last_line = now
                    try:
                        finished, _ = wait(
                            list(pending),
                            timeout=min(POLL_S, period),
                            return_when="FIRST_COMPLETED",
                        )
                    except TimeoutError:  # nothing finished for a while: is anyone working?
                        finished = set()
                    if not finished:
                        if client.scheduler_info().get("workers"):
                            last_worker = time.monotonic()
                        elif time.monotonic() - last_worker > no_worker_timeout:
                            raise SweepError(
                                f"the cluster has had no worker for {no_worker_timeout:g} s; "
                                f"{len(pending)} task(s) left undone (rerun to resume)"
                            )
                        continue
                    last_worker = last_line = time.monotonic()
                    for fut in finished:
                        if fut.status in ("lost", "pending"):
                            # it finished on a worker that died before its result was read:
                            # the scheduler computes it again, so it stays pending
                            continue
                        task = pending.pop(fut)
                        _finish(fut, task, store, report, bar, quiet, stream, on_task)
                        fut.release()
            finally:
                if pending:
                    client.cancel(list(pending))
                if bar is not None:
                    bar.close()
        finally:
            if client is not None:
                client.close(timeout=connect_timeout)
            if cluster is not None:
                cluster.close(timeout=connect_timeout)


def _timed(task: Task) -> tuple[list[dict], float]:
    """`run_task` on a worker, with its own run time in seconds."""
    t = time.perf_counter()
    rows = run_task(task)
    return rows, time.perf_counter() - t


def _finish(fut, task, store, report, bar, quiet, stream, on_task) -> None:
    n = report.skipped + report.done + len(report.failed) + 1
    if fut.status == "finished":
        rows, secs = fut.result()
        store.write_part(task, rows)
        report.done += 1
        status = "done"
        if bar is not None:
            bar.update(1)
        elif not quiet:
            print(f"[{n}/{report.total}] done   {task.label()} ({secs:.1f} s)", file=stream)
    else:
        exc = fut.exception() if fut.status == "error" else None
        err = (
            f"{type(exc).__name__}: {exc}".strip().splitlines()[0]
            if exc is not None
            else f"the scheduler reports the task {fut.status}"
        )
        report.failed.append((task, err))
        status = "failed"
        line = f"[{n}/{report.total}] FAILED {task.label()}: {err}"
        if bar is not None:
            bar.update(1)
            bar.write(line, file=stream)
        else:
            print(line, file=stream)
    if on_task is not None:
        on_task(task, status)


def _bar(total: int, initial: int, quiet: bool, stream):
    if quiet or not stream.isatty():
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="task", file=stream, desc="sweep")


def _quiet_forkserver() -> None:
    """Start multiprocessing's fork server with SIGINT ignored, so that every local worker,
    forked from it, ignores Ctrl-C.

    Ctrl-C is the terminal's SIGINT to the whole process group: a worker that got it would
    print a KeyboardInterrupt traceback (dozens of lines, two per worker) before this
    process says that it stopped. A process started while SIGINT is ignored ignores it
    (Python installs its KeyboardInterrupt handler only where SIGINT is at its default),
    and the fork server hands what it started with to the workers it forks. SIGINT is
    ignored here only while the server process is launched (milliseconds, main thread
    only); a server already running (an earlier sweep in this process) is kept.
    """
    import multiprocessing.forkserver

    from distributed.utils import get_mp_context

    get_mp_context()  # the server's preload (distributed), as Dask sets it
    if threading.current_thread() is not threading.main_thread():
        multiprocessing.forkserver.ensure_running()
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        multiprocessing.forkserver.ensure_running()
    finally:
        signal.signal(signal.SIGINT, previous)


def _local_cluster(workers: int, timeout: float):
    """A LocalCluster of ``workers`` processes with one thread each, started within
    ``timeout`` seconds (else [`SweepError`][apf_robot.errors.SweepError])."""
    from distributed import LocalCluster

    box: dict = {}

    def start():
        try:
            box["cluster"] = LocalCluster(
                n_workers=workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=":0",  # a free port: two sweeps never collide
                silence_logs=logging.CRITICAL,  # a closing worker's heartbeat errors
            )
        except BaseException as exc:  # noqa: BLE001 - handed to the caller below
            box["error"] = exc

    thread = threading.Thread(target=start, daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise SweepError(f"{workers} local worker(s) did not start within {timeout:g} s")
    if "error" in box:
        exc = box["error"]
        raise SweepError(f"cannot start a local cluster ({type(exc).__name__}: {exc})")
    return box["cluster"]
