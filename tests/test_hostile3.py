"""Hostile inputs, round 3 (issue 17): sweeps, huge worlds, full disks, outputs that alias
inputs. Each case ends as docs/promises.md says: exit 2 with one line before any work and
nothing written, or, for a fault after the start, exit 1 with one line naming what failed
and nothing that could be taken for a result."""

import contextlib
import json
import os
import resource
import signal
import socket
import stat
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import OK, listing

from apf_robot.cli import main
from apf_robot.errors import InputError

ROOT = Path(__file__).resolve().parent.parent
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def refused(capsys, folder: Path, *argv, words: str) -> str:
    """The CLI exits 2 with one line holding ``words`` and changes nothing in ``folder``."""
    before = listing(folder)
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert words in lines[0], lines[0]
    assert listing(folder) == before, "a file was written, changed or left behind"
    return lines[0]


def cli(*argv, timeout=120, preexec_fn=None, env=None, **kw):
    """``apf-robot ARGV`` in a child process (stderr not a terminal)."""
    return subprocess.run(
        [sys.executable, "-m", "apf_robot", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env or ENV,
        preexec_fn=preexec_fn,
        **kw,
    )


def spec_file(tmp_path, text, name="spec.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# ------------------------------------------------------------------- sweeps: the inputs


def test_a_fifo_spec_or_world_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)
    r = cli("sweep", fifo, "--out", tmp_path / "r.parquet", timeout=60)
    assert r.returncode == 2 and "not a regular file" in r.stderr, r.stderr
    world = tmp_path / "w.toml"
    os.mkfifo(world)
    spec = spec_file(tmp_path, 'worlds = ["w.toml"]\nseeds = [0]\ntrials = 1', "s2.toml")
    r = cli("sweep", spec, "--out", tmp_path / "r.parquet", timeout=60)
    assert r.returncode == 2 and "worlds[0]" in r.stderr and "not a regular file" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s2.toml", "spec.toml", "w.toml"]


def test_dev_zero_as_spec_or_world_is_refused(tmp_path, capsys):
    refused(capsys, tmp_path, "sweep", "/dev/zero", "--out", tmp_path / "r.parquet",
            words="/dev/zero: cannot read the file (not a regular file)")  # fmt: skip
    spec = spec_file(tmp_path, 'worlds = ["/dev/zero"]\nseeds = [0]\ntrials = 1')
    refused(capsys, tmp_path, "sweep", spec, "--out", tmp_path / "r.parquet",
            words="worlds[0]: /dev/zero: cannot read the file (not a regular file)")  # fmt: skip


def test_the_world_size_limit_holds_in_a_spec(tmp_path, capsys):
    from apf_robot.maze.world import MAX_WORLD_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:  # 73 MB, sparse: nothing is really written
        fh.truncate(73_000_000)
    assert big.stat().st_size > MAX_WORLD_BYTES
    spec = spec_file(tmp_path, 'worlds = ["big.toml"]\nseeds = [0]\ntrials = 1')
    refused(capsys, tmp_path, "sweep", spec, "--out", tmp_path / "r.parquet",
            words="is 73 MB; a world file (.toml) is at most 64 MiB")  # fmt: skip
    huge_spec = tmp_path / "huge.toml"
    with open(huge_spec, "wb") as fh:
        fh.truncate(2_000_000)
    refused(capsys, tmp_path, "sweep", huge_spec, "--out", tmp_path / "r.parquet",
            words="a sweep spec (.toml) is at most 1 MB")  # fmt: skip


def test_a_billion_combinations_are_counted_not_built(tmp_path, capsys):
    import tracemalloc

    values = ", ".join(f"{1.001 + i / 1000:.3f}" for i in range(1000))
    rho = ", ".join(f"{1 + i / 100:.2f}" for i in range(1000))
    rewards = ", ".join(str(1 + i) for i in range(1000))
    spec = spec_file(tmp_path, f"""
        worlds = ["u_trap"]
        seeds = [0]
        trials = 1
        [parameters]
        "planner.fill_speed" = [{values}]
        "field.rho0" = [{rho}]
        "rewards.goal" = [{rewards}]
        """)  # fmt: skip
    tracemalloc.start()
    t = time.monotonic()
    line = refused(capsys, tmp_path, "sweep", spec, "--out", tmp_path / "r.parquet",
                   words="the sweep has 1,000,000,000 tasks, more than 1,000,000")  # fmt: skip
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert time.monotonic() - t < 20 and peak < 200e6, (peak, line)


BAD_SPEC_VALUES = [
    ("seeds = [18446744073709551616]\ntrials = 1", "seeds: 18446744073709551616 is not"),
    ('seeds = [0]\ntrials = 1\nmodes = ["continuous"]\nnoise = [["low"]]', "is not a level"),
    ("seeds = [0]\ntrials = 1\nmax_steps = 9223372036854775808", "'max_steps' must be a"),
    ("seeds = [0]\ntrials = 1\nsimulations = 10000000", "'simulations' must be a whole"),
    ("seeds = [0]\ntrials = 1000000\nsimulations = 1000000", "budget"),
    ("seeds = [2, 2.0]\ntrials = 1", "lists 2.0 twice (as 2 and 2.0)"),
    ('seeds = [0]\ntrials = 1\n[parameters]\n"rewards.obstacle" = [0.0, -0.0]', "twice"),
    ("seeds = [0]\ntrials = " + "9" * 5000, "a value cannot be read"),
]


@pytest.mark.parametrize("body, words", BAD_SPEC_VALUES, ids=[w for _, w in BAD_SPEC_VALUES])
def test_bad_spec_values_exit_2_and_leave_no_output(tmp_path, capsys, body, words):
    spec = spec_file(tmp_path, 'worlds = ["u_trap"]\n' + body)
    refused(capsys, tmp_path, "sweep", spec, "--out", tmp_path / "r.parquet", words=words)
    refused(capsys, tmp_path, "sweep", spec, words=words)  # the default --out: spec.parquet


def test_a_scheduler_that_is_no_address_exits_2(tmp_path, capsys):
    spec = spec_file(tmp_path, 'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1')
    refused(capsys, tmp_path, "sweep", spec, "--scheduler", "not-an-address",
            words="--scheduler 'not-an-address': not a scheduler address")  # fmt: skip


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_fails_fast_and_leaves_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = spec_file(tmp_path, 'worlds = ["u_trap"]\nseeds = [0]\ntrials = 1')
    before = listing(tmp_path)
    t = time.monotonic()
    code = main(["sweep", str(spec), "--scheduler", f"tcp://127.0.0.1:{free_port()}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and "cannot reach the scheduler" in err[0], err
    assert time.monotonic() - t < 10
    assert listing(tmp_path) == before  # no 0-row table at --out


# ------------------------------------------------------------------------ sweeps: resume


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    c = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )
    try:
        yield c
    finally:
        c.close()


def table_of(path):
    import pyarrow.parquet as pq
    from pyarrow import csv

    if str(path).endswith(".csv"):
        import pyarrow as pa

        return csv.read_csv(path, convert_options=csv.ConvertOptions(
            column_types={"task": pa.string()})).to_pylist()  # fmt: skip
    return pq.read_table(path).to_pylist()


def keys(rows):
    return sorted((r["task"], r["simulation"], r["trial"]) for r in rows)


THREE = 'worlds = ["u_trap"]\nseeds = [0, 1]\nsimulations = 1\ntrials = 3\n'


def test_resume_drops_repeated_csv_rows_and_redoes_the_task(tmp_path, capsys, cluster):
    spec = spec_file(tmp_path, THREE)
    out = tmp_path / "r.csv"
    addr = cluster.scheduler_address
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr, "--quiet"]) == 0
    good = table_of(out)
    lines = out.read_text().splitlines()
    out.write_text("\n".join(lines + lines[1:3]) + "\n")  # two rows duplicated by hand
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr]) == 0
    err = capsys.readouterr().err
    assert "1 task(s) had rows missing or repeated; they run again" in err
    assert keys(table_of(out)) == keys(good) and len(table_of(out)) == 6


