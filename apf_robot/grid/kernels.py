"""Every grid learner as one plain scalar loop per simulation, compiled by numba when it is
installed, the same loop in plain Python otherwise.

A *block* function advances one simulation by one decision per uniform number in ``us``
until the numbers or the simulation's trials run out, and returns how many it used. Its
state between blocks lives in ``st`` (int64, :data:`ST_SIZE`): the agent's state, its trial,
the decisions (steps) of the trial so far, its collisions and raises, then a status and the
state where a run stopped (:data:`apf_robot.method.planner.OK` while all is well), and
whether to record the path (1) or not (0: ``path`` may then have a single column).
``out`` (int64 ``(OUT_ROWS * trials,)``) receives each finished trial's steps, reached
(0/1), collisions, raises and how it stopped short (0 it did not, 1 plain descent's local
minimum, 2 it entered a failure state: outcome ``failed``); ``path``, when
recorded, the state after each decision (``-1`` for a stop, a decision but not a step).

A *many* function runs the blocks of several simulations, one per row of its 2-D
arguments, over ``prange`` (numba spreads them over the cores; in plain Python it is
``range``). The rows are independent: simulation ``i`` reads only row ``i`` and the model's
shared tables, so the order, the batch and the core count never change a result. Each
decision takes the next number of its simulation's own stream, as the lockstep batches
did, so results are the same as theirs, seed for seed.

Every kernel reads ``terminal`` as :attr:`TabularModel.ends
<apf_robot.method.model.TabularModel.ends>` (int8: 0 go on, 1 a goal, 2 a failure state;
a bool goal mask reads the same): entering a state with a nonzero entry ends the trial.

The tie rule, eq. 8's raise and the overflow-free potentials' arithmetic are the ones in
:mod:`apf_robot.method.planner` and :mod:`apf_robot.method.potentials`, compiled into the
kernels (see :func:`compiled`). The water-flow decision itself is
:func:`~apf_robot.method.planner.decide_scaled`'s, written out in :func:`waterflow_block`
for speed (its docstring says why, and which test holds them equal).
"""

from __future__ import annotations

import functools
import hashlib
import math
import sys
import types
from pathlib import Path
from typing import Any

from apf_robot.method import planner as _planner
from apf_robot.method import potentials as _potentials
from apf_robot.method.planner import NAN_NEIGHBOUR, NOT_FINITE, OK, fill, tie_pick, tie_threshold
from apf_robot.method.potentials import less, normalise, scaled

ST_SIZE = 8  # state, trial, count, hits, lifts, status, state where it stopped, record
OUT_ROWS = 5  # steps, reached, collisions, raised, stopped (1 local minimum, 2 failed)

prange = range  # numba's prange in the compiled copies


def _finish(st, out, trials, count, hits, lifts, end, stop):
    """Write trial ``st[1]``'s results; ``end`` is ``ends`` of the state it ended in (1 a
    goal, 2 a failure state), ``stop`` whether plain descent stopped at a local minimum."""
    t = st[1]
    out[0 * trials + t] = count
    out[1 * trials + t] = 1 if end == 1 else 0
    out[2 * trials + t] = hits
    out[3 * trials + t] = lifts
    out[4 * trials + t] = 1 if stop else (2 if end == 2 else 0)


def _at_scale(nxt, blk, mant, expo, k, em, wide):
    """Neighbour ``k``'s potential at the scale ``2^(-512 em)`` of the lowest one (``+inf``
    when the action is blocked); ``wide`` False: every open neighbour's exponent is 0."""
    if blk[k]:
        return math.inf
    nb = nxt[k]
    if wide:
        return scaled(mant[nb], expo[nb] - em)
    return mant[nb]


