"""``[[movers]]`` on the grid (issue 26, item 2; apf_robot/grid/movers.py): the cells a disc
covers per step against shapely, a mover crossing a corridor (waits and contacts against an
independent replay of the rule), the field never raised by a mover, both engines bit for bit,
and what a grid run with movers refuses."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest
import shapely

from apf_robot.cli import main
from apf_robot.errors import InputError, WorldError
from apf_robot.grid.movers import (
    cells_covered,
    mover_arrays,
    position_at,
    step_seconds,
)
from apf_robot.maze.movers import Mover
from apf_robot.maze.world import load_world, parse_world
from apf_robot.runs import run_grid

CS = 0.5  # metres per cell, [continuous] cell_size's default
CORRIDOR = 'map = """\n#########\n#S.....G#\n#########\n"""\n'  # row 1, columns 1 to 7
needs_numba = pytest.mark.skipif(
    importlib.util.find_spec("numba") is None, reason="numba is not installed"
)


ACROSS = "[[2.25, 0.0], [2.25, 1.5]]"  # up across the corridor's column 4, and back


def mover_text(radius: float, speed: float, path: str) -> str:
    return f"[[movers]]\nradius_m = {radius}\nspeed_mps = {speed}\npath = {path}\n"


def shapely_covers(m: Mover, t: float, row: int, col: int) -> float:
    """The distance from the disc's centre at ``t`` to the cell's square, minus the radius
    (below 0: the disc covers the cell), by shapely."""
    x, y = m.position(t)
    square = shapely.box(col * CS, row * CS, (col + 1) * CS, (row + 1) * CS)
    return square.distance(shapely.Point(x, y)) - m.radius_m


def test_the_cells_covered_at_a_step_are_the_squares_shapely_finds_within_the_radius():
    rng = np.random.default_rng(7)
    rows, cols = 6, 8
    for trial in range(20):
        movers = []
        for i in range(int(rng.integers(1, 4))):
            pts = [
                (float(rng.uniform(0, cols * CS)), float(rng.uniform(0, rows * CS)))
                for _ in range(int(rng.integers(2, 5)))
            ]
            movers.append(Mover(i + 1, float(rng.uniform(0.05, 0.7)), 0.3, tuple(pts)))
        dt = float(rng.uniform(0.5, 3.0))
        for k in (0, 1, 5, 17, 60):
            got = cells_covered(movers, k, dt, CS, (rows, cols))
            want, edge = set(), set()
            for r in range(rows):
                for c in range(cols):
                    d = min(shapely_covers(m, k * dt, r, c) for m in movers)
                    if abs(d) < 1e-9:  # on the edge: rounding may go either way
                        edge.add((r, c))
                    elif d < 0:
                        want.add((r, c))
            assert got - edge == want, (trial, k)
            assert got  # a disc's centre lies on the map: it covers its own cell


def test_a_disc_that_only_touches_a_cells_edge_does_not_cover_it():
    # centre (1.25, 0.75) m, radius 0.25 m: its edge touches x = 1.0 and 1.5 and y = 0.5 and
    # 1.0 exactly (all binary fractions), the four sides of cell [1, 2]; that cell alone
    m = Mover(1, 0.25, 0.1, ((1.25, 0.75), (1.25, 2.0)))
    assert cells_covered([m], 0, 1.0, CS, (4, 5)) == {(1, 2)}


def test_the_kernels_position_is_the_movers_own():
    m = Mover(1, 0.1, 0.37, ((0.2, 0.3), (2.9, 0.3), (2.9, 1.7), (0.4, 2.2)))
    a = mover_arrays([m])
    for t in np.linspace(0.0, 60.0, 301):
        got = position_at(a.px, a.py, a.seg, 0, 4, a.total[0], a.speed[0], float(t))
        assert tuple(map(float, got)) == m.position(float(t))  # bit for bit


def replay(m: Mover, dt: float, start: int, goal: int, row: int = 1) -> tuple[int, int, int]:
    """The rule of apf_robot/grid/movers.py written out for an agent walking east along
    corridor ``row`` (the only way to the goal, so its choice is always the next cell east),
    the cover by shapely: ``(steps, waits, contacts)`` of one trial."""

    def cov(c: int, k: int) -> bool:
        return shapely_covers(m, k * dt, row, c) < 0

    col, k, waits, contacts = start, 0, 0, int(cov(start, 0))
    while col != goal:
        was = cov(col, k)
        if cov(col + 1, k):
            waits += 1
        else:
            col += 1
        k += 1
        if not was and cov(col, k):
            contacts += 1
    return k, waits, contacts