def test_resume_redoes_a_task_with_rows_missing(tmp_path, capsys, cluster):
    import pyarrow.parquet as pq

    spec = spec_file(tmp_path, THREE)
    out = tmp_path / "r.parquet"
    addr = cluster.scheduler_address
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr, "--quiet"]) == 0
    good = pq.read_table(out)
    pq.write_table(good.slice(2, 4), out)  # 2 of the first task's 3 rows gone
    capsys.readouterr()
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr]) == 0
    captured = capsys.readouterr()
    assert "1 task(s) had rows missing or repeated" in captured.err
    assert "1 task(s) run, 1 already done" in captured.out
    assert pq.read_table(out).equals(good)


def test_a_corrupt_part_is_dropped_and_its_task_redone(tmp_path, capsys, cluster):
    from apf_robot.sweep import load_spec, run_task
    from apf_robot.sweep.store import Store

    spec_path = spec_file(tmp_path, THREE)
    spec = load_spec(spec_path)
    out = tmp_path / "r.parquet"
    store = Store(out, spec)
    store.write_part(spec.tasks[1], run_task(spec.tasks[1]))
    bad = store.parts / f"{spec.tasks[0].id}.parquet"
    bad.write_bytes(b"PAR1 this is no parquet file")
    foreign = store.parts / "0123456789abcdef0123.parquet"  # a task of no spec: left alone
    foreign.write_bytes(b"not mine")
    addr = cluster.scheduler_address
    capsys.readouterr()
    assert Store(out, spec).notes == [f"{bad}: dropped (it cannot be read: ArrowInvalid); its "
                                      "task runs again"]  # fmt: skip
    assert foreign.read_bytes() == b"not mine"  # not this spec's: neither used nor deleted
    bad.write_bytes(b"PAR1 this is no parquet file")
    assert main(["sweep", str(spec_path), "--out", str(out), "--scheduler", addr]) == 0
    captured = capsys.readouterr()
    assert f"{bad}: dropped (it cannot be read" in captured.err
    assert "1 task(s) run, 1 already done" in captured.out
    assert keys(table_of(out)) == sorted((t.id, 1, k) for t in spec.tasks for k in (1, 2, 3))


