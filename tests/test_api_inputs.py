# ruff: noqa: E501  (the tables read best one case a line)
"""docs/promises.md's promise, in Python: every bad argument of every public function (the
names of ``apf_robot.__all__`` and the Gymnasium constructors) is an ``InputError`` with a
one-line message, raised before any work, in the command line's words for the same mistake.

One table of calls, each with a fragment its message must hold. "Before any work" is
observed: a run's kernels are replaced by one that fails the test if it is ever called.
"""

from __future__ import annotations

import numpy as np
import pytest

import apf_robot as A
from apf_robot.cli import main
from apf_robot.errors import InputError
from apf_robot.grid import runner

W = A.load_world("u_trap")
M = A.maze_model(W)
N = M.n_states
SEED_MAX = f"{2**63 - 1:,}"


def _model(**bad):
    ok = dict(
        next_state=M.next_state,
        blocked=M.blocked,
        reward=M.reward,
        obstacle=M.obstacle,
        terminal=M.terminal,
        coords=M.coords,
        start=M.start,
    )
    return lambda: A.TabularModel(**{**ok, **bad})


def _gym(name: str, **kw):
    def call():
        envs = pytest.importorskip("apf_robot.gym.envs")
        return getattr(envs, name)(**kw)

    return call


# (id, call, fragment of the message)
CASES = [
    # counts, with the command line's range and words
    ("grid trials=-1", lambda: A.run_grid(W, trials=-1), "trials=-1: must be between 1 and 1,000,000, got -1"),
    ("grid trials=0", lambda: A.run_grid(W, trials=0), "trials=0: must be between 1 and 1,000,000, got 0"),
    ("grid trials=2.5", lambda: A.run_grid(W, trials=2.5), "trials=2.5: expected a whole number"),
    ("grid trials=True", lambda: A.run_grid(W, trials=True), "trials=True: expected a whole number"),
    ("grid trials='3'", lambda: A.run_grid(W, trials="3"), "trials='3': expected a whole number"),
    ("grid simulations=0", lambda: A.run_grid(W, trials=1, simulations=0), "simulations=0: must be between 1 and 1,000,000"),
    ("grid max_steps=0", lambda: A.run_grid(W, trials=1, max_steps=0), "max_steps=0: must be between 1 and 1,000,000,000"),
    ("model trials=-1", lambda: A.run_grid(M, trials=-1), "trials=-1: must be between"),
    ("robot trials=0", lambda: A.run_robot(W, trials=0), "trials=0: must be between 1 and 1,000,000"),
    ("robot max_steps=-5", lambda: A.run_robot(W, trials=1, max_steps=-5), "max_steps=-5: must be between 1"),
    ("robot simulation=-1", lambda: A.run_robot(W, trials=1, simulation=-1), "simulation=-1: must be between 0 and 999,999"),
    ("compare trials=0", lambda: A.compare(W, trials=0), "trials=0: must be between 1 and 1,000,000"),
    # seeds
    ("grid seed=-1", lambda: A.run_grid(W, trials=1, seed=-1), f"seed=-1: must be between 0 and {SEED_MAX}, got -1"),
    ("grid seed=2**64", lambda: A.run_grid(W, trials=1, seed=2**64), f"must be between 0 and {SEED_MAX}"),
    ("grid seed=1.5", lambda: A.run_grid(W, trials=1, seed=1.5), "seed=1.5: expected a whole number"),
    ("robot seed=-1", lambda: A.run_robot(W, trials=1, seed=-1), "seed=-1: must be between 0"),
    ("robot noise_seed=-1", lambda: A.run_robot(W, trials=1, noise_seed=-1), "noise_seed=-1: must be between 0"),
    ("compare seed=-3", lambda: A.compare(W, trials=1, seed=-3), "seed=-3: must be between 0"),
    # overrides, by key name, with did-you-mean
    ("grid fill_sped", lambda: A.run_grid(W, trials=1, fill_sped=3), "unknown parameter 'fill_sped'; did you mean 'fill_speed'?"),
    ("grid fill_speed=-1", lambda: A.run_grid(W, trials=1, fill_speed=-1), "[planner] fill_speed must be in (0, 1000], got -1"),
    ("model fill_speed=-1", lambda: A.run_grid(M, trials=1, fill_speed=-1), "fill_speed=-1: [planner] fill_speed must be in (0, 1000]"),
    ("model goal=3", lambda: A.run_grid(M, trials=1, goal=3), "unknown parameter 'goal' for a model"),
    ("robot cell_sise", lambda: A.run_robot(W, trials=1, cell_sise=0.4), "did you mean 'cell_size'?"),
    ("robot kind", lambda: A.run_robot(W, trials=1, kind="bogus"), "[estimator] kind must be one of"),
    ("robot noise='hihg'", lambda: A.run_robot(W, trials=1, noise="hihg"), "noise='hihg': unknown noise level 'hihg'; did you mean 'high'?"),
    ("robot noise dict", lambda: A.run_robot(W, trials=1, noise={"wheel_sped": 1}), "did you mean 'wheel_speed'?"),
    ("compare noise='hihg'", lambda: A.compare(W, trials=1, noise="hihg"), "unknown noise level 'hihg'"),
    ("potential rho0=-1", lambda: A.potential(M, rho0=-1), "rho0=-1: [field] rho0 must be in (0, 100]"),
    ("potential quadratic_radius=nan", lambda: A.potential(M, quadratic_radius=float("nan")), "quadratic_radius=nan: [field] quadratic_radius must be a finite number"),
    ("planner fill_speed=0", lambda: A.WaterFlowPlanner.from_model(M, fill_speed=0), "[planner] fill_speed must be in (0, 1000]"),
    # fields: shape, dtype, NaN, file
    ("grid field shape", lambda: A.run_grid(W, trials=1, field=np.zeros(3)), f"field: must have shape ({N},)"),
    ("grid field 2-d", lambda: A.run_grid(W, trials=1, field=np.zeros((1, N))), f"got (1, {N})"),
    ("grid field strings", lambda: A.run_grid(W, trials=1, field=np.array(["a"] * N)), f"field: must be an array of {N} numbers"),
    ("grid field object", lambda: A.run_grid(W, trials=1, field=object()), "got object"),
    ("grid field NaN", lambda: A.run_grid(W, trials=1, field=np.where(np.arange(N) == 7, np.nan, 0.0)), "field: a NaN at state 7 (1 in all)"),
    ("grid field file", lambda: A.run_grid(W, trials=1, field="/nonexistent/f.npz"), "no such field file"),
    ("robot field shape", lambda: A.run_robot(W, trials=1, field=np.zeros(2)), f"field: must have shape ({N},)"),
    ("compare field shape", lambda: A.compare(W, trials=1, field=np.zeros(2)), f"field: must have shape ({N},)"),
    ("grid observer, 2 simulations", lambda: A.run_grid(W, trials=1, simulations=2, observer=object()), "run simulations=1"),
    # worlds and models
    ("grid world name", lambda: A.run_grid("u_trapp", trials=1), "did you mean 'u_trap'?"),
    ("grid world int", lambda: A.run_grid(42, trials=1), "world: must be a World, a bundled world's name"),
    ("robot world name", lambda: A.run_robot("nope", trials=1), "no such file or bundled world"),
    ("compare world name", lambda: A.compare("nope", trials=1), "no such file or bundled world"),
    ("load_world name", lambda: A.load_world("u_trapp"), "u_trapp: no such file or bundled world; did you mean 'u_trap'?"),
    ("load_world None", lambda: A.load_world(None), "got NoneType"),
    ("maze_model str", lambda: A.maze_model("u_trap"), "world: must be a World (load_world('key_door') reads one), got str"),
    ("potential of a world", lambda: A.potential(W), "model: must be a TabularModel"),
    ("shortest_path_length str", lambda: A.shortest_path_length("x"), "model: must be a TabularModel, got str"),
    ("StateSpace rows=0", lambda: A.StateSpace(0, 3), "StateSpace: rows must be a whole number >= 1, got 0"),
    ("StateSpace cols=2.5", lambda: A.StateSpace(2, 2.5), "cols must be a whole number >= 1, got 2.5"),
    ("TabularModel list", _model(next_state=[[0]]), "next_state must be a numpy array, not list"),
    ("TabularModel start", _model(start=N + 5), "TabularModel:"),
    ("WaterFlowPlanner shapes", lambda: A.WaterFlowPlanner(M.next_state, M.blocked[:3], M.terminal), "next_state and blocked must be (n, A) arrays of one shape"),
    ("from_gymnasium", lambda: A.from_gymnasium(object()), "has no transition table env.unwrapped.P"),
    ("from_minigrid", lambda: A.from_minigrid(object()), "is not a MiniGrid environment"),
    ("minigrid_replay", lambda: A.minigrid_replay(object(), None), "is not a MiniGrid environment"),
    ("lidar_scan world", lambda: A.lidar_scan("u_trap", 1.0, 1.0, 0.0), "lidar_scan: world must be a World"),
    ("lidar_scan x=nan", lambda: A.lidar_scan(W, float("nan"), 1.0, 0.0), "lidar_scan:"),
    ("lidar_scan beams=0", lambda: A.lidar_scan(W, 1.0, 1.0, 0.0, beams=0), "lidar_scan: [lidar] beams must be"),
    ("lidar_scan door_open", lambda: A.lidar_scan(W, 1.0, 1.0, 0.0, door_open="yes"), "door_open must be True or False"),
    # the Gymnasium constructors
    ("MazeEnv world", _gym("MazeEnv", world="nope"), "no such file or bundled world"),
    ("MazeEnv render_mode", _gym("MazeEnv", render_mode="human"), "render_mode must be one of"),
    ("RobotEnv world", _gym("RobotEnv", world="u_trapp"), "did you mean 'u_trap'?"),
    ("RobotEnv render_mode", _gym("RobotEnv", render_mode="human"), "render_mode must be one of"),
    ("RobotEnv noise", _gym("RobotEnv", noise="hihg"), "unknown noise level 'hihg'"),
]  # fmt: skip


