"""Every grid learner as one plain scalar loop per simulation, run by the engine
(`apf_robot.engine`): compiled by numba, or as plain Python.

A *block* function advances one simulation by one decision per uniform number in ``us``
until the numbers or the simulation's trials run out, and returns how many it used. Its
state between blocks lives in ``st`` (int64, `ST_SIZE`): the agent's state, its trial,
the decisions (steps) of the trial so far, its collisions and raises, then a status and the
state where a run stopped (`apf_robot.method.planner.OK` while all is well), and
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

Every kernel reads ``terminal`` as [`TabularModel.ends`][apf_robot.method.model.TabularModel.ends]
(int8: 0 go on, 1 a goal, 2 a failure state; a bool goal mask reads the same): entering a state with
a nonzero entry ends the trial.

The water-flow decision is [`decide_scaled`][apf_robot.method.planner.decide_scaled], called, never
copied; the other learners' ties are its tie scan ([`tie_scan`][apf_robot.method.planner.tie_scan]),
and every learner's trial ends in `_end`. numba compiles each kernel with every helper
it calls (`compiled`, `apf_robot.engine`).
"""

from __future__ import annotations

import math

from apf_robot import engine as E
from apf_robot.grid.belief import reveal
from apf_robot.grid.sensing import sense
from apf_robot.method.planner import OK, decide_scaled, tie_scan
from apf_robot.method.space import cell_at

# state, trial, count, hits, lifts, status, state where it stopped, record, then in an unknown
# world the cells that became known and the obstacle cells among them, in the trial so far
ST_SIZE = 10
# steps, reached, collisions, raised, stopped (1 local minimum, 2 failed), cells discovered,
# obstacle cells discovered (both 0 in a known world)
OUT_ROWS = 7

prange = range  # numba's prange in the compiled copies


def _end(st, out, limits, start, count, hits, lifts, end, stop):
    """The trial end, one for every learner: write trial ``st[1]``'s results (``end`` is
    ``ends`` of the state it ended in: 1 a goal, 2 a failure state; ``stop`` whether plain
    descent stopped at a local minimum), move ``st`` to the next trial, and return the
    agent's state and counters for it: ``(start, 0, 0, 0)``."""
    trials = len(limits)
    t = st[1]
    out[0 * trials + t] = count
    out[1 * trials + t] = 1 if end == 1 else 0
    out[2 * trials + t] = hits
    out[3 * trials + t] = lifts
    out[4 * trials + t] = 1 if stop else (2 if end == 2 else 0)
    out[5 * trials + t] = st[8]
    out[6 * trials + t] = st[9]
    st[8] = 0
    st[9] = 0
    st[1] = t + 1
    return start, 0, 0, 0


def _after_step(st, out, terminal, limits, start, nx, count, hits, lifts):
    """After a decision into ``nx`` (``count`` decisions, ``hits`` collisions and ``lifts``
    raises in the trial so far): the trial ends (`_end`) when ``nx`` ends it (a goal
    or a failure state) or its step limit is reached; returns the agent's state and
    counters from there."""
    end = terminal[nx]
    if end != 0 or count >= limits[st[1]]:
        return _end(st, out, limits, start, count, hits, lifts, end, False)
    return nx, count, hits, lifts


def _water_step(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, u, st, out, vals, s,
                count, hits, lifts):  # fmt: skip
    """One decision of the water-flow method from ``s`` with the uniform number ``u``
    ([`decide_scaled`][apf_robot.method.planner.decide_scaled]) and its bookkeeping (the
    trial's collisions, raises and decisions; the trial's end, `_after_step`). Returns the
    agent's state and counters after it and the state moved into, or ``-1`` on a fault
    (``st[5]`` its status, ``st[6]`` the state), nothing counted."""
    nx, action, up, status = decide_scaled(nxt, blk, terminal, mant, expo, n_actions, s, u, v, vals)
    if status != OK:
        st[5] = status
        st[6] = s
        return s, count, hits, lifts, -1
    if blk[s * n_actions + action]:
        hits += 1
    if up:
        lifts += 1
    count += 1
    s, count, hits, lifts = _after_step(st, out, terminal, limits, start, nx, count, hits, lifts)
    return s, count, hits, lifts, nx


