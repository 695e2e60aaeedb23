"""How the water-flow method settles on generated mazes, and where its decisions go.

Two questions from issue 18 item 6 (a 1001x1001 maze, learned for 20 trials, should take
fewer steps trial by trial): how many trials does a maze take to settle as it grows, and in
a trial that does not settle, what do the decisions do?

``table``: mazes of :func:`apf_robot.maze.generate.maze_world` (the generator of
``scripts/generate_maze.py`` and ``scripts/bench_million.py``; ``--loops 0`` is a perfect
maze, a tree, plus its key and door), each learned in one simulation until it settles
(``--settle`` optimal trials in a row; the optimum is the model's breadth-first search, as
``apf-robot info`` reports it) or a trial or decision budget runs out. One row per maze and
seed: the optimum, the trials that reached the goal, the trial the settled run starts at,
the decisions before it, the steps of trials 1, 2, 5, 10, 20, 50, 100 and 200, the largest
potential (log2) and the seconds; then a summary per size (ranges over the runs) and the
mean steps per trial over windows of trial / optimum. Variants of the rule, to see what
the settling depends on: ``--fill-speed`` (``v``), ``--ties first|last`` (a fixed tie rule
instead of the draws), ``--no-key`` (the key and door cells freed), ``--learner
lrta_zero|lrta_route`` (the project's LRTA* baseline instead of the method).

``summary``: the summary of ``table --json`` files, several runs together; ``--windows``
adds each run's steps over windows of trials.

``trace``: one maze, trial by trial: the steps, the share of decisions that raise a
potential (eq. 8), the distinct states raised and visited, the share of steps off every
shortest path (the dead ends) and on which plane (without or with the key), the share of
those off-path steps in states an earlier trial already visited, how many states of the
shortest paths would send the agent somewhere else (a *wrong* state: its lowest neighbour,
ties included, is not one step closer to the goal; a trial takes the optimum exactly when no
state on its way is wrong), and the largest potential.

``check``: the trial-by-trial driver below makes the decisions of
:func:`apf_robot.grid.runner.run_waterflow` with ``engine="numba"``, bit for bit (steps,
raises, final potentials), on a few small mazes.

    python scripts/bench_maze_settling.py table [--sizes 21 41 81 161] [--maze-seeds 1 2 3]
        [--seeds 0 1 2] [--loops 0] [--max-trials 20000] [--max-decisions 2e9] [--json FILE]
        [--fill-speed V] [--ties random|first|last] [--no-key] [--learner waterflow]
    python scripts/bench_maze_settling.py trace [--size 1001] [--maze-seed 7] [--loops 12]
        [--seed 0] [--trials 100] [--max-steps 200000000] [--windows 10 20 50 100]
        [--json FILE]
    python scripts/bench_maze_settling.py summary FILE.json... [--windows 20 100 1000]
    python scripts/bench_maze_settling.py check

Needs numba (the compiled kernel). Decisions and trial numbers are deterministic per seed;
the seconds depend on the machine's load.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
from apf_robot import engine as E  # noqa: E402
from apf_robot.grid import kernels as K  # noqa: E402
from apf_robot.grid.baselines import run_lrta_star  # noqa: E402
from apf_robot.grid.runner import run_waterflow  # noqa: E402
from apf_robot.maze.generate import MIN_SIZE, maze_text, maze_world  # noqa: E402
from apf_robot.maze.model import maze_model  # noqa: E402
from apf_robot.maze.world import DOOR, FREE, KEY, parse_world  # noqa: E402
from apf_robot.method import seeding  # noqa: E402
from apf_robot.method.field import potential  # noqa: E402
from apf_robot.method.model import TabularModel  # noqa: E402
from apf_robot.method.planner import FILL_SPEED, OK, TIE_RTOL  # noqa: E402
from apf_robot.method.potentials import UP, Potentials  # noqa: E402

BLOCK = 1 << 20  # uniform numbers drawn at a time
TIES = {"random": None, "first": 0.0, "last": 0.999999}  # --ties: the draw of every decision
SHOWN = (1, 2, 5, 10, 20, 50, 100, 200)  # trials whose steps the table shows
PHASES = (0, 0.002, 0.01, 0.05, 0.1, 0.2, 0.3, 0.4)  # trial / optimum: the summary's windows


class Learner:
    """One simulation of the water-flow method, one trial at a time, through the grid's
    compiled kernel (:func:`apf_robot.grid.kernels.compiled`).

    It takes the same stream as :func:`run_waterflow` (simulation 0 of run ``seed``) and
    uses its numbers in order, one per decision, so its trials are run_waterflow's, trial
    for trial (``check`` tests this); unlike run_waterflow it can stop after any trial.
    With ``record``, :meth:`trial` also counts each state's visits in the trial.
    ``tie_draw`` replaces every draw by one constant in [0, 1): 0 always takes the first
    tie in action order (as ``numpy.argmin`` would), 0.999999 the last.
    """

    def __init__(
        self,
        model: TabularModel,
        field: np.ndarray,
        seed: int,
        max_steps: int,
        fill_speed: float = FILL_SPEED,
        record: bool = False,
        tie_draw: float | None = None,
    ):
        self.model = model
        pots = Potentials.from_float(np.asarray(field, dtype=float)[None, :])
        self.mant, self.expo = pots.mantissa, pots.exponent  # (1, n), learned in place
        self.rng = seeding.stream(seed, 0, seeding.PLANNER)
        self.tie_draw = tie_draw  # a constant draw instead of the stream: a fixed tie rule
        self.buf = np.zeros(0)
        self.max_steps = max_steps
        self.v = float(fill_speed)
        self.record = record
        self.kernel = K.compiled("waterflow_many", False)
        self.nxt = np.ascontiguousarray(model.next_state).reshape(-1)
        self.blk = np.ascontiguousarray(model.blocked).reshape(-1)
        self.ends = model.ends
        self.st = np.zeros((1, K.ST_SIZE), dtype=np.int64)
        self.st[0, 0] = model.start
        self.st[0, 7] = 1 if record else 0
        self.path = np.empty((1, BLOCK if record else 1), dtype=np.int64)
        self.limits = np.zeros(0, dtype=np.int64)
        self.rows = np.zeros(1, dtype=np.int64)
        self.scratch = np.zeros((1, model.n_actions))  # decide_scaled's scratch row
        self.decisions = 0

    def trial(self) -> tuple[int, bool, int, np.ndarray | None]:
        """Run the next trial: ``(steps, reached, raises, visits)``, ``visits`` ``(n,)`` the
        times each state was entered (None without ``record``)."""
        t = int(self.st[0, 1])
        if len(self.limits) < t + 1:  # the kernel stops when st[1] reaches len(limits)
            self.limits = np.full(2 * (t + 1), self.max_steps, dtype=np.int64)
        limits = self.limits[: t + 1]
        out = np.empty((1, K.OUT_ROWS * (t + 1)), dtype=np.int64)  # _end writes trial t
        visits = np.zeros(self.model.n_states, dtype=np.int64) if self.record else None
        used = np.zeros(1, dtype=np.int64)
        while self.st[0, 1] == t:
            if len(self.buf) < BLOCK // 2:  # keep the unused numbers, in order
                new = self.rng.random(BLOCK) if self.tie_draw is None else self._const()
                self.buf = np.concatenate([self.buf, new])
            us = self.buf[:BLOCK].reshape(1, -1)
            self.kernel(
                self.nxt, self.blk, self.ends, self.mant, self.expo, self.model.n_actions,
                int(self.model.start), limits, self.v, self.rows, us, self.st, out,
                self.path, used, self.scratch,
            )  # fmt: skip
            k = int(used[0])
            if self.st[0, 5] != OK:
                raise RuntimeError(f"the run stopped in trial {t + 1} (status {self.st[0, 5]})")
            if visits is not None:
                visits += np.bincount(self.path[0, :k], minlength=len(visits))
            self.buf = self.buf[k:]
            self.decisions += k
        trials = t + 1
        steps, reached, raises = (int(out[0, r * trials + t]) for r in (0, 1, 3))
        return steps, bool(reached), raises, visits

    def _const(self) -> np.ndarray:
        return np.full(BLOCK, self.tie_draw, dtype=float)

    @property
    def potentials(self) -> Potentials:
        return Potentials(self.mant[0], self.expo[0])


def distances(model: TabularModel) -> tuple[np.ndarray, np.ndarray]:
    """Breadth-first distances ``(from_start, to_goal)``, ``(n,)`` int64 (-1 unreachable),
    over the open moves; an independent search, checked against the model's optimum."""
    import numba

    n, a = model.next_state.shape
    nxt = np.ascontiguousarray(model.next_state, dtype=np.int64)
    nxt[np.asarray(model.blocked)] = -1
    src = np.repeat(np.arange(n, dtype=np.int64), a).reshape(n, a)
    # the reverse graph, as CSR: who moves into each state
    keep = nxt.reshape(-1) >= 0
    tgt, frm = nxt.reshape(-1)[keep], src.reshape(-1)[keep]
    order = np.argsort(tgt, kind="stable")
    indptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(np.bincount(tgt, minlength=n), out=indptr[1:])
    rev = frm[order]
    fwd_ptr = np.zeros(n + 1, dtype=np.int64)
    np.cumsum(keep.reshape(n, a).sum(axis=1), out=fwd_ptr[1:])
    fwd = nxt.reshape(-1)[keep]

    @numba.njit(cache=False)
    def bfs(ptr, adj, sources, stop):  # stop: states not expanded (the goal ends a trial)
        d = np.full(len(ptr) - 1, -1, dtype=np.int64)
        q = np.empty(len(ptr) - 1, dtype=np.int64)
        head, tail = 0, 0
        for s in sources:
            d[s] = 0
            q[tail] = s
            tail += 1
        while head < tail:
            s = q[head]
            head += 1
            if stop[s]:
                continue
            for j in range(ptr[s], ptr[s + 1]):
                t = adj[j]
                if d[t] < 0:
                    d[t] = d[s] + 1
                    q[tail] = t
                    tail += 1
        return d

    stop = np.asarray(model.terminal | model.failure, dtype=np.bool_)
    from_start = bfs(fwd_ptr, fwd, np.array([model.start]), stop)
    goals = np.flatnonzero(model.terminal)
    to_goal = bfs(indptr, rev, goals, np.asarray(model.failure, dtype=np.bool_))
    return from_start, to_goal