def test_store_counts_a_task_done_from_the_output_or_a_part_only_when_whole(tmp_path):
    """The resume bookkeeping itself (issue 14: the mutation at store.py:91 survived)."""
    from apf_robot.sweep import load_spec, run_task
    from apf_robot.sweep.store import Store

    spec = load_spec(spec_file(tmp_path, THREE))
    a, b = spec.tasks
    out = tmp_path / "r.parquet"
    store = Store(out, spec)
    store.write_part(a, run_task(a))
    assert Store(out, spec).finished() == {a.id} and not Store(out, spec).complete()
    store.write_part(b, run_task(b)[:2])  # a part missing a row is not done
    assert Store(out, spec).finished() == {a.id}
    store = Store(out, spec)
    store.write_part(b, run_task(b))
    store.consolidate()
    assert Store(out, spec).finished() == {a.id, b.id}  # from the output alone
    store = Store(out, spec)  # output rows and parts count together
    import pyarrow.parquet as pq

    pq.write_table(pq.read_table(out).slice(0, 3), out)  # the output holds only task a
    store = Store(out, spec)
    assert store.finished() == {a.id}
    store.write_part(b, run_task(b))
    assert Store(out, spec).finished() == {a.id, b.id}


def test_ctrl_c_keeps_the_parts_and_writes_no_output(tmp_path, capsys, cluster, monkeypatch):
    from apf_robot.sweep import cluster as sweep_cluster

    spec = spec_file(tmp_path, 'worlds = ["u_trap"]\nseeds = [0, 1, 2, 3]\ntrials = 2')
    out = tmp_path / "r.parquet"
    real = sweep_cluster._finish
    calls = []

    def finish_then_ctrl_c(*args):
        real(*args)
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(sweep_cluster, "_finish", finish_then_ctrl_c)
    addr = cluster.scheduler_address
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr, "--quiet"]) == 130
    err = capsys.readouterr().err
    assert not out.exists(), "an interrupted sweep must not look finished"
    assert "2 of 4 tasks are stored in" in err and "rerun the same command to resume" in err
    assert len(list((tmp_path / "r.parquet.parts").glob("*.parquet"))) == 2
    monkeypatch.setattr(sweep_cluster, "_finish", real)
    assert main(["sweep", str(spec), "--out", str(out), "--scheduler", addr]) == 0
    assert "resuming: 2 of 4 tasks already done" in capsys.readouterr().err
    assert len(table_of(out)) == 8 and not (tmp_path / "r.parquet.parts").exists()


def test_the_sweep_output_may_not_be_its_spec_or_a_world(tmp_path, capsys):
    world = tmp_path / "w.toml"
    world.write_text(OK)
    spec = spec_file(tmp_path, 'worlds = ["w.toml"]\nseeds = [0]\ntrials = 1')
    refused(capsys, tmp_path, "sweep", spec, "--out", spec, words="an output must never be")
    refused(capsys, tmp_path, "sweep", spec, "--out", world, words="an output must never be")


# ------------------------------------------------------------------------------- memory


def big_world(tmp_path, n=300) -> Path:
    rows = ["#" * n] + ["#" + "." * (n - 2) + "#" for _ in range(n - 2)] + ["#" * n]
    rows[1] = "#SK" + rows[1][3:]
    rows[-2] = rows[-2][:-2] + "G#"
    p = tmp_path / "big.toml"
    p.write_text('map = """\n' + "\n".join(rows) + '\n"""\n')
    return p