def waterflow_block(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, us, st, out, path,
                    vals):  # fmt: skip
    """The water-flow method: each decision is
    [`decide_scaled`][apf_robot.method.planner.decide_scaled]'s (eq. 8 on overflow-free potentials
    ``mant``/``expo``), ``vals`` its ``(A,)`` scratch row."""
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    k = 0
    while k < len(us) and st[1] < trials:
        s, count, hits, lifts, nx = _water_step(nxt, blk, terminal, mant, expo, n_actions,
                                                start, limits, v, us[k], st, out, vals, s,
                                                count, hits, lifts)  # fmt: skip
        if nx < 0:  # a fault: st[5] and st[6] say which, at which state
            break
        if record:
            path[k] = nx
        k += 1
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
    return k


def waterflow_unknown_block(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, opaque,
                            sources, known, planes, nrows, ncols, radius, dplane, drow, dcol,
                            weight, gain, attract, us, st, out, path, vals, found):  # fmt: skip
    """The water-flow method in a world it does not know (docs/unknown-worlds.md): before
    each decision the agent senses from its cell (`apf_robot.grid.sensing.sense`, into
    ``known``, its ``(rows, cols)`` map, kept across trials) and every repulsive source among
    the new cells (``sources``, the truth) updates its field locally
    (`apf_robot.grid.belief.reveal`); then it decides as `waterflow_block` does. Moves are the
    truth's (``nxt``, ``blk``): the agent always knows its own cell and its four neighbours.
    ``found`` is a scratch row of `apf_robot.grid.sensing.found_size` entries; ``st[8]`` and
    ``st[9]`` count the trial's new cells and new obstacle cells."""
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    k = 0
    while k < len(us) and st[1] < trials:
        _, r, c = cell_at(s, nrows, ncols)
        n = sense(opaque, known, r, c, radius, found)
        if n > 0:
            st[8] += n
            st[9] += reveal(found, n, sources, mant, expo, planes, nrows, ncols, dplane, drow,
                            dcol, weight, gain, attract)  # fmt: skip
        s, count, hits, lifts, nx = _water_step(nxt, blk, terminal, mant, expo, n_actions,
                                                start, limits, v, us[k], st, out, vals, s,
                                                count, hits, lifts)  # fmt: skip
        if nx < 0:  # a fault: st[5] and st[6] say which, at which state
            break
        if record:
            path[k] = nx
        k += 1
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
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
        s, count, hits, _ = _after_step(st, out, terminal, limits, start, nx, count, hits, 0)
    st[0], st[2], st[3] = s, count, hits
    return k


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
        action = tie_scan(nbr_u, base, n_actions, low[s], us[k])
        k += 1
        if pit[s]:
            if st[7]:
                path[k - 1] = -1
            s, count, _, _ = _end(st, out, limits, start, count, 0, 0, 0, True)
            continue
        nx = nxt[base + action]
        if st[7]:
            path[k - 1] = nx
        count += 1
        s, count, _, _ = _after_step(st, out, terminal, limits, start, nx, count, 0, 0)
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
        action = tie_scan(f, 0, n_actions, m, us[k])
        nx = nxt[base + action]
        if st[7]:
            path[k] = nx
        k += 1
        count += 1
        s, count, _, lifts = _after_step(st, out, terminal, limits, start, nx, count, 0, lifts)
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
                action = tie_scan(negq, 0, n_actions, -m, (u - e) / (1 - e))
        else:
            for a in range(n_actions):
                negq[a] = -q[base + a]
            action = tie_scan(negq, 0, n_actions, -m, u)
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
        s, count, hits, _ = _after_step(st, out, terminal, limits, start, nx, count, hits, 0)
    st[0], st[2], st[3] = s, count, hits
    return k


