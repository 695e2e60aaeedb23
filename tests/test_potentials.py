"""Overflow-free potentials (issue 18 items 1, 2 and 4).

The oracle is today's code (commit 70ae5e6, kept in tests/reference_grid.py): the float64
water-flow rule in numpy, run in lockstep. Wherever its field stays finite, the new planner
(mantissa + exponent, one compiled or plain-Python loop per simulation) must make the same
decisions, tie for tie, with the same draws; beyond, it must go on where float64 gave +inf.
Exactness is checked against Python's exact rationals (fractions.Fraction), independent of
the code under test.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from fractions import Fraction

import numpy as np
import pytest
import reference_grid as R

from apf_robot import engine
from apf_robot.errors import PotentialError, PotentialFault, RangeError
from apf_robot.grid import baselines as B
from apf_robot.grid import kernels, runner
from apf_robot.grid.runner import Tables, run_kernel, run_waterflow
from apf_robot.maze.generate import maze_world, serpentine_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method import seeding
from apf_robot.method.field import potential
from apf_robot.method.planner import decide_scaled
from apf_robot.method.potentials import WINDOW, Potentials, less, normalise, scaled

HAVE_NUMBA = importlib.util.find_spec("numba") is not None
needs_numba = pytest.mark.skipif(not HAVE_NUMBA, reason="numba is not installed")
# the two engines: plain Python and numba's copies (apf_robot.engine)
ENGINES = ["python", pytest.param("numba", marks=needs_numba)]


def exact(f: float, e: int) -> Fraction:
    return Fraction(f) * Fraction(2) ** (WINDOW * e)


# ------------------------------------------------------------------- the representation


def random_canonical(rng, n):
    f = rng.uniform(-1, 1, n) * 2.0 ** rng.integers(-300, 300, n)
    e = rng.integers(0, 4, n)
    out = [normalise(float(a), int(b)) for a, b in zip(f, e, strict=True)]
    return [a for a, _ in out], [b for _, b in out]


def test_normalise_is_exact_and_canonical():
    rng = np.random.default_rng(0)
    for y in rng.uniform(-1, 1, 300) * 2.0 ** rng.integers(-1000, 1000, 300):
        for e in (0, 1, 7):
            f, k = normalise(float(y), e)
            assert exact(f, k) == exact(float(y), e)
            assert (k == 0 and (abs(f) < 2.0**256)) or 2.0**-256 <= abs(f) < 2.0**256
            assert k >= 0


def test_less_is_the_exact_order():
    rng = np.random.default_rng(1)
    f, e = random_canonical(rng, 400)
    f += [0.0, math.inf, -math.inf]
    e += [0, 0, 0]
    for i in range(len(f)):
        for j in rng.integers(0, len(f), 20):
            a = exact(f[i], e[i]) if math.isfinite(f[i]) else f[i]
            b = exact(f[j], e[j]) if math.isfinite(f[j]) else f[j]
            assert less(f[i], e[i], f[j], e[j]) == (a < b), (f[i], e[i], f[j], e[j])


def test_scaled_is_exact_one_window_away_and_ordered_beyond():
    rng = np.random.default_rng(2)
    f, e = random_canonical(rng, 300)
    for a, k in zip(f, e, strict=True):
        if k == 0 and abs(a) < 2.0**-256:
            continue
        assert Fraction(scaled(a, 0)) == Fraction(a)
        assert Fraction(scaled(a, 1)) == Fraction(a) * 2**512
        assert Fraction(scaled(a, -1)) == Fraction(a) / 2**512
        assert abs(scaled(a, 2)) == math.inf and scaled(a, -2) == 0.0


def test_float64_converts_exactly_both_ways():
    rng = np.random.default_rng(3)
    x = rng.uniform(-1, 1, 2000) * 2.0 ** rng.integers(-1074, 1024, 2000)
    x = np.concatenate([x, [0.0, np.inf, -np.inf, 2.0**1023 * 1.999, 2.0**256, 2.0**768]])
    p = Potentials.from_float(x)
    for v, f, k in zip(x, p.mantissa, p.exponent, strict=True):
        if math.isfinite(v):
            assert exact(float(f), int(k)) == Fraction(v)
    assert np.array_equal(p.to_float(), x)
    assert p.fits_float().all()


def test_too_large_for_float64_is_an_error_not_inf():
    p = Potentials(np.array([1.0, 3.0]), np.array([0, 5]))
    assert not p.fits_float()[1]
    with pytest.raises(RangeError, match=r"exceed float64 \(up to 2\^2562"):
        p.to_float()
    assert p.log2()[1] == pytest.approx(math.log2(3) + 2560)


# ------------------------------------------------ one decision: the proof, checked by cases


def random_decisions(rng, count, spread):
    """Random neighbourhoods of float64 potentials, with exact ties, near-ties, values at
    the window boundaries (2^256, 2^768), zeros, negatives and blocked actions."""
    for _ in range(count):
        n_actions = int(rng.integers(1, 6))
        n = n_actions + 1
        base = 2.0 ** float(rng.integers(-spread, spread))
        kind = rng.integers(0, 4, n)
        vals = np.where(
            kind == 0,
            base,  # exact ties
            np.where(
                kind == 1,
                base * (1 + rng.uniform(-3e-12, 3e-12, n)),  # around the tie window
                base * 2.0 ** rng.uniform(-4, 4, n),
            ),
        )
        vals[rng.random(n) < 0.1] = 0.0
        vals[rng.random(n) < 0.05] *= -1
        vals[rng.random(n) < 0.1] = np.inf
        vals[rng.random(n) < 0.1] = rng.choice([2.0**256, 2.0**768, 2.0**256 * (1 - 2**-53)])
        nxt = np.arange(1, n_actions + 1, dtype=np.int64)
        blk = rng.random(n_actions) < 0.2
        terminal = np.array([rng.random() < 0.1] + [False] * n_actions)
        yield nxt, blk, terminal, vals, float(rng.random()), float(rng.choice([2.0, 1.5, 3, 0.9]))


def float64_decision(nxt, blk, terminal, field, u, v):
    """State 0's decision on float64 ``field`` by today's (70ae5e6) float64 batch rule
    (tests/reference_grid.py), state 0 being the only one with moves of its own."""
    n, n_actions = len(field), len(nxt)
    next_state = np.tile(np.arange(n)[:, None], (1, n_actions))
    next_state[0] = nxt
    blocked = np.ones((n, n_actions), bool)
    blocked[0] = blk
    planner = R.WaterFlowPlanner(next_state, blocked, np.asarray(terminal, bool), v)
    rows = field[None]
    with np.errstate(invalid="ignore", over="ignore"):
        d = planner.decide(rows, np.array([0]), np.array([0]), np.array([u]))
    field[:] = rows[0]
    return (int(d.next_state[0]), int(d.action[0]), bool(d.raised[0]), float(d.old_value[0]),
            float(d.new_value[0]))  # fmt: skip


@pytest.mark.parametrize("spread", [8, 300, 1020])
def test_one_decision_is_float64s_wherever_float64_is_finite(spread):
    rng = np.random.default_rng(spread)
    checked = 0
    for nxt, blk, terminal, vals, u, v in random_decisions(rng, 3000, spread):
        field = vals.copy()
        want = float64_decision(nxt, blk, terminal, field, u, v)
        if not math.isfinite(want[4]) and math.isfinite(want[3]):
            continue  # float64 overflowed in this very raise
        p = Potentials.from_float(vals)
        scratch = np.zeros(len(nxt))
        got = decide_scaled(nxt, blk, terminal, p.mantissa, p.exponent, len(nxt), 0, u, v, scratch)
        assert got[:3] == want[:3], (vals, u, v)
        assert got[3] == 0
        assert np.array_equal(p.to_float(), field)  # the raised value, bit for bit
        checked += 1
    assert checked > 2500


def _one_kernel_decision(kernel, nxt, blk, terminal, mant, expo, u, v):
    """One decision of the water-flow kernel at state 0 (a trial of one step): the next
    state, whether it raised, whether the action was blocked, and its status."""
    st = np.zeros(kernels.ST_SIZE, dtype=np.int64)
    st[7] = 1
    out = np.zeros(kernels.OUT_ROWS, dtype=np.int64)
    path = np.full(1, -7, dtype=np.int64)
    ends = np.asarray(terminal, dtype=np.int8)
    args = (nxt, blk.astype(bool), ends, mant, expo, len(nxt), 0,
            np.ones(1, dtype=np.int64), v, np.array([u]), st, out, path,
            np.zeros(len(nxt)))  # fmt: skip
    kernel(*(runner._views(args) if kernel is kernels.waterflow_block else args))
    return int(path[0]), bool(out[3]), bool(out[2]), int(st[5])


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
@pytest.mark.parametrize("spread", [8, 1020])
def test_the_kernels_decision_is_the_planners(compiled, spread):
    # the kernel calls decide_scaled, plain or compiled: the same next state, raise,
    # collision, status and raised value, on fields with exponents, ties, inf and NaN
    block = kernels.waterflow_block
    if compiled:
        block = engine.numba_copy(kernels.waterflow_block)
    rng = np.random.default_rng(spread)
    stops = 0
    for nxt, blk, terminal, vals, u, v in random_decisions(rng, 1500, spread):
        p = Potentials.from_float(vals)
        p.exponent[rng.random(len(vals)) < 0.3] += int(rng.integers(1, 4))
        p.mantissa[rng.random(len(vals)) < 0.02] = math.nan
        p.exponent[~np.isfinite(p.mantissa)] = 0
        p.exponent[p.mantissa == 0] = 0
        want_f, want_e = p.mantissa.copy(), p.exponent.copy()
        nx, action, raised, status = decide_scaled(
            nxt, blk, terminal, want_f, want_e, len(nxt), 0, u, v, [0.0] * len(nxt)
        )
        got_f, got_e = p.mantissa.copy(), p.exponent.copy()
        got = _one_kernel_decision(block, nxt, blk, terminal, got_f, got_e, u, v)
        assert got[3] == status, (vals, u, v)
        if status:
            stops += 1
            continue
        assert got[:3] == (nx, raised, bool(blk[action])), (vals, u, v)
        assert np.array_equal(got_f, want_f, equal_nan=True) and np.array_equal(got_e, want_e)
    assert stops > 10  # the NaN cases were met


def test_the_tie_window_keeps_its_meaning_at_any_size():
    # neighbours m, m (1 + 0.5e-12) tie and m (1 + 2e-12) does not, at 2^3 and at 2^25603
    nxt, blk, term = np.array([1, 2, 3]), np.zeros(3, bool), np.zeros(4, bool)
    for e in (0, 50):
        m = 1.5
        f = np.array([9.0, m * (1 + 2e-12), m, m * (1 + 0.5e-12)])
        e_arr = np.full(4, e)
        e_arr[0] = e + 1  # the agent's own state is far higher: no raise
        picks = {
            decide_scaled(nxt, blk, term, f.copy(), e_arr, 3, 0, u, 2.0, [0.0] * 3)[1]
            for u in (0.1, 0.9)
        }
        assert picks == {1, 2}


def test_a_raise_beyond_float64_is_exact():
    # the minimum at 1.5 x 2^(512 x 3): doubled exactly, however large
    nxt, blk, term = np.array([1]), np.zeros(1, bool), np.zeros(2, bool)
    f, e = np.array([1.0, 1.5]), np.array([0, 3])
    _, _, raised, status = decide_scaled(nxt, blk, term, f, e, 1, 0, 0.5, 2.0, [0.0])
    assert raised and status == 0
    assert exact(f[0], int(e[0])) == 3 * Fraction(2) ** 1536


# ------------------------------------------------------------------------- whole runs


def worlds():
    out = {name: load_world(name) for name in ("key_door", "u_trap", "open_room", "serpentine")}
    out["big_maze"] = load_world("big_maze")
    out["maze 21x21 perfect"] = maze_world(21, 21, seed=3, loops=0)
    out["maze 25x31 loops"] = maze_world(25, 31, seed=11, loops=6)
    out["serpentine 40x11"] = parse_world(serpentine_text(40, 11), source="serpentine 40x11")
    return out


WORLDS = worlds()


def gym_models():
    gym = pytest.importorskip("gymnasium")
    from apf_robot.gym import from_gymnasium

    return {
        "FrozenLake 4x4": from_gymnasium(
            gym.make("FrozenLake-v1", map_name="4x4", is_slippery=False)
        ),
        "FrozenLake 8x8": from_gymnasium(
            gym.make("FrozenLake-v1", map_name="8x8", is_slippery=False)
        ),
        "CliffWalking": from_gymnasium(gym.make("CliffWalking-v1")),
    }


def assert_same(a, b, what):
    for name in ("steps", "reached", "collisions", "raised"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), (what, name)
    assert a.decisions == b.decisions, what
    for pa, pb in zip(a.paths, b.paths, strict=True):
        for x, y in zip(pa, pb, strict=True):
            assert np.array_equal(x, y), what


def model_of(name):
    if name in WORLDS:
        m = maze_model(WORLDS[name])
    else:
        m = gym_models()[name]
    return m, potential(m)


SIZES = {"serpentine 40x11": (1, 6, 1000), "big_maze": (1, 2, 2000)}
FILLS = {"key_door", "u_trap", "serpentine", "big_maze", "serpentine 40x11", "CliffWalking"}


@pytest.mark.parametrize("name", [*WORLDS, "FrozenLake 4x4", "FrozenLake 8x8", "CliffWalking"])
def test_identical_decisions_to_todays_float64_planner(name):
    """Seeds 0-9 (two simulations each), every bundled world, generated mazes, a
    serpentine, Gymnasium's models: the same steps, paths, raises and learned field."""
    m, f = model_of(name)
    sims, trials, max_steps = SIZES.get(name, (2, 4, 1000))
    raised = 0
    for seed in range(10):
        kw = dict(simulations=sims, trials=trials, max_steps=max_steps, seed=seed)
        kw |= dict(fill_speed=2.0, record_paths=True)
        ref = R.run_waterflow(m, f, **kw)
        assert np.isfinite(ref.fields[~np.isinf(np.broadcast_to(f, ref.fields.shape))]).all()
        new = run_waterflow(m, f, engine="python", **kw)
        assert_same(new, ref, (name, seed))
        assert np.array_equal(new.fields, ref.fields), (name, seed)
        raised += ref.raised.sum()
    assert raised > 0 or name not in FILLS  # long enough to fill local minima


