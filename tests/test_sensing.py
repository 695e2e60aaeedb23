"""Sensing on the grid (`apf_robot.grid.sensing`), against a line of sight written here: the
ideal line's cells by exact rounding (fractions, ties away from the agent), not Bresenham's
error term."""

import math
from fractions import Fraction

import numpy as np
import pytest

from apf_robot import engine
from apf_robot.grid import sensing as S
from apf_robot.maze.world import WorldError
from tests.helpers import world_from


def _round_away(q: Fraction) -> int:
    """``q`` rounded to the nearest whole number, a half rounded away from zero."""
    k = math.floor(abs(q) + Fraction(1, 2))
    return k if q >= 0 else -k


def line_cells(row, col, r, c):
    """The cells of the line from ``(row, col)`` to ``(r, c)``: one per step of the major
    axis, the minor coordinate the exact ideal one rounded (ties away from the agent)."""
    dr, dc = r - row, c - col
    n = max(abs(dr), abs(dc))
    out = []
    for i in range(n + 1):
        if abs(dc) >= abs(dr):
            out.append((row + _round_away(Fraction(i * dr, n)), col + int(math.copysign(i, dc))))
        else:
            out.append((row + int(math.copysign(i, dr)), col + _round_away(Fraction(i * dc, n))))
    return out


def seen_by_hand(opaque, row, col, radius):
    """The cells seen from ``(row, col)``: its own, and those within ``radius`` whose line has
    no opaque cell strictly between."""
    rows, cols = opaque.shape
    seen = {(row, col)}
    for r in range(rows):
        for c in range(cols):
            if (r - row) ** 2 + (c - col) ** 2 > radius**2 or (r, c) == (row, col):
                continue
            between = line_cells(row, col, r, c)[1:-1]
            if not any(opaque[y, x] for y, x in between):
                seen.add((r, c))
    return seen


def run(copy, opaque, known, row, col, radius):
    found = np.full(S.found_size(radius), -7, dtype=np.int64)
    with engine.using(copy):
        n = S.sense(opaque, known, row, col, radius, found)
    return n, found


COPIES = ["python"] + (["numba"] if engine.numba_usable() else [])


@pytest.mark.parametrize("copy", COPIES)
def test_what_is_sensed_is_the_line_of_sight_computed_here(copy):
    rng = np.random.default_rng(5)
    for trial in range(60):
        rows, cols = rng.integers(3, 14, size=2)
        opaque = rng.random((rows, cols)) < 0.3
        row, col = int(rng.integers(rows)), int(rng.integers(cols))
        opaque[row, col] = False
        radius = int(rng.integers(1, 7))
        known = rng.random((rows, cols)) < 0.15
        before = known.copy()
        n, found = run(copy, opaque, known, row, col, radius)
        expect = {(r, c) for r, c in seen_by_hand(opaque, row, col, radius) if not before[r, c]}
        got = [(int(i) // cols, int(i) % cols) for i in found[:n]]
        assert len(got) == len(set(got)) == len(expect), trial
        assert set(got) == expect, trial
        assert (found[n:] == -7).all()
        # known afterwards: what was known, and what was found
        after = before.copy()
        for r, c in expect:
            after[r, c] = True
        assert np.array_equal(known, after), trial


@pytest.mark.parametrize("copy", COPIES)
def test_radius_one_senses_exactly_the_four_neighbours(copy):
    opaque = np.ones((5, 5), dtype=bool)  # everything a wall: still seen, being adjacent
    opaque[2, 2] = False
    known = np.zeros((5, 5), dtype=bool)
    n, found = run(copy, opaque, known, 2, 2, 1)
    assert sorted(found[:n].tolist()) == sorted([12, 7, 17, 11, 13])
    assert found[0] == 12  # the agent's own cell first
    # a second call finds nothing new
    assert run(copy, opaque, known, 2, 2, 1)[0] == 0


@pytest.mark.parametrize("copy", COPIES)
def test_a_wall_hides_what_is_behind_it_and_is_seen_itself(copy):
    opaque = np.zeros((1, 7), dtype=bool)
    opaque[0, 3] = True
    known = np.zeros((1, 7), dtype=bool)
    n, found = run(copy, opaque, known, 0, 0, 6)
    assert sorted(found[:n].tolist()) == [0, 1, 2, 3]


@pytest.mark.parametrize("copy", COPIES)
def test_the_tie_rule_takes_the_cell_away_from_the_agent(copy):
    # from (0, 0) to (1, 2) the ideal line passes (0.5, 1): the cell (1, 1) is on the line,
    # (0, 1) is not; a wall at (1, 1) hides (1, 2), one at (0, 1) does not
    for wall, hidden in (((1, 1), True), ((0, 1), False)):
        opaque = np.zeros((2, 3), dtype=bool)
        opaque[wall] = True
        known = np.zeros((2, 3), dtype=bool)
        run(copy, opaque, known, 0, 0, 3)
        assert known[1, 2] == (not hidden)


def test_a_short_buffer_changes_nothing_and_says_so():
    opaque = np.zeros((4, 4), dtype=bool)
    known = np.zeros((4, 4), dtype=bool)
    found = np.zeros(4 * 4 - 1, dtype=np.int64)  # the 5x5 box clipped to the 4x4 map: 16
    assert S.sense(opaque, known, 1, 1, 2, found) == -1
    assert not known.any()


def test_the_buffer_is_bounded_by_the_map_not_by_the_radius():
    """sense_radius 1000 on a 3x4 map: the box holds at most the map's 12 cells, so a
    12-entry buffer is enough (the unclipped box, 2001^2 entries, is 32 MB a simulation)."""
    assert S.found_size(1000, (3, 4)) == 12 and S.found_size(2, (9, 9)) == 25
    opaque = np.zeros((3, 4), dtype=bool)
    known = np.zeros((3, 4), dtype=bool)
    found = np.full(12, -7, dtype=np.int64)
    assert S.sense(opaque, known, 1, 1, 1000, found) == 12
    assert known.all() and sorted(found.tolist()) == list(range(12))


def test_the_knowledge_table_is_read_and_checked():
    w = world_from("#####\n#S.G#\n#####", '[knowledge]\nmap = "unknown"\nsense_radius = 3\n')
    k = w.table("knowledge")
    assert (k.map, k.sense_radius, k.prob_hit, k.occupied_thresh) == ("unknown", 3, 0.7, 0.65)
    assert isinstance(k.sense_radius, int)
    assert world_from("#####\n#S.G#\n#####").table("knowledge").map == "known"
    for extra, words in (
        ('[knowledge]\nmap = "partly"\n', "[knowledge] map must be one of"),
        ("[knowledge]\nsense_radius = 0\n", "[knowledge] sense_radius"),
        ("[knowledge]\nsense_radius = 1.5\n", "[knowledge] sense_radius"),
        ("[knowledge]\noccupied_thresh = 0.99\n", "occupied_thresh (0.99) must lie between"),
    ):
        with pytest.raises(WorldError, match=__import__("re").escape(words)):
            world_from("#####\n#S.G#\n#####", extra)