def test_a_world_too_large_for_the_budget_is_refused_before_its_model(
    tmp_path, capsys, monkeypatch
):
    import apf_robot.runs as runs

    def no_model(*a, **k):
        raise AssertionError("the model was built before the budget was checked")

    monkeypatch.setattr(runs, "maze_model", no_model)
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    world = big_world(tmp_path)
    # 300 x 300 cells with a key: 180,000 states; at 160 bytes each, 28.8 MB > 10 MB
    for argv in (["run", world], ["run", world, "--mode", "continuous"], ["compare", world]):
        line = refused(capsys, tmp_path, *argv, words="a 300x300 world with a key has 180,000")
        assert "more than the 10 MB budget" in line and "APF_ROBOT_MEMORY_GB" in line


def test_a_run_too_large_for_the_budget_is_refused_before_its_field_file_is_read(
    tmp_path, capsys, monkeypatch
):
    # the world's size is known from the world: the budget is checked first, so a damaged
    # (or huge) field file is never opened for a run that cannot fit
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    world = big_world(tmp_path)
    damaged = tmp_path / "f.npz"
    damaged.write_bytes(b"not a zip archive")
    for mode in ("grid", "continuous"):
        line = refused(
            capsys, tmp_path, "run", world, "--mode", mode, "--load-field", damaged,
            words="a 300x300 world with a key has 180,000",
        )  # fmt: skip
        assert "more than the 10 MB budget" in line and "f.npz" not in line


def test_a_run_whose_trials_exceed_the_budget_is_refused_before_its_field_file_is_read(
    tmp_path, capsys, monkeypatch
):
    # docs/promises.md: "run --load-field FILE checks the budget before it reads the field
    # file: a run that cannot fit is refused without opening it". A small world whose
    # per-trial results (25 bytes a trial: 25 MB for 10^6 trials) exceed a 10 MB budget
    # cannot fit either; the world file alone is within the budget, so the early check
    # must count the run's trials (review: cmd_run checks 1 simulation of 1 trial)
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    damaged = tmp_path / "f.npz"
    damaged.write_bytes(b"not a zip archive")
    line = refused(
        capsys, tmp_path, "run", "u_trap", "--trials", "1000000", "--load-field", damaged,
        words="more than the 10 MB budget",
    )  # fmt: skip
    assert "f.npz" not in line


@pytest.mark.parametrize("value", ["nan", "inf", "16GB", "0", "-1", ""])
def test_a_bad_memory_budget_exits_2(tmp_path, capsys, monkeypatch, value):
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", value)
    refused(capsys, tmp_path, "info", "u_trap", words=f"APF_ROBOT_MEMORY_GB={value!r}: must be")


def test_baselines_checks_every_method_before_any_runs(tmp_path, capsys, monkeypatch):
    import apf_robot.grid.compare_learners as cl
    from apf_robot.budget import batch_bytes, model_bytes

    def no_run(*a, **k):
        raise AssertionError("a method ran before every budget was checked")

    monkeypatch.setattr(cl, "run_baselines", no_run)
    n, sims, trials = 1400, 400, 100  # key_door: 25 x 28 cells, with a key
    fits = model_bytes(n) + batch_bytes(n, sims, trials)  # the method's batch fits ...
    q_table = batch_bytes(4 * n, sims, trials)  # ... Q-learning's Q table does not
    assert fits < q_table
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", str((fits + q_table) / 2 / 1e9))
    refused(capsys, tmp_path, "baselines", "key_door", "--simulations", sims,
            words=f"{sims} simulations need about")  # fmt: skip


# -------------------------------------------------------------------------------- files


def fresh_world(tmp_path) -> Path:
    w = tmp_path / "w.toml"
    w.write_text(OK)
    return w


def test_an_output_is_never_an_input(tmp_path, capsys):
    w = fresh_world(tmp_path)
    refused(capsys, tmp_path, "run", w, "--out", w, words="--out names the world file")
    link = tmp_path / "link.json"
    link.symlink_to(w)
    refused(capsys, tmp_path, "run", w, "--out", link, words="an output must never be an input")
    hard = tmp_path / "hard.json"
    os.link(w, hard)
    refused(capsys, tmp_path, "run", w, "--out", hard, words="an output must never be an input")
    refused(capsys, tmp_path, "run", w, "--save-field", w, words="--save-field names the world")
    field = tmp_path / "f.npz"
    assert main(["run", str(w), "--trials", "1", "--save-field", str(field), "--quiet"]) == 0
    refused(capsys, tmp_path, "run", w, "--load-field", field, "--out", field,
            words="--out names --load-field")  # fmt: skip
    refused(capsys, tmp_path, "run", w, "--load-field", field, "--save-field", field,
            words="--save-field names --load-field")  # fmt: skip
    refused(capsys, tmp_path, "table1", w, "--out", hard, words="names the world file")
    refused(capsys, tmp_path, "compare", w, "--out", link, words="names the world file")


