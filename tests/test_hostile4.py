"""Hostile inputs, round 4 (issue 28): map YAML and images, extreme numbers, the exponent's
limit, field files for any world name, schedulers, MiniGrid ids, bounded messages.

The corpus (tests/hostile/corpus.py, run whole by scripts/hostile_corpus.py) sends each
family's inputs to the command line in a child process with 3 GiB of address space and a
timeout, and checks exit 2 (1 for a fault after the start), one line of at most 200
characters, no traceback and nothing written; the tests below run two cases of each family,
the whole corpus (marked slow), and check in-process what the corpus cannot see."""

import socket
import threading
import time
from collections import defaultdict

import numpy as np
import pytest
from helpers import listing
from hostile.corpus import MAX_LINE, bomb_yaml, cases, map_yaml, run_case

from apf_robot.cli import main

CASES = cases()


def _sample() -> list:
    """Two cases of each family (the first two not marked slow)."""
    by_family = defaultdict(list)
    for c in CASES:
        if not c.slow and len(by_family[c.family]) < 2:
            by_family[c.family].append(c)
    return [c for group in by_family.values() for c in group]


def test_the_corpus_has_at_least_100_new_cases_in_every_family():
    families = {c.family for c in CASES}
    assert len(CASES) >= 100 and len({c.name for c in CASES}) == len(CASES)
    assert families >= {"yaml", "map numbers", "image header", "field files", "schedulers",
                        "minigrid ids", "command line", "environment"}  # fmt: skip


@pytest.mark.parametrize("case", _sample(), ids=lambda c: c.name)
def test_a_sample_of_each_family_is_refused_in_one_line(case):
    outcome = run_case(case)
    assert outcome.ok, (outcome.why, outcome.line)


@pytest.mark.slow
def test_the_whole_corpus_holds():
    """The cases the sample above does not run, two child processes at a time (each case
    has its own folder and port; most of a case's time is the child's start-up)."""
    from concurrent.futures import ThreadPoolExecutor

    sampled = {c.name for c in _sample()}
    rest = [c for c in CASES if c.name not in sampled]
    with ThreadPoolExecutor(max_workers=2) as pool:
        outcomes = list(pool.map(run_case, rest))
    failed = [(o.case.name, o.why, o.line) for o in outcomes if not o.ok]
    assert len(outcomes) == len(CASES) - len(sampled) and not failed, failed


# ------------------------------------------------------------- messages: one home, bounded


def test_cut_keeps_80_characters_and_says_the_length():
    from apf_robot.messages import cut, cut_path

    assert cut("abc") == "'abc'"
    long = "x" * 1000
    assert cut(long) == "'" + "x" * 79 + "... (1,002 characters)"  # repr adds two quotes
    assert cut(long, quote=False) == "x" * 80 + "... (1,000 characters)"
    assert cut(list(range(300_000))).endswith("... (2,288,890 characters)")  # len(repr(...))
    assert cut(10**5000) == "<a whole number of 16,610 bits>"  # past Python's 4,300 digits
    assert cut("a\nb") == "'a\\nb'"
    deep: list = []
    for _ in range(100_000):
        deep = [deep]
    assert "nested too deep" in cut(deep)
    assert cut_path("/a/" + "d" * 100 + "/m.pgm").endswith("d" * 74 + "/m.pgm")
    assert cut_path("/a/" + "d" * 100 + "/m.pgm").startswith("[109 characters] ...")


# ---------------------------------------------------------------------------- YAML


def test_the_strict_loader_refuses_aliases_duplicates_and_depth(tmp_path):
    pytest.importorskip("yaml")
    from apf_robot.errors import MapError
    from apf_robot.maze.map_read import read_yaml

    p = tmp_path / "m.yaml"
    for text, words in [
        (bomb_yaml("mode"), "an anchor (&name) is not allowed"),
        (map_yaml(mode="*x"), "an alias (*name) is not allowed"),
        (map_yaml() + "negate: 1\n", "the key 'negate' is given twice"),
        (map_yaml(origin="[[[[[0]]]]]"), "nested more than 4 levels"),
        (map_yaml(resolution="9" * 5000), "a value cannot be read"),
    ]:
        p.write_text(text)
        with pytest.raises(MapError, match=None) as err:
            read_yaml(p, "t")
        assert words in str(err.value) and len(str(err.value)) < MAX_LINE, str(err.value)
    p.write_text(map_yaml(resolution="5e-2"))  # YAML 1.2's float, as map_server reads it
    assert read_yaml(p, "t")["resolution"] == 0.05
    p.write_text(map_yaml())
    assert read_yaml(p, "t")["origin"] == [0.0, 0.0, 0.0]


