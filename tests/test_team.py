"""Several robots in one world (issue 26, docs/teams.md): the ``[[robots]]`` entries, the
grid's lockstep team runner, and a world without entries unchanged.

Every position check here is made on the recorded positions alone (no two robots in one
cell, no swap, one cell per step, never on a wall), not on the runner's own counters."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from apf_robot.errors import WorldError
from apf_robot.grid.runner import run_waterflow
from apf_robot.grid.team import run_team_grid
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import bundled_worlds, load_world, parse_world
from apf_robot.method.field import potential
from apf_robot.runs import run_grid

ROOM = '''
map = """
##########
#S.......#
#........#
#........#
#........#
#........#
#........#
#.......G#
##########
"""
[[robots]]
start = [1, 8]
goal = [7, 1]
[[robots]]
start = [7, 1]
goal = [1, 8]
[[robots]]
start = [7, 8]
goal = [1, 1]
'''


def corridor(bay: int) -> str:
    """A one-cell corridor (row 2, columns 1-11) with one passing bay above column ``bay``;
    robot 1 goes left to right, robot 2 right to left."""
    top = ["#"] * 13
    top[bay] = "."
    return f'''
map = """
#############
{"".join(top)}
#S.........G#
#############
"""
[[robots]]
start = [2, 11]
goal = [2, 1]
'''


def check_positions(world, run) -> None:
    """The reservation's promises, read off the positions alone."""
    walls = world.walls
    for pos in run.positions:
        for k in range(pos.shape[0]):
            on = pos[k, :, 2] == 1
            cells = [tuple(c) for c in pos[k, on, :2]]
            assert len(cells) == len(set(cells)), f"two robots in one cell at step {k}"
            assert not walls[pos[k, :, 0], pos[k, :, 1]].any()
            if k == 0:
                continue
            prev = pos[k - 1]
            assert (np.abs(pos[k, :, :2] - prev[:, :2]).sum(axis=1) <= 1).all()
            n = pos.shape[1]
            for i in range(n):
                for j in range(i + 1, n):
                    if prev[i, 2] and prev[j, 2] and (prev[i, :2] != prev[j, :2]).any():
                        swapped = (pos[k, i, :2] == prev[j, :2]).all() and (
                            pos[k, j, :2] == prev[i, :2]
                        ).all()
                        assert not swapped, f"robots {i} and {j} swapped at step {k}"


# ------------------------------------------------------------------------ [[robots]] entries


def test_robots_entries_are_read_with_the_map_robot_first():
    w = parse_world(ROOM)
    assert [r.start for r in w.robots] == [(1, 8), (7, 1), (7, 8)]
    assert [r.name for r in w.robots] == ["robot 2", "robot 3", "robot 4"]
    assert (w.start, w.goal) == ((1, 1), (7, 8))


def _with(entry: str) -> str:
    return ROOM.split("[[robots]]")[0] + entry


@pytest.mark.parametrize(
    "entry, words",
    [
        ("[[robots]]\nstart = [1, 12]\ngoal = [2, 2]", "lies outside the 9x10 map"),
        ("[[robots]]\nstart = [0, 3]\ngoal = [2, 2]", "is on a wall"),
        ("[[robots]]\nstart = [1, 1]\ngoal = [2, 2]", "is robot 1's start too"),
        ("[[robots]]\nstart = [2, 2]", "missing 'goal'"),
        ("[[robots]]\nstart = [2, 2]\ngoal = [2, 2]", r"start and goal are one cell, \[2, 2\]"),
        ("[[robots]]\nstart = [2, 2]\ngoal = [3, 3]\nspeed = 1", "unknown key 'speed'"),
        ("[[robots]]\nstart = [2.5, 2]\ngoal = [3, 3]", "whole numbers"),
        ("[robots]\nstart = [2, 2]", "array of tables"),
        ("[team]\nmemory = 'both'", r'\[team\] memory must be one of "private", "shared"'),
        ("[team]\norca = 'yes'", r'\[team\] orca must be one of "off", "on"'),
        ("[team]\nmemory = 'private'", r"\[team\] sets how a team runs, but .* no \[\[robots\]\]"),
    ],
)
def test_a_bad_robot_entry_is_refused_in_one_line(entry, words):
    with pytest.raises(WorldError, match=words) as err:
        parse_world(_with(entry))
    assert "\n" not in str(err.value)


def test_more_than_sixteen_robots_are_refused():
    free = [(r, c) for r in range(2, 8) for c in range(1, 9) if (r, c) != (7, 8)]
    entries = [f"[[robots]]\nstart = [{r}, {c}]\ngoal = [1, 5]\n" for r, c in free[:16]]
    with pytest.raises(WorldError, match="17 robots .* at most 16: remove 1"):
        parse_world(_with("".join(entries)))
    assert len(parse_world(_with("".join(entries[:15]))).robots) == 15


