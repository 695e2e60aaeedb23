"""The public Python API: the README's example, the state space, model validation, one
source of defaults, and the CLI as a thin layer over the run functions."""

import doctest
import json
import re
from pathlib import Path

import numpy as np
import pytest

import apf_robot as apf
from apf_robot import params as P
from apf_robot.cli import main
from apf_robot.files.results import plain
from apf_robot.method.space import StateSpace
from apf_robot.report import parameter_table_markdown

ROOT = Path(__file__).resolve().parent.parent


def test_readme_python_api_example_runs():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Python API") : text.index("## The method")]
    parser = doctest.DocTestParser()
    test = parser.get_doctest(section, {}, "README Python API", "README.md", 0)
    assert len(test.examples) >= 10
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    runner.run(test)
    assert runner.failures == 0


def test_help_lists_every_public_name_with_a_summary():
    doc = apf.__doc__
    for name in apf.__all__:
        assert hasattr(apf, name), name
        line = next((ln for ln in doc.splitlines() if f"``{name}``" in ln), None)
        assert line is not None, f"{name} is not listed in apf_robot's docstring"
        assert len(line.split(":", 1)[-1].strip()) > 10, name


# ------------------------------------------------------------------------ the state space


def test_state_space_numbering_by_hand():
    s = StateSpace(25, 28, 2)
    assert s.n == 1400 and s.shape == (2, 25, 28)
    assert s.names == ("row", "col", "has_key")
    # by hand: plane 1 starts after 700 states; row 23 starts 23 * 28 = 644 in
    assert s.index(23, 26, 1) == 700 + 644 + 26 == 1370
    assert s.cell(1370) == (23, 26, 1)
    assert s.index(0, 0) == 0 and s.index(24, 27, 0) == 699
    r, c, k = s.cell(np.arange(s.n))
    assert np.array_equal(s.index(r, c, k), np.arange(s.n))
    coords = s.coords()
    assert coords.shape == (1400, 3) and tuple(coords[1370]) == (23, 26, 1)
    field = np.arange(1400.0)
    assert s.as_planes(field)[1, 23, 26] == 1370


@pytest.mark.parametrize("cell", [(25, 0, 0), (0, 28, 0), (0, 0, 2), (-1, 0, 0)])
def test_state_space_refuses_cells_outside_it(cell):
    with pytest.raises(ValueError, match="outside"):
        StateSpace(25, 28, 2).index(*cell)
    with pytest.raises(ValueError, match="outside"):
        StateSpace(25, 28, 2).index(*(np.array([v]) for v in cell))


def test_no_state_index_is_computed_outside_the_state_space():
    # the numbering formula (plane * rows * cols + row * cols + col) lives in space.py only
    pattern = re.compile(r"rows \* cols|\* cols \+|\* self\.cols \+|cols \+ c\b|% \(rows")
    offenders = []
    for path in (ROOT / "apf_robot").rglob("*.py"):
        if path.name == "space.py":
            continue
        for i, line in enumerate(path.read_text().splitlines(), 1):
            if pattern.search(line):
                offenders.append(f"{path.relative_to(ROOT)}:{i}: {line.strip()}")
    assert offenders == []


def test_the_model_owns_the_space_its_users_share():
    w = apf.load_world("key_door")
    m = apf.maze_model(w)
    assert m.space == StateSpace(25, 28, 2, "has_key")
    assert m.coord_names == m.space.names
    assert np.array_equal(m.coords, m.space.coords())
    assert m.start == m.space.index(*w.start, 0)
    assert np.flatnonzero(m.terminal).tolist() == [m.space.index(*w.goal, 1)]


# ----------------------------------------------------------------------- model validation


def corridor(**changes):
    s = np.arange(5)
    kw = dict(
        coords=s[:, None].astype(float),
        next_state=np.stack([np.minimum(s + 1, 4), np.maximum(s - 1, 0)], axis=1),
        blocked=np.stack([s == 4, s == 0], axis=1),
        reward=np.where(s == 4, 10.0, 0.0),
        obstacle=np.zeros(5, bool),
        terminal=s == 4,
        start=0,
        action_names=("right", "left"),
        coord_names=("x",),
    )
    kw.update(changes)
    return apf.TabularModel(**kw)


def test_a_valid_model_is_accepted():
    assert corridor().n_states == 5


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"coords": np.zeros(5)}, "coords must be a 2-D"),
        ({"coords": np.full((5, 1), np.nan)}, "coords must be finite"),
        ({"next_state": np.zeros((4, 2), int)}, "next_state must have shape"),
        ({"next_state": np.zeros((5, 2))}, "next_state must hold integers"),
        ({"next_state": np.full((5, 2), 5)}, "indices outside"),
        ({"next_state": np.full((5, 2), -1)}, "indices outside"),
        ({"blocked": np.zeros((5, 2), int)}, "blocked must be a bool array"),
        ({"reward": np.zeros(4)}, "reward must be a numeric array"),
        ({"reward": np.array([0, 0, np.inf, 0, 1.0])}, "reward must be finite"),
        ({"terminal": np.zeros(5, int)}, "terminal must be a bool array"),
        ({"obstacle": [False] * 5}, "obstacle must be a numpy array"),
        ({"start": 7}, "start 7 is outside"),
        ({"start": 4}, "start 4 is an obstacle or a terminal state"),
        ({"start": 1.5}, "start must be an integer"),
        ({"action_names": ("right",)}, "1 action names for 2 actions"),
        ({"coord_names": ("x", "y")}, "2 coordinate names for 1 coordinates"),
        ({"space": StateSpace(2, 3)}, "numbers 6 states, the model has 5"),
    ],
)
def test_a_bad_model_is_refused_with_a_clear_error(changes, words):
    with pytest.raises(ValueError, match=re.escape(words)):
        corridor(**changes)


