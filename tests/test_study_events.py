"""``study`` on a world with ``at_trial`` events (issue 26 item 4): the grid learns across
them, each noise level's robot drives them, the transfer drives the last version; teams,
movers and ``at_time_s`` events refused in one line. Optima from tests/helpers.py's BFS."""

from __future__ import annotations

import re

import numpy as np
import pytest

from apf_robot.cli import main
from apf_robot.errors import WorldError
from apf_robot.study import study
from tests.helpers import bfs, world_from

ROUTES = "#########\n#.......#\n#.#####.#\n#S#####G#\n#.#####.#\n#.#####.#\n#.......#\n#########"


def test_study_across_a_block_scores_each_trial_against_its_own_optimum():
    world = world_from(ROUTES, "[[events]]\nat_trial = 3\nblock = [[1, 4]]\n")
    after = world.cells.copy()
    after[1, 4] = "#"
    optima = np.array([bfs(world.cells)] * 2 + [bfs(after)] * 3)  # 10, 10, 12, 12, 12
    doc = study(
        world, levels=("none",), trials=5, simulations=1, transfer_trials=2, seed=0,
        max_steps=200, workers=1,
    ).to_dict()  # fmt: skip
    assert doc["optimal_steps"] == bfs(after)
    assert [e["applied_before_trial"] for e in doc["events"]] == [3]
    learning, transfer = doc["levels"][0]["learning"], doc["levels"][0]["transfer"]
    # noise none: the robot makes the grid's decisions before and after the block, and the
    # grid's transfer and the robot's drive the same (last) world
    assert learning["agreement"]["fraction"] == 1.0
    assert transfer["agreement"]["fraction"] == 1.0
    steps = np.array(learning["steps"]["median"])  # one simulation: its steps
    assert learning["success_rate"] == 1.0 and (steps[2:] >= bfs(after)).all()
    assert learning["mean_extra_steps"] == pytest.approx(float((steps - optima).mean()))
    # within 10 % of each trial's own optimum, trial by trial (1-based), counted here
    within = [i + 1 for i in range(5) if steps[i] <= 1.1 * optima[i]]
    assert learning["median_within_10pct_first_trial"] == within[0]
    outside = [i + 1 for i in range(5) if i + 1 not in within]
    assert learning["median_within_10pct_from_trial"] == (outside[-1] + 1 if outside else 1)
    assert outside, "a trial outside 10 % keeps the from-trial check meaningful"
    assert transfer["mean_extra_steps"] == pytest.approx(
        float(np.mean(transfer["steps"]["median"])) - bfs(after)
    )


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        ("[[robots]]\nstart = [6, 1]\ngoal = [6, 7]\n", "a team's study is not built yet"),
        (
            # movers it runs (tests/test_study_movers.py), where a grid run takes them
            "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[0.75, 0.75], [2.5, 0.75]]\n"
            '[knowledge]\nmap = "unknown"\n',
            "a grid run with [[movers]] takes a known map",
        ),
        (
            "[[events]]\nat_time_s = 3.0\nblock = [[1, 4]]\n",
            "study cannot put [[events]] 1 (at_time_s = 3)",
        ),
        (
            '[[events]]\nat_trial = 3\nblock = [[1, 4]]\n[knowledge]\nmap = "unknown"\n',
            "study on an unknown map that changes",
        ),
    ],
)
def test_study_refuses_in_one_line_before_any_work(tmp_path, capsys, extra, words):
    with pytest.raises(WorldError, match=re.escape(words)):
        study(world_from(ROUTES, extra), levels=("none",), trials=1, simulations=1, workers=1)
    path = tmp_path / "w.toml"
    path.write_text(f'map = """\n{ROUTES}\n"""\n{extra}')
    argv = [
        "study",
        str(path),
        "--trials",
        "1",
        "--levels",
        "none",
        "--out-dir",
        str(tmp_path / "o"),
    ]
    assert main([*argv, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert words in err and "\n" not in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "extra",
    [
        "[[events]]\nat_trial = 3\nblock = [[1, 4]]\n",
        "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[0.75, 0.75], [2.5, 0.75]]\n",
        "[[robots]]\nstart = [6, 1]\ngoal = [6, 7]\n",
    ],
)
def test_table1_refuses_what_its_protocol_is_not_in_one_line(tmp_path, capsys, extra):
    path = tmp_path / "w.toml"
    path.write_text(f'map = """\n{ROUTES}\n"""\n{extra}')
    assert main(["table1", str(path), "--trials", "2", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "table1 runs worlds without [[" in err and "the paper's Table 1 protocol" in err
    assert "\n" not in err
