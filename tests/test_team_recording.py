"""A team's recording: every robot with its own entity, colour and trajectory (issue 26
item 4), read back with rerun's own reader."""

import json
from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

from apf_robot.cli import main  # noqa: E402
from apf_robot.grid.team import run_team_grid  # noqa: E402
from apf_robot.maze.world import load_world  # noqa: E402
from tests.helpers import TEAM_ROOM as ROOM  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
SWAP = str(ROOT / "worlds" / "teams" / "corridor_swap.toml")
CORNERS = str(ROOT / "worlds" / "teams" / "room_corners.toml")


def _read(path):
    """Entity path (no leading ``/``) -> its record batches."""
    out: dict = {}
    for chunk in RrdReader(str(path)).stream():
        out.setdefault(str(chunk.entity_path).removeprefix("/"), []).append(chunk.to_record_batch())
    return out


def _column(batches, name):
    return [v for b in batches if name in b.schema.names for v in b.column(name).to_pylist()]


def _robot(name):  # the path part rerun makes of a name (a space escaped), written out here
    return "world/robots/" + name.replace(" ", "\\ ")


def _positions(batches, timeline):
    """((trial, time), (x, y)) of every position row, in time order."""
    rows = []
    for b in batches:
        if "Points2D:positions" not in b.schema.names or timeline not in b.schema.names:
            continue
        trial = b.column("trial").cast("int64").to_pylist()
        time = b.column(timeline).cast("int64").to_pylist()
        for tr, ti, p in zip(trial, time, b.column("Points2D:positions").to_pylist(), strict=True):
            rows.append(((tr, ti), tuple(p[0])))
    return sorted(rows)


def _colour(batches, archetype):
    (c,) = _column(batches, f"{archetype}:colors")  # logged once, static
    return tuple(c)


