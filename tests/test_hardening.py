"""Bad input, told in one line with exit 2, refused before any work, leaving nothing behind
and touching nothing but the named outputs; signals close recordings properly."""

import io
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import OK, listing

from apf_robot.cli import main


def refused(capsys, folder: Path, *argv, words: str):
    """Run the CLI; it must exit 2 with one line holding ``words`` and change nothing."""
    before = listing(folder)
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err and words in lines[0], lines[0]
    assert listing(folder) == before, "a file was written, changed or left behind"
    return lines[0]


# ---------------------------------------------------------------------------- world files

BAD_WORLD_TEXTS = [
    ("nested arrays", OK + "[field]\nrho0 = " + "[" * 1000 + "]" * 1000, "nested too deeply"),
    ("nested tables", OK + "x = " + "{a = " * 600 + "1" + "}" * 600, "nested too deeply"),
    ("huge integer", OK + "[field]\nrho0 = " + "9" * 400, "400-digit integer"),
    ("rho0 1e19", OK + "[field]\nrho0 = 1e19", "[field] rho0 must be in (0, 100]"),
    ("cell_size 1e308", OK + "[continuous]\ncell_size = 1e308", "cell_size must be in"),
    ("mass 1e308", OK + "[robot]\nmass = 1e308", "[robot] mass must be in [0.01, 10000]"),
    ("mass 5e-324", OK + "[robot]\nmass = 5e-324", "[robot] mass must be in [0.01, 10000]"),
    ("radius 1e-300", OK + "[robot]\nradius = 1e-300", "[robot] radius must be in [0.005, 10]"),
    ("goal 1e308", OK + "[rewards]\ngoal = 1e308", "[rewards] goal must be in (0, 1e+06]"),
    (
        "hysteresis near half a cell",
        OK + "[continuous]\nhysteresis = 0.23",
        "plus [controller] tolerance",
    ),
    (
        "tiny cell, robot scaled to fit",
        OK + "[continuous]\ncell_size = 0.07\nhysteresis = 0.02\n[robot]\nradius = 0.03",
        "plus [controller] tolerance",
    ),
    (
        "unbounded recovery budget",
        OK + "[robot]\nmax_speed = 0\n[recovery]\nbudget_s = 1e308\n",
        "[recovery] budget_s must be in (0, 1e+06]",
    ),
]


@pytest.mark.parametrize("what, text, words", BAD_WORLD_TEXTS, ids=[c[0] for c in BAD_WORLD_TEXTS])
def test_bad_world_files(tmp_path, capsys, what, text, words):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    refused(capsys, tmp_path, "info", path, words=words)
    refused(capsys, tmp_path, "run", path, "--out", tmp_path / "r.json", words=words)


def test_a_byte_order_mark_is_accepted(tmp_path, capsys):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + OK.encode())
    assert main(["info", str(path)]) == 0


@pytest.mark.parametrize("special", ["/dev/zero", "/dev/urandom", "/dev/null"])
def test_a_device_is_not_a_world_file(tmp_path, capsys, special):
    refused(capsys, tmp_path, "info", special, words="not a regular file")


def test_a_fifo_is_refused_without_blocking(tmp_path, capsys):
    fifo = tmp_path / "w.toml"
    os.mkfifo(fifo)
    refused(capsys, tmp_path, "info", fifo, words="not a regular file")


def test_world_names_and_paths_cannot_break_the_terminal_or_the_one_line(tmp_path, capsys):
    path = tmp_path / "esc.toml"
    path.write_text('name = "\\u001b[31mred"\ndescription = "bell \\u0007"\n' + OK)
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\x07" not in out and "\\x1b[31mred" in out
    odd = tmp_path / "two\nlines.toml"
    odd.write_text("map = 3")
    refused(capsys, tmp_path, "info", odd, words="two\\nlines.toml")


# ---------------------------------------------------------------------------- field files


def field_file(path: Path, **arrays) -> Path:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def npy(path: Path, array) -> Path:
    with open(path, "wb") as fh:
        np.save(fh, array)
    return path


def good(**override):
    arrays = {
        "field": np.ones(15 * 22),
        "shape": np.array([1, 15, 22]),
        "world": np.array("u_trap"),
    }
    arrays.update(override)
    return arrays


def test_a_good_field_file_loads(tmp_path, capsys):
    f = field_file(tmp_path / "f.npz", **good())
    assert main(["run", "u_trap", "--trials", "1", "--load-field", str(f), "--quiet"]) == 0


def _corrupt(path: Path) -> Path:
    data = bytearray(path.read_bytes())
    data[120] ^= 0xFF  # inside the first member's data: the CRC no longer matches
    path.write_bytes(bytes(data))
    return path


def _bomb(path: Path) -> Path:
    # a member declared (and compressed) far larger than any field of the world
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.writestr("field.npy", b"\0" * 50_000_000)
        for name in ("shape", "world"):
            b = io.BytesIO()
            np.save(b, good()[name])
            zf.writestr(f"{name}.npy", b.getvalue())
    return path


def _huge_header(path: Path) -> Path:
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        buf, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)}
    )
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("field.npy", buf.getvalue())
        for name in ("shape", "world"):
            b = io.BytesIO()
            np.save(b, good()[name])
            zf.writestr(f"{name}.npy", b.getvalue())
    return path