def test_a_goal_cut_off_from_its_start_is_refused():
    text = 'map = """\n#####\n#S#G#\n#.#.#\n#####\n"""\n'
    with pytest.raises(WorldError, match="cannot be reached"):
        parse_world(text + "[[robots]]\nstart = [2, 3]\ngoal = [1, 1]")


def test_an_occupancy_map_takes_robots_in_metres():
    office = load_world("worlds/maps/office.toml")
    text = open("worlds/maps/office.toml").read()
    # the map's own start point, given again in metres, lands in the map robot's cell
    with pytest.raises(WorldError, match="robot 1's start too"):
        parse_world(text + "\n[[robots]]\nstart = [1.0, 1.0]\ngoal = [2.0, 7.0]\n",
                    source="worlds/maps/office.toml", folder="worlds/maps")  # fmt: skip
    assert office.robots == ()


def test_the_cli_refuses_a_bad_entry_with_exit_2(tmp_path, capsys):
    from apf_robot.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(_with("[[robots]]\nstart = [0, 3]\ngoal = [2, 2]"))
    assert main(["run", str(bad), "--trials", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert "entry 1: start [0, 3] is on a wall" in err and "\n" not in err


# -------------------------------------------------------------------- without [[robots]]


# sha256 (first 16 hex digits) of run_grid(name, trials=4, simulations=2, seed=3,
# max_steps=2000)'s optimal_steps and simulations records, computed at main 38cab87, the
# tree before teams: a world without [[robots]] must give the same records, bit for bit
BEFORE_TEAMS = {
    "big_maze": "45bf0592dbf7d0c1",
    "key_door": "d51f149bd506135c",
    "open_room": "9f94e7cbe84eb211",
    "serpentine": "f82680646212a39b",
    "u_trap": "f8b0086750faea35",
}


def test_a_world_without_robots_gives_the_records_of_the_tree_before_teams():
    # every bundled world but those with [[movers]] (worlds/door_movers.toml, issue 26)
    static = [n for n, p in bundled_worlds().items() if not load_world(p).movers]
    assert sorted(static) == sorted(BEFORE_TEAMS)
    for name, digest in BEFORE_TEAMS.items():
        doc = run_grid(name, trials=4, simulations=2, seed=3, max_steps=2000).to_dict()
        assert "robots" not in doc and "team" not in doc
        body = json.dumps([doc["optimal_steps"], doc["simulations"]], sort_keys=True)
        assert hashlib.sha256(body.encode()).hexdigest()[:16] == digest, name


def test_a_team_of_one_makes_the_lone_robots_decisions():
    world = load_world("key_door")
    model = maze_model(world)
    lone = run_waterflow(model, potential(model), simulations=1, trials=6, max_steps=3000,
                         seed=5)  # fmt: skip
    team = run_team_grid(world, trials=6, max_steps=3000, seed=5)
    np.testing.assert_array_equal(team.steps[0], lone.steps[0])
    np.testing.assert_array_equal(team.reached[0], lone.reached[0])
    np.testing.assert_array_equal(team.raised[0], lone.raised[0])
    assert team.steps[0, 0] > 83  # trial 1 fills minima (the check is not vacuous)
    pots = team.potentials(0)
    np.testing.assert_array_equal(pots.mantissa, lone.potentials.mantissa[0])
    np.testing.assert_array_equal(pots.exponent, lone.potentials.exponent[0])


# --------------------------------------------------------------------------- the done-whens


def test_four_robots_swap_the_corners_of_an_open_room():
    world = parse_world(ROOM)
    for seed in range(3):
        run = run_team_grid(world, trials=4, max_steps=200, seed=seed, record=True)
        assert run.reached.all()
        assert (run.robot_contacts == 0).all()
        check_positions(world, run)
        # no robot beats its breadth-first optimum: 13 steps corner to opposite corner
        assert (run.steps >= 13).all() and (run.makespan >= 13).all()


def test_four_robots_on_key_door_reach_their_goals_under_the_team_key():
    world = load_world("worlds/teams/key_door_team.toml")  # key_door, 3 more robots
    assert len(world.robots) == 3 and world.key is not None
    run = run_team_grid(world, trials=5, max_steps=5000, seed=0, record=True)
    assert run.reached.all()
    assert (run.unresolved == 0).all()
    check_positions(world, run)
    # the key is the team's: some robot passes a door cell without ever having stood on the
    # key (alone, a robot's door opens only with its own key: maze_model)
    doors, kr, kc = world.door_mask, *world.key
    keyless_passes = 0
    for pos in run.positions:
        for i in range(pos.shape[1]):
            r, c = pos[:, i, 0], pos[:, i, 1]
            keyless_passes += bool(doors[r, c].any() and not ((r == kr) & (c == kc)).any())
    assert keyless_passes > 0


@pytest.mark.parametrize("bay", [2, 3, 6, 9, 10])
def test_the_corridor_swap_never_deadlocks(bay):
    world = parse_world(corridor(bay))
    for seed in range(20 if bay == 6 else 2):
        run = run_team_grid(world, trials=2, max_steps=200, seed=seed, record=True)
        assert run.reached.all(), (bay, seed)
        assert (run.deadlocks >= 1).all()  # they meet in the corridor: a deadlock, resolved
        assert (run.unresolved == 0).all()
        check_positions(world, run)


def test_shared_memory_fills_a_trap_once_for_robots_of_one_goal():
    base = open(load_world("u_trap").source).read()
    entries = "".join(f"[[robots]]\nstart = [{r}, 1]\ngoal = [7, 20]\n" for r in (6, 8))
    raised, first = {}, {}
    for memory in ("private", "shared"):
        world = parse_world(base + entries + f'[team]\nmemory = "{memory}"\n')
        run = run_team_grid(world, trials=2, max_steps=3000, seed=0)
        assert run.reached.all()
        raised[memory], first[memory] = int(run.raised[:, 0].sum()), int(run.makespan[0])
        assert len(run.fields) == (1 if memory == "shared" else 3)
    assert raised["shared"] < raised["private"]
    assert first["shared"] < first["private"]


def test_the_run_document_gains_robots_and_team(tmp_path):
    doc = run_grid(parse_world(corridor(6)), trials=2, seed=0, max_steps=200).to_dict()
    assert [r["name"] for r in doc["robots"]] == ["robot 1", "robot 2"]
    assert doc["robots"][0]["trials"][0]["steps"] == doc["trials"][0]["steps"]
    assert [t["all_reached"] for t in doc["team"]] == [True, True]
    assert {"makespan", "robot_contacts"} <= set(doc["team"][0])


def test_the_run_summary_says_whose_lines_and_the_teams(capsys):
    """The summary's first lines are the map's robot's, so its header says so; two lines
    say the team's: all four robots reach their 13-step corners, so no makespan is below 13
    (a breadth-first count on the open room), and the room has no contact."""
    from apf_robot.cli import main

    room = Path(__file__).resolve().parent.parent / "worlds" / "teams" / "room_corners.toml"
    assert main(["run", str(room), "--trials", "3"]) == 0
    text = capsys.readouterr().out
    assert "(grid, seed 0, robot 1 of 4): 3 trials" in text
    line = next(x for x in text.splitlines() if x.startswith("  team    "))
    assert "4 robots; all reached their goals in 3 of 3 trials" in line
    first = int(line.split("makespan trial 1 ")[1].split()[0])
    assert first >= 13
    assert "  team contacts   0 robot-robot;" in text
    assert main(["run", "u_trap", "--trials", "2"]) == 0  # one robot: no team lines
    assert "team" not in capsys.readouterr().out


def test_the_lower_priority_robot_yields_and_holds_until_the_other_has_passed():
    """docs/teams.md's yielding rule, read off the positions: in a one-cell corridor with a
    bay on each side of the meeting place, robot 2 (the lower priority) can reach a bay, so
    it is robot 2 that steps aside and never robot 1; it holds there until its path and
    robot 1's share no cell, i.e. until robot 1 is beyond the bay's column (or gone)."""
    top = ["#"] * 13
    top[4] = top[8] = "."
    world = parse_world(corridor(6).replace("#" * 6 + "." + "#" * 6, "".join(top)))
    assert world.cells[1, 4] == world.cells[1, 8] == "."
    for seed in range(10):
        run = run_team_grid(world, trials=2, max_steps=200, seed=seed, record=True)
        assert run.reached.all() and (run.unresolved == 0).all() and (run.deadlocks >= 1).all()
        check_positions(world, run)
        for pos in run.positions:
            assert not (pos[:, 0, 0] == 1).any(), "robot 1 stepped aside"
            in_bay = pos[:, 1, 0] == 1
            assert in_bay.any(), "nobody stepped aside"
            for k in np.flatnonzero(in_bay[:-1] & ~in_bay[1:]):  # robot 2 leaves the bay
                bay_col = pos[k, 1, 1]
                assert not pos[k + 1, 0, 2] or pos[k + 1, 0, 1] > bay_col, (seed, k)