def test_a_grid_team_recording_has_each_robot_its_colour_and_trajectory(tmp_path):
    rrd, out = tmp_path / "team.rrd", tmp_path / "team.json"
    argv = ["run", CORNERS, "--trials", "2", "--seed", "0", "--quiet"]
    assert main([*argv, "--record", str(rrd), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    found = _read(rrd)
    # the same run, its positions kept: the recording shows them as cell centres (x = col
    # + 0.5, y = row + 0.5 cells), each robot's up to the step it arrived
    team = run_team_grid(load_world(CORNERS), trials=2, max_steps=10_000, seed=0, record=True)
    colours = set()
    for i, robot in enumerate(doc["robots"]):
        base = _robot(robot["name"])
        rows = _positions(found[f"{base}/position"], "step")
        offset = 0
        want = []
        for t, trial in enumerate(robot["trials"]):
            k = trial["steps"] + 1  # its start and each step to its goal
            cells = team.positions[t][:k, i, :2]
            want += [((t + 1, offset + s), (c + 0.5, r + 0.5)) for s, (r, c) in enumerate(cells)]
            offset += doc["team"][t]["makespan"]
        assert [(when, xy) for when, xy in rows] == want
        (r0, c0), (rg, cg) = robot["start"], robot["goal"]
        for trial_no in (1, 2):  # each trial starts on its start cell
            assert min(row for row in rows if row[0][0] == trial_no)[1] == (c0 + 0.5, r0 + 0.5)
        assert rows[-1][1] == (cg + 0.5, rg + 0.5)  # it ends on its goal
        strips = [row[0] for row in _column(found[f"{base}/trajectory"], "LineStrips2D:strips")]
        assert len(strips) == 2  # one per trial, from its start to its goal
        for strip in strips:
            assert tuple(strip[0]) == (c0 + 0.5, r0 + 0.5)
            assert tuple(strip[-1]) == (cg + 0.5, rg + 0.5)
        colour = _colour(found[f"{base}/position"], "Points2D")
        assert colour == _colour(found[f"{base}/trajectory"], "LineStrips2D")
        colours.add(colour)
    assert len(colours) == len(doc["robots"]) == 4  # one colour each
    makespans = [v[0] for v in _column(found["stats/team/makespan"], "Scalars:scalars")]
    assert makespans == [t["makespan"] for t in doc["team"]]


def test_a_robot_team_recording_has_each_robot_its_colour_and_trajectory(tmp_path):
    rrd, out = tmp_path / "team.rrd", tmp_path / "team.json"
    argv = ["run", SWAP, "--mode", "continuous", "--trials", "1", "--quiet"]
    assert main([*argv, "--record", str(rrd), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    found = _read(rrd)
    world = load_world(SWAP)
    cell = world.param("continuous", "cell_size")
    tolerance = world.param("controller", "tolerance")
    period_ns = round(world.table("continuous").pose_period_s * 1e9)
    colours = set()
    for robot in doc["robots"]:
        base = _robot(robot["name"])
        rows = _positions(found[f"{base}/position"], "sim_time")
        (r0, c0), (rg, cg) = robot["start"], robot["goal"]
        assert rows[0][0] == (1, 0)  # its first pose at the start, at its cell's centre
        assert np.allclose(rows[0][1], ((c0 + 0.5) * cell, (r0 + 0.5) * cell), atol=1e-6)
        # arrived within the controller's tolerance of its goal's centre
        gx, gy = (cg + 0.5) * cell, (rg + 0.5) * cell
        assert np.hypot(rows[-1][1][0] - gx, rows[-1][1][1] - gy) < tolerance + 1e-9
        times = np.array([ti for (_, ti), _ in rows])
        gaps = np.diff(times)  # every pose_period_s, and the tick it arrived
        assert np.allclose(gaps[:-1], period_ns, atol=1e3) and 0 < gaps[-1] <= period_ns + 1e3
        assert times[-1] / 1e9 == pytest.approx(robot["trials"][0]["sim_time_s"], abs=1e-4)
        ((strip,),) = _column(found[f"{base}/trajectory"], "LineStrips2D:strips")
        assert np.allclose(strip, [xy for _, xy in rows])
        colours.add(_colour(found[f"{base}/position"], "Points2D"))
    assert len(colours) == len(doc["robots"]) == 2


def test_a_robot_teams_scans_and_later_trials_are_where_and_when_they_were(tmp_path):
    """Two trials of a robot team with a lidar: each robot's scan points lie on a wall's
    edge or on the other robot's disc somewhere along its recorded track (shapely), so they
    were placed from that robot's own pose; trial 2's poses and scans start at trial 1's
    makespan on ``sim_time`` (the run's clock) and end within trial 2's."""
    shapely = pytest.importorskip("shapely")
    world_file = tmp_path / "room.toml"
    world_file.write_text(ROOM)
    rrd, out = tmp_path / "team.rrd", tmp_path / "team.json"
    argv = ["run", str(world_file), "--mode", "continuous", "--trials", "2", "--quiet"]
    assert main([*argv, "--record", str(rrd), "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    found = _read(rrd)
    world = load_world(str(world_file))
    cell = world.param("continuous", "cell_size")
    radius = world.param("robot", "radius")
    edges = shapely.union_all(
        [
            shapely.box(c * cell, r * cell, (c + 1) * cell, (r + 1) * cell)
            for r, c in zip(*np.nonzero(world.walls), strict=True)
        ]  # fmt: skip
    ).boundary
    first = doc["team"][0]["makespan_s"]
    names = [r["name"] for r in doc["robots"]]
    tracks = {
        name: shapely.LineString(
            [xy for _, xy in _positions(found[f"{_robot(name)}/position"], "sim_time")]
        )
        for name in names
    }
    for i, name in enumerate(names):
        other = tracks[names[1 - i]]
        scan = found[f"{_robot(name)}/scan"]
        points = [p for b in scan if "Points2D:positions" in b.schema.names
                  for row in b.column("Points2D:positions").to_pylist() for p in row]  # fmt: skip
        assert len(points) > 100
        for x, y in points:
            on_wall = edges.distance(shapely.Point(x, y)) < 1e-4
            on_disc = other.distance(shapely.Point(x, y)) < radius + 1e-3
            assert on_wall or on_disc, (name, x, y)
        rows = _positions(found[f"{_robot(name)}/position"], "sim_time")
        second = [ti / 1e9 for (tr, ti), _ in rows if tr == 2]
        assert second[0] == pytest.approx(first, abs=1e-3)
        assert second[-1] <= first + doc["team"][1]["makespan_s"] + 1e-3
        times = [t / 1e9 for b in scan if "sim_time" in b.schema.names
                 for t in b.column("sim_time").cast("int64").to_pylist()]  # fmt: skip
        trials = [t for b in scan if "trial" in b.schema.names
                  for t in b.column("trial").cast("int64").to_pylist()]  # fmt: skip
        assert {2} <= set(trials)
        assert all(t >= first - 1e-3 for t, tr in zip(times, trials, strict=True) if tr == 2)
