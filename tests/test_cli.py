"""The command line: every world-file error gives exit code 2 and one line, no traceback."""

import json
import subprocess
import sys

import pytest

from apf_robot.cli import main

OK = """
#####
#S.G#
#####
"""


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


BAD_WORLDS = [
    # (map picture or None for raw text, extra TOML, words the message must contain)
    (None, "map = [1, 2", "not valid TOML"),
    (None, 'name = "x"', "missing the required key 'map'"),
    (None, "map = 3", "'map' must be a string"),
    ("\n\n", "", "the map is empty"),
    ("#####\n#S.G#\n####", "", "map row 3 has 4 cells but row 1 has 5"),
    ("#####\n#S\t.G#\n#####", "", "map row 2, column 3: unknown cell a tab"),
    ("#####\n#S.X#\n#####", "", "unknown cell 'X'"),
    ("#####\n#..G#\n#####", "", "exactly one 'S' (start), found 0"),
    ("#####\n#SSG#\n#####", "", "exactly one 'S' (start), found 2"),
    ("#####\n#S..#\n#####", "", "exactly one 'G' (goal), found 0"),
    ("#####\n#SGG#\n#####", "", "exactly one 'G' (goal), found 2"),
    ("######\n#SKKG#\n######", "", "at most one 'K' (key), found 2"),
    ("######\n#S.DG#\n######", "", "door cells 'D'"),
    ("#####\n#S#G#\n#####", "", "the goal at row 2 column 4 cannot be reached from the start"),
    (
        "#######\n#S.DKG#\n#######",
        "",
        "the key at row 2 column 5 cannot be reached from the start without passing a door",
    ),
    ("#######\n#SK.#G#\n#######", "", "cannot be reached from the key"),
    (OK, "colour = 1", "unknown top-level key 'colour'"),
    (OK, "[feild]\nrho0 = 2", "did you mean 'field'?"),
    (OK, "[field]\nrho = 2", "unknown key 'rho' in [field]; did you mean 'rho0'?"),
    (OK, "[planner]\nfill_sped = 2", "did you mean 'fill_speed'?"),
    (OK, '[field]\nrho0 = "big"', "[field] rho0 must be a number, not str"),
    (OK, "[field]\nrho0 = true", "[field] rho0 must be a number, not bool"),
    (OK, "[field]\nrho0 = inf", "[field] rho0 must be a finite number"),
    (OK, "[field]\nrho0 = nan", "[field] rho0 must be a finite number"),
    (OK, "[field]\nrho0 = 0", "[field] rho0 must be in (0, 100], got 0"),
    (OK, "[planner]\nfill_speed = -1", "[planner] fill_speed must be in (0, 1000], got -1"),
    (OK, "[rewards]\ngoal = -3", "[rewards] goal must be in (0, 1e+06], got -3"),
    (OK, "[rewards]\nobstacle = 1", "[rewards] obstacle must be in [-1e+06, 0), got 1"),
    (OK, "field = 3", "'field' must be a table"),
    (OK, "[noise]\nwheel_speed = -0.1", "[noise] wheel_speed must be in [0, 1], got -0.1"),
    (OK, "[noise]\npose = 2", "[noise] pose must be in [0, 1], got 2"),
    (OK, "[noise]\nheading = nan", "[noise] heading must be a finite number"),
    (OK, "[noise]\npush_rat = 1", "unknown key 'push_rat' in [noise]; did you mean 'push_rate'?"),
    (OK, '[noise]\npush_impulse = "big"', "[noise] push_impulse must be a number, not str"),
    (OK, "[recovery]\nenabled = 0.5", "[recovery] enabled must be a whole number in [0, 1]"),
    (OK, '[estimator]\nkind = "ukf"', '[estimator] kind must be one of "ekf", "constant_gain"'),
    (
        OK,
        "[estimator]\nkind = 1",
        '[estimator] kind must be one of "ekf", "constant_gain", "particle", got int 1',
    ),
    (OK, "[robot]\nmass = 5e-324", "[robot] mass must be in [0.01, 10000], got 5e-324"),
    (OK, "[robot]\nradius = 1e-300", "[robot] radius must be in [0.005, 10], got 1e-300"),
    (OK, "[recovery]\nafter_s = 0", "[recovery] after_s must be in (0, 3600], got 0"),
    (OK, "noise = 1", "'noise' must be a table"),
]


