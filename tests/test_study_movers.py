"""``study`` on a world with ``[[movers]]`` (issue 26 item 4): the grid half among the movers'
covered cells (its waits and contacts against a replay with shapely written here), the robot
half among its kinematic discs, the summary counting mover contacts per level."""

from __future__ import annotations

import pytest

from apf_robot import params as P
from apf_robot.cli import main
from apf_robot.maze.world import parse_world
from apf_robot.robot.loop import run_continuous
from apf_robot.runs import prepare
from apf_robot.study import study
from tests.test_baselines_movers import CORRIDOR, MOVER, walk_east

KW = dict(levels=("none", "low"), trials=2, simulations=1, transfer_trials=1, workers=1)


@pytest.fixture(scope="module")
def doc():
    return study(parse_world(CORRIDOR + MOVER, source="corridor"), **KW).to_dict()


def test_the_grid_half_waits_for_the_mover_as_the_replay_does(doc):
    steps, waits, contacts = walk_east(1, 7)  # 10 steps, 4 waits, no contact (by hand too)
    g = doc["grid"]
    assert g["learning_steps"]["median"] == [steps, steps]
    assert g["movers"]["learning"] == {
        "mover_waits": 2 * waits,
        "mover_contacts": 2 * contacts,
        "mover_waits_per_trial": waits,
        "mover_contacts_per_trial": contacts,
    }
    assert g["movers"]["transfer"]["mover_waits"] == waits  # one transfer trial, the same


def test_each_levels_robot_meets_the_movers_and_the_summary_counts_its_contacts(doc):
    world = parse_world(CORRIDOR + MOVER, source="corridor")
    model, start, _ = prepare(world)
    for lv in doc["levels"]:
        robot = run_continuous(
            world, start, trials=2, max_steps=P.TRIAL_STEPS, seed=0, simulation=0,
            noise=P.noise_level(lv["level"]),
        )  # fmt: skip
        contacts = [t.mover_contacts for t in robot.trials]
        assert lv["learning"]["mover_contacts"] == sum(contacts) > 0  # it drove into a disc
        assert lv["learning"]["per_trial"]["mover_contacts"] == sum(contacts) / 2
        assert "mover_contacts" in lv["transfer"]
    none = doc["levels"][0]["learning"]
    assert none["success_rate"] == 1.0
    # at no noise the robot's decisions are the grid's once the grid's waits are left out
    # (the robot waits in its physics, making no decision)
    assert none["agreement"]["fraction"] == 1.0


def test_the_cli_studies_a_world_with_movers(tmp_path, capsys):
    w = tmp_path / "w.toml"
    w.write_text(CORRIDOR + MOVER)
    argv = ["study", str(w), "--levels", "none", "--trials", "1", "--simulations", "1",
            "--transfer-trials", "1", "--workers", "1", "--quiet"]  # fmt: skip
    assert main(argv) == 0
    capsys.readouterr()
    assert main(argv[:-1]) == 0
    text = capsys.readouterr().out
    assert "mover contacts" in text