# ------------------------------------------------------------------------------ D* Lite
# Koenig and Likhachev (2002), "D* Lite", Fig. 4 (the optimized version): a search backward
# from the goal states over predecessors, g and rhs per state, a priority queue of the
# locally inconsistent states keyed [min(g, rhs) + h(s_start, s) + k_m, min(g, rhs)], and the
# key modifier k_m, which grows by h(s_last, s_start) whenever edge costs change, so the keys
# already queued stay lower bounds after the agent has moved. The queue is an indexed binary
# heap (heap, pos, key1, key2): its order among equal keys changes which state is expanded
# first, never a g value, so never a path. meta holds [queue size, k_m, s_last, started].
# Each helper has one call site: numba inlines every callee into its caller (engine.py), and
# a helper inlined at many sites made the kernel's first compile take minutes.


def _key_less(a1, a2, b1, b2):
    """Whether key ``[a1, a2]`` is below ``[b1, b2]`` (lexicographic)."""
    return a1 < b1 or (a1 == b1 and a2 < b2)


def _heap_fix(heap, pos, key1, key2, i, size):
    """Move the entry at ``i`` up or down the heap to where its key belongs."""
    u = heap[i]
    moved = False
    while i > 0:
        p = (i - 1) // 2
        v = heap[p]
        if not _key_less(key1[u], key2[u], key1[v], key2[v]):
            break
        heap[i] = v
        pos[v] = i
        i = p
        moved = True
    while not moved:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size:
            w, v = heap[c + 1], heap[c]
            if key1[w] < key1[v] or (key1[w] == key1[v] and key2[w] < key2[v]):
                c += 1
        v = heap[c]
        if not (key1[v] < key1[u] or (key1[v] == key1[u] and key2[v] < key2[u])):
            break
        heap[i] = v
        pos[v] = i
        i = c
    heap[i] = u
    pos[u] = i


def _dist(hr, hc, a, b):
    """h(a, b): the Manhattan distance between the cells of states ``a`` and ``b`` (one move
    changes it by at most one, so it is consistent and obeys the triangle inequality)."""
    return float(abs(hr[a] - hr[b]) + abs(hc[a] - hc[b]))


def _update_vertex(g, rhs, heap, pos, key1, key2, meta, hr, hc, s_start, u):
    """UpdateVertex(u) of Fig. 4: U.Update or U.Insert ``u`` with its key when it is
    inconsistent, U.Remove it when it is consistent and queued."""
    size = meta[0]
    if g[u] != rhs[u]:
        m = min(g[u], rhs[u])
        if pos[u] < 0:
            heap[size] = u
            pos[u] = size
            size += 1
            meta[0] = size
        key1[u] = m + _dist(hr, hc, s_start, u) + meta[1]
        key2[u] = m
        i = pos[u]
    elif pos[u] >= 0:
        i = pos[u]
        size -= 1
        meta[0] = size
        pos[u] = -1
        if i == size:
            return
        heap[i] = heap[size]
        pos[heap[i]] = i
    else:
        return
    _heap_fix(heap, pos, key1, key2, i, size)


def _best_rhs(g, cnxt, ccost, n_actions, u):
    """min over u's actions of c(u, s') + g(s'), on the believed edges."""
    best = math.inf
    for a in range(n_actions):
        v = ccost[u * n_actions + a] + g[cnxt[u * n_actions + a]]
        if v < best:
            best = v
    return best


