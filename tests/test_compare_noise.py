"""``compare``'s text report says the robot's noise (issue 26's leftovers): the level
``--noise`` named, or the world's own ``[noise]`` table; values written in the test."""

from __future__ import annotations

import pytest

from apf_robot.cli import main

SMALL = 'map = """\n#####\n#S.G#\n#####\n"""\n'


@pytest.mark.parametrize(
    ("extra", "argv", "line"),
    [
        ("", ["--noise", "low"], "robot noise: level low (the grid has none)"),
        (
            "[noise]\nwheel_speed = 0.03\npose = 0.02\n",
            [],
            "robot noise: the world's [noise] table, wheel_speed 0.03, pose 0.02 (the grid "
            "has none)",
        ),
        ("", [], "robot noise: none (the world's [noise] table is all 0; the grid has none)"),
    ],
)
def test_compare_prints_the_robots_noise(tmp_path, capsys, extra, argv, line):
    world = tmp_path / "w.toml"
    world.write_text(SMALL + extra)
    assert main(["compare", str(world), "--trials", "1", *argv]) == 0
    assert line in capsys.readouterr().out.splitlines()


def test_compare_on_a_team_prints_the_robots_noise(capsys):
    argv = ["compare", "worlds/teams/corridor_swap.toml", "--trials", "1", "--noise", "low"]
    assert main(argv) == 0
    assert "robot noise: level low (the grid has none)" in capsys.readouterr().out.splitlines()