def test_a_bomb_in_a_maze_env_is_refused(tmp_path):
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("yaml")
    from hostile.corpus import ROOM, world

    import apf_robot.gym  # noqa: F401  (registers apf_robot/Maze-v0)
    from apf_robot.errors import MapError

    (tmp_path / "m.pgm").write_bytes(ROOM)
    (tmp_path / "m.yaml").write_text(bomb_yaml("origin"))
    (tmp_path / "w.toml").write_text(world())
    env_id = "apf_robot/Maze-v0"  # exactly: MiniGrid, once imported, registers other *Maze-v0 ids
    with pytest.raises(MapError, match="anchor"):
        gym.make(env_id, world=str(tmp_path / "w.toml"))


# ------------------------------------------------------------- extreme map numbers


def test_the_inflation_estimate_bounds_the_real_allocation():
    # the padded map inflate() allocates, computed here from its own formula by hand:
    # rows*k + 2p + k by cols*k + 2p + k bytes, p = ceil(rp) + 2k + 2
    from apf_robot.maze.map_world import inflation_cost

    h, w, k, rp = 40, 60, 7, 3.1
    p = 4 + 14 + 2
    rows, cols = 6, 9
    pad = (rows * k + 2 * p + k) * (cols * k + 2 * p + k)
    need, steps = inflation_cost(h, w, k, rp)
    assert need >= pad and steps >= rows * cols
    # a 3 m map in cells of 1000 m was a 13.4 GiB allocation: refused from the header now
    assert inflation_cost(40, 60, 20_000, 3.1)[0] > 13 * 2**30


@pytest.mark.parametrize(
    "table, words",
    [
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ncell = 1000", "covers the whole 3 x 2 m map"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1.5]\ninflation = 100", "leaves no free cell"),
        ("start = [0.5, 0.5]\ngoal = [0.55, 0.55]", "in the same planning cell"),
        ("start = [0.5, 0.5]\ngoal = [2.5, 1e308]", "at most 1e+06 in size"),
    ],
)
def test_extreme_map_numbers_are_refused_before_the_image_is_read(tmp_path, capsys, table,
                                                                  words):  # fmt: skip
    pytest.importorskip("PIL")
    from hostile.corpus import ROOM, map_yaml, world

    (tmp_path / "m.pgm").write_bytes(ROOM)
    (tmp_path / "m.yaml").write_text(map_yaml())
    (tmp_path / "w.toml").write_text(world('yaml = "m.yaml"\n' + table))
    before = listing(tmp_path)
    t = time.monotonic()
    code = main(["info", str(tmp_path / "w.toml")])
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and words in lines[0], lines
    assert len(lines[0]) <= MAX_LINE + len(str(tmp_path)) and listing(tmp_path) == before
    assert time.monotonic() - t < 30  # a bound, not a timing: inflation=100 never ended


def test_a_bomb_header_is_refused_with_the_budget_and_no_pillow_warning(tmp_path, capsys):
    pytest.importorskip("PIL")
    import warnings

    from hostile.corpus import png_header

    from apf_robot.errors import BudgetError
    from apf_robot.maze.map_read import BYTES_PER_PIXEL, image_size

    (tmp_path / "m.png").write_bytes(png_header(20_000, 20_000))  # past Pillow's 2x limit
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # Pillow's DecompressionBombWarning would raise here
        with pytest.raises(BudgetError) as err:
            image_size(tmp_path / "m.png", "t")
    need = 20_000 * 20_000 * BYTES_PER_PIXEL  # 19.2 GB, past the 8 GB default
    assert f"needs about {need / 1e9:.3g} GB" in str(err.value), str(err.value)
    from PIL import Image

    assert Image.MAX_IMAGE_PIXELS is not None  # Pillow's own limit is restored