def waterflow_block(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, us, st, out, path):
    """The water-flow method (eq. 8) on overflow-free potentials ``mant``/``expo``.

    Each decision is :func:`apf_robot.method.planner.decide_scaled`'s, written out here
    rather than called: compiled, the call (inlined or not) made a decision about twice as
    slow (about 120 against 60 ns on ``key_door``, one core, thread CPU time), and this loop
    is where the grid's time goes. Its scalar pieces are the planner's and the potentials'
    own (:func:`~apf_robot.method.potentials.less`, ``scaled``, ``normalise``,
    :func:`~apf_robot.method.planner.tie_threshold`, ``tie_pick``), and
    ``tests/test_potentials.py`` checks this loop against ``decide_scaled`` decision by
    decision on fields with ties, infinities, NaN and large exponents.
    """
    s, t, count, hits, lifts = st[0], st[1], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    limit = limits[t] if t < trials else 0
    k = 0
    n_us = len(us)
    while k < n_us and t < trials:
        base = s * n_actions
        # the lowest open neighbour, compared exactly as (exponent, mantissa)
        fm = math.inf
        em = 0
        wide = False  # some open neighbour has a nonzero exponent
        for a in range(n_actions):
            if not blk[base + a]:
                nb = nxt[base + a]
                f = mant[nb]
                if f != f:
                    st[5] = NAN_NEIGHBOUR
                    st[6] = s
                    break
                e = expo[nb]
                if e != 0:
                    wide = True
                if e == em:
                    if f < fm:
                        fm = f
                elif less(f, e, fm, em):
                    fm = f
                    em = e
        if st[5] != OK:
            break
        # ties at the minimum's scale, read before any raise is written
        thr = tie_threshold(fm)
        n_ties = 0
        for a in range(n_actions):
            if _at_scale(nxt, blk, mant, expo, base + a, em, wide) <= thr:
                n_ties += 1
        action = 0
        if n_ties > 0:
            pick = tie_pick(us[k], n_ties)
            seen = 0
            for a in range(n_actions):
                if _at_scale(nxt, blk, mant, expo, base + a, em, wide) <= thr:
                    if seen == pick:
                        action = a
                        break
                    seen += 1
        # eq. 8: a local minimum is raised above its lowest neighbour
        finite = math.isfinite(fm)
        up = False
        if finite and not terminal[s]:
            fc = mant[s]
            ec = expo[s]
            if less(fc, ec, fm, em):
                y, e = normalise(fill(fm, fc, v), ec if fm == 0 else em)
                if not math.isfinite(y):
                    st[5] = NOT_FINITE
                    st[6] = s
                    break
                mant[s] = y
                expo[s] = e
                up = True
        nx = nxt[base + action] if finite else s
        if record:
            path[k] = nx
        k += 1
        if blk[base + action]:
            hits += 1
        if up:
            lifts += 1
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limit:
            st[1] = t
            _finish(st, out, trials, count, hits, lifts, end, False)
            s, count, hits, lifts = start, 0, 0, 0
            t += 1
            if t < trials:
                limit = limits[t]
    st[0], st[1], st[2], st[3], st[4] = s, t, count, hits, lifts
    return k


def random_walk_block(nxt, blk, terminal, n_actions, start, limits, us, st, out, path):
    """A uniform random walk: action ``floor(u A)``, blocked ones included (a collision)."""
    s, count, hits = st[0], st[2], st[3]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        action = int(us[k] * n_actions)
        if action > n_actions - 1:
            action = n_actions - 1
        nx = nxt[s * n_actions + action]
        if st[7]:
            path[k] = nx
        k += 1
        if blk[s * n_actions + action]:
            hits += 1
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limits[st[1]]:
            _finish(st, out, trials, count, hits, 0, end, False)
            s, count, hits = start, 0, 0
            st[1] += 1
    st[0], st[2], st[3] = s, count, hits
    return k


def _argmin_ties(vals, base, n_actions, m, u):
    """The action the tie rule picks among ``vals[base:base + A]`` with minimum ``m``."""
    thr = tie_threshold(m)
    n_ties = 0
    for a in range(n_actions):
        if vals[base + a] <= thr:
            n_ties += 1
    if n_ties == 0:
        return 0
    pick = tie_pick(u, n_ties)
    seen = 0
    for a in range(n_actions):
        if vals[base + a] <= thr:
            if seen == pick:
                return a
            seen += 1
    return 0


def plain_descent_block(nxt, terminal, nbr_u, low, pit, n_actions, start, limits, us, st, out,
                        path):  # fmt: skip
    """Steepest descent on a fixed field: ``nbr_u`` ``(n * A,)`` the neighbours' potentials
    (``+inf`` when blocked), ``low`` their minimum, ``pit`` the strict local minima (where a
    trial ends, as a decision that is not a step)."""
    s, count = st[0], st[2]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        base = s * n_actions
        action = _argmin_ties(nbr_u, base, n_actions, low[s], us[k])
        k += 1
        if pit[s]:
            if st[7]:
                path[k - 1] = -1
            _finish(st, out, trials, count, 0, 0, 0, True)
            s, count = start, 0
            st[1] += 1
            continue
        nx = nxt[base + action]
        if st[7]:
            path[k - 1] = nx
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limits[st[1]]:
            _finish(st, out, trials, count, 0, 0, end, False)
            s, count = start, 0
            st[1] += 1
    st[0], st[2] = s, count
    return k