def test_out_probes_run_before_the_work(tmp_path, capsys):
    dangling = tmp_path / "d.json"
    dangling.symlink_to(tmp_path / "missing" / "x.json")
    refused(capsys, tmp_path, "run", "u_trap", "--out", dangling,
            words="is a symbolic link to")  # fmt: skip
    loop = tmp_path / "loop.json"
    loop.symlink_to(loop)
    refused(capsys, tmp_path, "run", "u_trap", "--out", loop, words="is a symbolic link loop")
    long_name = tmp_path / ("x" * 256)
    refused(capsys, tmp_path, "run", "u_trap", "--out", long_name, words="the name is 256 bytes")


def test_a_245_byte_name_is_written(tmp_path, capsys):
    """Legal itself; its temporary neighbour must be legal too."""
    out = tmp_path / ("r" * 240 + ".json")
    rrd = tmp_path / ("c" * 241 + ".rrd")
    assert len(out.name) == len(rrd.name) == 245
    argv = ["run", "u_trap", "--trials", "1", "--out", str(out), "--quiet"]
    pytest.importorskip("rerun")
    assert main(argv + ["--record", str(rrd)]) == 0, capsys.readouterr().err
    assert json.loads(out.read_text())["trials"] and rrd.stat().st_size > 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, rrd.name])


def root_only():
    if os.geteuid() != 0:
        pytest.skip("needs root (chattr, mount)")


def test_an_immutable_out_is_refused_before_the_work(tmp_path, capsys):
    root_only()
    out = tmp_path / "r.json"
    out.write_text("{}")
    if subprocess.run(["chattr", "+i", str(out)], capture_output=True).returncode:
        pytest.skip("chattr +i is not supported here")
    try:
        refused(capsys, tmp_path, "run", "u_trap", "--out", out, words="cannot be replaced")
    finally:
        subprocess.run(["chattr", "-i", str(out)])


@pytest.fixture
def mount(tmp_path):
    """A small tmpfs at tmp_path/mnt: ``mount(options)``; unmounted afterwards."""
    root_only()
    where = tmp_path / "mnt"
    where.mkdir()
    mounted = []

    def do(options):
        if mounted:
            subprocess.run(["umount", str(where)], check=True)
            mounted.pop()
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)],
                           capture_output=True)  # fmt: skip
        if r.returncode:
            pytest.skip("cannot mount a tmpfs here")
        mounted.append(1)
        return where

    yield do
    if mounted:
        subprocess.run(["umount", "-l", str(where)])


def test_a_link_onto_a_read_only_mount_is_refused_before_the_work(tmp_path, capsys, mount):
    where = mount("size=1m")
    (where / "r.json").write_text("{}")
    subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)
    link = tmp_path / "link.json"
    link.symlink_to(where / "r.json")
    refused(capsys, tmp_path, "run", "u_trap", "--out", link, words="cannot be replaced")
    refused(capsys, tmp_path, "run", "u_trap", "--out", where / "new.json",
            words="cannot write in")  # fmt: skip


def test_a_full_disk_names_the_output_and_keeps_no_part_of_it(tmp_path, mount):
    where = mount("size=64k")
    with open(where / "filler", "wb", buffering=0) as fh:  # fill the disk to the last block
        with contextlib.suppress(OSError):
            while True:
                fh.write(b"x" * 4096)
    out = where / "r.json"
    r = cli("run", "key_door", "--trials", "30", "--out", out, "--quiet")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert f"{out}: could not be written (No space left on device)" in lines[0]
    assert [p.name for p in where.iterdir()] == ["filler"]


def no_bigger_than(n):
    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (n, n))

    return limit


def test_a_full_disk_does_not_keep_a_cut_recording(tmp_path):
    """The disk fills mid-recording (a 60 kB file limit): exit 1, one line naming the file,
    no rerun log lines, nothing kept."""
    pytest.importorskip("rerun")
    rrd = tmp_path / "x.rrd"
    code = (
        "import sys, apf_robot.files.recording as R; R.CLOSE_TIMEOUT_S = 10; "
        "from apf_robot.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    r = subprocess.run(
        [sys.executable, "-c", code, "run", "u_trap", "--trials", "3", "--record", str(rrd),
         "--quiet"],
        capture_output=True, text=True, timeout=120, env=ENV, preexec_fn=no_bigger_than(60_000),
    )  # fmt: skip
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1, r.stderr
    assert f"{rrd}: the recording" in lines[0] and "nothing was kept" in lines[0]
    assert list(tmp_path.iterdir()) == []