# ------------------------------------------------------------------ the exponent's limit


def test_a_raise_past_the_exponent_limit_stops_and_writes_nothing():
    # a two-state chain: state 0's only open neighbour is state 1 (mantissa 2^255 at the
    # top exponent); with v = 1000 the raise is 2^255 + 999 * 2^255 > 2^256, which needs the
    # exponent MAX + 1: the rule must stop there and leave both arrays untouched
    from apf_robot.method import planner
    from apf_robot.method.potentials import MAX_EXPONENT

    nxt = np.array([1, 1, 0, 0], dtype=np.int64)  # 2 states x 2 actions
    blk = np.array([0, 1, 0, 1], dtype=np.bool_)
    terminal = np.array([0, 0], dtype=np.bool_)
    mant = np.array([2.0**254, 2.0**255])
    expo = np.array([MAX_EXPONENT, MAX_EXPONENT], dtype=np.int64)
    vals = [0.0, 0.0]
    args = (nxt.data, blk.data, terminal.data, mant.data, expo.data, 2, 0, 0.5, 1000.0, vals)
    _, _, raised, status = planner.decide_scaled(*args)
    assert status == planner.EXPONENT_LIMIT and not raised
    assert expo.tolist() == [MAX_EXPONENT] * 2 and mant[0] == 2.0**254
    # one below the limit the same raise is stored, its exponent one higher, not wrapped
    expo[:] = MAX_EXPONENT - 1
    _, _, raised, status = planner.decide_scaled(*args)
    assert status == planner.OK and raised and expo[0] == MAX_EXPONENT
    assert mant[0] == 1000 * 2.0**255 * 2.0**-512  # 2^255 + 999 |2^255|, renormalised


def test_both_engines_stop_at_the_limit_at_the_same_state():
    # the grid's kernels compiled by numba and their plain-Python copy: the same run stops
    # at the same simulation, trial and state, with nothing returned
    pytest.importorskip("numba")
    from apf_robot.errors import PotentialFault
    from apf_robot.maze.world import load_world
    from apf_robot.method.potentials import MAX_EXPONENT, Potentials
    from apf_robot.runs import run_grid

    w = load_world("u_trap")
    n = w.shape[0] * w.shape[1]
    rng = np.random.default_rng(0)
    pots = Potentials(2.0 ** rng.uniform(250, 255, n), np.full(n, MAX_EXPONENT, np.int64))
    messages = []
    for engine in ("python", "numba"):
        with pytest.raises(PotentialFault) as err:
            run_grid(w, trials=2, field=pots, fill_speed=1000.0, engine=engine)
        messages.append(str(err.value))
    assert messages[0] == messages[1], messages
    assert "simulation 1, trial 1, at state " in messages[0]
    assert "passes the exponent's limit (2^62)" in messages[0]
    assert (pots.exponent == MAX_EXPONENT).all()  # the caller's field is not raised


def test_a_field_at_the_limit_round_trips_and_one_past_it_is_refused(tmp_path):
    from apf_robot.errors import FieldFileError
    from apf_robot.files.fields import load_field, save_field
    from apf_robot.method.potentials import MAX_EXPONENT, Potentials
    from apf_robot.method.space import StateSpace

    space = StateSpace(2, 3, 1)
    mant = np.array([1.0, 2.0**100, 0.0, np.inf, 3.0, 2.0**-200])
    expo = np.array([MAX_EXPONENT, MAX_EXPONENT, 0, 0, 1, MAX_EXPONENT], dtype=np.int64)
    save_field(tmp_path / "f.npz", "w", space, Potentials(mant, expo))
    back = load_field(tmp_path / "f.npz", "w", space)
    assert back.exponent.tolist() == expo.tolist() and np.array_equal(back.mantissa, mant)
    expo[0] = MAX_EXPONENT + 1
    save_field(tmp_path / "g.npz", "w", space, Potentials(mant, expo))
    with pytest.raises(FieldFileError, match=r"an exponent passes the limit 2\^62"):
        load_field(tmp_path / "g.npz", "w", space)


