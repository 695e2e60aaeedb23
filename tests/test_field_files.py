"""Field files, format 2 (issue 18 item 3; issue 17's crafted archives; issue 14's field-file
mutations). Every refusal goes through the CLI: exit 2, one line, nothing written."""

from __future__ import annotations

import io
import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_hardening import refused

from apf_robot.cli import main
from apf_robot.errors import FieldFileError, InputError, OutputError
from apf_robot.files import fields as FF
from apf_robot.files.fields import load_field, save_field, world_identity
from apf_robot.maze.model import maze_model, maze_space
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method.potentials import Potentials

U_TRAP = load_world("u_trap")
SPACE = maze_space(U_TRAP)
ID = world_identity(U_TRAP.cells)


def v2(path: Path, **override) -> Path:
    n = SPACE.n
    arrays = {
        "version": np.array([2]),
        "mantissa": np.ones(n),
        "exponent": np.zeros(n, dtype=np.int64),
        "shape": np.array(SPACE.shape),
        "world": np.array("u_trap"),
        "identity": np.array(ID),
    }
    arrays.update(override)
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    path.write_bytes(buf.getvalue())
    return path


def run_with(tmp_path, capsys, path, words):
    return refused(
        capsys, tmp_path, "run", "u_trap", "--load-field", path, "--out", tmp_path / "r.json",
        words=words,
    )  # fmt: skip


def test_a_field_beyond_float64_round_trips_exactly(tmp_path):
    n = SPACE.n
    mant = np.linspace(1.0, 2.0, n)
    expo = np.arange(n, dtype=np.int64) % 5 * 1000  # up to 2^(512 x 4000)
    mant[expo == 0] = np.linspace(0.0, 7.0, int((expo == 0).sum()))
    pots = Potentials(mant, expo)
    save_field(tmp_path / "f.npz", "u_trap", SPACE, pots, ID)
    back = load_field(tmp_path / "f.npz", "u_trap", SPACE, ID)
    assert back.equal(pots) and back.source == str(tmp_path / "f.npz")


def test_a_version_1_file_converts_exactly(tmp_path):
    field = np.linspace(0, 2.0**1000, SPACE.n)
    buf = io.BytesIO()
    np.savez(buf, field=field, shape=np.array(SPACE.shape), world=np.array("u_trap"))
    (tmp_path / "old.npz").write_bytes(buf.getvalue())
    back = load_field(tmp_path / "old.npz", "u_trap", SPACE, ID)
    assert np.array_equal(back.to_float(), field) and back.exponent.max() == 2


def test_save_and_load_through_the_cli_reads_the_file_once(tmp_path, monkeypatch):
    f = tmp_path / "f.npz"
    assert main(["run", "u_trap", "--trials", "3", "--save-field", str(f), "--quiet"]) == 0
    with zipfile.ZipFile(f) as zf:
        assert sorted(zf.namelist()) == sorted(FF.MEMBERS[3])
    reads = []
    real = FF._read_members
    monkeypatch.setattr(FF, "_read_members", lambda *a: reads.append(1) or real(*a))
    assert main(["run", "u_trap", "--trials", "1", "--load-field", str(f), "--quiet"]) == 0
    assert reads == [1]


def test_field_file_errors_are_input_errors_not_output_errors(tmp_path):
    assert issubclass(FieldFileError, InputError) and not issubclass(FieldFileError, OutputError)
    with pytest.raises(FieldFileError):
        load_field(tmp_path / "missing.npz", "u_trap", SPACE)


def test_a_field_of_another_world_of_the_same_shape_is_refused(tmp_path, capsys):
    other = U_TRAP.cells.copy()
    r, c = np.argwhere(other == ".")[3]
    other[r, c] = "#"
    path = v2(tmp_path / "f.npz", identity=np.array(world_identity(other)))
    run_with(tmp_path, capsys, path, "learned on another world of the same size")


def test_a_keyed_field_is_refused_by_its_planes(tmp_path, capsys):
    # same rows and columns, one plane more: named as such (not as a wrong length)
    shape = np.array([2, *SPACE.shape[1:]])
    path = v2(tmp_path / "f.npz", shape=shape, mantissa=np.ones(2 * SPACE.n))
    run_with(tmp_path, capsys, path, "with 2 key plane(s)")


def test_a_newer_version_is_refused_with_what_to_do(tmp_path, capsys):
    run_with(tmp_path, capsys, v2(tmp_path / "f.npz", version=np.array([4])), "upgrade apf-robot")


def test_a_nan_field_is_refused_by_its_nan(tmp_path, capsys):
    m = np.ones(SPACE.n)
    m[5] = np.nan
    run_with(tmp_path, capsys, v2(tmp_path / "f.npz", mantissa=m), "holds NaN at 1 state(s)")


def test_non_canonical_potentials_are_refused(tmp_path, capsys):
    # 2^300 with exponent 0 must be stored as 2^-212 with exponent 1: the planner's order
    # of (exponent, mantissa) pairs relies on it
    m = np.ones(SPACE.n)
    m[0] = 2.0**300
    run_with(tmp_path, capsys, v2(tmp_path / "f.npz", mantissa=m), "canonical")


def test_a_float128_field_is_refused_for_its_type(tmp_path, capsys):
    if np.dtype(np.longdouble).itemsize != 16:
        pytest.skip("no 16-byte long double here")
    path = v2(tmp_path / "f.npz", mantissa=np.ones(SPACE.n, dtype=np.longdouble))
    line = run_with(tmp_path, capsys, path, "field files hold float64")
    assert "declares" not in line


