"""A team run that fails partway keeps what finished in its recording (as a lone robot's
recording does: docs/recordings.md), grid and robot: the trials before the failure, each
robot's positions equal to those of the same run that did not fail, and events that say
which trial failed and why the run ended."""

from pathlib import Path

import numpy as np
import pytest

rr = pytest.importorskip("rerun")

from apf_robot.cli import main  # noqa: E402
from apf_robot.grid import team as grid_team  # noqa: E402
from apf_robot.grid.team import run_team_grid  # noqa: E402
from apf_robot.maze.world import load_world  # noqa: E402
from apf_robot.robot import team as robot_team  # noqa: E402
from tests.test_team_recording import _column, _positions, _read, _robot  # noqa: E402

SWAP = str(Path(__file__).resolve().parent.parent / "worlds" / "teams" / "corridor_swap.toml")


def _fail_in_trial_2(monkeypatch, module, where):
    """Ctrl-C at the start of trial 2 (0-based 1) of the module's team runner, whose
    ``_trial`` takes the trial index as its argument ``where``."""
    original = module._trial

    def trial(*args, **kw):
        if args[where] == 1:
            raise KeyboardInterrupt
        return original(*args, **kw)

    monkeypatch.setattr(module, "_trial", trial)


def _events(found):
    return [t[0] for t in _column(found["events"], "TextLog:text")]


def test_a_grid_team_interrupted_in_trial_2_records_trial_1(tmp_path, monkeypatch):
    rrd = tmp_path / "team.rrd"
    whole = run_team_grid(load_world(SWAP), trials=1, max_steps=10_000, seed=0, record=True)
    _fail_in_trial_2(monkeypatch, grid_team, 2)
    assert main(["run", SWAP, "--trials", "3", "--quiet", "--record", str(rrd)]) == 130
    found = _read(rrd)
    for i, name in enumerate(("robot 1", "robot 2")):
        rows = _positions(found[f"{_robot(name)}/position"], "step")
        assert {when[0] for when, _ in rows} == {1}  # trial 1 only
        on = np.flatnonzero(whole.positions[0][:, i, 2] == 1)
        cells = whole.positions[0][: on[-1] + 2, i, :2]
        assert [xy for _, xy in rows] == [(c + 0.5, r + 0.5) for r, c in cells]
    texts = _events(found)
    assert any("failed in trial 2: its 1 finished trial(s) are recorded" in t for t in texts)
    assert any("ended early: KeyboardInterrupt" in t for t in texts)
    assert not list(tmp_path.glob(".*partial"))


def test_a_robot_team_interrupted_in_trial_2_records_trial_1(tmp_path, monkeypatch):
    rrd = tmp_path / "team.rrd"
    _fail_in_trial_2(monkeypatch, robot_team, 6)
    argv = ["run", SWAP, "--mode", "continuous", "--trials", "3", "--quiet"]
    assert main([*argv, "--record", str(rrd)]) == 130
    found = _read(rrd)
    for name in ("robot 1", "robot 2"):
        rows = _positions(found[f"{_robot(name)}/position"], "sim_time")
        assert rows and {when[0] for when, _ in rows} == {1}
    texts = _events(found)
    assert any("failed in trial 2: its 1 finished trial(s) are recorded" in t for t in texts)
    assert any("ended early: KeyboardInterrupt" in t for t in texts)
