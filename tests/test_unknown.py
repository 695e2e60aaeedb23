"""Worlds the agent does not know (issue 25, docs/unknown-worlds.md): the water-flow method
with ``map = "unknown"`` on the grid. Optima come from a breadth-first search written here."""

import json
import re

import numpy as np
import pytest

import apf_robot as apf
from apf_robot import engine
from apf_robot.cli import main
from apf_robot.errors import ArgumentError, InputError
from apf_robot.files.fields import load_field, load_known, save_field, world_identity
from apf_robot.grid import belief as B
from apf_robot.maze.generate import maze_world
from apf_robot.maze.model import maze_space
from apf_robot.method.model import shortest_path_length
from apf_robot.method.potentials import Potentials
from apf_robot.runs import run_grid
from tests.helpers import bfs, world_from


def test_key_door_unknown_reaches_every_trial_and_settles_on_83(capsys, tmp_path):
    optimum = bfs(apf.load_world("key_door").cells)
    assert optimum == 83
    out = tmp_path / "r.json"
    argv = ["run", "key_door", "--mode", "grid", "--map", "unknown", "--trials", "300"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    trials = doc["trials"]
    assert len(trials) == 300
    assert all(t["outcome"] == "reached" for t in trials)
    assert doc["converged_trial"] is not None
    assert all(t["steps"] == optimum for t in trials[doc["converged_trial"] - 1 :])
    assert doc["parameters"]["knowledge"] == {"map": "unknown", "sense_radius": 1}
    # trial 1 sensed what it passed; the walls among them are counted
    assert trials[0]["discovered"] > 0 and 0 < trials[0]["obstacles_discovered"]
    assert trials[0]["obstacles_discovered"] <= trials[0]["discovered"]
    assert trials[-1]["discovered"] == 0  # a settled route is known already


@pytest.mark.parametrize("name", ["u_trap", "open_room", "big_maze", "serpentine"])
def test_every_bundled_world_unknown_reaches_and_settles_on_the_optimum(name):
    world = apf.load_world(name)
    run = run_grid(world, trials=300, seed=0, map="unknown")
    assert run.result.reached.all()
    conv = run.converged_trial()
    assert conv is not None and conv < 300
    assert set(run.steps[0, conv - 1 :].tolist()) == {bfs(world.cells)}


def test_the_office_map_unknown_settles_on_its_optimum():
    # an occupancy map: its cuts are judged on the truth (the agent senses its neighbours)
    world = apf.load_world("worlds/maps/office.toml")
    run = run_grid(world, trials=300, seed=0, map="unknown")
    assert run.result.reached.all()
    conv = run.converged_trial()
    optimum = shortest_path_length(apf.maze_model(world))  # of the true model
    assert conv is not None and set(run.steps[0, conv - 1 :].tolist()) == {optimum}


BORDER_ONLY = """
##########
#S.......#
#........#
#.......G#
##########
"""


def test_a_world_whose_only_walls_are_its_border_runs_the_same_known_or_unknown():
    world = world_from(BORDER_ONLY)
    known = run_grid(world, trials=20, simulations=3, seed=4, record_paths=True)
    unknown = run_grid(world, trials=20, simulations=3, seed=4, record_paths=True, map="unknown")
    assert np.array_equal(known.steps, unknown.steps)
    assert known.result.learned().equal(unknown.result.learned())
    for a, b in zip(known.result.recorded_paths(), unknown.result.recorded_paths(), strict=True):
        assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert unknown.result.obstacles_found is not None
    assert unknown.result.obstacles_found.sum() == 0


# the top row to G is walled off just before it: the only route is the serpentine below,
# whose walls are discovered only as the agent walks it
LATE = """
###########
#S......#G#
#######.#.#
#.......#.#
#.#######.#
#.........#
###########
"""


def test_a_route_discovered_late_still_reaches_the_goal_in_trial_1():
    world = world_from(LATE)
    b = B.believe(world)
    # believed free, the goal is 8 steps away; the true route is far longer
    assert shortest_path_length(b.model()) == 8
    optimum = bfs(world.cells)
    assert optimum > 20
    run = run_grid(world, trials=30, seed=0, map="unknown")
    assert run.result.reached[0, 0]
    assert run.steps[0, 0] >= optimum
    assert run.result.obstacles_found[0, 0] > 0
    assert run.result.reached.all()


@pytest.mark.skipif(not engine.numba_usable(), reason="numba is not installed")
@pytest.mark.parametrize("radius", [1, 3])
def test_numba_and_python_make_the_same_decisions_unknown(radius):
    for world in (apf.load_world("key_door"), maze_world(15, 21, seed=2)):
        kw = dict(trials=12, simulations=3, seed=9, map="unknown", sense_radius=radius)
        py = run_grid(world, engine="python", **kw)
        nb = run_grid(world, engine="numba", **kw)
        assert np.array_equal(py.steps, nb.steps)
        assert py.result.learned().equal(nb.result.learned())
        assert np.array_equal(py.result.known, nb.result.known)
        assert np.array_equal(py.result.discovered, nb.result.discovered)
        assert np.array_equal(py.result.obstacles_found, nb.result.obstacles_found)


def test_the_observed_run_senses_as_the_kernel_does():
    class Quiet:
        def decision(self, *a):
            pass

        def trial_end(self, *a):
            pass

    world = apf.load_world("key_door")
    kernel = run_grid(world, trials=4, seed=1, map="unknown", sense_radius=2)
    seen = run_grid(world, trials=4, seed=1, map="unknown", sense_radius=2, observer=Quiet())
    assert np.array_equal(kernel.steps, seen.steps)
    assert kernel.result.learned().equal(seen.result.learned())
    assert np.array_equal(kernel.result.known, seen.result.known)
    assert np.array_equal(kernel.result.discovered, seen.result.discovered)


def test_the_field_is_the_local_update_of_what_was_discovered():
    # one simulation: its known cells at the end give a believed model whose full field,
    # raised where the run raised, is the run's field wherever nothing was raised
    world = apf.load_world("key_door")
    run = run_grid(world, trials=1, seed=3, max_steps=60, map="unknown")
    known = run.result.known[0]
    full = B.believed_model(world, known)
    ref = apf.potential(full, 3.0)
    got = run.fields[0]
    untouched = np.isclose(got, ref, rtol=1e-12, atol=0) | (np.isinf(got) & np.isinf(ref))
    assert untouched.sum() >= len(got) - run.result.raised[0, 0]


def test_a_known_run_documents_no_discoveries():
    doc = run_grid("key_door", trials=2, seed=0).to_dict()
    assert doc["parameters"]["knowledge"] == {"map": "known"}
    assert "discovered" not in doc["trials"][0]


def test_what_was_sensed_is_saved_with_the_field_and_read_back(tmp_path):
    world = apf.load_world("key_door")
    first = run_grid(world, trials=3, seed=0, map="unknown")
    path = tmp_path / "f.npz"
    space = maze_space(world)
    ident = world_identity(world.cells)
    save_field(path, world.name, space, first.result.learned()[0], ident, first.result.known[0])
    assert np.array_equal(load_known(path, world.name, space, ident), first.result.known[0])
    again = run_grid(world, trials=2, seed=5, map="unknown", field=path)
    # everything on the route was sensed already: nothing new in the first trial
    assert again.result.discovered[0, 0] == 0
    # a field learned with the map known remembers no map
    save_field(tmp_path / "k.npz", world.name, space, first.result.learned()[0], ident)
    assert load_known(tmp_path / "k.npz", world.name, space, ident) is None


def test_a_format_2_field_file_still_loads_and_remembers_no_map(tmp_path):
    import io
    import zipfile

    world = apf.load_world("key_door")
    space = maze_space(world)
    pots = Potentials.from_float(apf.potential(apf.maze_model(world)))
    buf = io.BytesIO()
    np.savez(
        buf,
        version=np.array([2], dtype=np.int64),
        mantissa=pots.mantissa,
        exponent=pots.exponent,
        shape=np.array(space.shape, dtype=np.int64),
        world=np.array(world.name),
        identity=np.array(world_identity(world.cells)),
    )
    path = tmp_path / "v2.npz"
    path.write_bytes(buf.getvalue())
    assert sorted(zipfile.ZipFile(path).namelist())[-1] == "world.npy"
    assert load_field(path, world.name, space).equal(pots)
    assert load_known(path, world.name, space) is None


def test_bad_knowledge_arguments_are_refused(capsys):
    with pytest.raises(InputError, match="map must be one of"):
        run_grid("key_door", trials=1, map="partly")
    with pytest.raises(ArgumentError, match="known: is the memory"):
        run_grid("key_door", trials=1, known=np.ones((25, 28), bool))
    assert main(["run", "key_door", "--map", "partly", "--quiet"]) == 2
    assert "invalid choice" in capsys.readouterr().err
    # (the robot runs an unknown map since robotmap: tests/test_mapping.py)


def test_lrta_star_unknown_runs_as_known_and_its_heuristic_ignores_walls():
    from apf_robot.grid.baselines import initial_heuristic, run_lrta_star

    world = apf.load_world("key_door")
    truth = apf.maze_model(world)
    believed = B.believed_model(world, B.border(world.shape))
    # the Manhattan distance to the key, then from the key to the goal, by hand
    space = truth.grid_space
    (kr, kc), (gr, gc) = world.key, world.goal
    r, c, plane = space.all_cells()
    route = np.where(plane == 0, abs(r - kr) + abs(c - kc) + abs(kr - gr) + abs(kc - gc), 0)
    route = np.where(plane == 1, abs(r - gr) + abs(c - gc), route)
    for model in (truth, believed):
        assert np.array_equal(initial_heuristic(model, "manhattan_route"), route)
    kw = dict(heuristic="manhattan", simulations=2, trials=15, max_steps=10_000, seed=3)
    known = run_lrta_star(truth, **kw)
    unknown = run_lrta_star(truth, heuristic_model=believed, **kw)
    assert np.array_equal(known.steps, unknown.steps)


def test_baselines_unknown_leave_out_plain_descent(capsys, tmp_path):
    out = tmp_path / "b.json"
    argv = ["baselines", "key_door", "--map", "unknown", "--simulations", "2", "--trials", "5"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    methods = [m["method"] for m in json.loads(out.read_text())["methods"]]
    assert "plain_apf" not in methods and methods[0] == "waterflow"
    assert json.loads(out.read_text())["knowledge"] == {"map": "unknown", "sense_radius": 1}


@pytest.mark.parametrize("knowledge", [[], ["--map", "unknown"]])
def test_the_baselines_progress_ends_at_its_total(capsys, knowledge):
    """The last progress line counts every learner's trials (7 learners: the method,
    Q-learning, LRTA* with two heuristics, D* Lite, plain descent, the random walk; plain
    descent left out on an unknown map), so it reads 100 %."""
    learners = 7 - bool(knowledge)
    argv = ["baselines", "u_trap", "--simulations", "1", "--trials", "3", *knowledge]
    assert main(argv) == 0
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"{3 * learners}/{3 * learners} trials (100 %)" in last, last


def test_knowledge_map_is_a_sweep_key():
    from apf_robot.sweep.spec import parse_spec
    from apf_robot.sweep.tasks import run_task

    spec = parse_spec(
        'worlds = ["key_door"]\nseeds = [1]\ntrials = 3\n'
        '[parameters]\n"knowledge.map" = ["known", "unknown"]'
    )
    rows = {t.params[0][1]: run_task(t) for t in spec.tasks}
    for mp in ("known", "unknown"):
        run = run_grid("key_door", trials=3, seed=1, map=mp)
        assert [r["steps"] for r in rows[mp]] == run.steps[0].tolist()
        assert all(r["knowledge.map"] == mp for r in rows[mp])


def test_minigrid_unknown_runs_the_learners_from_the_free_space_assumption():
    pytest.importorskip("minigrid")
    from apf_robot.gym.minigrid import minigrid_table

    doc = minigrid_table("MiniGrid-DoorKey-5x5-v0", [0], trials=30, map="unknown")
    rows = {r["learner"]: r for r in doc["rows"]}
    assert rows["waterflow"]["success"] and rows["waterflow"]["trials_to_settle"] is not None
    known = minigrid_table("MiniGrid-DoorKey-5x5-v0", [0], trials=30)
    same = {r["learner"]: r for r in known["rows"]}
    for learner in ("lrta_star_manhattan", "q_learning"):  # they never read the map
        assert rows[learner] == same[learner]


@pytest.mark.parametrize(
    "name, trials, sims, copy, digest",
    [
        ("key_door", 300, 2, "python", "e39bdecc2dff3721"),
        ("worlds/maps/office.toml", 100, 1, "auto", "1818c51dd7ae37a3"),
    ],
)
def test_known_runs_are_bit_for_bit_those_before_unknown_worlds(name, trials, sims, copy, digest):
    # the digests were computed by this function's body on the code this branch started
    # from (commit 10deafe, before [knowledge] existed), from a clean export of that commit
    import hashlib

    run = run_grid(name, trials=trials, simulations=sims, seed=7, engine=copy)
    h = hashlib.sha256()
    r = run.result
    for a in (r.steps, r.collisions, r.raised, r.potentials.mantissa, r.potentials.exponent):
        h.update(np.ascontiguousarray(a).tobytes())
    assert h.hexdigest()[:16] == digest


def test_the_known_maps_are_in_the_memory_budget(monkeypatch):
    from apf_robot.budget import batch_bytes, model_bytes
    from apf_robot.errors import BudgetError

    # one byte per cell and two counts per trial more per simulation, and nothing more
    # for a known map
    assert batch_bytes(100, 3, 7, cells=50) - batch_bytes(100, 3, 7) == 3 * (50 + 7 * 16)
    world = apf.load_world("key_door")
    cells = world.cells.size
    per_sim_known = batch_bytes(apf.maze_model(world).n_states, 1, 2)
    sims = 30  # room for their known-map simulations, not for their known maps as well
    n = apf.maze_model(world).n_states
    budget = model_bytes(n) + sims * (per_sim_known + (cells + 2 * 16) // 2)
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", str(budget / 1e9))
    run_grid(world, trials=2, simulations=sims, seed=0, max_steps=50)
    with pytest.raises(BudgetError):
        run_grid(world, trials=2, simulations=sims, seed=0, max_steps=50, map="unknown")


def test_compare_unknown_drives_the_grid_field_with_the_grid_map():
    """compare on a map the agent does not know: the robot without a lidar senses from its
    reported cell as the grid does, so at no noise it takes the grid's steps; the transfer
    starts from the map the grid learned, so it discovers fewer cells than a first trial."""
    from apf_robot.overrides import override
    from apf_robot.runs import compare

    world = override(apf.load_world("u_trap"), map="unknown")
    c = compare(world, trials=3, seed=0)
    assert [t.steps for t in c.robot.trials] == c.grid.steps[0].tolist()
    first = c.robot.trials[0].discovered
    assert first > 0
    assert c.transfer.trials[0].discovered < first / 4


def test_the_run_summary_says_the_map_was_unknown_and_what_was_found(capsys, tmp_path):
    out = tmp_path / "r.json"
    assert main(["run", "u_trap", "--map", "unknown", "--trials", "5", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    trials = json.loads(out.read_text())["trials"]
    cells = sum(t["discovered"] for t in trials)
    walls = sum(t["obstacles_discovered"] for t in trials)
    assert "(grid, seed 0, map unknown)" in text.splitlines()[0]
    assert (
        f"map learned     {cells} cells discovered (sense radius 1: the cells that became "
        f"known, free ones too), {walls} of them obstacles\n"
    ) in text
    assert main(["run", "u_trap", "--trials", "5"]) == 0  # a known map: neither line
    known = capsys.readouterr().out
    assert "map unknown" not in known and "map learned" not in known


def test_the_run_summary_says_what_sensed_the_cells_it_counts():
    """A grid run counts every cell that became known within [knowledge] sense_radius, a
    lidar robot only the cells its occupancy map made obstacles (docs/unknown-worlds.md): the
    summary line says which, with the radius or the lidar's range."""
    from apf_robot import report
    from apf_robot.overrides import override

    world = override(apf.load_world("u_trap"), map="unknown", sense_radius=2)
    doc = run_grid(world, trials=2).to_dict()
    line = report.run_summary(doc).splitlines()[-1]
    cells = sum(t["discovered"] for t in doc["trials"])
    assert line.startswith(f"  map learned     {cells} cells discovered (sense radius 2: ")
    assert "false" not in line
    blind = report.run_summary(dict(doc, mode="continuous"))  # a robot without a lidar
    assert "cells discovered (sense radius 2: the cells that became known, free ones" in blind
    # a lidar robot's document, as run_robot writes it (its trial records and parameters)
    lidar = {"beams": 360.0, "range_min_m": 0.12, "range_max_m": 3.5, "rate_hz": 5.0}
    robot = dict(doc, mode="continuous", parameters=dict(doc["parameters"], lidar=lidar))
    robot["trials"] = [
        dict(doc["trials"][0], discovered=24, obstacles_discovered=23, false_obstacles=1)
    ]
    assert report.run_summary(robot).splitlines()[-1] == (
        "  map learned     24 cells discovered (lidar, range 3.5 m: the cells its map made "
        "obstacles), 23 of them obstacles, 1 false"
    )


@pytest.mark.slow
def test_a_lidar_robots_run_summary_says_the_lidar_sensed_them(capsys, tmp_path):
    out = tmp_path / "r.json"
    argv = ["run", "u_trap", "--map", "unknown", "--mode", "continuous", "--lidar"]
    assert main([*argv, "--trials", "1", "--out", str(out), "--quiet"]) == 0
    doc = json.loads(out.read_text())
    from apf_robot import report

    t = doc["trials"][0]
    assert doc["parameters"]["lidar"]["range_max_m"] == 3.5  # the LDS-01's (params.py)
    assert report.run_summary(doc).splitlines()[5] == (
        f"  map learned     {t['discovered']} cells discovered (lidar, range 3.5 m: the cells "
        f"its map made obstacles), {t['obstacles_discovered']} of them obstacles, "
        f"{t['false_obstacles']} false"
    )


def test_a_sense_radius_of_5001_digits_is_refused_by_its_size():
    """Past 4,300 digits Python's str() of an integer raises its own ValueError (with advice
    about sys.set_int_max_str_digits): the message must say the number's size instead."""
    with pytest.raises(InputError, match=r"sense_radius must be .*a 5,001-digit integer") as e:
        apf.run_grid("key_door", trials=1, map="unknown", sense_radius=10**5000)
    assert "set_int_max_str_digits" not in str(e.value)


@pytest.mark.parametrize(
    "value, says",
    [
        ("x" * 40, "got 'xxxxxxxxxxxxxxxxxxxx"),  # a long word is shown, not called "str"
        ("unknwn", "got 'unknwn'; did you mean 'unknown'?"),
        (3, "got int 3"),
        (["known"] * 100, "got list ['known', 'known'"),
    ],
)
def test_a_bad_map_value_is_shown_in_the_message(value, says):
    with pytest.raises(InputError, match=re.escape(says)) as e:
        apf.run_grid("u_trap", trials=1, map=value)
    assert "\n" not in str(e.value) and len(str(e.value)) < 250


def test_a_sense_radius_on_a_known_map_is_refused_not_ignored():
    """On a known map nothing is sensed, so a sense_radius (or an occupancy-grid key) given
    as an argument would change nothing: refused, naming the fix, on the grid and the robot."""
    with pytest.raises(ArgumentError, match=r"sense_radius: .*give map='unknown' too") as e:
        apf.run_grid("u_trap", trials=1, sense_radius=3)
    assert "\n" not in str(e.value)
    with pytest.raises(ArgumentError, match=r"prob_hit, sense_radius: only a map"):
        apf.run_robot("u_trap", trials=1, max_steps=10, sense_radius=3, prob_hit=0.8)
    with pytest.raises(ArgumentError, match=r"sense_radius"):
        apf.run_grid("u_trap", trials=1, map="known", sense_radius=3)
    # map alone, or with the radius on an unknown map, runs
    assert apf.run_grid("u_trap", trials=1, map="known").result.reached.all()
    assert apf.run_grid("u_trap", trials=1, map="unknown", sense_radius=3).result.reached.all()


def test_a_field_that_remembers_a_map_is_not_dropped_on_a_known_map(capsys, tmp_path):
    """A format-3 file holds the map learned with the field: a run on the known map would
    lose it, so it is refused (exit 2, one line), and the robot reads it as the grid does."""
    from apf_robot.runs import run_robot

    world = apf.load_world("u_trap")
    first = run_grid(world, trials=3, seed=0, map="unknown")
    path = tmp_path / "f.npz"
    space, ident = maze_space(world), world_identity(world.cells)
    save_field(path, world.name, space, first.result.learned()[0], ident, first.result.known[0])
    with pytest.raises(ArgumentError, match="remembers a map learned with map='unknown'"):
        run_grid(world, trials=1, field=path)
    with pytest.raises(ArgumentError, match="remembers a map"):
        run_robot(world, trials=1, field=path)
    assert main(["run", "u_trap", "--trials", "1", "--load-field", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "add --map unknown" in err
    # with the map unknown the robot starts from what the file remembers, as the grid does
    robot = run_robot(world, trials=1, field=path, map="unknown")
    grid = run_grid(world, trials=1, field=path, map="unknown")
    assert robot.trials[0].discovered == grid.result.discovered[0, 0]


def test_the_study_runs_unknown_and_its_transfer_starts_from_the_grid_map(tmp_path):
    """study --map unknown: every robot senses as the grid does (no lidar), so at no noise
    its decisions are the grid's; the transfer's first trial starts from the map the grid
    learned, so it discovers less than a learning run's first trial."""
    from apf_robot.overrides import override
    from apf_robot.study import study

    world = override(apf.load_world("u_trap"), map="unknown")
    doc = study(world, levels=("none",), trials=5, simulations=2, transfer_trials=2,
                workers=1).to_dict()  # fmt: skip
    assert doc["parameters"]["knowledge"] == {"map": "unknown", "sense_radius": 1}
    (level,) = doc["levels"]
    for kind in ("learning", "transfer"):
        agreement = level[kind]["agreement"]
        assert agreement["decisions_compared"] > 0 and agreement["fraction"] == 1.0, kind


def test_a_batch_hands_its_learned_maps_on_with_its_fields():
    """run_waterflow(known=...): each simulation starts from its own map (the study's grid
    transfer); what a first run learned is not discovered again."""
    from apf_robot.grid.runner import run_waterflow
    from apf_robot.maze.model import maze_model
    from apf_robot.overrides import override
    from apf_robot.runs import world_field

    world = override(apf.load_world("u_trap"), map="unknown")
    model = maze_model(world)
    unknown = B.unknown_run(world, model)
    kw = dict(simulations=2, trials=3, max_steps=10_000, seed=0, unknown=unknown)
    first = run_waterflow(model, world_field(world, model), **kw)
    again = run_waterflow(model, first.learned(), known=first.known, **kw)
    assert (first.discovered[:, 0] > 0).all()
    # the learned route is known: its first trial senses only cells its own path adds
    assert (again.discovered[:, 0] < first.discovered[:, 0] / 4).all()
    with pytest.raises(ArgumentError, match="one map per simulation"):
        run_waterflow(model, first.learned(), known=first.known[0], **kw)
