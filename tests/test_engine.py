"""The engine (apf_robot/engine.py): one parameter, ``engine``, on every public function that
runs kernels; the old spellings refused; ``APF_ROBOT_JIT``; ``--version``; numba's disk
cache where it can be written and a run without one where it cannot. That both copies make
the same decisions bit for bit is in tests/test_potentials.py and tests/test_scale.py."""

import importlib.util
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from apf_robot import (
    compare,
    engine,
    load_world,
    maze_model,
    potential,
    run_grid,
    run_robot,
)
from apf_robot.errors import InputError
from apf_robot.grid import baselines as B
from apf_robot.grid.baselines import run_random_walk
from apf_robot.grid.compare_learners import run_baselines
from apf_robot.grid.runner import run_waterflow
from apf_robot.grid.table1 import table1
from apf_robot.gym.minigrid import minigrid_table

ROOT = Path(__file__).resolve().parent.parent
HAVE_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")


@pytest.fixture(scope="module")
def key_door():
    m = maze_model(load_world("key_door"))
    return m, potential(m)


def calls(m, f):
    """Every public function with an ``engine`` parameter, as a call taking extra keywords;
    each would run for a while if it got past its arguments."""
    kw = dict(simulations=2, trials=50, max_steps=3000, seed=0)
    return {
        "run_waterflow": lambda **x: run_waterflow(m, f, **kw, **x),
        "run_random_walk": lambda **x: run_random_walk(m, **kw, **x),
        "run_q_learning": lambda **x: B.run_q_learning(m, **kw, **x),
        "run_lrta_star": lambda **x: B.run_lrta_star(m, heuristic="zero", **kw, **x),
        "run_plain_apf": lambda **x: B.run_plain_apf(m, f, **kw, **x),
        "run_grid": lambda **x: run_grid("key_door", trials=50, **x),
        "compare": lambda **x: compare("key_door", trials=50, **x),
        "run_robot": lambda **x: run_robot("key_door", trials=50, **x),
        "run_baselines": lambda **x: run_baselines(
            m, f, **kw, fill_speed=2.0, optimal=m.optimal_steps, **x
        ),
        "table1": lambda **x: table1(
            m, f, **kw, test_step_limit=100, fill_speed=2.0, optimal=m.optimal_steps, **x
        ),
        "minigrid_table": lambda **x: minigrid_table("MiniGrid-Empty-5x5-v0", [0], **x),
    }


@pytest.mark.parametrize(
    "old, value, new",
    [
        ("single", "jit", "engine='numba'"),
        ("single", "python", "engine='python'"),
        ("single", None, "engine='auto'"),
        ("jit", True, "engine='numba'"),
        ("jit", False, "engine='python'"),
        ("jit", "aot", "engine='numba'"),
        ("jit", [1], "engine='auto', 'python' or 'numba'"),
    ],
)
def test_the_old_spellings_are_refused_naming_the_new_one(key_door, old, value, new):
    for name, call in calls(*key_door).items():
        with pytest.raises(InputError) as err:
            call(**{old: value})
        assert str(err.value) == f"{name}: {old}= is gone; use {new}", name


@pytest.mark.parametrize("bad", ["jit", "aot", "Numba", True, None, 1])
def test_an_unknown_engine_is_refused_before_any_work(key_door, bad):
    for name, call in calls(*key_door).items():
        with pytest.raises(InputError, match=rf"^{name}: engine={bad!r} is not one of 'auto',"):
            call(engine=bad)


