"""The kernels compiled ahead of time (apf_robot.grid.aot): when a run uses them, when it
leaves them for numba's parallel copies, and that they are never used on arguments or
source they were not built for. That they make the plain loops' decisions bit for bit is
in tests/test_potentials.py (every learner, several worlds, both index widths)."""

import importlib.util
import json
import shutil
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from apf_robot import load_world, maze_model, potential
from apf_robot.grid import aot, baselines, runner
from apf_robot.grid import kernels as K
from apf_robot.grid.runner import run_waterflow
from apf_robot.method.potentials import Potentials

ROOT = Path(__file__).resolve().parent.parent
KW = dict(trials=6, max_steps=3000, seed=3, record_paths=False)


@pytest.fixture(scope="module")
def key_door():
    m = maze_model(load_world("key_door"))
    return m, potential(m)


def test_a_fresh_process_runs_them_without_importing_numba(aot_built, key_door):
    script = (
        "import json, sys\n"
        "from apf_robot import load_world, maze_model, potential\n"
        "from apf_robot.grid.runner import run_waterflow\n"
        "m = maze_model(load_world('key_door'))\n"
        f"r = run_waterflow(m, potential(m), simulations=3, **{KW!r})\n"
        "print(json.dumps([r.engine, 'numba' in sys.modules, r.steps.tolist()]))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True, timeout=120
    )
    engine, numba_imported, steps = json.loads(out.stdout)
    assert (engine, numba_imported) == ("aot", False)
    m, f = key_door
    assert steps == run_waterflow(m, f, simulations=3, single="python", **KW).steps.tolist()


@pytest.fixture
def numba_not_imported(monkeypatch):
    """This process as a fresh one sees it: numba not imported yet (other tests import it)."""
    monkeypatch.setattr(K, "numba_loaded", lambda: False)


def test_a_long_batch_moves_to_numba_on_several_cores(
    aot_built, key_door, numba_not_imported, monkeypatch
):
    m, f = key_door
    ref = run_waterflow(m, f, simulations=4, single="python", **KW)
    monkeypatch.setattr(runner, "AOT_SWITCH", 1000)
    for cores, sims, engine in ((2, 4, "numba"), (1, 4, "aot"), (2, 1, "aot")):
        monkeypatch.setattr(runner, "_cores", lambda c=cores: c)
        r = run_waterflow(m, f, simulations=sims, **KW)
        assert r.engine == engine, (cores, sims)
        assert r.decisions > 2000  # more than one round
        assert np.array_equal(r.steps, ref.steps[:sims])
        assert r.potentials.equal(ref.potentials[:sims])
    monkeypatch.setattr(runner, "AOT_SWITCH", 10**12)
    monkeypatch.setattr(runner, "_cores", lambda: 2)
    assert run_waterflow(m, f, simulations=4, **KW).engine == "aot"


def test_every_form_of_starting_field_runs_them(aot_built, key_door, numba_not_imported):
    # a batch's copy of the field, made from any of these, has C-ordered rows (a copy of a
    # broadcast is F-ordered, which the ahead-of-time copies refuse: numba's would run)
    m, f = key_door
    ref = run_waterflow(m, f, simulations=3, single="python", **KW)
    forms = {
        "float (n,)": f,
        "float (simulations, n)": np.tile(f, (3, 1)),
        "Potentials (n,)": Potentials.from_float(f),
        "Potentials (simulations, n)": Potentials.from_float(np.tile(f, (3, 1))),
    }
    for what, field in forms.items():
        r = run_waterflow(m, field, simulations=3, **KW)
        assert r.engine == "aot", what
        assert np.array_equal(r.steps, ref.steps) and r.potentials.equal(ref.potentials), what


def test_an_unknown_choice_of_copy_is_refused(key_door):
    m, f = key_door
    kw = dict(simulations=2, trials=2, max_steps=100, seed=0)
    for bad in ("jit", "numba", "python"):  # run_waterflow's `single` words, not `jit`'s
        with pytest.raises(ValueError, match="jit must be None, True, False or 'aot'"):
            baselines.run_random_walk(m, jit=bad, **kw)
    # a numpy bool chooses as a bool does (it had silently run plain Python)
    assert baselines.run_random_walk(m, jit=np.False_, **kw).engine == "python"
    if K.have_numba():
        assert baselines.run_random_walk(m, jit=np.True_, **kw).engine == "numba"