@needs_numba
@pytest.mark.parametrize("name", ["key_door", "maze 25x31 loops", "CliffWalking"])
def test_compiled_batches_are_the_plain_python_loops_bit_for_bit(name):
    m, f = model_of(name)
    kw = dict(simulations=4, trials=8, max_steps=2000, seed=5, fill_speed=2.0, record_paths=True)
    py = run_waterflow(m, f, engine="python", **kw)
    assert py.engine == "python"
    for parallel in (True, False):
        jit = run_waterflow(m, f, engine="numba", parallel=parallel, **kw)
        assert jit.engine == "numba"
        assert_same(jit, py, (name, parallel))
        assert py.potentials.equal(jit.potentials)


def overflowing():
    """A 20x7 serpentine with v = 1000: every fill multiplies by about 2^10, so float64
    gives out (2^1024) before the field settles (the new one peaks near 2^1147)."""
    m = maze_model(parse_world(serpentine_text(20, 7), source="s"))
    return m, potential(m)


@functools.cache
def overflow_reference(trials):
    m, f = overflowing()
    return R.run_waterflow(m, f, trials=trials, **OVERFLOW_KW)


OVERFLOW_KW = dict(simulations=1, max_steps=400, seed=0, fill_speed=1000.0, record_paths=True)


@pytest.mark.filterwarnings("ignore:overflow encountered")
@pytest.mark.parametrize("engine", ENGINES)
def test_same_decisions_until_float64_overflows_then_it_goes_on(engine):
    m, f = overflowing()
    kw = OVERFLOW_KW
    trials = 90
    ref = overflow_reference(trials)
    new = run_waterflow(m, f, trials=trials, engine=engine, **kw)
    differ = [t for t in range(trials) if not np.array_equal(new.paths[0][t], ref.paths[0][t])]
    assert differ, "float64 should have parted from the exact planner"
    d = differ[0]  # 0-based: trials 0 .. d-1 are identical, path for path
    assert np.array_equal(new.steps[0, :d], ref.steps[0, :d])
    # and they part only in the trial where float64 overflows: its field is finite before
    before = overflow_reference(d).fields[0]
    upto = overflow_reference(d + 1).fields[0]
    open_ = ~np.isinf(f)
    assert np.isfinite(before[open_]).all() and np.isinf(upto[open_]).any()
    # float64 is then stuck on +inf cells; the new planner keeps learning and settles
    pots = new.potentials[0]
    assert pots.max_log2() > 1024 and np.isfinite(pots.log2()[open_]).all()
    assert new.reached[0, -10:].all() and (new.steps[0, -10:] == m.optimal_steps).all()
    assert not (ref.steps[0, -10:] == m.optimal_steps).all()
    with pytest.raises(RangeError):
        new.fields  # noqa: B018 - asking for float64 is an error, never a silent inf