def test_a_cut_recording_is_told_from_a_whole_one(tmp_path):
    pytest.importorskip("rerun")
    from apf_robot.files.recording import _unfinished

    rrd = tmp_path / "whole.rrd"
    assert main(["run", "u_trap", "--trials", "2", "--record", str(rrd), "--quiet"]) == 0
    assert _unfinished(rrd) is None
    data = rrd.read_bytes()
    for name, cut, why in (("half", len(data) // 2, "it is cut short"),
                           ("footless", len(data) - 10, "it has no footer"),
                           ("empty", 0, "the file is empty")):  # fmt: skip
        (tmp_path / name).write_bytes(data[:cut])
        assert _unfinished(tmp_path / name) == why, name


@pytest.mark.slow
def test_two_sigterms_5_ms_apart_keep_a_whole_recording(tmp_path):
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader

    rrd = tmp_path / "s.rrd"
    # the run says on stdout when its first trial has ended: its handlers are installed
    # (main does that first) and its recording holds a trial, so the signals land in the work
    # however loaded the machine; 1,000 trials cannot all end before they do (the first
    # takes seconds, each later one at least 83 cells of driving)
    code = (
        "import sys, apf_robot.cli.commands as C\n"
        "update = C._Checked.update\n"
        "def told(self, n=1):\n"
        "    update(self, n)\n"
        "    if not getattr(C, 'told', False):\n"
        "        C.told = True\n"
        "        print('trial ended', flush=True)\n"
        "C._Checked.update = told\n"
        "from apf_robot.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    proc = subprocess.Popen(
        [sys.executable, "-c", code, "run", "key_door", "--mode", "continuous",
         "--trials", "1000", "--record", str(rrd), "--quiet"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    assert proc.stdout is not None
    hung = threading.Timer(600, proc.kill)  # a run that hangs silent ends, and fails below
    hung.start()
    said = proc.stdout.readline()  # blocks until the first trial ended (or the run died)
    hung.cancel()
    assert said == "trial ended\n", (said, proc.communicate(timeout=120))
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    rest, err = proc.communicate(timeout=120)
    assert proc.returncode == 143 and not rest, err
    assert len(err.strip().splitlines()) == 1, err
    assert rrd.exists() and not list(tmp_path.glob(".s.rrd.*")), list(tmp_path.iterdir())
    assert sum(1 for _ in RrdReader(str(rrd)).stream()) > 0


def test_run_grid_on_a_model_without_a_space_and_a_field_file(tmp_path):
    from apf_robot.method.model import TabularModel
    from apf_robot.runs import run_grid

    model = TabularModel(
        coords=np.array([[0.0], [1.0]]),
        next_state=np.array([[1], [1]]),
        blocked=np.array([[False], [False]]),
        reward=np.array([0.0, 10.0]),
        obstacle=np.array([False, False]),
        terminal=np.array([False, True]),
        start=0,
        action_names=("right",),
        coord_names=("x",),
    )
    with pytest.raises(ValueError, match="has none .it is not a grid.; pass the field as an"):
        run_grid(model, trials=1, field=str(tmp_path / "f.npz"))


# ------------------------------------------------------------------------- weak cases


def test_a_failed_set_leaves_no_member(tmp_path, monkeypatch):
    from apf_robot.errors import WriteError
    from apf_robot.files import results

    a, b = tmp_path / "study.json", tmp_path / "study.png"
    a.write_text("old")

    def fail(*args, **kw):
        raise WriteError("b: could not be written (No space left on device)")

    with pytest.raises(WriteError), results.output_set():
        results.write_json(a, {"x": 1})
        fail()
    assert a.read_text() == "old" and not b.exists() and sorted(tmp_path.iterdir()) == [a]
    with results.output_set():
        results.write_json(a, {"x": 1})
        results.write_atomic(b, b"png")
    assert json.loads(a.read_text()) == {"x": 1} and b.read_bytes() == b"png"


def test_run_writes_out_and_save_field_together_or_not_at_all(tmp_path, capsys, monkeypatch):
    import apf_robot.cli.commands as c
    from apf_robot.errors import WriteError

    def full_disk(path, *a):
        raise WriteError(f"{path}: could not be written (No space left on device); nothing "
                         "was kept")  # fmt: skip

    monkeypatch.setattr(c, "save_field", full_disk)
    out, field = tmp_path / "r.json", tmp_path / "f.npz"
    code = main(["run", "u_trap", "--trials", "1", "--out", str(out), "--save-field",
                 str(field), "--quiet"])  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and f"{field}: could not be written" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_out_through_a_symlink_to_a_0600_file_keeps_link_and_mode(tmp_path):
    target = tmp_path / "secret.json"
    target.write_text("{}")
    target.chmod(0o600)
    link = tmp_path / "link.json"
    link.symlink_to(target)
    assert main(["run", "u_trap", "--trials", "1", "--out", str(link), "--quiet"]) == 0
    assert link.is_symlink() and os.readlink(link) == str(target)
    assert stat.S_IMODE(target.stat().st_mode) == 0o600
    assert json.loads(target.read_text())["world"] == "u_trap"


def test_plot_must_be_a_png(tmp_path, capsys):
    refused(capsys, tmp_path, "baselines", "u_trap", "--plot", tmp_path / "x.txt",
            words="the plot is a PNG; give a name ending .png")  # fmt: skip


@pytest.mark.parametrize(
    "char, point", [("\u0405", "U+0405"), ("\uff27", "U+FF27"), ("\u0301", "U+0301")]
)
def test_look_alike_map_characters_are_shown_with_their_code_point(tmp_path, capsys, char, point):
    w = tmp_path / "w.toml"
    w.write_text(f'map = """\n#####\n#S.{char}#\n#####\n"""\n', encoding="utf-8")
    refused(capsys, tmp_path, "run", w, words=f"'{char}' ({point})")


def test_symlink_loops_are_reported_as_such(tmp_path, capsys):
    loop = tmp_path / "w.toml"
    loop.symlink_to(loop)
    refused(capsys, tmp_path, "run", loop, words="is a symbolic link loop")
    refused(capsys, tmp_path, "sweep", loop, words="is a symbolic link loop")


def test_size_limits_read_the_same_in_messages_and_docs(tmp_path, capsys):
    """The figures the messages give are the ones docs/promises.md gives."""
    docs = (ROOT / "docs" / "promises.md").read_text()
    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(70_000_000)
    line = refused(capsys, tmp_path, "info", big, words="world files are at most")
    limit = line.split("world files are at most ")[1].strip()
    assert f"at most {limit}" in docs, limit
    field = tmp_path / "f.npz"
    with open(field, "wb") as fh:
        fh.truncate(1_200_000_000)
    line = refused(capsys, tmp_path, "run", "u_trap", "--load-field", field,
                   words="field files are at most")  # fmt: skip
    limit = line.split("field files are at most ")[1].strip()
    assert f"at most {limit}" in docs, limit


@pytest.mark.slow
def test_ctrl_c_during_study_with_workers_prints_no_worker_tracebacks(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "apf_robot", "study", "key_door", "--workers", "2",
         "--simulations", "4", "--trials", "30", "--levels", "none,high"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
        start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip

    def workers():
        kids = Path(f"/proc/{proc.pid}/task/{proc.pid}/children")
        return [int(k) for k in kids.read_text().split()] if kids.exists() else []

    try:
        deadline = time.monotonic() + 60
        while len(workers()) < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert len(workers()) >= 2
        time.sleep(1.0)
        for pid in workers():  # a worker alone gets SIGINT: it leaves it to the main process
            os.kill(pid, signal.SIGINT)
        time.sleep(1.0)
        assert proc.poll() is None
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole group
        _, err = proc.communicate(timeout=60)
    finally:  # a failed check must not leave the study running (it did once, for hours)
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert err.strip().splitlines()[-1] == "apf-robot: interrupted", err


def test_a_study_stopped_with_workers_leaves_no_pool_thread_behind():
    """A stopped study waits for its pool's manager thread. One left running closes its
    wake-up pipe while Python's exit hook writes to it: "Exception ignored ... Bad file
    descriptor" after the CLI's one line (the Ctrl-C test above failed so in CI, once)."""
    from concurrent.futures.process import _ExecutorManagerThread

    import apf_robot as apf
    from apf_robot.study import study

    def stop(level, done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        study(apf.load_world("u_trap"), levels=("none",), trials=5, simulations=4,
              transfer_trials=2, workers=2, progress=stop)  # fmt: skip
    left = [t for t in threading.enumerate() if isinstance(t, _ExecutorManagerThread)]
    assert not any(t.is_alive() for t in left), left


# ------------------------------------------------------------------- a newcomer's trial


def test_progress_lines_at_a_steady_pace_off_a_terminal(tmp_path):
    env = dict(ENV, APF_ROBOT_PROGRESS_S="0.2")
    r = cli("run", "key_door", "--mode", "continuous", "--trials", "3", env=env)
    lines = [x for x in r.stderr.splitlines() if "/3 trials (" in x]
    assert r.returncode == 0, r.stderr
    assert len(lines) >= 2 and lines[0].startswith("apf-robot: key_door (robot): "), r.stderr
    done = [int(x.split(": ")[2].split("/")[0]) for x in lines]
    assert done == sorted(done)  # a count that only grows, one line per period
    r = cli("run", "u_trap", "--trials", "5", "--quiet", env=env)
    assert r.stderr == ""


def test_a_bad_progress_period_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("APF_ROBOT_PROGRESS_S", "0")
    refused(capsys, tmp_path, "info", "u_trap", words="APF_ROBOT_PROGRESS_S='0': must be")


def test_a_last_optimal_trial_alone_is_not_settled():
    from apf_robot.outcomes import converged_trial
    from apf_robot.report import SETTLED_TRIALS, run_summary

    def doc(steps):
        conv = converged_trial(np.array(steps), np.ones(len(steps), bool), 83)
        trials = [{"trial": i + 1, "steps": s, "outcome": "reached"} for i, s in
                  enumerate(steps)]  # fmt: skip
        return {"world": "w", "mode": "grid", "seed": 0, "optimal_steps": 83,
                "trials": trials, "converged_trial": conv}  # fmt: skip

    text = run_summary(doc([797, 83, 755, 83, 1327, 83, 761, 85, 719, 83]))
    assert "not settled: only the last 1 trial(s) take the optimal 83 steps" in text
    assert f"settled needs {SETTLED_TRIALS} in a row" in text
    assert SETTLED_TRIALS == 5  # the number docs/promises.md states
    text = run_summary(doc([797, 83, 755, 83, 83, 83, 83, 83]))  # 5 in a row
    assert "every trial from 4 on takes the optimal 83 steps (5 trials)" in text
    assert "not settled" in run_summary(doc([797, 755, 83, 83, 83, 83]))


def test_the_cluster_recipe_passes_host_to_every_dask_worker():
    text = (ROOT / "docs" / "sweeps.md").read_text()
    commands = [ln for ln in text.splitlines() if "dask worker " in ln]
    assert commands, "docs/sweeps.md shows no dask worker command"
    assert all("--host" in ln for ln in commands), commands


# ------------------------------------------------------------------ one error hierarchy


def test_every_bad_input_error_is_an_input_error():
    from apf_robot.errors import (
        BudgetError,
        Fault,
        InputError,
        OutputError,
        UsageError,
        WorldError,
        WriteError,
    )
    from apf_robot.sweep import SpecError, SweepError

    for cls in (UsageError, BudgetError, OutputError, WorldError, SpecError):
        assert issubclass(cls, InputError), cls
    for cls in (SweepError, WriteError):  # faults after the start: exit 1, not 2
        assert issubclass(cls, Fault) and not issubclass(cls, InputError), cls


def test_load_world_names_a_symlink_loop_and_a_dangling_link(tmp_path):
    """From Python too, a loop is a loop and a dangling link says where it points (the CLI
    checked this before the loader did)."""
    from apf_robot import load_world
    from apf_robot.errors import InputError

    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(InputError, match="is a symbolic link loop"):
        load_world(a)
    gone = tmp_path / "gone.toml"
    gone.symlink_to(tmp_path / "missing" / "w.toml")
    with pytest.raises(InputError, match="symbolic link to a missing file"):
        load_world(gone)


def test_a_missing_extra_is_named_with_its_pip_command(monkeypatch, tmp_path, capsys):
    """Without pyarrow a sweep, without Pillow a map, is exit 2 and the extra to install
    (they were internal errors)."""
    import importlib.util

    real = importlib.util.find_spec
    gone = {"pyarrow", "PIL"}
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name in gone else real(name, *a)
    )
    assert main(["sweep", str(ROOT / "scripts" / "sweep_example.toml"), "--out",
                 str(tmp_path / "r.parquet")]) == 2  # fmt: skip
    assert "pip install 'apf-robot[sweep]'" in capsys.readouterr().err
    assert main(["info", str(ROOT / "worlds" / "maps" / "office.toml")]) == 2
    assert "pip install 'apf-robot[maps]'" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_a_stop_swallowed_by_a_finaliser_prints_no_traceback():
    """A SIGTERM that lands in pymunk's ffi.gc callback is 'unraisable': Python would print
    its traceback (seen once in a signal test). The CLI's hook keeps quiet about it, since
    check_signals raises it again; other unraisable errors still reach Python's hook."""
    import signal as sig
    import types

    from apf_robot.cli import _quiet_unraisable
    from apf_robot.errors import Terminated

    seen: list[object] = []
    hook = _quiet_unraisable(seen.append)
    stop = types.SimpleNamespace(exc_value=Terminated(sig.SIGTERM))
    other = types.SimpleNamespace(exc_value=ValueError("x"))
    hook(stop)
    hook(types.SimpleNamespace(exc_value=KeyboardInterrupt()))
    hook(other)
    assert seen == [other]


def test_a_budget_no_single_simulation_fits_does_not_advise_zero_simulations(monkeypatch):
    from apf_robot.budget import check_budget

    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.01")
    with pytest.raises(InputError) as err:
        check_budget(100, 2, 10_000_000)
    assert "at most 0" not in str(err.value)
    assert "run fewer trials" in str(err.value)