def lrta_block(nxt, cost, terminal, h, n_actions, start, limits, us, st, out, path, f):
    """LRTA* with unit costs on heuristic table ``h`` (learned in place); ``cost`` ``(n * A,)``
    is 1 or ``+inf`` (blocked), ``f`` an ``(A,)`` scratch row."""
    s, count, lifts = st[0], st[2], st[4]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        base = s * n_actions
        m = math.inf
        for a in range(n_actions):
            f[a] = h[nxt[base + a]] + cost[base + a]
            if f[a] < m:
                m = f[a]
        cur = h[s]
        up = m > cur and math.isfinite(m)
        if up:
            h[s] = m
            lifts += 1
        action = _argmin_ties(f, 0, n_actions, m, us[k])
        nx = nxt[base + action]
        if st[7]:
            path[k] = nx
        k += 1
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limits[st[1]]:
            _finish(st, out, trials, count, 0, lifts, end, False)
            s, count, lifts = start, 0, 0
            st[1] += 1
    st[0], st[2], st[4] = s, count, lifts
    return k


def q_block(nxt, blk, terminal, q, reward_of, cont, n_actions, start, limits, alpha, eps,
            greedy_trial, us, st, out, path, negq):  # fmt: skip
    """Tabular Q-learning, epsilon-greedy, on table ``q`` ``(n * A,)`` (learned in place);
    trial ``greedy_trial`` (the test trial) and later ones are greedy. Ties between greedy
    actions are the tie rule on the negated values (``negq``, an ``(A,)`` scratch row):
    ``-Q <= -max + 1e-12 |max|`` is exactly ``Q >= max - 1e-12 |max|``."""
    s, count, hits = st[0], st[2], st[3]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        u = us[k]
        base = s * n_actions
        m = -math.inf
        for a in range(n_actions):
            if q[base + a] > m:
                m = q[base + a]
        e = eps if st[1] < greedy_trial else 0.0
        if eps > 0:
            if u < e:
                action = int(u / e * n_actions)
                if action > n_actions - 1:
                    action = n_actions - 1
            else:
                for a in range(n_actions):
                    negq[a] = -q[base + a]
                action = _argmin_ties(negq, 0, n_actions, -m, (u - e) / (1 - e))
        else:
            for a in range(n_actions):
                negq[a] = -q[base + a]
            action = _argmin_ties(negq, 0, n_actions, -m, u)
        sa = base + action
        nx = nxt[sa]
        fut = -math.inf
        for a in range(n_actions):
            if q[nx * n_actions + a] > fut:
                fut = q[nx * n_actions + a]
        q[sa] += alpha * (reward_of[sa] + cont[nx] * fut - q[sa])
        if st[7]:
            path[k] = nx
        k += 1
        if blk[sa]:
            hits += 1
        count += 1
        s = nx
        end = terminal[nx]
        if end != 0 or count >= limits[st[1]]:
            _finish(st, out, trials, count, hits, 0, end, False)
            s, count, hits = start, 0, 0
            st[1] += 1
    st[0], st[2], st[3] = s, count, hits
    return k


# ------------------------------------------------------------- several simulations at once
# Row j of the 2-D arguments belongs to simulation rows[j]; used[j] receives its count.