def _before(m, f, sims=2):
    pots = Potentials.from_float(np.broadcast_to(f, (sims, m.n_states)))
    nxt = np.ascontiguousarray(m.next_state).reshape(-1)
    blk = np.ascontiguousarray(m.blocked).reshape(-1)
    limits = runner.step_limits(2, 50)
    return [nxt, blk, m.ends, pots.mantissa, pots.exponent, m.n_actions, int(m.start), limits, 2.0]


def test_arguments_they_were_not_built_for_run_another_copy(aot_built, key_door):
    m, f = key_door
    good = _before(m, f)
    assert aot.kernel("waterflow_many", tuple(good)) is aot_built.waterflow_many_i4
    numpy_scalars = [*good[:6], np.int64(good[6]), good[7], np.float64(good[8])]
    assert aot.kernel("waterflow_many", tuple(numpy_scalars)) is aot_built.waterflow_many_i4
    wide = [good[0].astype(np.int64), *good[1:]]
    assert aot.kernel("waterflow_many", tuple(wide)) is aot_built.waterflow_many_i8
    wrong = {
        "an F-ordered field": (3, np.asfortranarray(good[3])),
        "a float32 field": (3, good[3].astype(np.float32)),
        "int16 indices": (0, good[0].astype(np.int16)),
        "a strided mask": (1, np.repeat(good[1], 2)[::2]),
        "a bool as the action count": (5, True),
        "a float as the start": (6, float(good[6])),
        "an int32 start": (6, np.int32(good[6])),
        "a start beyond int64": (6, 2**63),
        "a float32 fill speed": (8, np.float32(good[8])),
        "a long double fill speed": (8, np.longdouble(good[8])),
        "a list for the limits": (7, list(good[7])),
    }
    for what, (i, arg) in wrong.items():
        args = list(good)
        args[i] = arg
        assert aot.kernel("waterflow_many", tuple(args)) is None, what
    assert aot.kernel("waterflow_many", tuple(good[:-1])) is None  # an argument short
    # a model with int16 indices runs on another copy, with the same decisions
    m16 = maze_model(load_world("key_door"))
    object.__setattr__(m16, "next_state", m16.next_state.astype(np.int16))
    ref = run_waterflow(m, f, simulations=2, single="python", **KW)
    r = run_waterflow(m16, f, simulations=2, **KW)
    assert r.engine != "aot" and np.array_equal(r.steps, ref.steps)
    with pytest.raises(RuntimeError, match="no ahead-of-time kernel waterflow_many"):
        run_waterflow(m16, f, simulations=2, single="aot", **KW)


def test_a_build_of_other_source_is_never_loaded_and_refresh_removes_it(aot_built, tmp_path):
    built = aot_built.__file__
    suffix = built[built.index(aot.module_name()) + len(aot.module_name()) :]
    stale = tmp_path / f"_aot_000000000000{suffix}"
    shutil.copy(built, stale)
    assert aot.load(tmp_path) is None  # named for other source: not found
    shutil.copy(built, tmp_path / f"{aot.module_name()}{suffix}")
    aot._LOADED.clear()
    assert aot.refresh(tmp_path).name == f"{aot.module_name()}{suffix}"  # no new build
    assert not stale.exists()
    assert aot.load(tmp_path) is not None


def test_a_build_for_other_argument_types_is_never_loaded(aot_built, monkeypatch):
    # SIGNATURES (or the tail) edited, the kernels' source not: the module built before
    # unboxes the former types, so it must not be found
    name = aot.module_name()
    v_int = (*aot.SIGNATURES["waterflow_many"][:-1], "i8")
    for attr, value in (
        ("SIGNATURES", dict(aot.SIGNATURES, waterflow_many=v_int)),
        ("_TAIL", (*aot._TAIL[:-1], "i4:1")),
    ):
        with monkeypatch.context() as m:
            m.setattr(aot, attr, value)
            assert aot.module_name() != name, attr
            aot._LOADED.clear()
            try:
                assert aot.load() is None, attr
                assert aot.kernel("waterflow_many", ()) is None
            finally:
                aot._LOADED.clear()
    assert aot.module_name() == name and aot.load() is aot_built