@pytest.mark.parametrize("name", ["n" * 3000, "名" * 2000, "a\nb" * 500, "x"])
def test_what_save_field_writes_load_field_reads_for_any_world_name(tmp_path, capsys, name):
    world = tmp_path / "w.toml"
    world.write_text(
        f"name = {name!r}\n".replace("\\n", "\\n") + 'map = """\n#####\n#S.G#\n#####\n"""\n'
        if "\n" not in name
        else 'name = "' + name.replace("\n", "\\n") + '"\nmap = """\n#####\n#S.G#\n#####\n"""\n'
    )
    assert main(["run", str(world), "--trials", "2", "--quiet", "--save-field",
                 str(tmp_path / "f.npz")]) == 0  # fmt: skip
    assert main(["run", str(world), "--trials", "2", "--quiet", "--load-field",
                 str(tmp_path / "f.npz")]) == 0  # fmt: skip
    assert capsys.readouterr().err == ""


def test_load_field_of_a_number_is_an_input_error():
    from apf_robot.errors import FieldFileError
    from apf_robot.files.fields import load_field
    from apf_robot.method.space import StateSpace

    with pytest.raises(FieldFileError, match="not int"):
        load_field(123, "w", StateSpace(1, 1, 1))


# ------------------------------------------------------------------------ schedulers


def test_a_silent_scheduler_is_given_up_within_its_timeout(tmp_path):
    from apf_robot.errors import SweepError
    from apf_robot.sweep.cluster import _reachable

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    held = []
    threading.Thread(target=lambda: held.append(srv.accept()), daemon=True).start()
    try:
        t = time.monotonic()
        with pytest.raises(SweepError, match="sent nothing within 1 s"):
            _reachable(f"tcp://127.0.0.1:{srv.getsockname()[1]}", 1.0)
        assert time.monotonic() - t < 20  # a bound: Dask's own handshake waited past 140 s
    finally:
        srv.close()


def test_a_peer_that_is_not_dask_is_named_so_and_a_dask_scheduler_passes():
    distributed = pytest.importorskip("distributed")
    from apf_robot.errors import SweepError
    from apf_robot.sweep.cluster import _reachable

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)

    def http():
        conn, _ = srv.accept()
        conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
        time.sleep(1)
        conn.close()

    threading.Thread(target=http, daemon=True).start()
    try:
        with pytest.raises(SweepError, match=r"is not a Dask scheduler \(it sent b'HTTP/1.1'\)"):
            _reachable(f"tcp://127.0.0.1:{srv.getsockname()[1]}", 5.0)
    finally:
        srv.close()
    cluster = distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0",
                                       protocol="tcp://")  # fmt: skip
    try:
        _reachable(cluster.scheduler_address, 5.0)  # a real handshake: no error
    finally:
        cluster.close()


def test_no_stored_line_without_a_parts_folder(tmp_path, capsys):
    spec = tmp_path / "s.toml"
    spec.write_text('worlds = ["u_trap"]\nseeds = [0]\ntrials = 1\n')
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    try:
        port = srv.getsockname()[1]
        srv.close()  # nothing listens now: refused at once
        code = main(["sweep", str(spec), "--scheduler", f"tcp://127.0.0.1:{port}"])
    finally:
        srv.close()
    err = capsys.readouterr().err
    assert code == 1 and "tasks are stored" not in err and len(err.strip().splitlines()) == 1


# ------------------------------------------------------------------------- MiniGrid


