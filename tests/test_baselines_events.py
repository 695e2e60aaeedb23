"""``baselines`` on a world with ``[[events]]`` (issue 26 item 4): every learner runs across
the events, keeping its memory, and the rows report each phase against its own optimum, the
optima from a breadth-first search written in the test (tests/helpers.py's ``bfs``)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from apf_robot.cli import main
from apf_robot.errors import WorldError
from apf_robot.grid import belief as B
from apf_robot.grid.baselines import (
    run_dstar_lite,
    run_lrta_star,
    run_plain_apf,
    run_q_learning,
    run_random_walk,
)
from apf_robot.grid.changing import run_changing_dstar
from apf_robot.grid.compare_learners import METHODS, learner_row, run_baselines
from apf_robot.maze.world import parse_world
from apf_robot.runs import prepare, run_grid
from tests.helpers import bfs, world_from

# two_routes (worlds/changing/) with its short route blocked before trial 6
ROUTES = """
#########
#.......#
#.#####.#
#S#####G#
#.#####.#
#.#####.#
#.......#
#########
"""
BLOCK = "[[events]]\nat_trial = 6\nblock = [[1, 4]]\n"
KW = dict(simulations=2, trials=14, seed=1, max_steps=400, fill_speed=2.0, optimal=None)


def _after(cells: np.ndarray, block: list[tuple[int, int]]) -> np.ndarray:
    out = cells.copy()
    for rc in block:
        out[rc] = "#"
    return out


def _runs(world, **extra):
    model, field, _ = prepare(world)
    return {r.method: r for r in run_baselines(model, field, world=world, **KW, **extra)}


@pytest.mark.parametrize("mp", ["known", "unknown"])
def test_every_learner_runs_across_the_block_and_reports_each_phase(mp):
    world = world_from(ROUTES, BLOCK + f'[knowledge]\nmap = "{mp}"\n')
    before, after = bfs(world.cells), bfs(_after(world.cells, [(1, 4)]))
    assert (before, after) == (10, 12)
    runs = _runs(world)
    want = [m for m in METHODS if not (mp == "unknown" and m == "plain_apf")]
    assert list(runs) == want
    # the optimum row: each trial the breadth-first optimum of its own version of the world
    assert runs["optimal"].steps.tolist() == [[before] * 5 + [after] * 9] * 2
    for name in ("waterflow", "lrta_star_manhattan", "lrta_star_zero", "dstar_lite"):
        r = runs[name]
        assert r.reached.all(), name
        assert (r.steps[:, 5:] >= after).all(), name  # never shorter than the new optimum
        if name != "lrta_star_zero":  # which learns slowest: 20 steps in a last trial
            assert (r.steps[:, -1] == after).all(), name  # on the new optimum by then
    # D* Lite plans a shortest path of what it believes: with the map known it is told of
    # the block and takes the new optimum at once
    if mp == "known":
        assert (runs["dstar_lite"].steps[:, 5:] == after).all()
    # the rows: settled against the last version's optimum, and phase by phase
    row = learner_row(runs["dstar_lite"], after)
    assert [(p["first_trial"], p["trials"], p["optimal_steps"]) for p in row["phases"]] == [
        (1, 5, before),
        (6, 9, after),
    ]
    # each phase's first trial is trial 1 and trial 6 (the event's), read from the runs here
    firsts = {
        name: [p["first_trial_steps"] for p in learner_row(r, after)["phases"]]
        for name, r in runs.items()
    }
    assert firsts == {
        name: [float(np.median(r.steps[:, 0])), float(np.median(r.steps[:, 5]))]
        for name, r in runs.items()
    }
    assert firsts["optimal"] == [before, after]
    assert firsts["waterflow"][1] > after  # it meets the block unannounced: not a last trial
    opt = learner_row(runs["optimal"], after)
    assert opt["settled_trial"] == 6 and [p["settled_trial"] for p in opt["phases"]] == [1, 6]
    # the method's row is run's grid run across the events, bit for bit
    grid = run_grid(world, trials=14, simulations=2, seed=1, max_steps=400)
    assert np.array_equal(runs["waterflow"].steps, grid.steps)


@pytest.mark.parametrize("mp", ["known", "unknown"])
def test_an_event_that_changes_nothing_gives_every_learner_its_run_without_it(mp):
    """Each learner's stream goes on across the phase boundary (one number per decision,
    and one per plain descent stop): blocking a border wall before trial 4 changes nothing,
    so every row is that learner's own run on the static world."""
    text = open("worlds/u_trap.toml").read() + f'\n[knowledge]\nmap = "{mp}"\n'
    plain = parse_world(text)
    world = parse_world(text + "[[events]]\nat_trial = 4\nblock = [[0, 3]]\n")
    kw = dict(simulations=2, trials=8, max_steps=2000, seed=1)
    model, field, _ = prepare(world)
    got = {
        r.method: r
        for r in run_baselines(model, field, world=world, fill_speed=2.0, optimal=None, **kw)
    }
    unknown = B.unknown_run(plain, model) if mp == "unknown" else None
    believed = B.believed_model(plain, unknown.known) if unknown is not None else None
    pm, pfield, _ = prepare(plain)
    alone = {
        "waterflow": run_grid(plain, **kw).result,
        "q_learning": run_q_learning(pm, **kw),
        "lrta_star_manhattan": run_lrta_star(
            pm, heuristic="manhattan", heuristic_model=believed, **kw
        ),
        "lrta_star_zero": run_lrta_star(pm, heuristic="zero", **kw),
        "dstar_lite": run_dstar_lite(pm, unknown=unknown, **kw),
        "random_walk": run_random_walk(pm, **kw),
    }
    if mp == "known":
        alone["plain_apf"] = run_plain_apf(pm, pfield, **kw)
        assert alone["plain_apf"].stopped.any()  # the u-trap stops it: stops use numbers
    for name, want in alone.items():
        assert np.array_equal(got[name].steps, want.steps), name
        assert np.array_equal(got[name].reached, want.reached), name
        assert len(got[name].phases) == 2, name
    if mp == "unknown":  # the map-unknown D* Lite is the one across events
        res, _ = run_changing_dstar(world, **kw)
        assert np.array_equal(got["dstar_lite"].steps, res.steps)