@pytest.mark.parametrize(
    ("speed", "waits", "contacts", "path"),
    # by hand, for the waits: dt = 0.5 / 0.22 s; at 0.1 m/s the disc (0.2 m, from y 0 up
    # column 4) covers row 1 (y 0.5 to 1.0) while its centre is in (0.3, 1.2) m, 3 to 12 s:
    # steps 2 to 5, and the agent reaches column 3 at step 2: 4 waits. At 0.05 m/s, from 6
    # s (step 3), onto the agent that entered column 4 at step 3: a contact. At 0.22 m/s
    # (max_speed: a cell per step, the fastest a grid run takes) the replay alone counts; so
    # it does for a disc going up and down the corridor from the start cell (covered at
    # time 0: a contact)
    [
        (0.1, 4, 0, ACROSS),
        (0.05, 0, 1, ACROSS),
        (0.22, None, None, ACROSS),
        (0.1, None, None, "[[1.0, 0.75], [2.6, 0.75]]"),
    ],
)
def test_a_mover_crossing_a_corridor_makes_the_agent_wait_and_it_still_reaches_the_goal(
    speed, waits, contacts, path
):
    text = CORRIDOR + mover_text(0.2, speed, path)
    world = parse_world(text)
    m = world.movers[0]
    dt = step_seconds(world)
    assert dt == 0.5 / 0.22
    steps, w, c = replay(m, dt, 1, 7)
    if waits is not None:
        assert (w, c) == (waits, contacts)  # the replay agrees with the hand count
    waits, contacts = w, c
    run = run_grid(world, trials=3, seed=0, engine="python")
    doc = run.to_dict()
    for t in doc["trials"]:  # the movers restart every trial: three alike
        assert t["outcome"] == "reached"
        assert (t["steps"], t["mover_waits"], t["mover_contacts"]) == (steps, waits, contacts)
        assert t["raised"] == 0
    assert doc["parameters"]["mover_step_s"] == dt
    assert steps == 6 + waits  # the BFS optimum, 6, plus the waits
    # the field learned nothing from the waits: a covered cell blocking the only way downhill
    # made no local minimum (a blocked-move rule would raise column 3 each wait)
    start = run_grid(parse_world(CORRIDOR), trials=1, seed=0).fields  # no minimum: untouched
    assert np.array_equal(run.fields, start)


def test_a_mover_that_never_covers_a_chosen_cell_changes_nothing():
    """The same draws and decisions as without movers: a disc going back and forth over the
    outer wall of key_door (row 0) covers no cell the agent can enter."""
    base = load_world("key_door")
    width = base.shape[1] * CS
    world = dataclasses.replace(
        base, movers=(Mover(1, 0.2, 0.2, ((0.2, 0.2), (width - 0.2, 0.2))),)
    )
    a = run_grid(world, trials=4, simulations=2, seed=3, engine="python")
    b = run_grid(base, trials=4, simulations=2, seed=3, engine="python")
    assert np.array_equal(a.result.steps, b.result.steps)
    assert np.array_equal(a.fields, b.fields)
    assert not a.result.mover_waits.any() and not a.result.mover_contacts.any()
    assert "mover_waits" not in b.to_dict()["simulations"][0]["trials"][0]


CROSSINGS = (  # scripts/movers_table.py's first two: across key_door's left and door corridors
    ((0.6, 6.25), (1.4, 6.25)),
    ((8.1, 6.25), (8.9, 6.25)),
)


@needs_numba
def test_both_engines_make_the_same_decisions_among_movers_bit_for_bit():
    world = dataclasses.replace(
        load_world("key_door"),
        movers=tuple(Mover(i + 1, 0.3, 0.2, p) for i, p in enumerate(CROSSINGS)),
    )
    kw = dict(trials=3, simulations=2, seed=1, max_steps=400, record_paths=True)
    p = run_grid(world, engine="python", **kw)
    n = run_grid(world, engine="numba", **kw)
    assert p.result.engine == "python" and n.result.engine == "numba"
    for a, b in ((p.result, n.result),):
        for name in ("steps", "reached", "collisions", "raised", "mover_waits", "mover_contacts"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert np.array_equal(p.fields, n.fields)
        for pa, pb in zip(a.recorded_paths(), b.recorded_paths(), strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(pa, pb, strict=True))
    assert p.result.mover_waits.sum() > 0  # the movers did stand in the way


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        ('[knowledge]\nmap = "unknown"\n', "takes a known map"),
        ("[robot]\nmax_speed = 0\n", "max_speed is 0"),
        ("[[events]]\nat_trial = 2\nblock = [[1, 4]]\n", r"does not apply \[\[events\]\] too"),
        # a tiny max_speed makes a step long: the 0.1 m/s disc moves 1 m (2 cells) a step
        ("[robot]\nmax_speed = 0.05\n", "mover 1 moves 1 m per grid step"),
    ],
)
def test_what_a_grid_run_with_movers_does_not_model_is_refused_in_one_line(extra, match):
    world = parse_world(CORRIDOR + extra + mover_text(0.2, 0.1, "[[2.25, 0.0], [2.25, 1.5]]"))
    with pytest.raises(WorldError, match=match) as e:
        run_grid(world, trials=1)
    assert "\n" not in str(e.value)


