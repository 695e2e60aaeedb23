"""``compare`` on worlds that change, hold movers or a team (issue 26 item 4): what it puts
side by side for each, and what it refuses in one line. Optima from tests/helpers.py's
breadth-first search; noise none throughout."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apf_robot.cli import main
from apf_robot.compare_worlds import without_waits
from apf_robot.errors import InputError
from apf_robot.runs import compare, run_grid
from tests.helpers import bfs, world_from

ROUTES = "#########\n#.......#\n#.#####.#\n#S#####G#\n#.#####.#\n#.#####.#\n#.......#\n#########"
CORRIDOR = "#########\n#S.....G#\n#########"
MOVER = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[2.25, 0.0], [2.25, 1.5]]\n"


def test_compare_across_an_at_trial_block_both_runs_apply_it_and_the_transfer_drives_the_last():
    world = world_from(ROUTES, "[[events]]\nat_trial = 3\nblock = [[1, 4]]\n")
    after = world.cells.copy()
    after[1, 4] = "#"  # the picture after the event, edited by hand
    c = compare(world, trials=5, seed=0, max_steps=200)
    doc = c.to_dict()
    for side in ("grid", "continuous"):
        assert [
            (e["applied_before_trial"], e["optimal_steps_after"]) for e in doc[side]["events"]
        ] == [(3, bfs(after))]
        assert all(t["outcome"] == "reached" for t in doc[side]["trials"])
        assert all(t["steps"] >= bfs(after) for t in doc[side]["trials"][2:])  # no shortcut left
    assert doc["grid"]["optimal_steps"] == bfs(after) == 12 and bfs(world.cells) == 10
    # noise none: the robot makes the grid's decisions before and after the change
    assert doc["agreement"]["fraction"] == 1.0
    assert [t["steps"] for t in doc["grid"]["trials"]] == [
        t["steps"] for t in doc["continuous"]["trials"]
    ]
    # the transfer drives the grid's field in the world it learned it in last
    assert np.array_equal(c.transfer.world.cells, after)
    assert doc["transfer"]["optimal_steps"] == bfs(after)
    assert doc["transfer"]["outcome"] == "reached" and doc["transfer"]["steps"] >= bfs(after)


def test_compare_refuses_an_at_time_s_event_in_one_line_writing_nothing(tmp_path, capsys):
    path = tmp_path / "w.toml"
    path.write_text(f'map = """\n{ROUTES}\n"""\n[[events]]\nat_time_s = 3.0\nblock = [[1, 4]]\n')
    out = tmp_path / "c.json"
    assert main(["compare", str(path), "--trials", "1", "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "compare cannot put [[events]] 1 (at_time_s = 3)" in err and "\n" not in err
    assert "the grid, whose trials have no time, does not" in err
    assert not out.exists()


def test_without_waits_drops_each_state_equal_to_the_one_before():
    assert without_waits(np.array([4, 5, 5, 5, 6, 6, 7])).tolist() == [4, 5, 6, 7]
    assert without_waits(np.array([3])).tolist() == [3]


def test_compare_with_a_mover_puts_waits_and_contacts_side_by_side(tmp_path, capsys):
    """A disc crossing a one-cell corridor: the grid agent waits for it (the waits are its
    extra steps: its moves are the corridor's 6 by BFS), the robot drives into it; with the
    waits left out the decisions agree."""
    world = world_from(CORRIDOR, MOVER)
    path = tmp_path / "m.toml"
    path.write_text(f'map = """\n{CORRIDOR}\n"""\n{MOVER}')
    out = tmp_path / "m.json"
    argv = ["compare", str(path), "--trials", "2", "--max-steps", "200", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    alone = run_grid(world, trials=2, seed=0, max_steps=200).to_dict()
    grid = doc["grid"]["trials"]
    assert [t["mover_waits"] for t in grid] == [t["mover_waits"] for t in alone["trials"]]
    assert all(t["mover_waits"] > 0 for t in grid)
    assert [t["steps"] - t["mover_waits"] for t in grid] == [bfs(world.cells)] * 2
    robot = doc["continuous"]["trials"]
    assert [t["steps"] for t in robot] == [bfs(world.cells)] * 2
    assert all(t["mover_contacts"] >= 1 for t in robot)
    assert doc["agreement"]["same"] == doc["agreement"]["decisions_compared"] == 12
    waits = sum(t["mover_waits"] for t in grid)
    assert f"movers: grid {waits} waits" in text


def test_compare_on_a_team_puts_every_robot_and_the_team_side_by_side(tmp_path, capsys):
    """The corridor swap (worlds/teams/): each robot's cell moves on both sides, the team's
    records, the transfer of the grid team's fields, and the agreement named as not
    compared."""
    out = tmp_path / "t.json"
    argv = ["compare", "worlds/teams/corridor_swap.toml", "--trials", "2", "--out", str(out)]
    assert main(argv) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    grid, robot = doc["grid"], doc["continuous"]
    cells = world_from("#############\n######.######\n#S.........G#\n#############").cells
    alone = bfs(cells)  # either robot alone: 10 cells along the corridor
    for side in (grid, robot):
        assert [r["name"] for r in side["robots"]] == ["robot 1", "robot 2"]
        assert all(t["all_reached"] and t["robot_contacts"] == 0 for t in side["team"])
        for r in side["robots"]:
            assert all(t["outcome"] == "reached" for t in r["trials"])
    for g, c in zip(grid["robots"], robot["robots"], strict=True):
        moves = [t["steps"] - t["waits"] for t in g["trials"]]
        assert min(moves) >= alone and min(t["steps"] for t in c["trials"]) >= alone
    ran = run_grid("worlds/teams/corridor_swap.toml", trials=2, seed=0).to_dict()
    assert grid["team"] == ran["team"]
    assert doc["transfer"]["team"]["all_reached"]
    assert [r["name"] for r in doc["transfer"]["robots"]] == ["robot 1", "robot 2"]
    assert "agreement" in doc["not_compared"] and "agreement" not in doc
    assert "grid team against robot team, 2 robots" in text


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--record", "x.rrd"], "compare on a world with [[robots]] is not recorded yet"),
        (["--map", "unknown"], '[[robots]] with [knowledge] map = "unknown" is not supported'),
    ],
)
def test_compare_on_a_team_refuses_in_one_line_writing_nothing(tmp_path, capsys, extra, words):
    extra = [str(tmp_path / e) if e.endswith(".rrd") else e for e in extra]
    out = tmp_path / "t.json"
    argv = ["compare", "worlds/teams/corridor_swap.toml", "--trials", "1", "--out", str(out)]
    assert main([*argv, *extra, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []


def test_compare_on_a_team_drives_the_robot_team_under_its_noise_level(tmp_path):
    # the robot team takes noise (each robot on its own estimate): compare's --noise must
    # reach its learning run and its transfer, not leave them noiseless
    from apf_robot.params import NOISE_LEVELS

    out = tmp_path / "t.json"
    argv = ["compare", "worlds/teams/corridor_swap.toml", "--trials", "1", "--out", str(out)]
    assert main([*argv, "--noise", "low", "--quiet"]) == 0
    doc = json.loads(out.read_text())
    low = NOISE_LEVELS["low"]
    assert doc["continuous"]["parameters"]["noise"]["pose"] == low.pose > 0
    assert doc["continuous"]["parameters"]["noise_level"] == "low"
    # the transfer: a robot team trial whose estimates are not the true poses
    quiet = compare("worlds/teams/corridor_swap.toml", trials=1, seed=0).to_dict()
    noisy = compare("worlds/teams/corridor_swap.toml", trials=1, seed=0, noise="low").to_dict()
    assert noisy["transfer"]["team"] != quiet["transfer"]["team"]


def test_the_python_compare_refuses_a_field_on_a_team():
    with pytest.raises(InputError, match="does not take it yet"):
        compare("worlds/teams/corridor_swap.toml", trials=1, field=np.zeros(3))


def test_the_python_compare_refuses_a_model_on_a_team_rather_than_ignore_it():
    # the team's grid and robot runs build their own models: a model handed in was dropped
    from apf_robot.maze.model import maze_model
    from apf_robot.maze.world import load_world

    world = load_world("worlds/teams/corridor_swap.toml")
    with pytest.raises(InputError, match="model: compare on a world with") as e:
        compare(world, trials=1, model=maze_model(world))
    assert "\n" not in str(e.value)


def test_compare_across_a_block_on_an_unknown_map_makes_the_grids_decisions():
    # robot runs sense a change on a map they do not know (robot/sensed_change.py): at noise
    # none the robot makes the grid's decisions across the block, and every trial after it
    # takes the new breadth-first optimum or more
    routes = (
        "#########\n#.......#\n#.#####.#\n#S#####G#\n#.#####.#\n#.#####.#\n#.......#\n#########"
    )
    world = world_from(
        routes, '[[events]]\nat_trial = 3\nblock = [[1, 4]]\n[knowledge]\nmap = "unknown"\n'
    )
    after = world.cells.copy()
    after[1, 4] = "#"
    doc = compare(world, trials=5, seed=0).to_dict()
    assert doc["agreement"]["fraction"] == 1.0 and doc["agreement"]["decisions_compared"] > 0
    steps = [t["steps"] for t in doc["grid"]["trials"]]
    assert min(steps[2:]) >= bfs(after) == 12


def test_compare_with_the_lidar_localisation_applies_an_at_trial_block_in_both_runs():
    # docs/changing-worlds.md's table: compare takes at_trial events with the lidar
    # localisation (the particle filter's likelihood field rebuilt at the event); on a map
    # the robot does not know the two together are refused in one line
    from apf_robot.errors import WorldError
    from apf_robot.overrides import override, with_lidar

    world = with_lidar(world_from(ROUTES, "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"))
    after = world.cells.copy()
    after[1, 4] = "#"
    doc = compare(world, trials=3, seed=0, max_steps=200).to_dict()
    assert doc["continuous"]["parameters"]["estimator"]["kind"] == "particle"
    for side in ("grid", "continuous"):
        assert [e["applied_before_trial"] for e in doc[side]["events"]] == [2]
        assert all(t["outcome"] == "reached" for t in doc[side]["trials"])
        assert min(t["steps"] for t in doc[side]["trials"][1:]) >= bfs(after) == 12
    with pytest.raises(WorldError, match="unknown map with the lidar localisation") as e:
        compare(override(world, map="unknown"), trials=1, seed=0)
    assert "\n" not in str(e.value)