def _shortest_path(g, rhs, cnxt, ccost, pptr, psa, terminal, heap, pos, key1, key2, meta, hr,
                   hc, n_actions, s_start, todo):  # fmt: skip
    """ComputeShortestPath() of Fig. 4; returns the number of states expanded. Each
    expansion updates the rhs of ``u``'s predecessors as Fig. 4 does, then calls
    UpdateVertex on them and on ``u`` (``todo``: UpdateVertex(s) reads only g(s), rhs(s),
    so calling it after the loop leaves the same states queued with the same keys)."""
    expanded = 0
    while True:
        m0 = min(g[s_start], rhs[s_start])
        s1 = m0 + meta[1]  # h(s_start, s_start) = 0
        t1, t2 = math.inf, math.inf
        u = -1
        if meta[0] > 0:
            u = heap[0]
            t1, t2 = key1[u], key2[u]
        if not (_key_less(t1, t2, s1, m0) or rhs[s_start] > g[s_start]):
            break
        expanded += 1
        n_todo = 1
        todo[0] = u
        mu = min(g[u], rhs[u])
        if _key_less(t1, t2, mu + _dist(hr, hc, s_start, u) + meta[1], mu):
            pass  # k_old < k_new: U.Update(u, k_new), by UpdateVertex(u) below
        elif g[u] > rhs[u]:
            g[u] = rhs[u]  # U.Remove(u): by UpdateVertex(u) below, u now consistent
            for j in range(pptr[u], pptr[u + 1]):
                sa = psa[j]
                if cnxt[sa] != u:
                    continue  # this move does not (or no longer) lead to u
                s = sa // n_actions
                if terminal[s] != 1:
                    v = ccost[sa] + g[u]
                    if v < rhs[s]:
                        rhs[s] = v
                todo[n_todo] = s
                n_todo += 1
        else:
            g_old = g[u]
            g[u] = math.inf
            # Pred(u) and u itself; no move of u leads to u at a finite cost, so rhs(u) stands
            for j in range(pptr[u], pptr[u + 1]):
                sa = psa[j]
                if cnxt[sa] != u:
                    continue
                s = sa // n_actions
                if terminal[s] != 1 and rhs[s] == ccost[sa] + g_old:
                    rhs[s] = _best_rhs(g, cnxt, ccost, n_actions, s)
                todo[n_todo] = s
                n_todo += 1
        for j in range(n_todo):
            _update_vertex(g, rhs, heap, pos, key1, key2, meta, hr, hc, s_start, todo[j])
    return expanded


def dstar_block(tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque, radius,
                n_actions, start, limits, values, places, cnxt, ccost, known, found, todo, meta,
                us, st, out, path):  # fmt: skip
    """D* Lite (Fig. 4 of Koenig and Likhachev 2002, optimized, with the key modifier k_m)
    on the believed edges ``cnxt``/``ccost`` ``(n * A,)`` (learned in place, as the map is);
    ``tnxt``/``tcost`` are the true ones, revealed cell by cell as ``sense`` makes a cell
    known (``csa[cptr[c]:cptr[c + 1]]``: the moves into cell ``c``); ``psa[pptr[u]:pptr[u +
    1]]`` every move that may lead to ``u`` (believed or true), the predecessors.

    Each decision senses at the agent's cell first; when that changes an edge, k_m grows by
    h(s_last, s_start) and the search repairs (ComputeShortestPath). A new trial (the agent
    back at the start) repairs as well. The move is the first action in action order with
    the least c(s, s') + g(s'); with no route (rhs infinite) the agent stays (a step). The
    uniform number is drawn and not used: the tie rule is the action order. ``lifts``
    counts the states the trial's searches expanded, ``st[8]`` and ``st[9]`` the cells it
    made known and the opaque ones (walls, doors) among them; ``hits`` a move that ran
    into what it did not know (never with ``radius >= 1``).

    ``values`` ``(4 n,)`` holds g, rhs and the two key rows, ``places`` ``(2 n,)`` the heap
    and each state's place in it (-1: not queued): so the call stays under 30 arguments,
    which Python would pass as ``*args``, and numba does not inline such a call."""
    n = len(places) // 2
    g, rhs, key1, key2 = values[0:n], values[n : 2 * n], values[2 * n : 3 * n], values[3 * n :]
    heap, pos = places[0:n], places[n:]
    s, count, hits, lifts = st[0], st[2], st[3], st[4]
    trials = len(limits)
    record = st[7] != 0
    k = 0
    while k < len(us) and st[1] < trials:
        repair = False
        n_goals = 0
        if meta[3] == 0:  # Initialize() of Fig. 4: rhs(goal) = 0, the goals queued
            meta[0] = 0
            meta[1] = 0
            meta[2] = s
            meta[3] = 1
            n_goals = len(goals)
            repair = True
        elif count == 0:  # a new trial: the agent is back at the start
            meta[1] += int(_dist(hr, hc, meta[2], s))
            meta[2] = s
            repair = True
        seen = sense(opaque, known, hr[s], hc[s], radius, found)
        st[8] += seen
        for j in range(seen):
            _, fr, fc = cell_at(found[j], opaque.shape[0], opaque.shape[1])
            if opaque[fr, fc]:
                st[9] += 1
        # the edges changed (Fig. 4: c_old, c(u, v) updated, rhs(u) repaired, then
        # UpdateVertex(u)), after the goals of Initialize(): one loop, one UpdateVertex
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
        if rhs[s] < math.inf:  # Fig. 4: rhs(s_start) = inf means no known path
            best = math.inf
            action = 0
            for a in range(n_actions):
                v = ccost[base + a] + g[cnxt[base + a]]
                if v < best:
                    best = v
                    action = a
            nx = tnxt[base + action]
            if tcost[base + action] == math.inf:
                hits += 1  # believed open, found shut only by running into it
                nx = s
        if record:
            path[k] = nx
        k += 1
        count += 1
        s, count, hits, lifts = _after_step(st, out, terminal, limits, start, nx, count, hits,
                                            lifts)  # fmt: skip
    st[0], st[2], st[3], st[4] = s, count, hits, lifts
    return k