@pytest.mark.parametrize("picture, extra, words", BAD_WORLDS)
@pytest.mark.parametrize("command", ["info", "run"])
def test_bad_world_exits_2_with_one_line(tmp_path, capsys, picture, extra, words, command):
    path = tmp_path / "bad.toml"
    text = extra if picture is None else f'map = """\n{picture}\n"""\n{extra}'
    path.write_text(text)
    code, out, err = run_cli(capsys, command, str(path))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    assert words in lines[0]
    assert "Traceback" not in err


def test_unreadable_world_file(tmp_path, capsys):
    folder = tmp_path / "adir.toml"
    folder.mkdir()
    code, _, err = run_cli(capsys, "info", str(folder))
    assert code == 2 and "cannot read the file" in err and len(err.strip().splitlines()) == 1
    bad = tmp_path / "latin.toml"
    bad.write_bytes(b'map = "\xff"')
    code, _, err = run_cli(capsys, "info", str(bad))
    assert code == 2 and "cannot read the file" in err


def test_unknown_world_name_suggests(capsys):
    code, _, err = run_cli(capsys, "info", "key_dor")
    assert code == 2 and "did you mean 'key_door'?" in err


def test_usage_errors_are_one_line(capsys):
    for argv in (
        ["run", "key_door", "--trials", "0"],
        ["run", "key_door", "--fill-speed", "x"],
        ["run", "key_door", "--mode", "warp"],
        ["fly"],
    ):
        code, _, err = run_cli(capsys, *argv)
        assert code == 2 and len(err.strip().splitlines()) == 1, err


def test_out_into_missing_folder_fails_before_running(tmp_path, capsys):
    target = tmp_path / "nope" / "r.json"
    code, _, err = run_cli(capsys, "run", "u_trap", "--out", str(target))
    assert code == 2 and "does not exist" in err and not target.exists()


def test_info_json(capsys):
    code, out, _ = run_cli(capsys, "info", "key_door", "--json")
    doc = json.loads(out)
    assert code == 0
    assert {
        k: doc[k]
        for k in (
            "rows",
            "cols",
            "states",
            "attractive_sources",
            "repulsive_sources",
            "optimal_steps",
        )
    } == {
        "rows": 25,
        "cols": 28,
        "states": 1400,
        "attractive_sources": 1,
        "repulsive_sources": 411,
        "optimal_steps": 83,
    }
    assert doc["repulsive_sources_by_key"] == {"0": 207, "1": 204}
    assert doc["world"] == "key_door"


def test_run_json_and_determinism(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    for p in (a, b):
        code, _, _ = run_cli(
            capsys, "run", "u_trap", "--trials", "30", "--seed", "3", "--out", str(p), "--quiet"
        )
        assert code == 0
    doc = json.loads(a.read_text())
    assert a.read_text() == b.read_text()
    for key in (
        "world",
        "mode",
        "seed",
        "parameters",
        "optimal_steps",
        "trials",
        "converged_trial",
    ):
        assert key in doc
    assert doc["mode"] == "grid" and doc["seed"] == 3 and doc["optimal_steps"] == 29
    assert [t["trial"] for t in doc["trials"]] == list(range(1, 31))
    assert set(doc["trials"][0]) >= {"trial", "steps", "outcome", "collisions"}
    assert doc["parameters"]["quadratic_radius"] == "inf"


def test_run_parameter_overrides(tmp_path, capsys):
    out = tmp_path / "r.json"
    run_cli(
        capsys,
        "run",
        "u_trap",
        "--trials",
        "3",
        "--fill-speed",
        "3",
        "--rho0",
        "1.5",
        "--max-steps",
        "500",
        "--out",
        str(out),
        "--quiet",
    )
    p = json.loads(out.read_text())["parameters"]
    assert (p["fill_speed"], p["rho0"], p["max_steps"]) == (3.0, 1.5, 500)


def test_table1_json(tmp_path, capsys):
    out = tmp_path / "t.json"
    code, text, _ = run_cli(
        capsys, "table1", "u_trap", "--simulations", "5", "--trials", "90", "--out", str(out)
    )
    assert code == 0 and "published in the paper" in text
    rows = json.loads(out.read_text())["rows"]
    assert {"method", "step_limit", "L1", "P1", "L2", "P2", "published"} <= set(rows[0])
    assert [r["published"] for r in rows[:2]] == [False, False]
    assert all(r["published"] for r in rows[2:])


def test_console_script_and_module_entry_point(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("map = 3")
    r = subprocess.run(
        [sys.executable, "-m", "apf_robot", "info", str(bad)], capture_output=True, text=True
    )
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    r = subprocess.run(
        [sys.executable, "-m", "apf_robot", "info", "u_trap"], capture_output=True, text=True
    )
    assert r.returncode == 0 and "29 steps" in r.stdout
