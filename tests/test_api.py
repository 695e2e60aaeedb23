"""The public Python API: the state space, model validation, one
source of defaults, and the CLI as a thin layer over the run functions."""

import json
import re
import subprocess
import sys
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
    """Every table of params.TABLES is documented once, in a block equal to the code's."""
    seen: list[str] = []
    for page in sorted((ROOT / "docs").glob("*.md")):
        for tables, block in _parameter_blocks(page.read_text()):
            assert block == parameter_table_markdown(tables), page.name
            seen += list(tables or P.TABLES)
    assert sorted(seen) == sorted(P.TABLES)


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


# ------------------------------------------------------------------ a light root package

OPTIONAL = ("gymnasium", "dask", "distributed", "matplotlib", "rerun", "numba", "pyarrow")


def test_import_apf_robot_loads_no_optional_library():
    """``import apf_robot`` (and so every CLI call) imports none of the extras; a name that
    needs one (``from_gymnasium``) imports it on first use."""
    code = (
        "import sys, apf_robot\n"
        f"print(sorted(m for m in {OPTIONAL!r} if m in sys.modules))\n"
        "apf_robot.from_gymnasium\n"
        "print('gymnasium' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split("\n")[:2] == ["[]", "True"]


def test_gymnasium_finds_our_environments_by_module_in_a_fresh_process():
    pytest.importorskip("gymnasium")
    code = (
        "import gymnasium\n"
        "env = gymnasium.make('apf_robot.gym:apf_robot/Maze-v0', world='u_trap')\n"
        "print(env.reset(seed=0)[0])\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().isdigit()


def test_the_version_has_one_home():
    """pyproject.toml takes the version from apf_robot/_version.py instead of writing it."""
    from apf_robot._version import __version__

    text = (ROOT / "pyproject.toml").read_text()
    assert 'dynamic = ["version"]' in text and 'path = "apf_robot/_version.py"' in text
    assert not re.search(r"^version\s*=", text, flags=re.M)
    assert apf.__version__ == __version__


def module_imports() -> dict[str, set[str]]:
    """Each module of the package -> the package modules it imports at module level (imports
    inside functions are deliberate late imports and are left out)."""
    import ast

    pkg = ROOT / "apf_robot"
    names = {
        ".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__"): p
        for p in pkg.rglob("*.py")
    }
    graph: dict[str, set[str]] = {}
    for mod, path in names.items():
        deps: set[str] = set()
        for node in ast.parse(path.read_text()).body:  # module level only
            if isinstance(node, ast.Import):
                found = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                # `from pkg import sub` needs the submodule; `from pkg import name`, the
                # module that defines the name
                subs = [f"{node.module}.{a.name}" for a in node.names]
                found = [s if s in names else node.module for s in subs]
            else:
                continue
            deps |= {f for f in found if f in names and f != mod}
        graph[mod] = deps
    return graph


def test_no_module_level_import_cycle():
    graph = module_imports()
    assert "apf_robot.runs" in graph["apf_robot"]  # the walk sees real imports
    state: dict[str, int] = {}

    def visit(mod: str, path: list[str]) -> None:
        state[mod] = 1
        for dep in sorted(graph[mod]):
            if dep == "apf_robot":
                raise AssertionError(f"{mod} imports the package root: " + " -> ".join(path))
            if state.get(dep) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*path, dep]))
            if dep not in state:
                visit(dep, [*path, dep])
        state[mod] = 2

    for mod in sorted(graph):
        if mod not in state:
            visit(mod, [mod])


def test_the_trial_step_limit_has_one_home():
    """Every entry point's default step limit is params.TRIAL_STEPS, and nothing writes the
    number again (the random walk's limit of Table 1 is the paper's own constant)."""
    import inspect

    from apf_robot.cli.parser import build_parser
    from apf_robot.study import study

    for fn in (apf.run_grid, apf.run_robot, apf.compare, study):
        assert inspect.signature(fn).parameters["max_steps"].default == P.TRIAL_STEPS, fn
    sub = build_parser()._subparsers._group_actions[0].choices  # type: ignore[union-attr]
    for name in ("run", "compare", "study", "baselines", "table1"):
        ns = sub[name].parse_args(["key_door"])
        if hasattr(ns, "max_steps"):
            assert ns.max_steps == P.TRIAL_STEPS, name
    code = re.compile(r"max_steps[^\n]*=\s*10_?000\b|default=10_?000\b")
    for path in (ROOT / "apf_robot").rglob("*.py"):
        assert not code.search(path.read_text()), path


GYM_HIDDEN = """
import sys


class Hide:
    # gymnasium is not installed, as far as this interpreter can tell
    def find_spec(self, name, path=None, target=None):
        if name == "gymnasium" or name.startswith("gymnasium."):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None


sys.meta_path.insert(0, Hide())
"""


def test_importing_the_gym_package_without_gymnasium_names_the_pip_command():
    import subprocess
    import sys

    fix = "pip install 'apf-robot[gym]'"
    for module in ("apf_robot.gym", "apf_robot.gym.envs"):
        out = subprocess.run(
            [sys.executable, "-c", GYM_HIDDEN + f"import {module}\n"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert out.returncode == 1
        last = out.stderr.strip().splitlines()[-1]
        assert last == (
            f"ModuleNotFoundError: apf_robot.gym needs gymnasium, which is not installed: {fix}"
        ), out.stderr
        assert "During handling" not in out.stderr  # no chained traceback of the lookup
    code = GYM_HIDDEN + (
        "try:\n    import apf_robot.gym\nexcept ImportError as e:\n    print(e.name, '|', e)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert (
        out.stdout.strip()
        == f"gymnasium | apf_robot.gym needs gymnasium, which is not installed: {fix}"
    )