def test_check_says_whether_the_install_built_them(aot_built, monkeypatch, capsys):
    assert aot.main(["--check"]) == 0
    assert capsys.readouterr().out.strip() == aot_built.__file__
    monkeypatch.setattr(aot, "module_name", lambda: "_aot_000000000000")
    aot._LOADED.clear()
    try:
        assert aot.main(["--check"]) == 1
    finally:
        aot._LOADED.clear()
    err = capsys.readouterr().err
    assert "no _aot_000000000000" in err and "pip install -e ." in err
    assert aot.main(["a", "b"]) == 2


def test_only_this_interpreters_build_counts(aot_built, tmp_path, monkeypatch):
    # a tree shared by several Pythons: another interpreter's build of the same source (a
    # suffix this one does not import; here not even a module) sorts before this one's
    name = aot.module_name()
    own = aot_built.__file__[aot_built.__file__.index(name) + len(name) :]
    foreign = tmp_path / f"{name}.cpython-0-foreign.so"
    foreign.write_bytes(b"not this interpreter's module")
    built = []

    def build(directory):  # instead of 20 s of compiling: a copy of this interpreter's build
        built.append(directory)
        return Path(shutil.copy(aot_built.__file__, tmp_path / f"{name}{own}"))

    monkeypatch.setattr(aot, "build", build)
    assert aot.built_in(tmp_path) is None and aot.load(tmp_path) is None
    aot._LOADED.clear()
    assert aot.refresh(tmp_path) == tmp_path / f"{name}{own}"
    assert built == [tmp_path]  # the foreign build did not stand in for this one's
    assert foreign.exists()  # kept: it is the other interpreter's
    assert aot.load(tmp_path).waterflow_many_i8 is not None
    assert aot.refresh(tmp_path) == tmp_path / f"{name}{own}" and len(built) == 1


