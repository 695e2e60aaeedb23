"""apf-robot sweep: spec validation, a LocalCluster sweep, resume, failures, and a real
scheduler with two worker processes, one of them killed mid-sweep."""

import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

pytest.importorskip("distributed")
pa = pytest.importorskip("pyarrow")

import pyarrow.parquet as pq  # noqa: E402
from pyarrow import csv  # noqa: E402

from apf_robot.cli import main  # noqa: E402
from apf_robot.runs import run_grid  # noqa: E402
from apf_robot.sweep import Spec, Task, parse_spec, run_sweep, run_task  # noqa: E402
from apf_robot.sweep.spec import WorldSource  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

SMALL = """
worlds = ["u_trap", "key_door"]
modes = ["grid"]
seeds = [0, 1]
trials = 6
max_steps = 2000
[parameters]
"planner.fill_speed" = [2.0, 3.0]
"""


def write(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def rows_of(path):
    path = Path(path)
    if path.suffix == ".csv":
        opts = csv.ConvertOptions(column_types={"task": pa.string()})
        table = csv.read_csv(path, convert_options=opts)
    else:
        table = pq.read_table(path)
    return table.to_pylist()


def serial(spec):
    """Every task run here, one after another: the reference rows."""
    return [row for task in spec.tasks for row in run_task(task)]


# ------------------------------------------------------------------------- the spec


BAD_SPECS = [
    ('seed = [0]\nworlds = ["u_trap"]\nseeds = [0]\ntrials = 1', "unknown key 'seed'"),
    ('worlds = ["u_trap"]\ntrials = 1', "missing the required key 'seeds'"),
    (
        'worlds = ["u_trap"]\nseeds = [0]\ntrials = 0',
        "'trials' must be a whole number in [1, 1,000,000], got 0",
    ),
    ('worlds = ["u_trap"]\nseeds = [0, 0]\ntrials = 1', "'seeds' lists 0 twice"),
    ('worlds = ["u_trap"]\nseeds = [-1]\ntrials = 1', "seeds: -1 is not a whole number"),
    ('worlds = ["u_trp"]\nseeds = [0]\ntrials = 1', "did you mean 'u_trap'?"),
    ("worlds = []\nseeds = [0]\ntrials = 1", "'worlds' must be a non-empty list"),
    ('worlds = ["u_trap"]\nmodes = ["grd"]\nseeds = [0]\ntrials = 1', "unknown mode 'grd'"),
    ('worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\nnoise = ["loud"]', "unknown level 'loud'"),
    (
        'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n[parameters]\n"planner.fill_sped" = [2.0]',
        "did you mean 'planner.fill_speed'?",
    ),
    (
        'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n[parameters]\n"planner.fill_speed" = [-1]',
        "[planner] fill_speed must be in (0, 1000], got -1",
    ),
    (
        'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n[parameters]\n"field.rho0" = ["big"]',
        "[field] rho0 must be a number, not str",
    ),
    (
        'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n[parameters]\n"robot.radius" = [0.1]',
        "'robot.radius' has no effect in mode 'grid'",
    ),
    (
        'worlds = ["u_trap"]\nmodes = ["continuous"]\nseeds = [0]\ntrials = 1\n'
        '[parameters]\n"continuous.cell_size" = [0.2]',
        "does not fit",
    ),
    ('worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\nparameters = 3', "must be a table"),
    ("worlds = [", "not valid TOML"),
]


@pytest.mark.parametrize("text, words", BAD_SPECS)
def test_bad_spec_exits_2_with_one_line_before_any_work(tmp_path, capsys, text, words):
    spec = write(tmp_path, text)
    out = tmp_path / "out.parquet"
    code = main(["sweep", str(spec), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(spec) in lines[0] and words in lines[0], lines[0]
    assert "Traceback" not in err
    assert not out.exists() and not (tmp_path / "out.parquet.parts").exists()


def test_spec_is_the_cartesian_product_in_order(tmp_path):
    spec = parse_spec(SMALL, tmp_path / "s.toml")
    assert len(spec.tasks) == 2 * 2 * 2
    got = [(t.world.name, dict(t.params)["planner.fill_speed"], t.seed) for t in spec.tasks]
    assert got == [(w, v, s) for w in ("u_trap", "key_door") for v in (2.0, 3.0) for s in (0, 1)]
    assert spec.parameters == ("planner.fill_speed",)
    assert len({t.id for t in spec.tasks}) == len(spec.tasks)


def test_world_paths_are_relative_to_the_spec(tmp_path, make_world):
    make_world("#####\n#S.G#\n#####", name="tiny")
    spec = parse_spec('worlds = ["tiny.toml"]\nseeds = [0]\ntrials = 2', tmp_path / "s.toml")
    assert spec.tasks[0].world.name == "tiny"


def test_a_task_is_the_run_it_names():
    spec = parse_spec(
        'worlds = ["key_door"]\nseeds = [1]\ntrials = 6\nmax_steps = 2000\n'
        '[parameters]\n"planner.fill_speed" = [1.1]'
    )
    rows = run_task(spec.tasks[0])
    run = run_grid("key_door", trials=6, seed=1, max_steps=2000, fill_speed=1.1)
    default = run_grid("key_door", trials=6, seed=1, max_steps=2000)
    assert run.steps.tolist() != default.steps.tolist()  # the parameter matters here
    assert [r["steps"] for r in rows] == run.steps[0].tolist()
    assert [r["outcome"] for r in rows] == run.result.outcomes(0)
    assert {r["converged_trial"] for r in rows} == {run.converged_trial(0)}
    assert [r["trial"] for r in rows] == list(range(1, 7))
    assert all(r["planner.fill_speed"] == 1.1 and r["world"] == "key_door" for r in rows)


def test_a_continuous_task_runs_the_robot():
    spec = parse_spec(
        'worlds = ["u_trap"]\nmodes = ["continuous"]\nseeds = [3]\ntrials = 2\nsimulations = 2'
    )
    rows = run_task(spec.tasks[0])
    assert [(r["simulation"], r["trial"]) for r in rows] == [(1, 1), (1, 2), (2, 1), (2, 2)]
    assert all(r["outcome"] in ("reached", "step_limit", "stuck", "time_limit") for r in rows)


def test_noise_levels_sweep_the_robot_and_leave_the_grid_alone():
    from apf_robot.runs import run_robot

    spec = parse_spec(
        'worlds = ["u_trap"]\nmodes = ["grid", "continuous"]\nseeds = [4]\ntrials = 2\n'
        'noise = ["none", "high"]'
    )
    kinds = [(t.mode, t.noise) for t in spec.tasks]
    assert kinds == [("grid", None), ("continuous", "none"), ("continuous", "high")]
    rows = {t.noise: run_task(t) for t in spec.tasks if t.mode == "continuous"}
    noisy = run_robot("u_trap", trials=2, seed=4, noise="high")
    assert [r["steps"] for r in rows["high"]] == [t.steps for t in noisy.trials]
    for key in ("deviations", "misreports", "pushes", "recoveries"):
        assert [r[key] for r in rows["high"]] == [getattr(t, key) for t in noisy.trials], key
    assert [r["sim_time_s"] for r in rows["high"]] == [round(t.sim_time_s, 4) for t in noisy.trials]
    grid_rows = run_task(spec.tasks[0])
    assert all(r["deviations"] is None and r["sim_time_s"] is None for r in grid_rows)
    assert all(r["noise"] == "high" for r in rows["high"])
    ideal = run_robot("u_trap", trials=2, seed=4)
    assert [r["steps"] for r in rows["none"]] == [t.steps for t in ideal.trials]


# ---------------------------------------------------------------- an in-process cluster


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=":0")
    try:
        yield c
    finally:
        c.close()


def test_sweep_on_a_local_cluster_equals_a_serial_run(tmp_path, cluster):
    spec = parse_spec(SMALL, tmp_path / "s.toml")
    out = tmp_path / "r.parquet"
    rep = run_sweep(spec, out, scheduler=cluster.scheduler_address, quiet=True)
    assert (rep.done, rep.skipped, rep.failed, rep.rows) == (8, 0, [], 8 * 6)
    assert rows_of(out) == serial(spec)
    assert not (tmp_path / "r.parquet.parts").exists()
    # a rerun of the same command does nothing and keeps the table
    again = run_sweep(spec, out, scheduler=cluster.scheduler_address, quiet=True)
    assert (again.done, again.skipped) == (0, 8)
    assert rows_of(out) == serial(spec)


def test_sweep_resumes_from_parts_left_by_an_interrupted_run(tmp_path, cluster):
    from apf_robot.sweep.store import Store

    spec = parse_spec(SMALL, tmp_path / "s.toml")
    out = tmp_path / "r.csv"
    store = Store(out, spec)  # what an interrupted run leaves: parts of finished tasks
    for task in spec.tasks[:3]:
        store.write_part(task, run_task(task))
    ran = []
    rep = run_sweep(
        spec, out, scheduler=cluster.scheduler_address, quiet=True,
        on_task=lambda t, status: ran.append(t.id),
    )  # fmt: skip
    assert rep.skipped == 3 and sorted(ran) == sorted(t.id for t in spec.tasks[3:])
    ref = serial(spec)
    got = rows_of(out)
    assert len(got) == len(ref)
    for g, r in zip(got, ref, strict=True):  # CSV: the same values, None for no convergence
        assert g == r


def test_rows_stored_twice_by_a_crash_are_kept_once(tmp_path, cluster):
    from apf_robot.sweep.store import Store

    spec = parse_spec(SMALL, tmp_path / "s.toml")
    out = tmp_path / "r.parquet"
    run_sweep(spec, out, scheduler=cluster.scheduler_address, quiet=True)
    # a crash after the table was written but before the parts folder was removed
    Store(out, spec).write_part(spec.tasks[2], run_task(spec.tasks[2]))
    rep = run_sweep(spec, out, scheduler=cluster.scheduler_address, quiet=True)
    assert rep.done == 0 and rows_of(out) == serial(spec)


def test_a_failing_task_is_reported_and_the_rest_go_on(tmp_path, cluster, capsys):
    good = parse_spec('worlds = ["u_trap"]\nseeds = [0, 1]\ntrials = 2')
    broken = WorldSource("broken", "broken.toml", 'map = """\nS.G\n"""\n[field]\nrho0 = -1\n')
    bad = Task(broken, "grid", (), 7, 1, 2, 100)
    spec = Spec("s.toml", (*good.tasks, bad), (), False)
    out = tmp_path / "r.parquet"
    rep = run_sweep(spec, out, scheduler=cluster.scheduler_address, quiet=True)
    err = capsys.readouterr().err
    assert rep.done == 2 and len(rep.failed) == 1
    assert rep.failed[0][0] is bad and "rho0 must be in (0, 100]" in rep.failed[0][1]
    assert "FAILED broken grid seed=7" in err and "WorldError" in err
    # an incomplete sweep writes no output: its finished tasks wait in the parts folder
    assert not out.exists() and "2 of 3 tasks are stored in" in err
    assert {r["seed"] for r in rows_of(tmp_path / "r.parquet.parts")} == {0, 1}


def test_an_output_of_another_sweep_is_refused(tmp_path, cluster, capsys):
    out = tmp_path / "r.parquet"
    run_sweep(parse_spec('worlds = ["u_trap"]\nseeds = [9]\ntrials = 1'), out, scheduler=(
        cluster.scheduler_address), quiet=True)  # fmt: skip
    before = out.read_bytes()
    code = main(["sweep", str(write(tmp_path, SMALL)), "--out", str(out)])
    assert code == 2 and "holds another sweep's table" in capsys.readouterr().err
    assert out.read_bytes() == before


def test_cli_sweep_on_local_worker_processes(tmp_path, capsys):
    spec = write(tmp_path, 'worlds = ["u_trap"]\nseeds = [0, 1, 2]\ntrials = 3')
    out = tmp_path / "r.csv"
    code = main(["sweep", str(spec), "--workers", "1", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "3 task(s) run, 0 already done, 0 failed, of 3; 9 rows" in captured.out
    assert rows_of(out) == serial(parse_spec(spec.read_text(), spec))


def test_tasks_longer_than_the_poll_are_waited_for(tmp_path, cluster, monkeypatch):
    from apf_robot.sweep import cluster as sweep_cluster

    monkeypatch.setattr(sweep_cluster, "POLL_S", 0.001)  # every task outlasts a poll
    spec = parse_spec(SMALL, tmp_path / "s.toml")
    rep = run_sweep(spec, tmp_path / "r.parquet", scheduler=cluster.scheduler_address,
                    quiet=True)  # fmt: skip
    assert rep.done == 8 and rows_of(tmp_path / "r.parquet") == serial(spec)


def test_a_cluster_without_workers_stops_the_sweep(tmp_path, monkeypatch):
    from distributed import LocalCluster

    from apf_robot.sweep import SweepError
    from apf_robot.sweep import cluster as sweep_cluster

    monkeypatch.setattr(sweep_cluster, "POLL_S", 0.1)
    spec = parse_spec('worlds = ["u_trap"]\nseeds = [0]\ntrials = 1')
    with LocalCluster(n_workers=0, processes=False, dashboard_address=":0") as empty:
        with pytest.raises(SweepError, match="no worker for 0.5 s; 1 task"):
            run_sweep(spec, tmp_path / "r.parquet", scheduler=empty.scheduler_address,
                      quiet=True, no_worker_timeout=0.5)  # fmt: skip


def test_no_scheduler_is_an_error_within_the_timeout(tmp_path):
    from apf_robot.sweep import SweepError

    port = free_port()
    spec = parse_spec('worlds = ["u_trap"]\nseeds = [0]\ntrials = 1')
    t = time.monotonic()
    with pytest.raises(SweepError, match="cannot reach the scheduler"):
        run_sweep(spec, tmp_path / "r.parquet", scheduler=f"tcp://127.0.0.1:{port}",
                  connect_timeout=2, quiet=True)  # fmt: skip
    assert time.monotonic() - t < 30


# -------------------------------------------------------------- a real scheduler


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawn(args, log):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen(
        args, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
    )


def stop(proc):
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)


@pytest.fixture
def dask_cluster(tmp_path):
    """``dask scheduler`` and two ``dask worker`` processes on loopback; always stopped."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = []
    log = open(tmp_path / "cluster.log", "w")  # noqa: SIM115 - closed in finally
    try:
        procs.append(spawn([*dask, "--host", "127.0.0.1", "--port", str(port),
                            "--no-dashboard"], log))  # fmt: skip
        worker = [sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads",
                  "1", "--no-nanny", "--host", "127.0.0.1", "--no-dashboard",
                  "--death-timeout", "60"]  # fmt: skip
        workers = [spawn([*worker, "--name", f"w{i}"], log) for i in range(2)]
        procs += workers
        with Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=90)
        yield address, workers
    finally:
        for p in procs:
            stop(p)
        log.close()


@pytest.mark.slow
def test_sweep_on_a_real_scheduler_survives_a_killed_worker(tmp_path, dask_cluster):
    from distributed import Client

    address, workers = dask_cluster
    # robot tasks (about 0.5 s each here): long enough that worker w0 is caught mid-task;
    # grid tasks on the kernels compiled ahead of time take about 0.01 s, and the sweep
    # could end before the kill
    text = """
    worlds = ["key_door"]
    modes = ["continuous"]
    seeds = [0, 1, 2, 3, 4, 5]
    simulations = 1
    trials = 2
    max_steps = 200
    [parameters]
    "planner.fill_speed" = [2.0, 3.0]
    """
    spec_path = write(tmp_path, text)
    out = tmp_path / "r.parquet"
    parts = tmp_path / "r.parquet.parts"
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with Client(address, timeout=30) as client:  # opened first: no delay once parts appear
        w0 = next(a for a, w in client.scheduler_info()["workers"].items() if w["name"] == "w0")
        sweep = subprocess.Popen(
            [sys.executable, "-m", "apf_robot", "sweep", str(spec_path), "--out", str(out),
             "--scheduler", address],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
            start_new_session=True,
        )  # fmt: skip
        try:
            deadline, done_at_kill = time.monotonic() + 120, -1
            while time.monotonic() < deadline and sweep.poll() is None:
                done = len(list(parts.glob("*.parquet"))) if parts.is_dir() else 0
                if done >= 2 and client.processing(workers=[w0]).get(w0):
                    done_at_kill = done
                    os.killpg(workers[0].pid, signal.SIGKILL)  # one worker dies mid-task
                    break
                time.sleep(0.02)
            assert sweep.poll() is None and 2 <= done_at_kill < 12, "the sweep was not mid-way"
            workers[0].wait(timeout=30)
            stdout, stderr = sweep.communicate(timeout=240)
        finally:
            stop(sweep)
    assert sweep.returncode == 0, stderr
    assert "12 task(s) run" in stdout
    got = rows_of(out)
    spec = parse_spec(textwrap.dedent(text), spec_path)
    keys = [(r["task"], r["simulation"], r["trial"]) for r in got]
    assert len(keys) == len(set(keys)) == 12 * 1 * 2  # every task's rows, exactly once
    assert got == serial(spec)  # and the same rows as a serial run, wherever they ran


def test_a_task_the_scheduler_gave_up_on_is_reported_with_its_status_not_none():
    # a future that ended without an exception (cancelled by the scheduler) once printed
    # "FAILED ...: NoneType: None"
    import io

    from apf_robot.sweep import cluster

    class Gone:
        status = "cancelled"

        def exception(self):
            raise AssertionError("only an errored future has an exception to read")

    class Report:
        skipped = done = 0
        total = 1
        failed: list = []

    text = 'worlds = ["u_trap"]\nmodes = ["grid"]\nseeds = [0]\ntrials = 2\n'
    spec = parse_spec(text, Path("s.toml"))
    task = spec.tasks[0]
    out, report = io.StringIO(), Report()
    cluster._finish(Gone(), task, None, report, None, False, out, None)
    assert report.failed == [(task, "the scheduler reports the task cancelled")]
    assert "NoneType" not in out.getvalue() and "cancelled" in out.getvalue()


def _interrupted_sweep(tmp_path, after_done: bool) -> tuple[int, str]:
    """A local two-worker ``apf-robot sweep`` sent SIGINT to its whole process group (what
    Ctrl-C in a terminal does) while its workers start, or once a task is done; its exit
    status and stderr. Every wait is bounded."""
    import threading

    # 200 tasks of about 2 s: far more than any wait below, so that on a loaded machine the
    # sweep is still running when the signal comes (with 20 it once finished first, at load 9)
    spec = write(tmp_path, f'worlds = ["big_maze"]\nseeds = {list(range(200))}\ntrials = 200')
    cmd = [sys.executable, "-c", "import sys; from apf_robot.cli import main; sys.exit(main())"]
    args = [*cmd, "sweep", str(spec), "--workers", "2", "--out", str(tmp_path / "r.csv")]
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen(
        args, stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True, env=env,
        start_new_session=True,
    )  # fmt: skip
    lines: list[str] = []
    first_done = threading.Event()

    def read():
        for line in proc.stderr:
            lines.append(line)
            if " done " in line:
                first_done.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        if after_done:
            assert first_done.wait(240), "".join(lines)
        else:
            # the workers are starting: the fork server and its first children exist
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline and len(_children(proc.pid)) < 3:
                time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        code = proc.wait(timeout=120)
        reader.join(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=30)
    return code, "".join(lines)


def _children(pid: int) -> list[int]:
    """Every process below ``pid`` (Linux: /proc)."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/task/{p}/children") as fh:
                kids = [int(k) for k in fh.read().split()]
        except OSError:
            kids = []
        out += kids
        todo += kids
    return out


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux's /proc")
@pytest.mark.parametrize("after_done", [False, True], ids=["while-starting", "while-working"])
def test_ctrl_c_on_a_local_sweep_says_one_thing_and_no_worker_traceback(tmp_path, after_done):
    code, err = _interrupted_sweep(tmp_path, after_done)
    assert code == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    tail = [line for line in err.splitlines() if " done " not in line]
    assert tail[-1] == "apf-robot: interrupted", err
    parts = tmp_path / "r.csv.parts"
    if parts.is_dir():  # tasks are stored: the line says so and how to resume
        assert len(tail) == 2 and "rerun the same command to resume" in tail[0], err
    else:  # nothing stored: no "0 of N tasks are stored in ..." about a folder that is not there
        assert tail == ["apf-robot: interrupted"], err
