"""Rerun recordings, read back with rerun's own reader."""

import json
import math
import stat
from collections import defaultdict

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
import reference_grid  # noqa: E402
from rerun.chunk import RrdReader  # noqa: E402

from apf_robot.cli import main  # noqa: E402
from apf_robot.files.recording import Recorder  # noqa: E402
from apf_robot.grid.runner import run_waterflow  # noqa: E402
from apf_robot.maze.model import maze_model  # noqa: E402
from apf_robot.maze.world import load_world  # noqa: E402
from apf_robot.method.field import potential  # noqa: E402
from apf_robot.robot.frame import Frame  # noqa: E402


@pytest.fixture(autouse=True)
def strict():
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(False)


def read(path):
    rows, timelines, batches = defaultdict(int), defaultdict(set), defaultdict(list)
    for chunk in RrdReader(str(path)).stream():
        name = str(chunk.entity_path)
        rows[name] += chunk.num_rows
        timelines[name] |= set(chunk.timeline_names)
        batches[name].append(chunk.to_record_batch())
    return rows, timelines, batches


def column(batches, name):
    out = []
    for b in batches:
        if name in b.schema.names:
            out += b.column(name).to_pylist()
    return out


def test_grid_recording(tmp_path, capsys):
    rrd, out = tmp_path / "g.rrd", tmp_path / "g.json"
    assert (
        main(
            [
                "run",
                "u_trap",
                "--trials",
                "4",
                "--seed",
                "1",
                "--record",
                str(rrd),
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    rows, timelines, batches = read(rrd)
    for path in (
        "/world/walls",
        "/world/start",
        "/world/goal",
        "/world/grid",
        "/world/agent",
        "/world/trajectory",
        "/field/plane_0",
        "/field/surface",
        "/events",
        "/stats/steps",
        "/meta/run",
    ):
        assert rows[path] > 0, path
    assert rows["/world/trajectory"] == 4  # one strip per trial
    steps = [v[0] for v in column(batches["/stats/steps"], "Scalars:scalars")]
    doc = json.loads(out.read_text())
    assert steps == [t["steps"] for t in doc["trials"]]
    fmt = column(batches["/field/plane_0"], "Image:format")[0][0]
    assert (fmt["height"], fmt["width"]) == (15, 22)  # the world's shape
    assert {"trial", "step"} <= timelines["/stats/steps"]
    assert rows["/world/agent"] == sum(steps)
    # raised states: counted independently from a run with the same seed
    m = maze_model(load_world("u_trap"))
    u = potential(m)
    raised_states = []
    for t in range(1, 5):
        r = run_waterflow(m, u, simulations=1, trials=t, max_steps=10000, seed=1, fill_speed=2.0)
        raised_states.append(int((r.fields[0] != u).sum()))
    got = [v[0] for v in column(batches["/stats/raised_states"], "Scalars:scalars")]
    assert got == raised_states and raised_states[0] > 0
    meta = column(batches["/meta/run"], "TextDocument:text")[0][0]
    assert '"seed": 1' in meta and "rerun_sdk_version" in meta


def test_continuous_recording_has_poses_and_sim_time(tmp_path, capsys):
    rrd = tmp_path / "c.rrd"
    assert (
        main(
            [
                "run",
                "key_door",
                "--mode",
                "continuous",
                "--trials",
                "1",
                "--record",
                str(rrd),
                "--quiet",
            ]
        )
        == 0
    )
    rows, timelines, batches = read(rrd)
    assert rows["/world/heading"] > 0 and rows["/world/waypoint"] > 0
    assert rows["/field/plane_1"] > 0 and rows["/world/door"] == 1
    assert "sim_time" in timelines["/world/agent"]
    texts = [t[0] for t in column(batches["/events"], "TextLog:text")]
    assert any("key taken" in t for t in texts)
    assert any(t.startswith("trial 1: reached") for t in texts)
    # waypoints are stamped with the time of their decision, not the trial's start
    times = []
    for b in batches["/world/waypoint"]:
        times += b.column("sim_time").cast("int64").to_pylist()
    assert len(times) == rows["/world/waypoint"] > 80
    assert times == sorted(times) and len(set(times)) == len(times)
    assert times[-1] > 100e9  # over 100 s (nanoseconds) into the 187 s trial


def test_an_existing_recording_is_replaced_like_every_output(tmp_path, capsys):
    """One overwrite rule (docs/promises.md): an existing output is replaced, atomically,
    keeping its permission bits; --force is still accepted and changes nothing."""
    rrd = tmp_path / "x.rrd"
    rrd.write_bytes(b"old")
    rrd.chmod(0o600)
    assert main(["run", "u_trap", "--trials", "1", "--record", str(rrd), "--quiet"]) == 0
    assert read(rrd)[0]["/world/trajectory"] == 1
    assert stat.S_IMODE(rrd.stat().st_mode) == 0o600
    assert main(["run", "u_trap", "--trials", "1", "--record", str(rrd), "--force", "--quiet"]) == 0
    assert read(rrd)[0]["/world/trajectory"] == 1


class Boom(Exception):
    pass


def test_an_interrupted_run_leaves_a_readable_file(tmp_path):
    world = load_world("u_trap")
    model = maze_model(world)
    field = potential(model)
    rrd = tmp_path / "cut.rrd"
    with pytest.raises(Boom):
        with Recorder(rrd, world, Frame(1.0), {"seed": 0}, field) as rec:
            seen = [0]
            original = rec.decision

            def decision(*args):
                original(*args)
                seen[0] += 1
                if seen[0] == 200:  # mid-trial
                    raise Boom

            rec.decision = decision
            run_waterflow(
                model,
                field,
                simulations=1,
                trials=5,
                max_steps=10000,
                seed=0,
                fill_speed=2.0,
                observer=rec,
            )
    rows, _, batches = read(rrd)
    plain = run_waterflow(
        model, field, simulations=1, trials=5, max_steps=10000, seed=0, fill_speed=2.0
    )
    finished = int((plain.steps[0].cumsum() < 200).sum())  # trials done before decision 200
    assert 0 < finished < 5
    assert rows["/world/trajectory"] == finished and rows["/world/agent"] > 0
    texts = [t[0] for t in column(batches["/events"], "TextLog:text")]
    assert any("ended early: Boom" in t for t in texts)
    assert not list(tmp_path.glob(".*partial"))


def test_without_record_rerun_is_not_imported():
    import subprocess
    import sys

    code = (
        "import sys; from apf_robot.cli import main; main(['run', 'u_trap', '--trials', "
        "'2', '--quiet']); print('rerun' in sys.modules)"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.stdout.strip() == "False"


def test_spawn_needs_a_record_file_and_a_screen(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "s.rrd"
    assert main(["run", "u_trap", "--trials", "1", "--spawn", "--quiet"]) == 2
    assert "--spawn goes with --record" in capsys.readouterr().err
    assert main(["run", "u_trap", "--trials", "1", "--spawn", "--record", str(rrd)]) == 2
    err = capsys.readouterr().err
    assert "needs a screen" in err and len(err.strip().splitlines()) == 1
    assert not rrd.exists()


def test_noisy_robot_recording_shows_true_and_estimated_pose(tmp_path, capsys):
    rrd = tmp_path / "n.rrd"
    assert (
        main(
            [
                "run",
                "u_trap",
                "--mode",
                "continuous",
                "--noise",
                "high*4",  # the EKF makes no misreport at high on u_trap
                "--trials",
                "2",
                "--seed",
                "3",
                "--record",
                str(rrd),
                "--quiet",
            ]
        )
        == 0
    )
    rows, timelines, batches = read(rrd)
    assert rows["/world/agent"] > 0 and rows["/world/estimate"] == rows["/world/agent"]
    assert rows["/world/trajectory"] == 2 and rows["/world/estimate_trajectory"] == 2
    true_xy = column(batches["/world/agent"], "Points2D:positions")
    seen_xy = column(batches["/world/estimate"], "Points2D:positions")
    gap = np.hypot(*(np.array([p[0] for p in true_xy]) - np.array([p[0] for p in seen_xy])).T)
    assert 0 < np.median(gap) < 0.2  # two different points, a localization error apart
    for name in ("misreports", "pushes", "recoveries", "deviations"):
        assert rows[f"/stats/{name}"] == 2, name
    texts = [t[0] for t in column(batches["/events"], "TextLog:text")]
    assert any(t.startswith("misreport") for t in texts)
    assert any(t.startswith("push of") for t in texts)


def test_a_recorded_run_makes_the_unrecorded_runs_decisions(tmp_path):
    # a recorded lone simulation runs decision by decision on the scalar rule; it must learn
    # exactly what the batch path and the fast path learn with the same seed
    world = load_world("key_door")
    model = maze_model(world)
    field = potential(model)
    kw = dict(simulations=1, trials=12, max_steps=10000, seed=3, fill_speed=2.0, record_paths=True)
    with Recorder(tmp_path / "r.rrd", world, Frame(1.0), {"seed": 3}, field) as rec:
        recorded = run_waterflow(model, field, observer=rec, **kw)
    for plain in (
        run_waterflow(model, field, **kw),
        reference_grid.run_waterflow(model, field, **kw),  # today's float64 lockstep path
    ):
        assert np.array_equal(recorded.steps, plain.steps)
        assert np.array_equal(recorded.collisions, plain.collisions)
        assert np.array_equal(recorded.raised, plain.raised)
        assert np.array_equal(recorded.fields, plain.fields)
        for a, b in zip(recorded.paths[0], plain.paths[0], strict=True):
            assert np.array_equal(a, b)


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_run_whose_potentials_pass_float64_is_recorded_to_its_end(tmp_path):
    # a 20x7 serpentine with v = 1000: every fill multiplies by about 2^10, and the settled
    # corridor passes 2^1024 around trial 50 (float64's run turns states into +inf there).
    # The recording goes on to the end, the run learns what the unrecorded run learns, the
    # potentials beyond float64 are drawn at the top of the colour range (not as obstacles,
    # dark grey) and their values are written 2^x
    from apf_robot.files.recording import _RAMP
    from apf_robot.maze.generate import serpentine_text
    from apf_robot.maze.world import parse_world

    world = parse_world(serpentine_text(20, 7), source="s")
    model = maze_model(world)
    field = potential(model)
    kw = dict(simulations=1, trials=60, max_steps=400, seed=0, fill_speed=1000.0)
    path = tmp_path / "big.rrd"
    with Recorder(path, world, Frame(1.0), {"seed": 0}, field) as rec:
        recorded = run_waterflow(model, field, observer=rec, **kw)
    plain = run_waterflow(model, field, **kw)
    assert np.array_equal(recorded.steps, plain.steps)
    assert recorded.potentials.equal(plain.potentials)
    pots = plain.potentials[0]
    big = ~pots.fits_float()
    assert big.any() and pots.max_log2() > 1024
    float64 = reference_grid.run_waterflow(model, field, **kw).fields[0]
    assert np.isinf(float64[np.isfinite(field)]).any()  # float64 could not have held it

    rows, _, batches = read(path)
    steps = [v[0] for v in column(batches["/stats/steps"], "Scalars:scalars")]
    assert steps == plain.steps[0].tolist()  # every trial, to the last
    last = np.array(column(batches["/field/plane_0"], "Image:buffer")[-1], dtype=np.uint8)
    image = last.reshape(*world.shape, 3)
    for s in np.flatnonzero(big):
        r, c = model.space.cell(s)[:2]
        assert image[r, c].tolist() == _RAMP[-1].astype(np.uint8).tolist(), (r, c)
    texts = [t for row in column(batches["/events"], "TextLog:text") for t in row]
    beyond = [float(t.split("-> 2^")[1]) for t in texts if "-> 2^" in t]
    assert beyond and all(1024 <= x <= pots.max_log2() + 0.05 for x in beyond)


def test_potentials_beyond_float64_are_shown_by_their_logarithm():
    from apf_robot.files.recording import log10_field, shown
    from apf_robot.method.potentials import Potentials, value

    # 1.5 x 2^1024 and 2^2000 (mantissa 2^-48, exponent 4: 2^(-48 + 2048)), beside float64
    # values, a zero, a negative potential and an obstacle
    pots = Potentials(
        np.array([1.5, 2.0**-48, 3.0, 0.0, -2.0, np.inf]), np.array([2, 4, 0, 0, 0, 0])
    )
    got = log10_field(pots)
    want = [
        (1024 + math.log2(1.5)) * math.log10(2),
        2000 * math.log10(2),
        math.log10(3.0),
        -300.0,
        -300.0,
        math.inf,
    ]
    assert got.tolist() == pytest.approx(want, rel=1e-15)
    assert shown(value(1.5, 2)) == "2^1024.6"
    assert shown(value(-1.5, 2)) == "-2^1024.6"
    assert value(0.5, 2) == 2.0**1023 and shown(value(0.5, 2)) == "8.988e+307"
    assert value(3.0, 1) == 3.0 * 2.0**512


# ------------------------------------------------------- every entity is listed, and logged

# the runs recorded, each with the conditions of apf_robot.files.entities.WHEN that hold for
# it (read off the world files: key_door has a key and a door; u_trap neither; the office
# map is a map with both; the lidar world adds [lidar] and the particle filter on its scans)
LIDAR_TABLES = '\n[lidar]\nbeams = 360\n[estimator]\nkind = "particle"\nmeasurement = "lidar"\n'
RUNS = {
    "grid": (["run", "key_door", "--trials", "2"], "grid", {"", "single", "cells", "door", "key"}),
    "lidar": (
        ["run", "LIDAR", "--mode", "continuous", "--trials", "1"],
        "continuous",
        {"", "single", "cells", "door", "key", "lidar", "particle", "estimate"},
    ),
    "compare": (
        ["compare", "u_trap", "--trials", "1"],
        "continuous",
        {"", "single", "cells", "compare"},
    ),
    "map": (
        ["run", "worlds/maps/office.toml", "--trials", "1"],
        "grid",
        {"", "single", "map", "door", "key"},
    ),
    "mapping": (  # the robot maps an unknown room with its lidar
        ["run", "UNKNOWN", "--mode", "continuous", "--trials", "1"],
        "continuous",
        {"", "single", "cells", "lidar", "particle", "estimate", "unknown", "mapping"},
    ),
    "unknown": (
        ["run", "key_door", "--trials", "2", "--map", "unknown"],
        "grid",
        {"", "single", "cells", "door", "key", "unknown"},
    ),
    "team_grid": (  # a team: one subtree per robot (docs/teams.md)
        ["run", "worlds/teams/corridor_swap.toml", "--trials", "1"],
        "grid",
        {"", "cells", "team"},
    ),
    "team_robot": (
        ["run", "worlds/teams/corridor_swap.toml", "--mode", "continuous", "--trials", "1"],
        "continuous",
        {"", "cells", "team"},
    ),
    "team_lidar": (  # the team's lidars see the walls and the other robots
        ["run", "TEAM_LIDAR", "--mode", "continuous", "--trials", "1"],
        "continuous",
        {"", "cells", "team", "team_lidar"},
    ),
}
UNKNOWN_ROOM = (
    'name = "unknown_room"\nmap = """\n##########\n#S.......#\n#...##...#\n#...##..G#\n'
    '##########\n"""\n[knowledge]\nmap = "unknown"\n' + LIDAR_TABLES
)


def entities_of(path):
    """Entity path (no leading ``/``) -> (timelines, archetypes, logged as static), as
    rerun reads the file back, a robot's subtree as listed (``world/robots/{robot}/...``);
    rerun's own ``/__properties`` and ``log_time`` left out."""
    from apf_robot.files.entities import template_of

    found: dict = {}
    for chunk in RrdReader(str(path)).stream():
        name = template_of(str(chunk.entity_path).removeprefix("/"))
        if name.startswith("__"):
            continue
        times = set(chunk.timeline_names) - {"log_time"}
        arch = {c.split(":")[0] for c in chunk.to_record_batch().schema.names if ":" in c}
        t, a, s = found.get(name, (set(), set(), False))
        found[name] = (t | times, a | arch, s or not chunk.timeline_names)
    return found


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from pathlib import Path

    tmp = tmp_path_factory.mktemp("entities")
    root = Path(__file__).resolve().parent.parent
    lidar = tmp / "key_door_lidar.toml"
    lidar.write_text((root / "worlds" / "key_door.toml").read_text() + LIDAR_TABLES)
    unknown = tmp / "unknown_room.toml"
    unknown.write_text(UNKNOWN_ROOM)
    team_lidar = tmp / "corridor_swap_lidar.toml"
    team_lidar.write_text((root / "worlds/teams/corridor_swap.toml").read_text() + "\n[lidar]\n")
    out = {}
    rr.set_strict_mode(True)
    try:
        for name, (argv, _, _) in RUNS.items():
            argv = [str(lidar) if a == "LIDAR" else a for a in argv]
            argv = [str(unknown) if a == "UNKNOWN" else a for a in argv]
            argv = [str(team_lidar) if a == "TEAM_LIDAR" else a for a in argv]
            argv = [str(root / a) if a.startswith("worlds/") else a for a in argv]
            rrd = tmp / f"{name}.rrd"
            assert main([*argv, "--seed", "1", "--record", str(rrd), "--quiet"]) == 0, name
            out[name] = entities_of(rrd)
    finally:
        rr.set_strict_mode(False)
    return out


@pytest.mark.parametrize("run", list(RUNS))
def test_a_recording_holds_exactly_the_listed_entities_of_its_run(recorded, run):
    from apf_robot.files.entities import ENTITIES

    _, kind, holds = RUNS[run]
    found = recorded[run]
    listed = {e.path: e for e in ENTITIES}
    assert set(found) <= set(listed), f"not in ENTITIES: {sorted(set(found) - set(listed))}"
    expected = {e.path for e in ENTITIES if kind in e.runs and e.when in holds}
    assert set(found) == expected, (
        f"listed, not logged: {sorted(expected - set(found))}; "
        f"logged, listed for other runs: {sorted(set(found) - expected)}"
    )
    for name, (times, arch, static) in found.items():
        e = listed[name]
        assert times <= set(e.timelines), name
        assert arch <= set(e.archetypes), name
        assert static == e.static, name


def test_every_listed_entity_and_timeline_is_seen_in_some_recording(recorded):
    from apf_robot.files.entities import ENTITIES

    times: dict = defaultdict(set)
    archetypes: dict = defaultdict(set)
    for found in recorded.values():
        for name, (t, a, _) in found.items():
            times[name] |= t
            archetypes[name] |= a
    for e in ENTITIES:
        assert e.path in times, e.path
        assert times[e.path] == set(e.timelines), e.path
        assert archetypes[e.path] == set(e.archetypes), e.path