def test_a_bad_APF_ROBOT_JIT_is_refused_in_one_line(monkeypatch, key_door, capsys):
    m, f = key_door
    monkeypatch.setenv("APF_ROBOT_JIT", "yes")
    with pytest.raises(InputError, match=r"^APF_ROBOT_JIT='yes': must be 1 .* or 0 "):
        run_waterflow(m, f, simulations=1, trials=1, max_steps=10, seed=0)
    from apf_robot.cli import main

    assert main(["info", "u_trap"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("apf-robot: error: APF_ROBOT_JIT='yes'") and err.count("\n") == 1


def test_APF_ROBOT_JIT_0_forces_plain_python(monkeypatch, key_door):
    m, f = key_door
    monkeypatch.setenv("APF_ROBOT_JIT", "0")
    monkeypatch.setattr(engine, "JIT_AFTER", 10)  # auto would move to numba at once
    kw = dict(simulations=2, trials=3, max_steps=500, seed=1)
    assert run_waterflow(m, f, **kw).engine == "python"
    with pytest.raises(InputError, match="engine='numba' but APF_ROBOT_JIT=0 forbids numba"):
        run_waterflow(m, f, engine="numba", **kw)
    assert engine.describe() == "engine: python (APF_ROBOT_JIT=0)"


def test_engine_numba_without_numba_says_what_to_install(monkeypatch, key_door):
    m, f = key_door
    why = "numba is not installed (pip install numba)"
    monkeypatch.setattr(engine, "_numba_problem", lambda: why)
    kw = dict(simulations=1, trials=2, max_steps=500, seed=1)
    with pytest.raises(InputError, match=r"engine='numba': numba is not installed \(pip install"):
        run_waterflow(m, f, engine="numba", **kw)
    monkeypatch.setattr(engine, "JIT_AFTER", 10)
    assert run_waterflow(m, f, **kw).engine == "python"  # auto: the plain-Python fallback
    assert engine.describe() == "engine: python (numba is not installed (pip install numba))"


def _fresh(code: str, cwd: Path | None = None, **env: str) -> list:
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
        env={**os.environ, **env},
    )
    return json.loads(out.stdout.splitlines()[-1])


def test_a_short_auto_run_never_imports_numba():
    code = (
        "import json, sys\n"
        "from apf_robot import run_grid\n"
        "r = run_grid('key_door', trials=20)\n"
        "print(json.dumps([r.result.engine, 'numba' in sys.modules, r.result.decisions]))\n"
    )
    used, imported, decisions = _fresh(code)
    assert used == "python" and not imported and 0 < decisions < engine.JIT_AFTER


LIDAR_ROBOT = (
    "from apf_robot import load_world\n"
    "w = load_world('key_door').with_params(lidar={'beams': 90},"
    " estimator={'kind': 'particle', 'measurement': 'lidar'})\n"
)


@needs_numba
def test_the_robots_kernels_follow_engine_python():
    """A lidar robot's kernels (ray march, particle filter) are `jit` kernels: with
    ``engine="python"`` neither run_robot nor compare imports numba, though numba is there
    and allowed; without ``engine=`` the process's choice (numba) still holds."""
    code = LIDAR_ROBOT + (
        "import json, sys\n"
        "from apf_robot import compare, run_robot\n"
        "a = run_robot(w, trials=1, max_steps=8, seed=1, engine='python')\n"
        "c = compare(w, trials=1, max_steps=8, seed=1, engine='python')\n"
        "print(json.dumps(['numba' in sys.modules, a.trials[0].to_dict()]))\n"
    )
    imported, plain = _fresh(code, APF_ROBOT_JIT="1")
    assert not imported
    code = LIDAR_ROBOT + (
        "import json, sys\n"
        "from apf_robot import run_robot\n"
        "a = run_robot(w, trials=1, max_steps=8, seed=1)\n"
        "print(json.dumps(['numba' in sys.modules, a.trials[0].to_dict()]))\n"
    )
    imported, compiled = _fresh(code, APF_ROBOT_JIT="1")
    assert imported and compiled == plain  # the same trial, bit for bit, either copy


def test_run_robot_refuses_numba_under_APF_ROBOT_JIT_0_before_any_work(monkeypatch):
    monkeypatch.setenv("APF_ROBOT_JIT", "0")
    with pytest.raises(InputError, match="run_robot: engine='numba' but APF_ROBOT_JIT=0"):
        run_robot("key_door", trials=1, engine="numba", cell_size=1e9)  # would be refused later


@needs_numba
def test_version_says_which_engine_runs():
    run = lambda **env: subprocess.run(  # noqa: E731
        [sys.executable, "-m", "apf_robot", "--version"],
        capture_output=True, text=True, timeout=300, env={**os.environ, **env},
    )  # fmt: skip
    import numba

    assert f"(engine: numba {numba.__version__} (" in run().stdout
    assert run(APF_ROBOT_JIT="0").stdout.endswith("(engine: python (APF_ROBOT_JIT=0))\n")


RANDOM_WALK = (
    "import json\n"
    "from apf_robot import engine, load_world, maze_model\n"
    "from apf_robot.grid.baselines import run_random_walk\n"
    "m = maze_model(load_world('u_trap'))\n"
    "r = run_random_walk(m, simulations=1, max_steps=300, seed=4, engine='numba')\n"
    "print(json.dumps([r.engine, r.steps.tolist(), engine.describe()]))\n"
)


@needs_numba
@pytest.mark.slow
def test_numba_keeps_its_compilations_in_NUMBA_CACHE_DIR(tmp_path):
    used, steps, said = _fresh(RANDOM_WALK, NUMBA_CACHE_DIR=str(tmp_path))
    want = run_random_walk(
        maze_model(load_world("u_trap")), simulations=1, max_steps=300, seed=4, engine="python"
    )
    assert used == "numba" and steps == want.steps.tolist()
    assert f"cache in NUMBA_CACHE_DIR={tmp_path}" in said
    assert list(tmp_path.rglob("*.nbi")) and list(tmp_path.rglob("*.nbc"))


@needs_numba
@pytest.mark.slow
def test_a_read_only_install_still_runs_compiled(tmp_path):
    # a copy of the package where no cache can be written: __pycache__ is a file beside each
    # module, and NUMBA_CACHE_DIR and the user cache directory lie under a file (as root,
    # permissions would not stop a write)
    copy = tmp_path / "site"
    skip = shutil.ignore_patterns("__pycache__")
    shutil.copytree(ROOT / "apf_robot", copy / "apf_robot", ignore=skip)
    shutil.copytree(ROOT / "worlds", copy / "apf_robot" / "worlds")  # as the wheel has them
    for d in [copy / "apf_robot", *(p for p in (copy / "apf_robot").rglob("*") if p.is_dir())]:
        (d / "__pycache__").write_text("not a directory")
    blocker = tmp_path / "blocker"
    blocker.write_text("")
    env = dict(
        PYTHONPATH=str(copy), NUMBA_CACHE_DIR=str(blocker / "numba"),
        XDG_CACHE_HOME=str(blocker / "cache"), HOME=str(blocker / "home"),
        PYTHONDONTWRITEBYTECODE="1",
    )  # fmt: skip
    used, steps, said = _fresh(RANDOM_WALK, cwd=tmp_path, **env)  # not this tree's package
    want = run_random_walk(
        maze_model(load_world("u_trap")), simulations=1, max_steps=300, seed=4, engine="python"
    )
    assert used == "numba" and steps == want.steps.tolist()
    assert "kernels compiled in memory, no disk cache (cannot cache function" in said
    assert not list(tmp_path.rglob("*.nbi"))


def test_jit_runs_a_plain_kernel_on_the_processs_engine(monkeypatch):
    def total(xs, n):
        s = 0.0
        for i in range(n):
            s += xs[i] * xs[i]
        return s

    xs = np.arange(5.0)
    monkeypatch.setenv("APF_ROBOT_JIT", "0")
    plain = engine.jit(total)
    assert plain(xs, 5) == 30.0 and plain.engine == "python" and plain.py_func is total
    if HAVE_NUMBA:
        monkeypatch.setenv("APF_ROBOT_JIT", "1")
        fast = engine.jit(total)
        assert fast.engine is None and fast(xs, 5) == 30.0 and fast.engine == "numba"