def _hatch_build(monkeypatch):
    """hatch_build.py's hook class, on a stand-in for hatchling's base class (the tests'
    environment need not have hatchling; pip's build of the package runs the real one)."""
    interface = types.ModuleType("hatchling.builders.hooks.plugin.interface")
    interface.BuildHookInterface = type("BuildHookInterface", (), {})
    for name in ("hatchling", "hatchling.builders", "hatchling.builders.hooks"):
        monkeypatch.setitem(sys.modules, name, types.ModuleType(name))
    monkeypatch.setitem(sys.modules, "hatchling.builders.hooks.plugin", interface)
    monkeypatch.setitem(sys.modules, interface.__name__, interface)
    spec = importlib.util.spec_from_file_location("hatch_build", ROOT / "hatch_build.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # not kept in sys.modules
    return module.AheadOfTimeKernels


def test_the_build_hook_builds_this_trees_source_and_restores_the_process(aot_built, monkeypatch):
    hook = _hatch_build(monkeypatch)()
    said = []
    hook.target_name, hook.root = "wheel", str(ROOT)
    hook.app = types.SimpleNamespace(display_info=said.append, display_warning=said.append)
    # an apf_robot of other source imported in the building process already
    other = types.ModuleType("apf_robot.grid.aot")
    other.module_name = lambda: "_aot_000000000000"
    monkeypatch.setitem(sys.modules, "apf_robot.grid.aot", other)
    before = dict(sys.modules)
    hook.initialize("editable", {})  # the tree's build is there (aot_built): no compiling
    assert said == [f"apf-robot: kernels compiled ahead of time ({aot.module_name()})"]
    now = {k: m for k, m in sys.modules.items() if k.split(".")[0] == "apf_robot"}
    assert now == {k: m for k, m in before.items() if k.split(".")[0] == "apf_robot"}


def test_a_failed_compilation_is_one_warning_line_and_the_build_goes_on(tmp_path, monkeypatch):
    # a tree whose aot fails as numba's compiler does, with a message of several lines
    grid = tmp_path / "apf_robot" / "grid"
    grid.mkdir(parents=True)
    (grid / "aot.py").write_text(
        "def module_name():\n    return '_aot_0'\n"
        "def refresh(directory):\n    raise RuntimeError('no C compiler:\\n  cc not found')\n"
    )
    hook = _hatch_build(monkeypatch)()
    said = []
    hook.target_name, hook.root = "wheel", str(tmp_path)
    hook.app = types.SimpleNamespace(display_info=said.append, display_warning=said.append)
    monkeypatch.delenv("APF_ROBOT_AOT", raising=False)
    before = {k: m for k, m in sys.modules.items() if k.split(".")[0] == "apf_robot"}
    hook.initialize("editable", {})
    assert len(said) == 1 and "\n" not in said[0], said
    assert said[0].startswith("apf-robot: the kernels were not compiled ahead of time")
    assert "(RuntimeError: no C compiler: cc not found)" in said[0]
    assert {k: m for k, m in sys.modules.items() if k.split(".")[0] == "apf_robot"} == before


def test_the_build_asks_for_numba_only_where_numba_has_wheels(monkeypatch):
    hook_class = _hatch_build(monkeypatch)
    hb = hook_class.initialize.__globals__  # hatch_build.py's namespace
    monkeypatch.delenv("APF_ROBOT_AOT", raising=False)
    hook = hook_class()
    assert hook.dependencies() == hb["BUILD_REQUIRES"]  # this machine: glibc x86_64 CPython
    assert any(r.startswith("numba") for r in hb["BUILD_REQUIRES"])
    platforms = {  # (implementation, sys.platform, machine, libc): has wheels
        ("CPython", "linux", "x86_64", "glibc"): True,
        ("CPython", "linux", "aarch64", "glibc"): True,
        ("CPython", "linux", "x86_64", ""): False,  # musl (Alpine): no libc_ver
        ("CPython", "darwin", "arm64", ""): True,
        ("CPython", "darwin", "x86_64", ""): False,
        ("CPython", "win32", "AMD64", ""): True,
        ("CPython", "win32", "ARM64", ""): False,
        ("PyPy", "linux", "x86_64", "glibc"): False,
        ("CPython", "freebsd14", "amd64", ""): False,
    }
    for (impl, plat, machine, libc), want in platforms.items():
        monkeypatch.setattr(hb["platform"], "python_implementation", lambda i=impl: i)
        monkeypatch.setattr(hb["platform"], "machine", lambda m=machine: m)
        monkeypatch.setattr(hb["platform"], "libc_ver", lambda c=libc: (c, ""))
        monkeypatch.setattr(hb["sys"], "platform", plat)
        assert hb["numba_has_wheels"]() is want, (impl, plat, machine, libc)
        assert (hook.dependencies() == hb["BUILD_REQUIRES"]) is want
    monkeypatch.setattr(hb["sys"], "platform", "linux")
    monkeypatch.setattr(hb["platform"], "python_implementation", lambda: "CPython")
    monkeypatch.setattr(hb["platform"], "machine", lambda: "x86_64")
    monkeypatch.setattr(hb["platform"], "libc_ver", lambda: ("glibc", "2.36"))
    monkeypatch.setattr(hb["sys"], "version_info", (3, 15, 0))
    assert hb["numba_has_wheels"]()  # numba 0.68.1 has cp315 wheels
    monkeypatch.setattr(hb["sys"], "version_info", (3, 16, 0))
    assert not hb["numba_has_wheels"]()  # a Python newer than numba's wheels
    monkeypatch.setattr(hb["sys"], "version_info", (3, 11, 0))
    monkeypatch.setattr(hb["sys"], "maxsize", 2**31 - 1)
    assert not hb["numba_has_wheels"]()  # a 32-bit build


def test_APF_ROBOT_AOT_0_skips_the_compilation_and_other_values_are_refused(monkeypatch):
    hook_class = _hatch_build(monkeypatch)
    hook = hook_class()
    said = []
    hook.target_name, hook.root = "wheel", str(ROOT)
    hook.app = types.SimpleNamespace(display_info=said.append, display_warning=said.append)
    monkeypatch.setenv("APF_ROBOT_AOT", "0")
    assert hook.dependencies() == []
    data: dict = {"force_include": {}}
    hook.initialize("standard", data)  # would take half a minute if it compiled
    assert data == {"force_include": {}} and said == [
        "apf-robot: APF_ROBOT_AOT=0: kernels not compiled ahead of time"
    ]
    for bad in ("yes", "2", ""):
        # SystemExit: pip shows the backend's one line (a ValueError showed a traceback)
        monkeypatch.setenv("APF_ROBOT_AOT", bad)
        for step in (hook.dependencies, lambda: hook.initialize("standard", data)):
            with pytest.raises(SystemExit, match=r"APF_ROBOT_AOT=.*must be 1 .* or 0") as err:
                step()
            assert "\n" not in str(err.value)


def test_every_call_is_checked_whole_against_what_was_built(aot_built, key_door):
    import inspect

    for name in aot.SIGNATURES:  # one code per parameter of the kernel itself
        assert len(aot.codes(name)) == len(inspect.signature(getattr(K, name)).parameters)
    assert aot.codes("q_many")[-1] == "f8:2" and aot.codes("waterflow_many")[-1] == "i8:1"
    m, f = key_door
    before = _before(m, f)
    rows = np.array([0, 1])
    i8 = np.int64
    tail = [rows, np.zeros((2, 4)), np.zeros((2, K.ST_SIZE), i8), np.zeros((2, 10), i8),
            np.zeros((2, 4), i8), np.zeros(2, i8)]  # fmt: skip
    aot.check_call("waterflow_many", (*before, *tail))  # as run_kernel builds them
    bad = [
        (13, np.zeros(4, np.int64)),  # a 1-D path
        (10, np.zeros((2, 4), np.float32)),  # float32 draws
        (10, np.zeros((2, 8))[:, ::2]),  # strided draws
        (9, rows.astype(np.int32)),  # int32 rows
    ]
    for k, arg in bad:
        args = [*before, *tail]
        args[k] = arg
        with pytest.raises(RuntimeError, match=f"argument {k} is"):
            aot.check_call("waterflow_many", tuple(args))
    with pytest.raises(RuntimeError, match="arguments, built ahead of time for"):
        aot.check_call("waterflow_many", (*before, *tail, np.zeros((2, 1))))  # a scratch row


def test_version_says_whether_the_kernels_were_compiled_ahead_of_time(
    aot_built, monkeypatch, capsys
):
    from apf_robot import __version__
    from apf_robot.cli import main

    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert (
        capsys.readouterr().out
        == f"apf-robot {__version__} (grid kernels compiled ahead of time)\n"
    )
    monkeypatch.setattr(aot, "load", lambda: None)
    for numba, runs in ((True, "runs use numba's;"), (False, "plain Python's (numba is not")):
        monkeypatch.setattr(K, "have_numba", lambda n=numba: n)
        with pytest.raises(SystemExit):
            main(["--version"])
        out = capsys.readouterr().out
        assert out.count("\n") == 1 and "not compiled ahead of time" in out and runs in out
        assert "pip install -e ." in out and "APF_ROBOT_AOT=0" in out


def test_building_without_numba_says_what_to_install(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "numba.pycc", None)  # import fails, as without numba
    assert aot.main([]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install numba setuptools" in err


def test_run_kernel_checks_every_ahead_of_time_call(aot_built, key_door, monkeypatch):
    m, f = key_door
    checked = []
    check = aot.check_call
    monkeypatch.setattr(aot, "check_call", lambda n, a: checked.append(n) or check(n, a))
    r = run_waterflow(m, f, simulations=2, single="aot", **(KW | dict(trials=40)))
    assert r.decisions > 2 * 8192  # more than one round (blocks of at most 8,192 each)
    assert r.engine == "aot" and len(checked) >= 2 and set(checked) == {"waterflow_many"}


def test_where_numba_has_no_wheels_the_build_says_so_and_goes_on(monkeypatch):
    hook = _hatch_build(monkeypatch)()
    hb = type(hook).initialize.__globals__
    said = []
    hook.target_name, hook.root = "wheel", str(ROOT)
    hook.app = types.SimpleNamespace(display_info=said.append, display_warning=said.append)
    monkeypatch.delenv("APF_ROBOT_AOT", raising=False)
    monkeypatch.setitem(hb, "numba_has_wheels", lambda: False)
    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda n, *a: None if n == "numba" else find_spec(n, *a)
    )
    data: dict = {"force_include": {}}
    hook.initialize("standard", data)  # no compiling, no import of the tree
    assert data == {"force_include": {}} and len(said) == 1
    assert "numba publishes no wheels for this interpreter" in said[0] and "\n" not in said[0]