# ----------------------------------------------------------------- never silent (item 2)


def test_a_nan_in_the_starting_field_is_refused_before_the_run():
    m, f = model_of("key_door")
    f = f.copy()
    f[100] = np.nan
    with pytest.raises(PotentialError, match="NaN or -inf at 1 place"):
        run_waterflow(m, f, simulations=1, trials=1, max_steps=10, seed=0)


@pytest.mark.parametrize("engine", ENGINES)
def test_a_nan_met_in_a_run_stops_it_naming_simulation_trial_and_state(engine):
    # bypass the start check: a NaN two cells from the start on u_trap's corridor
    m, f = model_of("u_trap")
    pots = Potentials.from_float(np.broadcast_to(f, (2, m.n_states)))
    nbr = int(m.next_state[m.start][~m.blocked[m.start]][0])
    pots.mantissa[1, nbr] = np.nan
    before = (
        np.ascontiguousarray(m.next_state).reshape(-1),
        np.ascontiguousarray(m.blocked).reshape(-1),
        m.terminal,
        pots.mantissa,
        pots.exponent,
        m.n_actions,
        int(m.start),
        runner.step_limits(3, 100),
        2.0,
    )
    with pytest.raises(PotentialFault) as err:  # a fault after the start: exit 1
        run_kernel(
            m,
            Tables("waterflow_many", before, scratch=m.n_actions),
            simulations=2,
            limits=runner.step_limits(3, 100),
            rngs=seeding.streams(0, 2, seeding.PLANNER),
            engine=engine,
        )
    msg = str(err.value)
    assert "simulation 2, trial 1" in msg and f"state {m.start} (row " in msg and "NaN" in msg