BAD_FIELDS = [
    ("empty", lambda p: write(p, b""), "damaged or truncated"),
    ("random bytes", lambda p: write(p, os.urandom(3000)), "damaged or truncated"),
    (
        "truncated",
        lambda p: write(p, field_file(p, **good()).read_bytes()[:300]),
        "damaged or truncated",
    ),
    ("CRC corrupt", lambda p: _corrupt(field_file(p, **good())), "damaged or truncated"),
    ("plain .npy", lambda p: npy(p, np.ones(330)), "damaged or truncated"),
    ("missing member", lambda p: field_file(p, field=np.ones(330)), "it holds field.npy"),
    (
        "shape of two",
        lambda p: field_file(p, **good(shape=np.array([15, 22]))),
        "not three whole numbers",
    ),
    (
        "shape of floats",
        lambda p: field_file(p, **good(shape=np.array([1.0, 15, 22]))),
        "not three whole numbers",
    ),
    ("strings", lambda p: field_file(p, **good(field=np.array(["a"] * 330))), "not a 1-D array"),
    ("complex", lambda p: field_file(p, **good(field=np.ones(330) * 1j)), "complex128"),
    (
        "objects",
        lambda p: field_file(p, **good(field=np.array([None] * 330, dtype=object))),
        "Python objects",
    ),
    # "holds NaN at", not "NaN": the temporary path holds the test id, NaN included
    ("NaN", lambda p: field_file(p, **good(field=np.full(330, np.nan))), "holds NaN at"),
    ("all inf", lambda p: field_file(p, **good(field=np.full(330, np.inf))), "no finite value"),
    ("wrong length", lambda p: field_file(p, **good(field=np.ones(329))), "holds 329 values"),
    (
        "another world",
        lambda p: field_file(p, **good(shape=np.array([2, 25, 28]), field=np.ones(1400))),
        "25x28 world",
    ),
    ("zip bomb", _bomb, "declares"),
    ("huge header", _huge_header, "declares"),
]


@pytest.mark.parametrize("what, make, words", BAD_FIELDS, ids=[c[0] for c in BAD_FIELDS])
def test_bad_field_files(tmp_path, capsys, what, make, words):
    path = make(tmp_path / "f.npz")
    line = refused(
        capsys,
        tmp_path,
        "run",
        "u_trap",
        "--load-field",
        path,
        "--out",
        tmp_path / "r.json",
        words=words,
    )
    assert "allow_pickle" not in line


def test_a_device_is_not_a_field_file(tmp_path, capsys):
    refused(
        capsys, tmp_path, "run", "u_trap", "--load-field", "/dev/zero", words="not a regular file"
    )


# ------------------------------------------------------------------ command-line arguments

BAD_ARGS = [
    (["run", "u_trap", "--seed", "-1"], "--seed: must be between 0 and"),
    (["run", "u_trap", "--trials", "99999999999999999999999"], "--trials: must be between"),
    (["run", "u_trap", "--max-steps", "1180591620717411303424"], "--max-steps: must be between"),
    (["run", "u_trap", "--rho0", "1e19"], "--rho0: must be in (0, 100]"),
    (["run", "u_trap", "--fill-speed", "nan"], "--fill-speed: must be a finite number"),
    (["run", "u_trap", "--trails", "3"], "did you mean --trials?"),
    (["stdy", "u_trap"], "did you mean 'study'?"),
    (["run", "u_trap", "--out", ""], "--out needs a file name"),
    (["study", "u_trap", "--out-dir", ""], "--out-dir needs a folder name"),
    (["sweep", "scripts/sweep_example.toml", "--out", ""], "--out needs a file name"),
    (["table1", "u_trap", "--simulations", "100000000", "--trials", "1"], "1,000,000"),
    (["table1", "key_door", "--simulations", "1000000", "--trials", "1"], "GB budget"),
    (["run", "u_trap", "--mode", "continuous", "--noise", "loud"], "unknown noise level 'loud'"),
    (["study", "u_trap", "--levels", "low,meduim"], "did you mean 'medium'?"),
    (["run", "u_trap", "--spawn"], "--spawn goes with --record"),
]


@pytest.mark.parametrize("argv, words", BAD_ARGS, ids=[" ".join(a[:4]) for a, _ in BAD_ARGS])
def test_bad_arguments(tmp_path, capsys, monkeypatch, argv, words):
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, tmp_path, *argv, words=words)
    assert not line.startswith("apf-robot: error: apf-robot")  # no doubled prefix