def waterflow_many(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, rows, us, st,
                   out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = waterflow_block(
            nxt, blk, terminal, mant[i], expo[i], n_actions, start, limits, v, us[j], st[i],
            out[i], path[j],
        )  # fmt: skip


def random_walk_many(nxt, blk, terminal, n_actions, start, limits, rows, us, st, out, path, used):
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = random_walk_block(
            nxt, blk, terminal, n_actions, start, limits, us[j], st[i], out[i], path[j]
        )


def plain_descent_many(nxt, terminal, nbr_u, low, pit, n_actions, start, limits, rows, us, st,
                       out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = plain_descent_block(
            nxt, terminal, nbr_u, low, pit, n_actions, start, limits, us[j], st[i], out[i],
            path[j],
        )  # fmt: skip


def lrta_many(nxt, cost, terminal, h, n_actions, start, limits, rows, us, st, out, path, used,
              scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = lrta_block(
            nxt, cost, terminal, h[i], n_actions, start, limits, us[j], st[i], out[i], path[j],
            scratch[j],
        )  # fmt: skip


def q_many(nxt, blk, terminal, q, reward_of, cont, n_actions, start, limits, alpha, eps,
           greedy_trial, rows, us, st, out, path, used, scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = q_block(
            nxt, blk, terminal, q[i], reward_of, cont, n_actions, start, limits, alpha, eps,
            greedy_trial, us[j], st[i], out[i], path[j], scratch[j],
        )  # fmt: skip


MANY = ("waterflow_many", "random_walk_many", "plain_descent_many", "lrta_many", "q_many")

# The scalar functions each kernel calls, by module: compiled into the kernels.
_HELPERS = (
    (_potentials, ("normalise", "scaled", "less")),
    (_planner, ("tie_threshold", "tie_pick", "fill")),
)
_BLOCKS = (
    "_finish",
    "_at_scale",
    "_argmin_ties",
    "waterflow_block",
    "random_walk_block",
    "plain_descent_block",
    "lrta_block",
    "q_block",
)

_COMPILED: dict[str, object] = {}


@functools.cache
def have_numba() -> bool:
    """Whether numba can be imported (asked once: a failed import is not cached by Python)."""
    import importlib.util

    return importlib.util.find_spec("numba") is not None


def numba_loaded() -> bool:
    """Whether numba is imported in this process already (its start-up is then paid)."""
    return "numba" in sys.modules


_SKIP_BLAS_PROBE = False


def skip_blas_probe() -> None:
    """Let this process's first numba load skip numba's BLAS probe (:func:`_import_numba`).

    For a process that runs no numba code of its own: the command line calls it
    (:func:`apf_robot.cli.main`); a program that imports apf-robot as a library does not
    get it unless it asks."""
    global _SKIP_BLAS_PROBE
    _SKIP_BLAS_PROBE = True


def _import_numba() -> types.ModuleType:
    """numba, imported without its BLAS probe once :func:`skip_blas_probe` was called.

    numba's first compile or cache load imports ``numba.np.arraymath``, which imports
    ``scipy.linalg`` (when SciPy is installed) only to choose how ``np.correlate`` and
    ``np.convolve`` take inner products. These kernels use neither, and the probe costs a
    fresh process about 0.3 s (measured on this project's 2-core machine), a fifth of a
    whole ``table1`` command. With the probe skipped, ``scipy.linalg.cython_blas`` is
    hidden during that one import, so numba's answer is "no BLAS" for the rest of the
    process: numba code of the same process would take those two functions' inner products
    with numba's plain loop (last bits may differ from BLAS), and numba's disk cache would
    keep such a compilation for later processes. Other threads importing SciPy in that
    moment would fail. That is why only the command line, which runs nothing else, skips
    it; the Python API leaves numba alone.
    """
    if (
        _SKIP_BLAS_PROBE
        and "numba.np.arraymath" not in sys.modules
        and "scipy.linalg" not in sys.modules
    ):
        sys.modules["scipy.linalg.cython_blas"] = None  # type: ignore[assignment]
        try:
            import numba.np.arraymath  # noqa: F401
        finally:
            del sys.modules["scipy.linalg.cython_blas"]
    import numba

    return numba


@functools.cache
def source_tag() -> str:
    """A hash of the source compiled into the kernels (this module, the planner and the
    potentials): the name of every compiled copy derives from it (:func:`numba_copies`,
    :func:`apf_robot.grid.aot.module_name`), so a changed rule never runs from a stale
    compilation."""
    files = (_planner.__file__, _potentials.__file__, __file__)
    return hashlib.sha1(b"".join(Path(f).read_bytes() for f in files)).hexdigest()[:12]


def numba_copies(parallel: bool, cache: bool = True) -> dict[str, Any]:
    """numba dispatchers of every kernel in :data:`MANY`, each calling numba copies of the
    scalar functions it uses; ``parallel`` compiles the kernels' ``prange``, ``cache``
    keeps compilations in numba's disk cache. ImportError without numba.

    numba's disk cache notices changes only in the file of the function it compiles, and
    these kernels have the planner's rule and the potentials compiled into them; so every
    copy's cache key (its name) carries :func:`source_tag`.
    """
    numba = _import_numba()
    tag = source_tag()
    env: dict[str, object] = {}

    def jit(fn, par=False):
        glob = dict(fn.__globals__, **env)
        if par:
            glob["prange"] = numba.prange
        copy = types.FunctionType(fn.__code__, glob, fn.__name__)
        copy.__qualname__ = f"{fn.__name__}_{tag}{'_par' if par else ''}"
        copy.__module__ = fn.__module__
        return numba.njit(cache=cache, parallel=par)(copy)

    for module, names in _HELPERS:
        for n in names:
            env[n] = jit(getattr(module, n))
    for n in _BLOCKS:
        env[n] = jit(globals()[n])
    return {n: jit(globals()[n], par=parallel) for n in MANY}


def compiled(name: str, parallel: bool = True):
    """The numba-compiled copy of kernel ``name`` (one of :data:`MANY`), from numba's disk
    cache when it holds one (:func:`numba_copies`); ``parallel`` spreads its simulations
    over the cores. ImportError without numba."""
    key = f"{name}/{parallel}"
    if key not in _COMPILED:
        for n, dispatcher in numba_copies(parallel).items():
            _COMPILED[f"{n}/{parallel}"] = dispatcher
    return _COMPILED[key]