def wrong_states(
    model: TabularModel, pots: Potentials, on: np.ndarray, to_goal: np.ndarray, on_path: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For the non-terminal states ``on`` (of a shortest path): whether each is *wrong* (a
    neighbour within the tie window of the lowest, by the kernel's own scaled comparison,
    is not one step closer to the goal), and whether such a neighbour is the previous state
    of a shortest path (``back``: the path itself climbs there) rather than off every
    shortest path (a dead end's entrance), and whether the right move is among the ties
    (``tied``: the draw decides)."""
    nb = np.asarray(model.next_state)[on].astype(np.int64)  # (k, A)
    blk = np.asarray(model.blocked)[on]
    f, e = pots.mantissa[nb], pots.exponent[nb].copy()
    f = np.where(blk, np.inf, f)
    e[blk | ~np.isfinite(f)] = np.iinfo(np.int64).max // 2  # after every finite value
    em = e.min(axis=1, keepdims=True)
    fm = np.where(e == em, f, np.inf).min(axis=1, keepdims=True)
    d = e - em
    with np.errstate(invalid="ignore", over="ignore"):
        val = np.where(d == 0, f, np.where(d == 1, f * UP, np.where(d > 1, np.inf, 0.0)))
    tie = val <= fm + TIE_RTOL * np.abs(fm)
    closer = to_goal[nb] == to_goal[on][:, None] - 1
    bad = tie & ~closer
    wrong = bad.any(axis=1)
    back = (bad & on_path[nb]).any(axis=1)
    tied = wrong & (tie & closer).any(axis=1)  # the right move ties with a wrong one
    return wrong, back, tied


def build(
    size: int, maze_seed: int, loops: int, key: bool = True
) -> tuple[TabularModel, np.ndarray]:
    """The generated maze's model and field; ``key=False`` frees the key and door cells."""
    if key:
        world = maze_world(size, size, seed=maze_seed, loops=loops)
    else:
        pic = maze_text(size, size, maze_seed, loops).replace(KEY, FREE).replace(DOOR, FREE)
        world = parse_world(f'name = "no key"\nmap = """\n{pic}\n"""\n', source="no key")
    model = maze_model(world)
    return model, potential(model)


def settle_run(model, field, seed, a):
    """Learn until ``a.settle`` optimal trials in a row or a budget ends: ``(settled_at,
    decisions_to_settle, steps, reached, learner)``; ``settled_at`` is the first trial of the
    settled run (1-based) or None, ``reached`` how many trials reached the goal.
    ``a.log_every`` > 0 prints progress to stderr."""
    opt = model.optimal_steps
    lr = Learner(model, field, seed, a.max_steps, a.fill_speed, tie_draw=TIES[a.ties])
    steps: list[int] = []
    run, at, at_decisions, n_reached = 0, None, 0, 0
    t0 = time.perf_counter()
    while len(steps) < a.max_trials and lr.decisions < a.max_decisions:
        n, reached, _, _ = lr.trial()
        steps.append(n)
        n_reached += reached
        if a.log_every and len(steps) % a.log_every == 0:
            last = steps[-a.log_every :]
            print(
                f"trial {len(steps):,}: mean steps of the last {a.log_every} "
                f"{np.mean(last):,.0f} ({np.mean(last) / opt:.1f} x optimum), "
                f"{lr.decisions:,} decisions, {time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
                flush=True,
            )
        if reached and n == opt:
            run += 1
            if run == 1:
                at_decisions = lr.decisions - n
            if run == a.settle:
                at = len(steps) - a.settle + 1
                break
        else:
            run = 0
    return at, at_decisions, steps, n_reached, lr


def lrta_run(model, seed, a):
    """The project's LRTA* baseline (``a.learner``: ``lrta_zero`` or ``lrta_route``, its
    ``zero`` and ``manhattan_route`` heuristics) for ``a.max_trials`` trials (it cannot stop
    early): ``(settled_at, decisions_to_settle, steps, reached, decisions)`` as
    :func:`settle_run`."""
    heuristic = {"lrta_zero": "zero", "lrta_route": "manhattan_route"}[a.learner]
    res = run_lrta_star(
        model, heuristic=heuristic, simulations=1, trials=a.max_trials, max_steps=a.max_steps,
        seed=seed, engine="numba",
    )  # fmt: skip
    steps, ok = res.steps[0].tolist(), res.reached[0] & (res.steps[0] == model.optimal_steps)
    at = next((t + 1 for t in range(len(steps) - a.settle + 1) if ok[t : t + a.settle].all()), None)
    dec = sum(steps[: at - 1]) if at else res.decisions
    return at, dec, steps, int(res.reached[0].sum()), res.decisions


def summarise(rows: list[dict]) -> None:
    """Per size: the ranges over the runs of trials and decisions to settle (per optimum and
    optimum squared) and of the largest potential; then the mean steps per trial (per
    optimum) in windows of trial / optimum (:data:`PHASES`)."""
    print(
        "| size | runs | optimum | settled | trials to settle / optimum | "
        "decisions to settle / optimum^2 | max log2 U / optimum |"
    )
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for size in sorted({r["size"] for r in rows}):
        rs = [r for r in rows if r["size"] == size]
        done = [r for r in rs if r["settled_at"]]
        opts = [r["optimum"] for r in rs]

        def span(vals: list[float], fmt: str) -> str:
            return f"{min(vals):{fmt}}-{max(vals):{fmt}}" if vals else "-"

        print(
            f"| {size} | {len(rs)} | {min(opts):,}-{max(opts):,} | {len(done)} of {len(rs)} | "
            f"{span([r['settled_at'] / r['optimum'] for r in done], '.2f')} | "
            f"{span([r['decisions'] / r['optimum'] ** 2 for r in done], '.2f')} | "
            f"{span([r['max_log2'] / r['optimum'] for r in rs if r['max_log2'] >= 0], '.2f')} |"
        )
    print()
    heads = " | ".join(f"{lo:g}-{hi:g}" for lo, hi in zip(PHASES, PHASES[1:], strict=False))
    print(f"mean steps / optimum, by trial / optimum:\n\n| size | runs | {heads} |")
    print("|---:|---:|" + "---:|" * (len(PHASES) - 1))
    for size in sorted({r["size"] for r in rows}):
        rs = [r for r in rows if r["size"] == size]
        cells = []
        for lo, hi in zip(PHASES, PHASES[1:], strict=False):
            vals = [
                np.mean(r["steps"][int(lo * r["optimum"]) : int(hi * r["optimum"])]) / r["optimum"]
                for r in rs
                if len(r["steps"]) > int(lo * r["optimum"])
                and int(hi * r["optimum"]) > int(lo * r["optimum"])
            ]
            cells.append(f"{min(vals):.1f}-{max(vals):.1f}" if vals else "-")
        print(f"| {size} | {len(rs)} | " + " | ".join(cells) + " |")


def cmd_summary(a) -> int:
    rows = [r for f in a.files for r in json.loads(Path(f).read_text())]
    summarise(rows)
    for r in rows if a.windows else []:  # the steps of each run over windows of trials
        print(f"\n{r['size']}x{r['size']}, maze seed {r['maze_seed']}, loops {r['loops']}, "
              f"seed {r['seed']}:\n")  # fmt: skip
        print("| trials | mean steps | mean / optimum | median | longest |")
        print("|---|---:|---:|---:|---:|")
        lo = 1
        for hi in [w for w in a.windows if w <= len(r["steps"])]:
            st = np.array(r["steps"][lo - 1 : hi])
            print(
                f"| {lo:,}-{hi:,} | {st.mean():,.0f} | {st.mean() / r['optimum']:.1f} | "
                f"{np.median(st):,.0f} | {st.max():,} |"
            )
            lo = hi + 1
    return 0


def cmd_table(a) -> int:
    cols = " | ".join(f"t{t}" for t in SHOWN)
    print(
        f"| size | loops | maze seed | seed | optimum | reached | settles at | trials/optimum | "
        f"decisions | {cols} | max log2 U | s |"
    )
    print("|" + "---:|" * (11 + len(SHOWN)))
    rows = []
    for size in a.sizes:
        for loops in a.loops:
            for ms in a.maze_seeds:
                model, field = build(size, ms, loops, key=not a.no_key)
                for seed in a.seeds:
                    t0 = time.perf_counter()
                    if a.learner == "waterflow":
                        at, dec, steps, reached, lr = settle_run(model, field, seed, a)
                        mx, total = lr.potentials.max_log2(), lr.decisions
                    else:  # LRTA*'s h is no potential: no largest potential to show
                        at, dec, steps, reached, total = lrta_run(model, seed, a)
                        mx = math.nan
                    secs = time.perf_counter() - t0
                    opt = model.optimal_steps
                    shown = [steps[t - 1] if t <= len(steps) else None for t in SHOWN]
                    row = {
                        "size": size, "loops": loops, "maze_seed": ms, "seed": seed,
                        "learner": a.learner, "optimum": opt, "settled_at": at,
                        "decisions": dec if at else total, "trials_run": len(steps),
                        "reached": reached,
                        "steps": steps, "max_log2": round(mx, 1), "seconds": round(secs, 2),
                    }  # fmt: skip
                    rows.append(row)
                    where = f"{at:,}" if at else f"not in {len(steps):,} trials"
                    ratio = f"{at / opt:.2f}" if at else "-"
                    dtxt = f"{row['decisions']:,}" if at else f">{row['decisions']:,}"
                    cells = " | ".join("-" if s is None else f"{s:,}" for s in shown)
                    print(
                        f"| {size} | {loops} | {ms} | {seed} | {opt:,} | "
                        f"{reached:,} of {len(steps):,} | {where} | {ratio} | "
                        f"{dtxt} | {cells} | {f'{mx:.0f}' if mx >= 0 else '-'} | {secs:.1f} |",
                        flush=True,
                    )
    print()
    summarise(rows)
    if a.json:
        Path(a.json).write_text(json.dumps(rows) + "\n")
    return 0


def cmd_trace(a) -> int:
    t0 = time.perf_counter()
    model, field = build(a.size, a.maze_seed, a.loops)
    opt = model.optimal_steps
    from_start, to_goal = distances(model)
    goal_d = int(from_start[model.terminal].min())
    if goal_d != opt:
        raise SystemExit(f"the independent search finds {goal_d} steps, the model {opt}")
    on_path = (from_start >= 0) & (to_goal >= 0) & (from_start + to_goal == opt)
    on = np.flatnonzero(on_path & ~np.asarray(model.terminal))
    plane = np.asarray(model.coords)[:, -1].astype(np.int64) if model.coords.shape[1] > 2 else 0
    plane = np.broadcast_to(plane, (model.n_states,))
    setup = time.perf_counter() - t0
    print(
        f"{a.size}x{a.size} maze (maze seed {a.maze_seed}, loops {a.loops}), seed {a.seed}: "
        f"{model.n_states:,} states, optimum {opt:,}, {int(on_path.sum()):,} states on a "
        f"shortest path; setup {setup:.1f} s",
        flush=True,
    )
    print(
        "| trial | steps | x optimum | raise share | states raised | states visited | "
        "off-path share | off-path, no key | off-path, revisited | wrong states | "
        "wrong: back | wrong: tied | max log2 U | s |"
    )
    print("|" + "---:|" * 14)
    lr = Learner(model, field, a.seed, a.max_steps, a.fill_speed, record=True)
    seen = np.zeros(model.n_states, dtype=bool)
    prev_m, prev_e = lr.mant[0].copy(), lr.expo[0].copy()
    rows = []
    for t in range(1, a.trials + 1):
        ts = time.perf_counter()
        steps, reached, raises, visits = lr.trial()
        assert visits is not None
        secs = time.perf_counter() - ts
        m, e = lr.mant[0], lr.expo[0]
        raised = int(((m != prev_m) | (e != prev_e)).sum())
        prev_m[:], prev_e[:] = m, e
        off = visits * ~on_path
        off_steps = int(off.sum())
        wrong, back, tied = wrong_states(model, lr.potentials, on, to_goal, on_path)
        row = {
            "trial": t, "steps": steps, "reached": reached, "raises": raises,
            "states_raised": raised, "states_visited": int((visits > 0).sum()),
            "off_path_steps": off_steps, "off_path_no_key": int(off[plane == 0].sum()),
            "off_path_revisited": int(off[seen].sum()), "wrong": int(wrong.sum()),
            "wrong_back": int(back.sum()), "wrong_tied": int(tied.sum()),
            "max_log2": round(lr.potentials.max_log2(), 1), "seconds": round(secs, 2),
        }  # fmt: skip
        seen |= visits > 0
        rows.append(row)
        print(
            f"| {t} | {steps:,}{'' if reached else ' (not reached)'} | {steps / opt:,.0f} | "
            f"{raises / steps:.2f} | {raised:,} | {row['states_visited']:,} | "
            f"{off_steps / steps:.3f} | {row['off_path_no_key'] / max(off_steps, 1):.2f} | "
            f"{row['off_path_revisited'] / max(off_steps, 1):.2f} | {row['wrong']:,} | "
            f"{row['wrong_back']:,} | {row['wrong_tied']:,} | {row['max_log2']:.0f} | {secs:.1f} |",
            flush=True,
        )
        if a.json:  # rewritten each trial, so a stopped run keeps what it did
            doc = {
                "size": a.size, "maze_seed": a.maze_seed, "loops": a.loops, "seed": a.seed,
                "states": model.n_states, "optimum": opt, "on_path": int(on_path.sum()),
                "decisions": lr.decisions, "trials": rows,
            }  # fmt: skip
            Path(a.json).write_text(json.dumps(doc) + "\n")
    print()
    print(
        "| trials | mean steps | median | fewest-most | mean x optimum | raise share | "
        "off-path share | off-path, revisited | wrong states at the end |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    lo = 1
    for hi in [w for w in a.windows if w <= len(rows)] or [len(rows)]:
        seg = rows[lo - 1 : hi]
        st = np.array([r["steps"] for r in seg])
        off = sum(r["off_path_steps"] for r in seg)
        print(
            f"| {lo}-{hi} | {st.mean():,.0f} | {np.median(st):,.0f} | {st.min():,}-{st.max():,} "
            f"| {st.mean() / opt:,.1f} | {sum(r['raises'] for r in seg) / st.sum():.2f} | "
            f"{off / st.sum():.2f} | "
            f"{sum(r['off_path_revisited'] for r in seg) / max(off, 1):.2f} | "
            f"{seg[-1]['wrong']:,} |"
        )
        lo = hi + 1
    total = sum(r["steps"] for r in rows)
    print(
        f"{sum(r['reached'] for r in rows)} of {len(rows)} trials reach the goal; "
        f"{lr.decisions:,} decisions ({total:,} steps) in {time.perf_counter() - t0:.0f} s"
    )
    return 0


def cmd_check(a) -> int:
    for size, ms, loops, seed, trials in ((21, 1, 0, 0, 40), (41, 3, 12, 1, 60), (81, 2, 0, 2, 30)):
        model, field = build(size, ms, loops)
        ref = run_waterflow(
            model, field, simulations=1, trials=trials, max_steps=10**7, seed=seed, engine="numba"
        )
        lr = Learner(model, field, seed, 10**7)
        got = [lr.trial() for _ in range(trials)]
        same = (
            [g[0] for g in got] == ref.steps[0].tolist()
            and [g[2] for g in got] == ref.raised[0].tolist()
            and lr.decisions == ref.decisions
            and lr.potentials.equal(ref.learned()[0])
        )
        print(f"{size}x{size} maze {ms}, loops {loops}, seed {seed}, {trials} trials: "
              f"{'identical' if same else 'DIFFERENT'}")  # fmt: skip
        if not same:
            return 1
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    t = sub.add_parser("table", help="trials to settle per maze size")
    t.add_argument("--sizes", type=int, nargs="+", default=[21, 41, 81, 161])
    t.add_argument("--maze-seeds", type=int, nargs="+", default=[1, 2, 3])
    t.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    t.add_argument("--loops", type=int, nargs="+", default=[0])
    t.add_argument("--settle", type=int, default=5, help="optimal trials in a row")
    t.add_argument("--max-trials", type=int, default=20_000)
    t.add_argument("--max-decisions", type=float, default=2e9)
    t.add_argument("--max-steps", type=int, default=200_000_000)
    t.add_argument("--fill-speed", type=float, default=FILL_SPEED)
    t.add_argument("--ties", choices=sorted(TIES), default="random", help="the tie rule")
    t.add_argument(
        "--learner", choices=["waterflow", "lrta_zero", "lrta_route"], default="waterflow",
        help="the water-flow method, or the project's LRTA* baseline (for comparison)",
    )  # fmt: skip
    t.add_argument("--no-key", action="store_true", help="free the key and door cells")
    t.add_argument("--log-every", type=int, default=0, help="progress every N trials")
    t.add_argument("--json", help="also write the rows (with every trial's steps) here")
    r = sub.add_parser("trace", help="one maze, trial by trial: where the decisions go")
    r.add_argument("--size", type=int, default=1001)
    r.add_argument("--maze-seed", type=int, default=7)
    r.add_argument("--loops", type=int, default=12)
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--trials", type=int, default=100)
    r.add_argument("--max-steps", type=int, default=200_000_000)
    r.add_argument("--fill-speed", type=float, default=FILL_SPEED)
    r.add_argument("--windows", type=int, nargs="+", default=[10, 20, 50, 100],
                   help="the last trial of each window of the summary")  # fmt: skip
    r.add_argument("--json", help="write the figures here (after every trial)")
    m = sub.add_parser("summary", help="the summary tables of table runs' --json files")
    m.add_argument("files", nargs="+")
    m.add_argument(
        "--windows", type=int, nargs="+", help="also each run's steps over windows of trials"
    )
    sub.add_parser("check", help="the driver makes run_waterflow's decisions")
    a = ap.parse_args()
    if not E.numba_usable():
        print("bench_maze_settling.py: error: needs numba (pip install numba)", file=sys.stderr)
        return 2
    if a.cmd == "table" and not math.isfinite(a.max_decisions):
        print("bench_maze_settling.py: error: --max-decisions must be finite", file=sys.stderr)
        return 2
    sizes = a.sizes if a.cmd == "table" else [a.size] if a.cmd == "trace" else []
    if any(n < MIN_SIZE for n in sizes):  # refused before any work
        print(f"bench_maze_settling.py: error: sizes must be >= {MIN_SIZE}", file=sys.stderr)
        return 2
    commands = {"table": cmd_table, "trace": cmd_trace, "summary": cmd_summary}
    return commands.get(a.cmd, cmd_check)(a)


if __name__ == "__main__":
    raise SystemExit(main())