def test_minigrid_families_and_the_agent_on_the_goal():
    gym = pytest.importorskip("gymnasium")
    pytest.importorskip("minigrid")
    from apf_robot.errors import MinigridError
    from apf_robot.gym.minigrid import FAMILIES, check_env_id, family, from_minigrid

    assert family("MiniGrid-LavaCrossingS9N1-v0") == "LavaCrossing"
    assert family("MiniGrid-KeyCorridorS3R1-v0") == "KeyCorridor"
    assert family("MiniGrid-MultiRoom-N2-S4-v0") == "MultiRoom"
    assert family("CarRacing-v3") is None
    for bad in ("CarRacing-v3", "MiniGrid-WFC-MazeSimple-v0", "GymV26Environment-v0"):
        with pytest.raises(MinigridError, match="families: Empty,FourRooms"):
            check_env_id(bad)
    assert check_env_id("MiniGrid-LockedRoom-v0") and "LockedRoom" in FAMILIES
    env = gym.make("MiniGrid-Empty-5x5-v0", size=3)
    env.reset(seed=0)
    with pytest.raises(MinigridError, match="the agent starts on the goal"):
        from_minigrid(env)


# ----------------------------------------------------------- strict numbers on the CLI


@pytest.mark.parametrize("text", [" 4 ", "1_000", "+4e0", "\u0664", "\uff14", "4GB", ""])
def test_the_memory_variable_is_a_plain_ascii_decimal(monkeypatch, text):
    from apf_robot.budget import memory_budget
    from apf_robot.errors import InputError

    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", text)
    with pytest.raises(InputError, match="APF_ROBOT_MEMORY_GB="):
        memory_budget()
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", "0.5")
    assert memory_budget() == 500_000_000


def test_abbreviated_options_are_refused(capsys):
    assert main(["run", "u_trap", "--tri", "3", "--quiet"]) == 2
    assert "unrecognized arguments: --tri" in capsys.readouterr().err


# ------------------------------------------------------------------------ robot, gym


def test_a_robot_that_never_moves_is_stuck_after_an_hour_whatever_the_budget():
    # docs/promises.md: "the stuck detector (at most an hour without a cell change)";
    # after_s = 3600 and budget_s = 20000 ran 20,000 simulated seconds before
    from apf_robot.params import RecoveryParams, RobotParams
    from apf_robot.robot.recovery import Recovery

    rec = Recovery(RecoveryParams(after_s=3600.0, budget_s=20000.0), RobotParams(max_speed=0.0))
    assert not rec.spent(3599.9)
    assert rec.spent(3600.0)
    rec.progress(5000.0)  # a cell change starts the hour again
    assert not rec.spent(8599.9) and rec.spent(8600.0)
    short = Recovery(RecoveryParams(after_s=10.0, budget_s=600.0), RobotParams())
    assert not short.spent(609.9) and short.spent(610.0)  # the budget, as before


@pytest.mark.parametrize("noise", [0.5, [1, 2], 3])
def test_a_robot_env_noise_of_the_wrong_kind_is_an_input_error(noise):
    pytest.importorskip("gymnasium")
    from apf_robot.errors import InputError
    from apf_robot.gym.envs import RobotEnv

    with pytest.raises(InputError) as err:
        RobotEnv("u_trap", noise=noise)
    assert str(err.value).startswith(f"noise={noise!r}: must be None, a level name")


def test_render_is_budgeted(monkeypatch):
    pytest.importorskip("gymnasium")
    from apf_robot.errors import BudgetError
    from apf_robot.gym.envs import MAZE_CELL_PX
    from apf_robot.gym.render import maze_image
    from apf_robot.maze.world import load_world

    w = load_world("big_maze")  # 31x41: 1.04 MB at the peak, above the budget's 1 MB floor
    rows, cols = w.cells.shape
    img = maze_image(w, MAZE_CELL_PX, False, False)
    assert img.shape == (rows * MAZE_CELL_PX, cols * MAZE_CELL_PX, 3)
    # the estimate by hand: colours, one repeated axis and the picture, 3 bytes a pixel
    need = 3 * rows * cols * (1 + MAZE_CELL_PX + MAZE_CELL_PX**2)
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", f"{(need - 1) / 1e9:.9f}")
    with pytest.raises(BudgetError, match="render: a"):
        maze_image(w, MAZE_CELL_PX, False, False)
    monkeypatch.setenv("APF_ROBOT_MEMORY_GB", f"{(need + 1000) / 1e9:.9f}")
    assert maze_image(w, MAZE_CELL_PX, False, False).shape == img.shape