# a mistyped option is matched against its own command's options only. The first four
# are close to another command's option (table1's --simulations and --baselines, run's
# --mode, study's --out-dir), which was suggested; the command has none like them, or (sweep)
# one of its own
MISTYPED_OPTIONS = [
    (["run", "u_trap", "--simulation", "3"], None),
    (["run", "u_trap", "--baseline"], None),
    (["compare", "u_trap", "--mod", "continuous"], None),
    (["sweep", "scripts/sweep_example.toml", "--out-dir", "x"], "--out"),
    (["run", "u_trap", "--load-feild", "f.npz"], "--load-field"),
    (["compare", "u_trap", "--trails", "3"], "--trials"),
    (["study", "u_trap", "--transfer-trails", "3"], "--transfer-trials"),
]


@pytest.mark.parametrize("argv, want", MISTYPED_OPTIONS, ids=lambda a: str(a))
def test_a_mistyped_option_is_matched_against_its_own_command_only(
    tmp_path, capsys, monkeypatch, argv, want
):
    monkeypatch.chdir(tmp_path)
    line = refused(capsys, tmp_path, *argv, words=f"unrecognized arguments: {argv[2]}")
    if want is None:
        assert "did you mean" not in line, line
    else:
        assert line.count("did you mean") == 1 and f"; did you mean {want}? (see" in line, line


def test_help_shows_defaults(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    out = capsys.readouterr().out
    assert "(default: 100)" in out and "(default: 10000)" in out


# ---------------------------------------------------------------------------- output paths


def test_the_same_file_twice_is_refused(tmp_path, capsys):
    same = tmp_path / "x.json"
    refused(
        capsys, tmp_path, "run", "u_trap", "--out", same, "--save-field", same, words="named twice"
    )
    refused(
        capsys,
        tmp_path,
        "run",
        "u_trap",
        "--out",
        same,
        "--record",
        tmp_path / "." / "x.json",
        words="named twice",
    )


def test_an_unwritable_place_is_refused_before_the_run(tmp_path, capsys):
    refused(
        capsys,
        tmp_path,
        "run",
        "key_door",
        "--trials",
        "100",
        "--out",
        "/proc/apf-robot.json",
        words="cannot write in /proc",
    )


def test_a_fifo_is_never_replaced(tmp_path, capsys):
    fifo = tmp_path / "out.json"
    os.mkfifo(fifo)
    for flag in ("--out", "--save-field"):
        refused(capsys, tmp_path, "run", "u_trap", flag, fifo, words="not a regular file")
    refused(
        capsys, tmp_path, "run", "u_trap", "--record", fifo, "--force", words="not a regular file"
    )
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_a_device_node_is_never_replaced(tmp_path, capsys):
    node = tmp_path / "null"
    try:
        os.mknod(node, 0o666 | stat.S_IFCHR, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("making a device node needs root")
    for flag in ("--out", "--save-field"):
        refused(capsys, tmp_path, "run", "u_trap", flag, node, words="not a regular file")
    refused(
        capsys, tmp_path, "run", "u_trap", "--record", node, "--force", words="not a regular file"
    )
    assert stat.S_ISCHR(os.lstat(node).st_mode)


def test_outputs_honour_the_umask(tmp_path, capsys):
    old = os.umask(0o027)
    try:
        for flag, name in (("--out", "r.json"), ("--save-field", "f.npz")):
            assert (
                main(["run", "u_trap", "--trials", "1", flag, str(tmp_path / name), "--quiet"]) == 0
            )
            assert stat.S_IMODE(os.stat(tmp_path / name).st_mode) == 0o640
    finally:
        os.umask(old)


def test_record_without_rerun_names_the_extra(tmp_path, capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "rerun" else real(name, *a)
    )
    refused(
        capsys,
        tmp_path,
        "run",
        "u_trap",
        "--record",
        tmp_path / "x.rrd",
        words="pip install 'apf-robot[record]'",
    )


def test_the_robot_trial_has_a_raised_count(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert (
        main(
            ["run", "u_trap", "--mode", "continuous", "--trials", "1", "--out", str(out), "--quiet"]
        )
        == 0
    )
    trial = json.loads(out.read_text())["trials"][0]
    assert trial["raised"] > 0  # u_trap's first trial fills the cup


# --------------------------------------------------------------------------------- signals


@pytest.mark.slow
@pytest.mark.parametrize(
    "sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130), (signal.SIGHUP, 129)]
)
def test_a_signal_leaves_a_verified_recording(tmp_path, sig, code):
    rerun = shutil.which(
        "rerun",
        path=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
    )
    if rerun is None:
        pytest.skip("the rerun command is not installed")
    rrd = tmp_path / "s.rrd"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "apf_robot",
            "run",
            "key_door",
            "--mode",
            "continuous",
            "--trials",
            "100",
            "--record",
            str(rrd),
            "--quiet",
        ],
        stderr=subprocess.PIPE,
        text=True,
        # a child inherits an ignored SIGINT (pytest run as a background job): reset it, or
        # the child, rightly, keeps ignoring Ctrl-C
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".s.rrd.*partial")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)  # well into the run
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert len(err.strip().splitlines()) == 1
    assert rrd.exists() and not list(tmp_path.glob(".s.rrd.*"))
    check = subprocess.run(
        [rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120
    )
    assert check.returncode == 0, check.stdout + check.stderr