# ------------------------------------------------------------- several simulations at once
# Row j of the 2-D arguments belongs to simulation rows[j]; used[j] receives its count.


def waterflow_many(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, rows, us, st,
                   out, path, used, scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = waterflow_block(
            nxt, blk, terminal, mant[i], expo[i], n_actions, start, limits, v, us[j], st[i],
            out[i], path[j], scratch[j],
        )  # fmt: skip


def waterflow_unknown_many(nxt, blk, terminal, mant, expo, n_actions, start, limits, v, opaque,
                           sources, known, planes, nrows, ncols, radius, dplane, drow, dcol,
                           weight, gain, attract, found, rows, us, st, out, path, used,
                           scratch):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = waterflow_unknown_block(
            nxt, blk, terminal, mant[i], expo[i], n_actions, start, limits, v, opaque, sources,
            known[i], planes, nrows, ncols, radius, dplane, drow, dcol, weight, gain, attract,
            us[j], st[i], out[i], path[j], scratch[j], found[i],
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


def dstar_many(tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque, radius,
               n_actions, start, limits, values, places, cnxt, ccost, known, found, todo, meta,
               rows, us, st, out, path, used):  # fmt: skip
    for j in prange(len(rows)):
        i = rows[j]
        used[j] = dstar_block(
            tnxt, tcost, pptr, psa, cptr, csa, terminal, goals, hr, hc, opaque, radius,
            n_actions, start, limits, values[i], places[i], cnxt[i], ccost[i], known[i], found[i],
            todo[i], meta[i], us[j], st[i], out[i], path[j],
        )  # fmt: skip


# every learner's kernel, by name (the plain functions themselves, whatever later rebinds
# a module name)
MANY = {
    f.__name__: f
    for f in (
        waterflow_many,
        waterflow_unknown_many,
        random_walk_many,
        plain_descent_many,
        lrta_many,
        q_many,
        dstar_many,
    )
}


def compiled(name: str, parallel: bool = True):
    """numba's copy of kernel ``name`` (one of `MANY`), with every helper it calls
    compiled into it (`apf_robot.engine.numba_copy`); ``parallel`` spreads its
    simulations over the cores. ImportError without numba."""
    return E.numba_copy(MANY[name], parallel=parallel)