# ------------------------------------------------------ every learner compiled (item 4)

LEARNERS = {
    "random walk": lambda m, f, **kw: B.run_random_walk(m, **kw),
    "plain descent": lambda m, f, **kw: B.run_plain_apf(m, f, **kw),
    "lrta manhattan": lambda m, f, **kw: B.run_lrta_star(m, heuristic="manhattan", **kw),
    "lrta zero": lambda m, f, **kw: B.run_lrta_star(m, heuristic="zero", **kw),
    "lrta route": lambda m, f, **kw: B.run_lrta_star(m, heuristic="manhattan_route", **kw),
    "q": lambda m, f, **kw: B.run_q_learning(m, **kw),
    "q eps": lambda m, f, **kw: B.run_q_learning(
        m, params=B.QLearningParams(epsilon=0.1, alpha=0.5), **kw
    ),
}
REF = {
    "random walk": lambda m, f, **kw: R.run_random_walk(m, **kw),
    "plain descent": lambda m, f, **kw: R.run_plain_apf(m, f, **kw),
    "lrta manhattan": lambda m, f, **kw: R.run_lrta_star(m, heuristic="manhattan", **kw),
    "lrta zero": lambda m, f, **kw: R.run_lrta_star(m, heuristic="zero", **kw),
    "lrta route": lambda m, f, **kw: R.run_lrta_star(m, heuristic="manhattan_route", **kw),
    "q": lambda m, f, **kw: R.run_q_learning(m, params=B.QLearningParams(), **kw),
    "q eps": lambda m, f, **kw: R.run_q_learning(
        m, params=B.QLearningParams(epsilon=0.1, alpha=0.5), **kw
    ),
}
TEST_TRIAL = {"lrta manhattan", "lrta zero", "lrta route", "q", "q eps"}


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("learner", LEARNERS)
@pytest.mark.parametrize("name", ["key_door", "maze 21x21 perfect", "FrozenLake 8x8"])
def test_every_learner_makes_todays_decisions(name, learner, engine):
    m, f = model_of(name)
    kw = dict(simulations=3, trials=4, max_steps=1500, seed=7, record_paths=True)
    if learner in TEST_TRIAL:
        kw["test_step_limit"] = 200
    ref = REF[learner](m, f, **kw)
    new = LEARNERS[learner](m, f, engine=engine, **kw)
    assert_same(new, ref, (name, learner))
    if ref.stopped is not None:
        assert np.array_equal(new.stopped, ref.stopped)