def test_the_command_on_a_door_that_shuts_and_opens(tmp_path, capsys):
    """door_shut_open (worlds/changing/) with its events moved to trials 4 and 7: the goal
    is cut off in trials 4-6, the rows say so per phase, the optimum is the last version's."""
    pic = "#########\n#S....#.#\n#.....D.#\n#K....#G#\n#########"
    events = '[[events]]\nat_trial = 4\ndoor = "shut"\n\n[[events]]\nat_trial = 7\ndoor = "open"\n'
    path = tmp_path / "door.toml"
    path.write_text(f'map = """\n{pic}\n"""\n{events}')
    world = world_from(pic)
    opt = bfs(world.cells)
    shut = world.cells.copy()
    shut[shut == "D"] = "#"
    with pytest.raises(AssertionError, match="no path"):
        bfs(shut)  # the independent search: no route while the door is shut
    out = tmp_path / "b.json"
    argv = ["baselines", str(path), "--simulations", "2", "--trials", "9", "--max-steps", "60"]
    assert main([*argv, "--out", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["optimal_steps"] == opt
    assert [(e["applied_before_trial"], e["goal_reachable_after"]) for e in doc["events"]] == [
        (4, False),
        (7, True),
    ]
    assert f"optimal path {opt} steps (after the last event)" in text
    assert "event 1         door shut, before trial 4; the goal cannot be reached then" in text
    assert "goal unreachable in 3 trial(s)" in text
    assert f"| Trials 1-3 (optimal {opt}) | Trials 4-6 (goal cut off) |" in text
    for m in doc["methods"]:
        cut = m["phases"][1]
        assert cut["optimal_steps"] is None and cut["outcomes"]["reached"] == 0, m["method"]
        assert cut["outcomes"]["step_limit"] + cut["outcomes"]["local_minimum"] == 6
    # D* Lite, the map known, is told of each change: the optimum before the door shuts,
    # and from the trial it opens again
    dstar = next(m for m in doc["methods"] if m["method"] == "dstar_lite")
    assert [p["settled_trial"] for p in dstar["phases"]] == [1, None, 7]
    assert dstar["phases"][2]["first_trial_steps"] == opt


def test_baselines_still_refuses_teams_and_movers_a_grid_run_does_not_take_in_one_line(capsys):
    pic = "#######\n#S...G#\n#.....#\n#######"
    # movers it runs (tests/test_baselines_movers.py), but not on an unknown map, as a grid
    # run does not
    movers = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[0.75, 0.75], [2.5, 0.75]]\n"
    unknown = '[knowledge]\nmap = "unknown"\n' + movers
    robots = "[[robots]]\nstart = [2, 1]\ngoal = [2, 5]\n"
    for extra, words in ((unknown, "[[movers]] takes a known map"), (robots, "runs one robot")):
        world = world_from(pic, extra)
        model, field, _ = prepare(world)
        with pytest.raises(WorldError, match=words.replace("[", r"\[").replace("]", r"\]")) as e:
            run_baselines(model, field, world=world, **KW)
        assert "\n" not in str(e.value)


@pytest.mark.parametrize("stops", [False, True])
def test_a_phase_hands_the_next_the_numbers_it_did_not_use(stops):
    """A decision takes one number, and so does plain descent's stop at a local minimum
    (a decision that is no step): phase 2 starts at number ``steps + stops`` of the
    simulation's stream, read here from numpy's generator directly."""
    from apf_robot.grid.changing import phases
    from apf_robot.grid.changing_learners import across_phases
    from apf_robot.grid.runner import BatchResult
    from apf_robot.method import seeding

    world = world_from(ROUTES, "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n")
    plan = phases(world, 2)
    firsts = []

    def run_phase(ph, rngs):
        firsts.append(rngs[0].random(10)[0])  # the kernel draws a block of 10
        one = np.ones((1, ph.trials), dtype=np.int64)
        return BatchResult(3 * one, one > 0, 0 * one, 0 * one, None, None, 3, one > 0)

    across_phases(plan, 1, 5, seeding.PLANNER, run_phase, stops=stops)
    want = seeding.streams(5, 1, seeding.PLANNER)[0].random(20)
    assert firsts == [want[0], want[3 + stops]]


def test_an_at_time_s_event_is_listed_not_applied_and_every_row_is_the_static_worlds():
    """A grid trial has no time: as run --mode grid, baselines lists an at_time_s event as
    not applied, and every learner runs the world as drawn."""
    text = open("worlds/u_trap.toml").read()
    plain, timed = (
        parse_world(text),
        parse_world(text + "[[events]]\nat_time_s = 2.0\nblock = [[0, 3]]\n"),
    )
    kw = dict(simulations=2, trials=4, seed=3, max_steps=2000, fill_speed=2.0)
    model, field, optimal = prepare(plain)
    want = run_baselines(model, field, optimal=optimal, **kw)
    got = run_baselines(*prepare(timed)[:2], world=timed, optimal=None, **kw)
    assert [r.method for r in got] == [r.method for r in want]
    for a, b in zip(got, want, strict=True):
        assert np.array_equal(a.steps, b.steps) and np.array_equal(a.reached, b.reached), a.method
    from apf_robot.grid.changing import events_summary

    assert events_summary(list(got[0].phases))[0]["applied_before_trial"] is None
