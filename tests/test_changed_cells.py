"""The cells an event changed have one home (`apf_robot.maze.events.changed_cells`), which
the grid's and the robot's unknown maps both forget (docs/changing-worlds.md): a ``block``
on a cell that is already a wall changes no cell, so an agent that does not know the map
forgets nothing, and its run is the run of the world without the event."""

from __future__ import annotations

import numpy as np

from apf_robot.maze.events import apply_change, changed_cells
from apf_robot.maze.world import parse_world
from apf_robot.runs import run_grid, run_robot

PIC = 'map = """\n#######\n#S...G#\n#.###.#\n#.....#\n#######\n"""\n'
UNKNOWN = "[knowledge]\nmap = 'unknown'\n"
# (0, 1), the border above S, is a wall known from the start; (2, 2) a wall inside the map,
# sensed from S's corridor in trial 1. Both are walls as drawn: blocking them changes nothing.
ON_WALLS = "[[events]]\nat_trial = 2\nblock = [[0, 1], [2, 2]]\n"


def test_changed_cells_are_the_cells_whose_drawing_differs():
    world = parse_world(PIC + "[[events]]\nat_trial = 2\nblock = [[0, 1], [1, 3]]\n")
    after = apply_change(world, world.events[0].change)
    want = np.zeros(world.shape, dtype=bool)
    want[1, 3] = True  # (0, 1) was a wall already
    assert (changed_cells(world, after) == want).all()


def _steps_and_found(trials) -> list[tuple[int, int]]:
    return [(t["steps"], t["discovered"]) for t in trials]


def test_a_block_on_walls_changes_nothing_on_the_grids_unknown_map():
    """With the event's cells forgotten instead (the grid's rule before), (0, 1) and (2, 2)
    were sensed again in trial 2 and counted as 2 more discoveries."""
    plain = run_grid(parse_world(PIC + UNKNOWN), trials=3, seed=0).to_dict()["trials"]
    moved = run_grid(parse_world(PIC + UNKNOWN + ON_WALLS), trials=3, seed=0).to_dict()
    assert moved["events"][0]["applied_before_trial"] == 2
    assert _steps_and_found(moved["trials"]) == _steps_and_found(plain)


def test_a_block_on_walls_changes_nothing_on_the_robots_unknown_map():
    plain = run_robot(parse_world(PIC + UNKNOWN), trials=3, seed=0)
    moved = run_robot(parse_world(PIC + UNKNOWN + ON_WALLS), trials=3, seed=0)
    got = [(t.steps, t.discovered) for t in moved.run.trials]
    assert got == [(t.steps, t.discovered) for t in plain.run.trials]
    assert (moved.run.known == plain.run.known).all()


def test_a_block_on_walls_changes_nothing_for_d_star_lite():
    """D* Lite (map unknown) senses each changed cell and its four neighbours anew: none
    here. With the event's cells forgotten instead (its rule before), it found them again."""
    from apf_robot.grid.changing import run_changing_dstar

    def run(text):
        res, _ = run_changing_dstar(
            parse_world(text), simulations=2, trials=3, max_steps=200, seed=0
        )
        return res.steps.tolist(), res.known.tolist()

    assert run(PIC + UNKNOWN + ON_WALLS) == run(PIC + UNKNOWN)