def _patch_members(path: Path, local_at: int, central_at: int, value: int) -> Path:
    """Set a 2-byte field of every local and central header (offsets from each
    signature) to ``value``."""
    data = bytearray(path.read_bytes())
    for sig, at in ((b"PK\x03\x04", local_at), (b"PK\x01\x02", central_at)):
        i = data.find(sig)
        while i >= 0:
            struct.pack_into("<H", data, i + at, value)
            i = data.find(sig, i + 4)
    path.write_bytes(bytes(data))
    return path


def test_members_flagged_encrypted_are_refused(tmp_path, capsys):
    path = _patch_members(v2(tmp_path / "f.npz"), 6, 8, 0x1)
    run_with(tmp_path, capsys, path, "is encrypted")


def test_compression_method_99_is_refused(tmp_path, capsys):
    path = _patch_members(v2(tmp_path / "f.npz"), 8, 10, 99)
    run_with(tmp_path, capsys, path, "compression method 99")


def test_a_header_declaring_a_400_digit_length_is_refused(tmp_path, capsys):
    header = "{'descr': '<f8', 'fortran_order': False, 'shape': (%s,), }" % ("9" * 400)
    header += " " * (64 - (10 + len(header) + 1) % 64) + "\n"
    npy = b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode()
    path = v2(tmp_path / "f.npz")
    with zipfile.ZipFile(path) as zf:
        members = {n: zf.read(n) for n in zf.namelist()}
    members["mantissa.npy"] = npy
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    line = run_with(tmp_path, capsys, path, "declares a")
    assert len(line) < 400


def test_a_zip_of_70000_members_gives_a_short_line(tmp_path, capsys):
    path = tmp_path / "f.npz"
    with zipfile.ZipFile(path, "w") as zf:
        for i in range(70_000):
            zf.writestr(f"m{i}.npy", b"")
    line = run_with(tmp_path, capsys, path, "it holds 70,000 members")
    assert len(line) < 300


def test_the_world_identity_is_the_map():
    assert world_identity(U_TRAP.cells) == ID
    assert world_identity(U_TRAP.cells.copy()) == ID
    keyed = load_world("key_door")
    assert world_identity(keyed.cells) != ID
    # the same map under another name and other parameters is the same world
    picture = "\n".join("".join(r) for r in U_TRAP.cells)
    twin = parse_world(f'name = "twin"\nmap = """\n{picture}\n"""\n[field]\nrho0 = 2.0\n', "t")
    assert world_identity(twin.cells) == ID
    assert maze_model(twin).n_states == SPACE.n


@pytest.mark.parametrize("flags", [["--record", "r.rrd"], ["--mode", "continuous"]])
def test_a_field_beyond_float64_is_recorded_and_driven_as_it_is(tmp_path, capsys, flags):
    # state 40 at 2^1536: the grid learns it exactly, a recording shows it and the robot
    # plans on it (both hold potentials as mantissa and exponent); nothing is refused
    expo = np.zeros(SPACE.n, dtype=np.int64)
    expo[40] = 3
    path = v2(tmp_path / "f.npz", exponent=expo)
    flags = [str(tmp_path / f) if f.endswith(".rrd") else f for f in flags]
    out = tmp_path / "learned.npz"
    argv = ["run", "u_trap", "--trials", "1", "--max-steps", "30", "--load-field", str(path)]
    assert main([*argv, *flags, "--save-field", str(out), "--quiet"]) == 0, capsys.readouterr()
    assert capsys.readouterr().err == ""
    learned = load_field(out, "u_trap", SPACE, ID)
    assert learned.exponent[40] == 3 and learned.mantissa[40] >= 1.0  # never lowered
    assert (learned.exponent[np.arange(SPACE.n) != 40] == 0).all()
    if "--record" in flags:
        assert (tmp_path / "r.rrd").stat().st_size > 0


def test_a_tiny_mantissa_with_an_exponent_is_refused(tmp_path, capsys):
    # 2^-300 x 2^512 must be stored as 2^212 with exponent 0: with exponent > 0 a mantissa
    # is at least 2^-256 (the canonical form's lower bound)
    m, e = np.ones(SPACE.n), np.zeros(SPACE.n, dtype=np.int64)
    m[0], e[0] = 2.0**-300, 1
    run_with(tmp_path, capsys, v2(tmp_path / "f.npz", mantissa=m, exponent=e), "canonical")


def test_a_file_of_exactly_the_limit_passes_the_size_check(tmp_path):
    from apf_robot.errors import FieldFileError
    from apf_robot.files.fields import MAX_FILE_BYTES

    assert MAX_FILE_BYTES == 1 << 30  # docs/promises.md: field files are at most 1 GiB
    path = tmp_path / "big.npz"
    with open(path, "wb") as fh:  # sparse: no disk is used
        fh.truncate(MAX_FILE_BYTES)
    with pytest.raises(FieldFileError) as info:
        load_field(path, "u_trap", SPACE, ID)
    assert "at most" not in str(info.value)  # refused for its content, not its size
    with open(path, "wb") as fh:
        fh.truncate(MAX_FILE_BYTES + 1)
    with pytest.raises(FieldFileError, match="field files are at most 1 GiB"):
        load_field(path, "u_trap", SPACE, ID)
