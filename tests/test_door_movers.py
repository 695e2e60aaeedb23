"""The bundled ``door_movers`` world (issue 26: key_door with 2 movers crossing its corridors):
listed by ``apf-robot worlds``, key_door's map and parameters, its movers across free corridor
cells, run on the grid and on the robot for a few trials."""

from __future__ import annotations

import shapely

from apf_robot.cli import main
from apf_robot.maze.world import load_world
from apf_robot.runs import run_grid, run_robot

CS = 0.5  # [continuous] cell_size, m


def test_door_movers_is_listed_and_is_key_door_with_two_movers(capsys):
    assert main(["worlds"]) == 0
    assert any(line.startswith("door_movers ") for line in capsys.readouterr().out.splitlines())
    w, kd = load_world("door_movers"), load_world("key_door")
    assert (w.cells == kd.cells).all() and w.params == kd.params and not kd.movers
    assert len(w.movers) == 2
    met = [sorted(c for _, c in _met(m, w.shape)) for m in w.movers]
    assert all({r for r, _ in _met(m, w.shape)} == {12} for m in w.movers)  # one row each
    # each disc (0.15 m about x 0.6 to 1.4, and 8.1 to 8.9) reaches 0.05 m past the
    # corridor's cells at both turns: the wall cells on either side, and beside the door's
    # corridor the door cell (12, 18) itself, covered for a moment at each turn
    assert met == [[0, 1, 2, 3], [15, 16, 17, 18]]
    free = [[c for c in cs if w.cells[12, c] == "."] for cs in met]
    assert free == [[1, 2], [16, 17]]  # the left corridor and the door's, wall to wall
    assert [w.cells[12, c] for c in (0, 3, 15, 18)] == ["#", "#", "#", "D"]


def _met(m, shape):
    """The cells ``[row, col]`` a mover's disc meets along its whole path (shapely)."""
    swept = shapely.LineString(m.path).buffer(m.radius_m)
    return {
        (r, c)
        for r in range(shape[0])
        for c in range(shape[1])
        if shapely.box(c * CS, r * CS, (c + 1) * CS, (r + 1) * CS).intersection(swept).area > 0
    }


def test_door_movers_runs_on_the_grid_and_on_the_robot():
    grid = run_grid("door_movers", trials=3, seed=0, engine="python")
    trials = grid.to_dict()["trials"]
    assert all(t["outcome"] == "reached" for t in trials)
    assert sum(t["mover_waits"] for t in trials) > 0 and sum(t["mover_contacts"] for t in trials)
    # the robot drives a field the grid learned (30 trials) twice: it meets the discs
    learned = run_grid("door_movers", trials=30, seed=0, engine="python").result.learned()[0]
    robot = run_robot("door_movers", trials=2, seed=0, max_steps=300, field=learned).to_dict()
    assert [t["outcome"] for t in robot["trials"]] == ["reached", "reached"]
    assert sum(t["mover_contacts"] for t in robot["trials"]) > 0