@pytest.fixture
def no_work(monkeypatch):
    """Any simulation started fails the test: a bad argument must be refused first."""

    def refused(*args, **kwargs):
        raise AssertionError("work started before the bad argument was refused")

    monkeypatch.setattr(runner, "run_kernel", refused)
    monkeypatch.setattr(runner, "_observed", refused)
    import apf_robot.robot.loop as loop

    monkeypatch.setattr(loop, "run_continuous", refused)


@pytest.mark.parametrize(("call", "fragment"), [c[1:] for c in CASES], ids=[c[0] for c in CASES])
def test_every_bad_argument_is_one_line_input_error_before_any_work(no_work, call, fragment):
    with pytest.raises(InputError) as info:
        call()
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message and message == message.strip()


def test_the_table_calls_every_public_function():
    # every callable public name (classes whose constructor takes arguments, functions) is
    # called with a bad argument at least once
    ids = " ".join(c[0] for c in CASES)
    words = {
        "run_grid": "grid ",
        "run_robot": "robot ",
        "compare": "compare ",
        "load_world": "load_world",
        "maze_model": "maze_model",
        "potential": "potential",
        "shortest_path_length": "shortest_path_length",
        "StateSpace": "StateSpace",
        "TabularModel": "TabularModel",
        "WaterFlowPlanner": "planner fill_speed",
        "from_gymnasium": "from_gymnasium",
        "from_minigrid": "from_minigrid",
        "minigrid_replay": "minigrid_replay",
        "lidar_scan": "lidar_scan",
    }
    # the rest are result types (built by the functions above), the error class, and World
    # (built by load_world, whose inputs are its file's: tests/test_hostile3.py)
    rest = {"Comparison", "GridRun", "RobotRun", "MinigridReplay", "World", "WorldError"}
    assert set(A.__all__) == set(words) | rest
    for name, word in words.items():
        assert word in ids, name
    assert "MazeEnv" in ids and "RobotEnv" in ids


