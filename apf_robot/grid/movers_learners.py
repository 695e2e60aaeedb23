"""The baselines' learners among moving obstacles (issue 26 item 4; docs/changing-worlds.md
#which-commands-take-which-worlds): ``apf-robot baselines`` on a world with ``[[movers]]``.

Every learner meets the movers as the method's grid run does (`apf_robot.grid.movers`, the one
home of the timing, the covered cells and the two counts):

- **What a learner knows of movers: nothing.** It decides exactly as in the world without
  them (the same call, the same uniform number): Q-learning its epsilon-greedy action, LRTA*
  its least ``1 + h`` (and its raise of ``h(s)``, made from the world's own neighbours before
  it moves), D* Lite the first move of its shortest believed path, plain descent its least
  neighbour, the random walk its draw. None of them plans around a disc, as the method's
  field does not.
- **A wait.** If the cell the decided move enters is covered at this step (step ``k`` of the
  trial at ``k * dt_step`` seconds, ``dt_step = cell_size / max_speed``), the move is not
  taken: the agent stays, one decision and one step of the trial, counted in
  ``mover_waits``. **A learner learns nothing from a wait**, as the method's field does not:
  Q-learning makes no update for a move not taken (a wait is no transition of its world;
  updated as a stay, its Q table would keep a wall that stood there for one step), LRTA*'s
  raise is the decision's own (made before the move, on the world's neighbours), D* Lite's
  map and search see no disc (it decides the same move again at the next step, and takes it
  once the cell is clear).
- **A contact**: after each step, the agent's cell covered when its cell before the step was
  covered by none (`apf_robot.grid.movers.movers_block`'s rule, written once more here in
  `_contact` for the learners' kernels), a covered start cell at time 0 one.
- **The method** is `apf_robot.grid.movers.run_movers`, exactly ``run --mode grid``'s run;
  **the optimum** row is the breadth-first optimum of the world without movers (a lower bound:
  no disc is in its way), with no counts.

What a grid run with movers refuses, ``baselines`` refuses too
(`apf_robot.grid.movers.check_grid_movers`: an unknown or occupancy map, events with movers,
``max_speed`` 0, a mover faster than ``max_speed``).

The kernels are the learners' kernels of `apf_robot.grid.kernels` with the mover rule put in
at the move (each a copy of its learner's loop with three calls added: `_start_contact`,
`_gate`, `_contact`; the originals stay as they are, so a world without movers is run bit
for bit as before). A world with no movers never comes here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.grid.baselines import (
    QLearningParams,
    _move_cost,
    blocked_reward,
    dstar_arguments,
    dstar_memory,
    dstar_tables,
    initial_heuristic,
    plain_descent_arguments,
    q_learning_parameters,
    random_walk_arguments,
)
from apf_robot.grid.kernels import (
    _after_step,
    _best_rhs,
    _dist,
    _end,
    _shortest_path,
    _update_vertex,
)
from apf_robot.grid.movers import covered, mover_arrays, run_movers, step_seconds
from apf_robot.grid.runner import BatchResult, Tables, run_kernel, step_limits, timed
from apf_robot.grid.sensing import sense
from apf_robot.method import seeding
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import tie_scan
from apf_robot.method.space import cell_at

prange = range  # numba's prange in the compiled copies
Progress = Callable[[int], None] | None


# ------------------------------------------------------------ the mover rule (scalar code)
# mpts (3, points): every path's x, y and segment lengths; mptr (movers + 1,) int64; mdisc
# (3, movers): each path's length, speed, radius; geo (4,): cell_size, dt_step, rows, cols.


def _covered(r, c, count, mpts, mptr, mdisc, geo):
    """Whether some mover covers cell ``[r, c]`` at step ``count`` of the trial."""
    return covered(r, c, count * geo[1], geo[0], mpts[0], mpts[1], mpts[2], mptr, mdisc[0],
                   mdisc[1], mdisc[2])  # fmt: skip


def _start_contact(s, count, mpts, mptr, mdisc, geo, st):
    """Whether the agent's cell (state ``s``) is covered at step ``count``, and at a trial's
    first step a covered start counted as a contact (``st[9]``)."""
    _, r, c = cell_at(s, int(geo[2]), int(geo[3]))
    was = _covered(r, c, count, mpts, mptr, mdisc, geo)
    if count == 0 and was:
        st[9] += 1
    return was


def _gate(s, nx, count, mpts, mptr, mdisc, geo, st):
    """``nx``, or ``s`` when the decided move enters another cell covered at step ``count``:
    a wait, counted in ``st[8]``."""
    _, r, c = cell_at(s, int(geo[2]), int(geo[3]))
    _, r2, c2 = cell_at(nx, int(geo[2]), int(geo[3]))
    if (r2 != r or c2 != c) and _covered(r2, c2, count, mpts, mptr, mdisc, geo):
        st[8] += 1
        return s
    return nx


def _contact(was, nx, count, mpts, mptr, mdisc, geo, st):
    """After the step that made the trial's decisions ``count``: the agent's cell (state
    ``nx``) covered when its cell before was covered by none is a contact (``st[9]``)."""
    if not was:
        _, r2, c2 = cell_at(nx, int(geo[2]), int(geo[3]))
        if _covered(r2, c2, count, mpts, mptr, mdisc, geo):
            st[9] += 1


# ------------------------------------------------------------------- the learners' kernels


def random_walk_movers_block(nxt, blk, terminal, n_actions, start, limits, mpts, mptr, mdisc,
                             geo, us, st, out, path):  # fmt: skip
    """`apf_robot.grid.kernels.random_walk_block` among movers."""
    s, count, hits = st[0], st[2], st[3]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        was = _start_contact(s, count, mpts, mptr, mdisc, geo, st)
        action = int(us[k] * n_actions)
        if action > n_actions - 1:
            action = n_actions - 1
        nx = _gate(s, nxt[s * n_actions + action], count, mpts, mptr, mdisc, geo, st)
        if st[7]:
            path[k] = nx
        k += 1
        if blk[s * n_actions + action]:
            hits += 1
        count += 1
        _contact(was, nx, count, mpts, mptr, mdisc, geo, st)
        s, count, hits, _ = _after_step(st, out, terminal, limits, start, nx, count, hits, 0)
    st[0], st[2], st[3] = s, count, hits
    return k


def plain_descent_movers_block(nxt, terminal, nbr_u, low, pit, n_actions, start, limits, mpts,
                               mptr, mdisc, geo, us, st, out, path):  # fmt: skip
    """`apf_robot.grid.kernels.plain_descent_block` among movers (a stop at a local minimum
    is no step: no wait, no contact)."""
    s, count = st[0], st[2]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        was = _start_contact(s, count, mpts, mptr, mdisc, geo, st)
        base = s * n_actions
        action = tie_scan(nbr_u, base, n_actions, low[s], us[k])
        k += 1
        if pit[s]:
            if st[7]:
                path[k - 1] = -1
            s, count, _, _ = _end(st, out, limits, start, count, 0, 0, 0, True)
            continue
        nx = _gate(s, nxt[base + action], count, mpts, mptr, mdisc, geo, st)
        if st[7]:
            path[k - 1] = nx
        count += 1
        _contact(was, nx, count, mpts, mptr, mdisc, geo, st)
        s, count, _, _ = _after_step(st, out, terminal, limits, start, nx, count, 0, 0)
    st[0], st[2] = s, count
    return k


def lrta_movers_block(nxt, cost, terminal, h, n_actions, start, limits, mpts, mptr, mdisc, geo,
                      us, st, out, path, f):  # fmt: skip
    """`apf_robot.grid.kernels.lrta_block` among movers: the raise of ``h(s)`` is the
    decision's (the world's neighbours), then the move or a wait."""
    s, count, lifts = st[0], st[2], st[4]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        was = _start_contact(s, count, mpts, mptr, mdisc, geo, st)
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
        action = tie_scan(f, 0, n_actions, m, us[k])
        nx = _gate(s, nxt[base + action], count, mpts, mptr, mdisc, geo, st)
        if st[7]:
            path[k] = nx
        k += 1
        count += 1
        _contact(was, nx, count, mpts, mptr, mdisc, geo, st)
        s, count, _, lifts = _after_step(st, out, terminal, limits, start, nx, count, 0, lifts)
    st[0], st[2], st[4] = s, count, lifts
    return k


def q_movers_block(nxt, blk, terminal, q, reward_of, cont, n_actions, start, limits, alpha, eps,
                   mpts, mptr, mdisc, geo, us, st, out, path, negq):  # fmt: skip
    """`apf_robot.grid.kernels.q_block` (no greedy test trial) among movers: a move not
    taken (a wait) updates nothing."""
    s, count, hits = st[0], st[2], st[3]
    trials = len(limits)
    k = 0
    while k < len(us) and st[1] < trials:
        was = _start_contact(s, count, mpts, mptr, mdisc, geo, st)
        u = us[k]
        base = s * n_actions
        m = -math.inf
        for a in range(n_actions):
            if q[base + a] > m:
                m = q[base + a]
        if eps > 0:
            if u < eps:
                action = int(u / eps * n_actions)
                if action > n_actions - 1:
                    action = n_actions - 1
            else:
                for a in range(n_actions):
                    negq[a] = -q[base + a]
                action = tie_scan(negq, 0, n_actions, -m, (u - eps) / (1 - eps))
        else:
            for a in range(n_actions):
                negq[a] = -q[base + a]
            action = tie_scan(negq, 0, n_actions, -m, u)
        sa = base + action
        nx = _gate(s, nxt[sa], count, mpts, mptr, mdisc, geo, st)
        if nx != s or nxt[sa] == s:  # the move taken (or a stay of the world's own): learned
            fut = -math.inf
            for a in range(n_actions):
                if q[nx * n_actions + a] > fut:
                    fut = q[nx * n_actions + a]
            q[sa] += alpha * (reward_of[sa] + cont[nx] * fut - q[sa])
            if blk[sa]:
                hits += 1
        if st[7]:
            path[k] = nx
        k += 1
        count += 1
        _contact(was, nx, count, mpts, mptr, mdisc, geo, st)
        s, count, hits, _ = _after_step(st, out, terminal, limits, start, nx, count, hits, 0)
    st[0], st[2], st[3] = s, count, hits
    return k


def dstar_movers_block(tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque,
                       radius, n_actions, start, limits, values, places, cnxt, ccost, known,
                       found, todo, meta, mv, us, st, out, path):  # fmt: skip
    """`apf_robot.grid.kernels.dstar_block` among movers (``mv`` the tuple ``(mpts, mptr,
    mdisc, geo)``, so the call stays under 30 arguments): the search sees no disc; a move
    into a covered cell is a wait, and the same move is decided again at the next step."""
    mpts, mptr, mdisc, geo = mv
    n = len(places) // 2
    g, rhs, key1, key2 = values[0:n], values[n : 2 * n], values[2 * n : 3 * n], values[3 * n :]
    heap, pos = places[0:n], places[n:]
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    k = 0
    while k < len(us) and st[1] < trials:
        was = _start_contact(s, count, mpts, mptr, mdisc, geo, st)
        repair = False
        n_goals = 0
        if meta[3] == 0:
            meta[0] = 0
            meta[1] = 0
            meta[2] = s
            meta[3] = 1
            n_goals = len(goals)
            repair = True
        elif count == 0:
            meta[1] += int(_dist(hr, hc, meta[2], s))
            meta[2] = s
            repair = True
        seen = sense(opaque, known, hr[s], hc[s], radius, found)
        # with the map known (radius 1, every cell known) nothing is new: the edges stay
        j = -n_goals
        i = 0
        sa = -1
        while j < seen:
            if j < 0:
                u = goals[j + n_goals]
                rhs[u] = 0.0
                j += 1
            else:
                if sa < 0:
                    i = cptr[found[j]]
                if i >= cptr[found[j] + 1]:
                    j += 1
                    sa = -1
                    continue
                sa = csa[i]
                i += 1
                if cnxt[sa] == tnxt[sa] and ccost[sa] == tcost[sa]:
                    continue
                if not repair:
                    meta[1] += int(_dist(hr, hc, meta[2], s))
                    meta[2] = s
                    repair = True
                u = sa // n_actions
                c_old = ccost[sa]
                v_old = cnxt[sa]
                nx = tnxt[sa]
                c = tcost[sa]
                cnxt[sa] = nx
                ccost[sa] = c
                if terminal[u] != 1:
                    if nx == v_old and c_old > c:
                        if c + g[nx] < rhs[u]:
                            rhs[u] = c + g[nx]
                    elif rhs[u] == c_old + g[v_old]:
                        rhs[u] = _best_rhs(g, cnxt, ccost, n_actions, u)
                    elif c + g[nx] < rhs[u]:
                        rhs[u] = c + g[nx]
            _update_vertex(g, rhs, heap, pos, key1, key2, meta, hr, hc, s, u)
        if repair:
            lifts += _shortest_path(g, rhs, cnxt, ccost, pptr, psa, terminal, heap, pos, key1,
                                    key2, meta, hr, hc, n_actions, s, todo)  # fmt: skip
        base = s * n_actions
        nx = s
        if rhs[s] < math.inf:
            best = math.inf
            action = 0
            for a in range(n_actions):
                v = ccost[base + a] + g[cnxt[base + a]]
                if v < best:
                    best = v
                    action = a
            nx = tnxt[base + action]
            if tcost[base + action] == math.inf:
                hits += 1
                nx = s
        nx = _gate(s, nx, count, mpts, mptr, mdisc, geo, st)
        if record:
            path[k] = nx
        k += 1
        count += 1
        _contact(was, nx, count, mpts, mptr, mdisc, geo, st)
        s, count, hits, lifts = _after_step(st, out, terminal, limits, start, nx, count, hits,
                                            lifts)  # fmt: skip
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
    return k


def random_walk_movers_many(nxt, blk, terminal, n_actions, start, limits, mpts, mptr, mdisc, geo,
                            rows, us, st, out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = random_walk_movers_block(
            nxt, blk, terminal, n_actions, start, limits, mpts, mptr, mdisc, geo, us[j], st[i],
            out[i], path[j],
        )  # fmt: skip


def plain_descent_movers_many(nxt, terminal, nbr_u, low, pit, n_actions, start, limits, mpts,
                              mptr, mdisc, geo, rows, us, st, out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = plain_descent_movers_block(
            nxt, terminal, nbr_u, low, pit, n_actions, start, limits, mpts, mptr, mdisc, geo,
            us[j], st[i], out[i], path[j],
        )  # fmt: skip


def lrta_movers_many(nxt, cost, terminal, h, n_actions, start, limits, mpts, mptr, mdisc, geo,
                     rows, us, st, out, path, used, scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = lrta_movers_block(
            nxt, cost, terminal, h[i], n_actions, start, limits, mpts, mptr, mdisc, geo, us[j],
            st[i], out[i], path[j], scratch[j],
        )  # fmt: skip


def q_movers_many(nxt, blk, terminal, q, reward_of, cont, n_actions, start, limits, alpha, eps,
                  mpts, mptr, mdisc, geo, rows, us, st, out, path, used, scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = q_movers_block(
            nxt, blk, terminal, q[i], reward_of, cont, n_actions, start, limits, alpha, eps,
            mpts, mptr, mdisc, geo, us[j], st[i], out[i], path[j], scratch[j],
        )  # fmt: skip


def dstar_movers_many(tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque, radius,
                      n_actions, start, limits, values, places, cnxt, ccost, known, found, todo,
                      meta, mv, rows, us, st, out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = dstar_movers_block(
            tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque, radius,
            n_actions, start, limits, values[i], places[i], cnxt[i], ccost[i], known[i], found[i],
            todo[i], meta[i], mv, us[j], st[i], out[i], path[j],
        )  # fmt: skip


# ------------------------------------------------------------------------------ the runs


def mover_tables(world: Any, model: TabularModel) -> tuple[np.ndarray, ...]:
    """The movers of ``world`` as the kernels read them: ``(mpts, mptr, mdisc, geo)``."""
    a = mover_arrays(world.movers)
    space = model.grid_space
    geo = np.array(
        [float(world.param("continuous", "cell_size")), step_seconds(world), space.rows,
         space.cols], dtype=np.float64,
    )  # fmt: skip
    return (
        np.ascontiguousarray(np.stack([a.px, a.py, a.seg])),
        a.ptr,
        np.ascontiguousarray(np.stack([a.total, a.speed, a.radius])),
        geo,
    )


@E.takes_engine
def run_learners_among_movers(
    world: Any,
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    seed: int,
    max_steps: int,
    fill_speed: float,
    field_parameters: dict[str, Any] | None = None,
    q_params: QLearningParams | None = None,
    progress: Progress = None,
    engine: E.Engine = "auto",
    record_paths: bool = False,
) -> list[tuple[str, dict[str, Any], BatchResult, float]]:
    """Every learner of `apf_robot.grid.compare_learners.METHODS` but the optimum among
    ``world``'s movers (the module docstring), in that order, on the streams and with the
    parameters of the run without movers.

    Args:
        world: the world, with its ``[[movers]]`` (map known, a grid of cells).
        model: its model.
        field: the method's starting field ``(n_states,)``, which plain descent walks on.
        simulations: independent simulations per learner.
        trials: trials per simulation.
        seed: the run's seed.
        max_steps: each trial's step limit.
        fill_speed: ``v`` of eq. 8.
        field_parameters: ``rho0`` and ``quadratic_radius``, for the documents.
        q_params: Q-learning's parameters (`QLearningParams` by default).
        progress: told of finished trials.
        engine: the kernels' copy.
        record_paths: keep each trial's states (a wait repeats the state).

    Returns:
        Per learner ``(method, parameters, result, seconds)``; each result has
        ``mover_waits`` and ``mover_contacts`` ``(simulations, trials)``.

    Raises:
        WorldError: what a grid run with movers does not model
            (`apf_robot.grid.movers.check_grid_movers`).
    """
    fp = dict(field_parameters or {})
    q_params = q_params or QLearningParams()
    mv = mover_tables(world, model)  # refuses max_speed 0 (step_seconds)
    common: dict[str, Any] = dict(
        simulations=simulations, trials=trials, max_steps=max_steps, seed=seed,
        progress=progress, engine=engine,
    )  # fmt: skip
    limits = step_limits(trials, max_steps)
    n, n_a = model.n_states, model.n_actions
    runs: list[tuple[str, dict[str, Any], BatchResult, float]] = []

    def run(kernel: str, many: Any, before: tuple, purpose: int, **kw: Any) -> BatchResult:
        extra: dict[str, np.ndarray] = {}
        steps, reached, collisions, raised, stopped, failed, paths, decisions, current = run_kernel(
            model, Tables(kernel, before, scratch=kw.get("scratch", 0), many=many),
            simulations=simulations, limits=limits,
            rngs=seeding.streams(seed, simulations, purpose), progress=progress, engine=engine,
            what=world.name, extra=extra, record_paths=record_paths,
        )  # fmt: skip
        return BatchResult(
            steps, reached, collisions, raised, None, paths, decisions,
            stopped if kw.get("stops") else None, failed, current,
            mover_waits=extra["discovered"], mover_contacts=extra["obstacles_found"],
        )  # fmt: skip

    res, sec = timed(
        run_movers, world, model, field, fill_speed=fill_speed, record_paths=record_paths,
        **common,
    )  # fmt: skip
    runs.append(("waterflow", {**fp, "fill_speed": fill_speed, "max_steps": max_steps}, res, sec))

    # Q-learning: run_q_learning's tables, no test trial
    q0 = float(max(model.reward.max(), 0.0)) if q_params.optimistic else 0.0
    q = np.full((simulations, n * n_a), q0)
    reward_of = np.where(
        model.blocked, blocked_reward(model), model.reward[model.next_state]
    ).reshape(-1)
    before_q = (
        np.ascontiguousarray(model.next_state).reshape(-1),
        np.ascontiguousarray(model.blocked).reshape(-1),
        model.ends, q, reward_of, np.where(model.ends != 0, 0.0, q_params.gamma), n_a,
        int(model.start), limits, float(q_params.alpha), float(q_params.epsilon), *mv,
    )  # fmt: skip
    res, sec = timed(run, "q_movers_many", q_movers_many, before_q, seeding.Q_LEARNING,
                     scratch=n_a)  # fmt: skip
    runs.append(
        ("q_learning", {**q_learning_parameters(q_params), "max_steps": max_steps}, res, sec)
    )

    # LRTA*: run_lrta_star's tables (a failure state a blocked move)
    into_failure = model.ends[model.next_state] == 2
    nxt = np.where(into_failure, np.arange(n)[:, None], model.next_state)
    nxt = nxt.astype(model.next_state.dtype)
    for heuristic in ("manhattan", "zero"):
        h = np.array(
            np.broadcast_to(initial_heuristic(model, heuristic), (simulations, n)), order="C"
        )
        before_l = (
            np.ascontiguousarray(nxt).reshape(-1),
            np.where(into_failure, np.inf, _move_cost(model)).reshape(-1),
            model.ends, h, n_a, int(model.start), limits, *mv,
        )  # fmt: skip
        res, sec = timed(run, "lrta_movers_many", lrta_movers_many, before_l, seeding.LRTA_STAR,
                         scratch=n_a)  # fmt: skip
        params = {"heuristic": heuristic, "cost": 1, "max_steps": max_steps}
        runs.append((f"lrta_star_{heuristic}", params, res, sec))

    # D* Lite, the map known: run_dstar_lite's tables
    t = dstar_tables(model)
    memory = dstar_memory(model, t, np.ones(t.opaque.shape, dtype=bool), simulations)
    before_d = (*dstar_arguments(model, t, t.opaque, 1, limits, memory), mv)
    res, sec = timed(run, "dstar_movers_many", dstar_movers_many, before_d, seeding.DSTAR_LITE)
    params = {"cost": 1, "heuristic": "manhattan", "ties": "action order", "max_steps": max_steps}
    runs.append(("dstar_lite", params, res, sec))

    u = np.asarray(field, dtype=float)
    before_p = (*plain_descent_arguments(model, u, limits), *mv)
    res, sec = timed(run, "plain_descent_movers_many", plain_descent_movers_many, before_p,
                     seeding.PLANNER, stops=True)  # fmt: skip
    runs.append(("plain_apf", {**fp, "max_steps": max_steps}, res, sec))

    before_r = (*random_walk_arguments(model, limits), *mv)
    res, sec = timed(run, "random_walk_movers_many", random_walk_movers_many, before_r,
                     seeding.RANDOM_WALK)  # fmt: skip
    runs.append(("random_walk", {"max_steps": max_steps}, res, sec))
    return runs