def test_a_mover_faster_than_a_cell_per_step_is_refused_not_undercounted(tmp_path, capsys):
    """Seen once a step, a 1 m/s disc going up and down the corridor's whole length jumps
    over the agent: in 9 steps of 2.27 s it crosses the 3.9 m corridor 5 times, and the
    agent, which is always in it, must be met each time (counted here from the path's
    length); the sampled rule found 1 contact. Such a mover is refused, in one line, exit 2,
    before any output; one at max_speed (a cell per step) runs."""
    along = "[[4.2, 0.75], [0.3, 0.75]]"
    fast = parse_world(CORRIDOR + mover_text(0.2, 1.0, along))
    dt = 0.5 / 0.22
    assert math.floor(9 * dt * 1.0 / 3.9) == 5  # the crossings in 9 steps
    with pytest.raises(WorldError, match=r"mover 1 moves 2.27 m per grid step .* at most"):
        run_grid(fast, trials=1)
    world = tmp_path / "fast.toml"
    world.write_text(CORRIDOR + mover_text(0.2, 1.0, along))
    out = tmp_path / "r.json"
    assert main(["run", str(world), "--trials", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "more than a cell (0.5 m)" in err and "\n" not in err
    assert not out.exists()
    doc = run_grid(parse_world(CORRIDOR + mover_text(0.2, 0.22, along)), trials=1).to_dict()
    assert doc["trials"][0]["outcome"] == "reached"


def test_the_cli_runs_a_grid_world_with_movers_and_refuses_a_bad_one(tmp_path, capsys):
    good = tmp_path / "w.toml"
    good.write_text(CORRIDOR + mover_text(0.2, 0.1, "[[2.25, 0.0], [2.25, 1.5]]"))
    out = tmp_path / "r.json"
    assert main(["run", str(good), "--trials", "1", "--out", str(out), "--quiet"]) == 0
    trial = json.loads(out.read_text())["trials"][0]
    assert (trial["mover_waits"], trial["outcome"]) == (4, "reached")
    bad = tmp_path / "b.toml"
    bad.write_text(CORRIDOR + mover_text(0.2, -0.1, "[[2.25, 0.0], [2.25, 1.5]]"))
    assert main(["run", str(bad), "--trials", "1"]) == 2
    assert "speed_mps must be above 0" in capsys.readouterr().err
    rec = ["--record", str(tmp_path / "x.rrd"), "--out", str(tmp_path / "x.json")]
    assert main(["run", str(good), "--trials", "1", *rec]) == 2  # recordings: not yet
    assert "--record does not take a grid run with [[movers]]" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.toml", "r.json", "w.toml"]


def test_the_python_api_refuses_an_observer_with_movers():
    class Observer:  # told nothing: the run is refused first
        def decision(self, *args):
            raise AssertionError("told of a decision")

        def trial_end(self, *args):
            raise AssertionError("told of a trial")

    world = parse_world(CORRIDOR + mover_text(0.2, 0.1, "[[2.25, 0.0], [2.25, 1.5]]"))
    with pytest.raises(InputError, match="not recorded yet"):
        run_grid(world, trials=1, observer=Observer())
    assert math.isfinite(step_seconds(world))


@pytest.mark.parametrize(
    "paths",
    [  # (speed, path) of two discs of 0.2 m along the corridor, found where counting per
        # mover gives more contacts than counting the movers together
        ((0.028, "[[2.78, 0.75], [1.35, 0.75]]"), (0.203, "[[0.36, 0.75], [3.47, 0.75]]")),
        ((0.026, "[[1.47, 0.75], [1.95, 0.75]]"), (0.149, "[[0.78, 0.75], [2.92, 0.75]]")),
    ],
)
def test_several_movers_count_one_contact_when_the_agents_cell_becomes_covered(paths):
    """The contact rule with two movers, replayed along the agent's recorded cells with
    shapely's cover: a contact is the agent's cell covered by any disc after a step whose
    cell before was covered by none; counted per disc it would be more."""
    text = CORRIDOR + "".join(mover_text(0.2, s, p) for s, p in paths)
    world = parse_world(text)
    run = run_grid(world, trials=1, seed=0, engine="python", record_paths=True, max_steps=200)
    trial = run.to_dict()["trials"][0]
    cols = [int(s) % 9 for s in run.result.recorded_paths()[0][0]]  # row 1 of 9 columns
    assert cols[0] == 1 and len(cols) == trial["steps"] + 1  # the start, then each step
    dt = step_seconds(world)

    def cov(m, col, k):
        return shapely_covers(m, k * dt, 1, col) < 0

    ms = world.movers
    together = int(any(cov(m, cols[0], 0) for m in ms))
    each = sum(cov(m, cols[0], 0) for m in ms)
    for k in range(1, len(cols)):
        before = any(cov(m, cols[k - 1], k - 1) for m in ms)
        together += not before and any(cov(m, cols[k], k) for m in ms)
        each += sum(not cov(m, cols[k - 1], k - 1) and cov(m, cols[k], k) for m in ms)
    assert trial["mover_contacts"] == together
    assert each > together  # the case tells the two rules apart