# The same mistake on the command line and in Python: the same words (the CLI adds where it
# came from, "argument --trials:", and its help hint).
SAME = [
    (["run", "u_trap", "--trials", "0"], lambda: A.run_grid(W, trials=0)),
    (["table1", "u_trap", "--simulations", "0"], lambda: A.run_grid(W, trials=1, simulations=0)),
    (["run", "u_trap", "--trials", "1", "--seed", "-1"], lambda: A.run_grid(W, trials=1, seed=-1)),
    (["run", "u_trap", "--trials", "1", "--max-steps", "0"], lambda: A.run_grid(W, trials=1, max_steps=0)),
    (["run", "u_trap", "--trials", "1", "--seed", "1.5"], lambda: A.run_grid(W, trials=1, seed=1.5)),
    (["run", "u_trap", "--trials", "1", "--fill-speed", "-1"], lambda: A.run_grid(M, trials=1, fill_speed=-1)),
    (["run", "u_trap", "--trials", "1", "--mode", "continuous", "--noise", "hihg"], lambda: A.run_robot(W, trials=1, noise="hihg")),
    (["run", "u_trapp", "--trials", "1"], lambda: A.run_grid("u_trapp", trials=1)),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "call"), SAME, ids=[" ".join(a) for a, _ in SAME])
def test_python_says_what_the_command_line_says(capsys, argv, call, no_work):
    assert main(argv) == 2
    cli = capsys.readouterr().err.strip()
    with pytest.raises(InputError) as info:
        call()
    api = str(info.value)
    # the reason (Python: after "keyword=value: ", CLI: after "argument --x: ") up to the
    # value, which the CLI quotes as typed ('1.5', not 1.5)
    start = min(api.find(w) for w in ("must be", "expected", "unknown", "no such") if w in api)
    core = api[start:].split(", got")[0]
    assert len(core) > 15 and core in cli, (cli, api)
    assert cli.count("\n") == 0
