"""``apf-robot run`` on a team world in both modes (issue 26 item 4, docs/teams.md): the
team's summary, the document's ``robots`` and ``team``, and what the robot team refuses."""

import json
import re
from pathlib import Path

import pytest

from apf_robot import runs
from apf_robot.cli import main
from apf_robot.errors import InputError
from apf_robot.maze.world import load_world

SWAP = str(Path(__file__).resolve().parent.parent / "worlds" / "teams" / "corridor_swap.toml")


def test_run_continuous_on_a_team_writes_robots_and_team(tmp_path, capsys):
    out = tmp_path / "team.json"
    argv = ["run", SWAP, "--mode", "continuous", "--trials", "1", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "(continuous, seed 0, robot 1 of 2): 1 trials" in text
    assert "  team            2 robots; all reached their goals in 1 of 1 trials" in text
    assert "  team robots     0 wall contact(s); 0 recoveries; " in text
    doc = json.loads(out.read_text())
    assert doc["mode"] == "continuous"
    assert [(r["name"], r["start"], r["goal"]) for r in doc["robots"]] == [
        ("robot 1", [2, 1], [2, 11]),
        ("robot 2", [2, 11], [2, 1]),
    ]
    assert doc["robots"][0]["trials"] == doc["trials"]  # the map's own robot's
    (team,) = doc["team"]
    assert team["all_reached"] and team["robot_contacts"] == 0
    times = [r["trials"][0]["sim_time_s"] for r in doc["robots"]]
    assert team["makespan_s"] == pytest.approx(max(times), abs=1e-3)
    # each robot drives 10 cells of 0.5 m (counted on the map) at no more than max_speed
    world = load_world(SWAP)
    fewest = 10 * world.param("continuous", "cell_size") / world.param("robot", "max_speed")
    assert min(times) >= fewest
    assert all(r["trials"][0]["outcome"] == "reached" for r in doc["robots"])
    assert min(r["trials"][0]["steps"] for r in doc["robots"]) >= 10  # cell changes
    line = next(x for x in text.splitlines() if x.startswith("  team    "))
    assert f"makespan trial 1 {team['makespan_s']:g} s" in line


def test_a_robot_teams_trial_ends_after_max_steps_cell_changes_of_one_robot():
    # 8 cell changes: past the meeting in the corridor (where both wait, deciding again
    # every tick), short of the 10 cells to either goal
    run = runs.run_robot(SWAP, trials=1, max_steps=8)
    doc = run.to_dict()
    steps = [r["trials"][0]["steps"] for r in doc["robots"]]
    assert max(steps) == 8
    assert max(r["trials"][0]["decisions"] for r in doc["robots"]) > 8
    assert [r["trials"][0]["outcome"] for r in doc["robots"]] == ["step_limit"] * 2
    assert not doc["team"][0]["all_reached"]


def test_run_grid_on_a_team_records_and_writes_robots_and_team(tmp_path, capsys):
    out, rrd = tmp_path / "team.json", tmp_path / "team.rrd"
    pytest.importorskip("rerun")
    argv = ["run", SWAP, "--trials", "2", "--out", str(out), "--record", str(rrd), "--quiet"]
    assert main(argv) == 0
    doc = json.loads(out.read_text())
    assert len(doc["robots"]) == 2 and len(doc["team"]) == 2
    assert rrd.stat().st_size > 0


@pytest.mark.parametrize(
    "extra, args",
    [
        ("", ["--lidar"]),
        ('[lidar]\n[estimator]\nkind = "particle"\nmeasurement = "lidar"\n', []),
    ],
    ids=["--lidar", "tables"],
)
def test_the_robot_team_localises_from_its_lidars(tmp_path, capsys, extra, args):
    """``--lidar`` or the tables: every robot scans and runs its own particle filter; each
    robot's records carry its localisation error, which a robot on its true pose would
    read as 0."""
    world = tmp_path / "team.toml"
    world.write_text(Path(SWAP).read_text() + "\n" + extra)
    out = tmp_path / "x.json"
    argv = ["run", str(world), "--mode", "continuous", "--trials", "1", "--quiet", *args]
    assert main([*argv, "--out", str(out)]) == 0, capsys.readouterr().err
    doc = json.loads(out.read_text())
    assert doc["parameters"]["estimator"]["kind"] == "particle"
    errors = [r["trials"][0]["localization_error_mean_m"] for r in doc["robots"]]
    assert len(errors) == 2 and all(0 < e < 0.05 for e in errors), errors
    assert doc["team"][0]["all_reached"]
    run = runs.run_robot(
        str(world),
        trials=1,
        **({"kind": "particle", "measurement": "lidar", "beams": 360} if args else {}),
    )
    assert run.team.localization_error_mean_m.shape == (2, 1)


def test_a_robot_team_whose_estimator_cannot_run_is_refused_before_any_work(tmp_path, capsys):
    world = tmp_path / "team.toml"
    world.write_text(Path(SWAP).read_text() + '\n[estimator]\nkind = "particle"\n')
    out, rrd = tmp_path / "x.json", tmp_path / "x.rrd"
    argv = ["run", str(world), "--mode", "continuous", "--trials", "1"]
    assert main([*argv, "--out", str(out), "--record", str(rrd)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert 'set measurement = "lidar"' in err and "\n" not in err and captured.out == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["team.toml"]  # nothing written


def test_a_team_on_an_unknown_map_is_refused_before_the_recording_opens(tmp_path, capsys):
    pytest.importorskip("rerun")
    out, rrd = tmp_path / "x.json", tmp_path / "x.rrd"
    argv = ["run", SWAP, "--map", "unknown", "--trials", "1", "--out", str(out)]
    assert main([*argv, "--record", str(rrd)]) == 2
    assert 'map = "unknown" is not supported' in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("kw", "words"),
    [
        ({"trials": 0}, "trials=0: must be between 1"),
        ({"trials": -1}, "trials=-1: must be between 1"),  # was numpy's bare ValueError
        ({"seed": -1}, "seed=-1: must be between 0"),  # was numpy's bare ValueError
        ({"seed": 1.5}, "seed=1.5"),  # was numpy's bare TypeError
        ({"max_steps": 0}, "max_steps=0: must be between 1"),  # was an empty trial
        ({"time_limit_s": -1.0}, "time_limit_s=-1"),  # was a trial of 0 s, exit 0
        ({"time_limit_s": float("nan")}, "time_limit_s=nan"),
    ],
)
def test_the_team_runners_refuse_a_bad_argument_by_name(kw, words):
    from apf_robot.grid.team import run_team_grid
    from apf_robot.robot.team import run_team_robot

    world = load_world(SWAP)
    args = {"trials": 1, "seed": 0, **kw}
    with pytest.raises(InputError, match=re.escape(words)) as e:
        run_team_robot(world, **args)
    assert "\n" not in str(e.value)
    if "time_limit_s" not in kw:
        with pytest.raises(InputError, match=re.escape(words)):
            run_team_grid(world, **{"max_steps": 10, **args})