# ----------------------------------------------------------------- one source of defaults


def _parameter_blocks(text: str) -> list[tuple[tuple[str, ...] | None, str]]:
    """Each ``<!-- parameters [TABLE ...] -->`` block of a page: its tables and its text."""
    out = []
    for m in re.finditer(r"<!-- parameters([^>]*)-->\n(.*?)<!-- /parameters -->", text, re.S):
        names = tuple(m.group(1).split())
        out.append((names or None, m.group(2).strip()))
    return out


def test_the_documented_parameter_tables_are_the_schema():
    # the robot's tables live on docs/robot.md; the README's block (the lead's, being moved
    # into the docs site) is checked for the tables the docs do not carry yet
    seen: set[str] = set()
    for page in sorted((ROOT / "docs").glob("*.md")):
        for tables, block in _parameter_blocks(page.read_text()):
            assert block == parameter_table_markdown(tables), page.name
            seen |= set(tables or P.TABLES)
    assert {"continuous", "robot", "recovery", "estimator", "noise"} <= seen
    rest = tuple(t for t in P.TABLES if t not in seen)
    readme = _parameter_blocks((ROOT / "README.md").read_text())
    if rest and readme:
        rows = readme[0][1].splitlines()
        want = parameter_table_markdown(rest).splitlines()
        assert want[2:] == [r for r in rows[2:] if r.split(" | ")[0][4:-2] in rest]


def test_defaults_of_a_bare_world_are_the_dataclass_defaults():
    w = apf.load_world("u_trap")  # a world file without robot tables
    for name, cls in P.TABLES.items():
        if name != "field":  # u_trap leaves [field] alone; open_room overrides it
            assert w.table(name) == cls(), name
    room = apf.load_world("open_room")
    assert room.table("field") == P.FieldParams(rho0=2.0)


def test_every_table_key_is_checked_against_its_range():
    for table, cls in P.TABLES.items():
        for key, (default, rule) in P.settings(cls).items():
            assert rule.admits(default), (table, key)
            assert P.check(table, key, default) == default
            with pytest.raises(ValueError, match=re.escape(f"[{table}] {key}")):
                P.check(table, key, rule.lo - 1 if not rule.lo_open else rule.lo)
            if rule.hi != float("inf"):
                with pytest.raises(ValueError):
                    P.check(table, key, rule.hi * 2 + 1)


# ------------------------------------------------------------------- the CLI is a thin layer


def test_run_grid_to_dict_is_the_cli_document(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "run",
                "u_trap",
                "--trials",
                "12",
                "--seed",
                "4",
                "--fill-speed",
                "3",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    doc = apf.run_grid("u_trap", trials=12, seed=4, fill_speed=3.0).to_dict()
    assert json.loads(out.read_text()) == json.loads(json.dumps(plain(doc)))


def test_run_robot_to_dict_is_the_cli_document(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert (
        main(
            [
                "run",
                "u_trap",
                "--mode",
                "continuous",
                "--trials",
                "1",
                "--seed",
                "2",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    cli = json.loads(out.read_text())
    doc = json.loads(json.dumps(plain(apf.run_robot("u_trap", trials=1, seed=2).to_dict())))
    for d in (cli, doc):  # timings differ between two runs; everything else may not
        d.pop("wall_time_s")
        d.pop("real_time_factor")
    assert cli == doc


def test_overrides_by_key_name():
    g = apf.run_grid("u_trap", trials=2, rho0=1.5, fill_speed=3.0)
    assert (g.parameters["rho0"], g.parameters["fill_speed"]) == (1.5, 3.0)
    with pytest.raises(TypeError, match="did you mean 'fill_speed'"):
        apf.run_grid("u_trap", trials=1, fill_sped=3.0)
    with pytest.raises(apf.WorldError, match=r"\[planner\] fill_speed must be"):
        apf.run_grid("u_trap", trials=1, fill_speed=-1.0)
    r = apf.run_robot("u_trap", trials=1, cell_size=0.4, max_speed=0.3)
    assert r.parameters["continuous"]["cell_size"] == 0.4
    assert r.parameters["robot"]["max_speed"] == 0.3


def test_a_model_run_takes_field_and_planner_overrides_only():
    m = corridor()
    g = apf.run_grid(m, trials=2, fill_speed=1.5, rho0=2.0)
    assert g.parameters["fill_speed"] == 1.5 and "rewards" not in g.parameters
    assert g.to_dict()["world"] == "model" and g.to_dict()["world_file"] is None
    with pytest.raises(TypeError, match="for a model"):
        apf.run_grid(m, trials=1, goal=3.0)


def test_several_simulations_are_listed_per_simulation():
    g = apf.run_grid("u_trap", trials=3, simulations=4, seed=1)
    doc = g.to_dict()
    assert [s["simulation"] for s in doc["simulations"]] == [1, 2, 3, 4]
    one = apf.run_grid("u_trap", trials=3, seed=1).to_dict()
    assert doc["simulations"][0]["trials"] == one["trials"]  # simulation 1 = a lone run


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "u_trap", "--trials", "1", "--quiet"],
        ["run", "u_trap", "--mode", "continuous", "--trials", "1", "--quiet"],
        ["demo", "--world", "u_trap", "--trials", "2", "--quiet"],
    ],
    ids=["compare", "run", "demo"],
)
def test_a_command_searches_for_the_optimum_once(monkeypatch, capsys, argv):
    # the model and its breadth-first optimum are built once per command and handed on
    import apf_robot.method.model as M

    calls = []
    real = M.shortest_path_length
    monkeypatch.setattr(M, "shortest_path_length", lambda m: calls.append(1) or real(m))
    assert main(argv) == 0
    assert len(calls) == 1