def _decide_scaled_block(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, us, st,
                         out, path, vals):  # fmt: skip
    """The water-flow block written here, in plain Python: a loop calling decide_scaled
    with its own trial bookkeeping (the oracle for the next test: the kernel's, plain and
    compiled, must do exactly this)."""
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        nx, action, up, status = decide_scaled(
            nxt, blk, terminal, mant, expo, n_actions, s, us[k], v, vals
        )
        if status != 0:
            st[5], st[6] = status, s
            break
        if st[7]:
            path[k] = nx
        k += 1
        hits += bool(blk[s * n_actions + action])
        lifts += bool(up)
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limits[st[1]]:
            t = st[1]
            for row, x in enumerate((count, end == 1, hits, lifts, 2 if end == 2 else 0)):
                out[row * trials + t] = x
            s, count, hits, lifts = start, 0, 0, 0
            st[1] += 1
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
    return k


def _random_case(rng):
    n, n_actions = int(rng.integers(2, 9)), int(rng.integers(1, 5))
    nxt = rng.integers(0, n, size=n * n_actions).astype(np.int64)
    blk = rng.random(n * n_actions) < 0.3
    ends = np.zeros(n, dtype=np.int8)
    ends[rng.random(n) < 0.15] = 1
    ends[rng.random(n) < 0.1] = 2
    ends[0] = 0
    kind = rng.integers(0, 8, n)
    wide = rng.normal(0, 1, n) * 10.0 ** rng.integers(-300, 300, n)
    vals = np.select(
        [kind == 0, kind == 1, kind == 2, kind == 3],
        [0.0, -0.0, np.inf, rng.choice([1.0, 2.0, -1.0], n)],
        wide,
    )
    if rng.random() < 0.05:
        vals[rng.integers(0, n)] = math.nan
    p = Potentials.from_float(vals)
    lift = (rng.random(n) < 0.2) & np.isfinite(p.mantissa) & (np.abs(p.mantissa) >= 2.0**-256)
    p.exponent[lift] += rng.integers(1, 4, int(lift.sum()))
    return nxt, blk, ends, p, n_actions


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_the_kernel_runs_like_a_loop_of_decide_scaled_across_trials_and_blocks(compiled):
    # several trials, numbers cut into random blocks (the state resumes between them),
    # goals, failure states, NaN stops, signed zeros, exponents and other fill speeds
    block = kernels.waterflow_block
    if compiled:
        block = engine.numba_copy(kernels.waterflow_block)
    rng = np.random.default_rng(1)
    stops = 0
    for _ in range(800):
        nxt, blk, ends, p, n_actions = _random_case(rng)
        v = float(rng.choice([2.0, 0.5, 1.5, 1000.0, 1.0]))
        trials = int(rng.integers(1, 5))
        limits = rng.integers(1, 12, trials).astype(np.int64)
        total = int(rng.integers(1, 60))
        us = rng.random(total)
        cuts = [*np.sort(rng.integers(0, total + 1, int(rng.integers(0, 5)))).tolist(), total]
        runs = []
        for impl in (_decide_scaled_block, block):
            mant, expo = p.mantissa.copy(), p.exponent.copy()
            st = np.zeros(kernels.ST_SIZE, np.int64)
            st[7] = 1
            out = np.zeros(kernels.OUT_ROWS * trials, np.int64)
            paths, lo = [], 0
            for hi in cuts:
                if st[1] >= trials or st[5] != 0 or hi <= lo:
                    continue
                seg = us[lo:hi]
                path = np.full(len(seg), -9, np.int64)
                args = (nxt, blk, ends, mant, expo, n_actions, 0, limits, v, seg, st, out, path,
                        np.zeros(n_actions))  # fmt: skip
                used = impl(*(runner._views(args) if not compiled else args))
                paths.append(path[:used].tolist())
                lo += used
            runs.append((mant, expo, st, out, paths))
        (ma, ea, sa, oa, pa), (mb, eb, sb, ob, pb) = runs
        assert np.array_equal(ma, mb, equal_nan=True) and np.array_equal(ea, eb)
        assert np.array_equal(np.signbit(ma), np.signbit(mb))
        assert np.array_equal(sa, sb) and np.array_equal(oa, ob) and pa == pb
        stops += sa[5] != 0
    assert stops > 10
