"""The run summary of a world with ``[[movers]]`` says what the trial records hold of them
(issue 26's leftovers), grid and robot; none without movers."""

from __future__ import annotations

import pytest

from apf_robot.cli import main
from tests.test_grid_movers import ACROSS, CORRIDOR, mover_text


def _summary(tmp_path, capsys, text: str, *argv: str) -> list[str]:
    world = tmp_path / "w.toml"
    world.write_text(text)
    assert main(["run", str(world), *argv]) == 0
    return [x for x in capsys.readouterr().out.splitlines() if x.startswith("  movers ")]


@pytest.mark.parametrize(
    ("speed", "waits", "contacts"),
    # tests/test_grid_movers.py's hand count of one trial: at 0.1 m/s the disc crossing
    # column 4 holds the agent 4 steps, no contact; at 0.05 m/s no wait, one contact. The
    # movers restart every trial: three alike
    [(0.1, 4, 0), (0.05, 0, 1)],
)
def test_the_grid_summary_says_the_movers_waits_and_contacts(
    tmp_path, capsys, speed, waits, contacts
):
    lines = _summary(tmp_path, capsys, CORRIDOR + mover_text(0.2, speed, ACROSS), "--trials", "3")
    assert lines == [
        f"  movers          {3 * waits} wait(s) (moves held while a mover covered the cell "
        f"chosen: counted in the steps above); {3 * contacts} contact(s) with a mover, in "
        f"{3 if contacts else 0} of 3 trial(s)"
    ]


def test_the_robot_summary_says_the_movers_contacts(tmp_path, capsys):
    """A 0.1 m disc going back and forth inside the wall row 0 (its centre at y 0.2 m, the
    robot's centre line at y 0.75: 0.55 m apart, more than the two radii) never touches
    the robot: 0 contacts. One crossing the corridor in front of it, as on the grid,
    touches it."""
    far = mover_text(0.1, 0.1, "[[0.3, 0.2], [4.2, 0.2]]")
    argv = ("--trials", "1", "--mode", "continuous")
    lines = _summary(tmp_path, capsys, CORRIDOR + far, *argv)
    assert lines == ["  movers          0 contact(s) with a mover, in 0 of 1 trial(s)"]
    lines = _summary(tmp_path, capsys, CORRIDOR + mover_text(0.2, 0.1, ACROSS), *argv)
    assert len(lines) == 1 and "in 1 of 1 trial(s)" in lines[0]


def test_no_movers_no_line(tmp_path, capsys):
    assert _summary(tmp_path, capsys, CORRIDOR, "--trials", "1") == []
