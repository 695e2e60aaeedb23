"""``baselines`` on a world with ``[[movers]]`` (issue 26 item 4;
apf_robot/grid/movers_learners.py): every learner meets the movers as the method's grid run
does, its waits and contacts counted per trial, against an independent replay with
shapely's cover written here."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
import shapely

from apf_robot.cli import main
from apf_robot.errors import WorldError
from apf_robot.grid.compare_learners import learner_row, run_baselines
from apf_robot.grid.movers_learners import run_learners_among_movers
from apf_robot.maze.world import parse_world
from apf_robot.runs import prepare

CS = 0.5  # [continuous] cell_size's default, m
DT = 0.5 / 0.22  # a grid step among movers: cell_size / [robot] max_speed's default, s
CORRIDOR = 'map = """\n#########\n#S.....G#\n#########\n"""\n'  # row 1, columns 1 to 7
# a disc of 0.2 m at 0.1 m/s up column 4 (x 2.0 to 2.5) across the corridor and back
MOVER = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[2.25, 0.0], [2.25, 1.5]]\n"


def cov(t: float, row: int, col: int) -> bool:
    """Whether the disc covers cell ``[row, col]`` at ``t`` s, by shapely (written here: the
    path up and back at 0.1 m/s, 1.5 m long)."""
    s = (0.1 * t) % 3.0
    y = s if s <= 1.5 else 3.0 - s
    square = shapely.box(col * CS, row * CS, (col + 1) * CS, (row + 1) * CS)
    return square.distance(shapely.Point(2.25, y)) < 0.2


def walk_east(start: int, goal: int) -> tuple[int, int, int]:
    """An agent that always decides the next cell east (the only way to the goal), waiting
    while it is covered: ``(steps, waits, contacts)`` of one trial."""
    col, k, waits, contacts = start, 0, 0, int(cov(0.0, 1, start))
    while col != goal:
        was = cov(k * DT, 1, col)
        if cov(k * DT, 1, col + 1):
            waits += 1
        else:
            col += 1
        k += 1
        if not was and cov(k * DT, 1, col):
            contacts += 1
    return k, waits, contacts


def contacts_along(cols: list[int]) -> int:
    """The contacts of a trial whose agent was in column ``cols[k]`` after step ``k``: its
    cell covered after a step whose cell before was not (a covered start one)."""
    n = int(cov(0.0, 1, cols[0]))
    for k in range(1, len(cols)):
        n += not cov((k - 1) * DT, 1, cols[k - 1]) and cov(k * DT, 1, cols[k])
    return n


@pytest.fixture(scope="module")
def corridor_runs():
    world = parse_world(CORRIDOR + MOVER)
    model, field, _ = prepare(world)
    runs = run_learners_among_movers(
        world, model, field, simulations=2, trials=3, seed=0, max_steps=60, fill_speed=0.2,
        engine="python", record_paths=True,
    )  # fmt: skip
    return {name: res for name, _, res, _ in runs}


def test_the_hand_replay_waits_four_steps_for_the_disc():
    # by hand: the disc covers row 1 (y 0.5 to 1.0) while its centre is in (0.3, 1.2) m,
    # 3 to 12 s: steps 2 to 5 (DT = 2.27 s); the agent reaches column 3 at step 2: 4 waits
    assert walk_east(1, 7) == (10, 4, 0)


@pytest.mark.parametrize("method", ["waterflow", "lrta_star_manhattan", "dstar_lite"])
def test_learners_that_go_straight_east_wait_as_the_replay_does(corridor_runs, method):
    """In the corridor the method, LRTA* with the Manhattan heuristic (exact here) and D*
    Lite (map known) always decide the next cell east: each trial is the replay's."""
    res = corridor_runs[method]
    steps, waits, contacts = walk_east(1, 7)
    assert res.reached.all()
    assert (res.steps == steps).all()
    assert (res.mover_waits == waits).all()
    assert (res.mover_contacts == contacts).all()


@pytest.mark.parametrize(
    "method", ["q_learning", "lrta_star_zero", "plain_apf", "random_walk", "waterflow"]
)
def test_every_learners_contacts_are_those_of_its_path_and_it_never_enters_a_covered_cell(
    corridor_runs, method
):
    res = corridor_runs[method]
    assert res.mover_contacts is not None
    seen_contact = 0
    for sim, trials in enumerate(res.paths):
        for t, states in enumerate(trials):
            cols = [int(s) % 9 for s in states]  # row 1 of 9 columns (no key: one plane)
            assert len(cols) == res.steps[sim, t] + 1
            assert res.mover_contacts[sim, t] == contacts_along(cols)
            seen_contact += res.mover_contacts[sim, t]
            for k in range(1, len(cols)):  # a move taken never enters a covered cell
                if cols[k] != cols[k - 1]:
                    assert not cov((k - 1) * DT, 1, cols[k])
    if method == "random_walk":  # the long walks meet the disc: the count is not vacuous
        assert seen_contact > 0


def test_a_wait_is_a_move_not_taken_into_a_covered_cell():
    """For LRTA* with the Manhattan heuristic every stay in the corridor is a wait (it never
    takes a blocked move): its waits are the stays of its path whose east cell is covered."""
    world = parse_world(CORRIDOR + MOVER)
    model, field, _ = prepare(world)
    runs = run_learners_among_movers(
        world, model, field, simulations=1, trials=2, seed=3, max_steps=60, fill_speed=0.2,
        engine="python", record_paths=True,
    )  # fmt: skip
    res = {n: r for n, _, r, _ in runs}["lrta_star_manhattan"]
    for t, states in enumerate(res.paths[0]):
        cols = [int(s) % 9 for s in states]
        stays = [k for k in range(1, len(cols)) if cols[k] == cols[k - 1]]
        assert all(cov((k - 1) * DT, 1, cols[k] + 1) for k in stays)
        assert res.mover_waits[0, t] == len(stays) == 4


def test_baselines_rows_count_the_movers_per_trial_and_the_cli_runs_them(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setenv("APF_ROBOT_JIT", "0")  # plain Python: the engines' test compiles
    w = tmp_path / "w.toml"
    w.write_text(CORRIDOR + MOVER)
    out = tmp_path / "b.json"
    assert main(["baselines", str(w), "--simulations", "2", "--trials", "3", "--max-steps",
                 "60", "--out", str(out), "--quiet"]) == 0  # fmt: skip
    doc = json.loads(out.read_text())
    rows = {r["method"]: r for r in doc["methods"]}
    _, waits, contacts = walk_east(1, 7)
    d = rows["dstar_lite"]
    assert d["mover_waits"] == {"total": 2 * 3 * waits, "per_trial": [[waits] * 3] * 2}
    assert d["mover_contacts"]["per_trial"] == [[contacts] * 3] * 2
    # settled on the route from trial 1: its moves (steps less waits) are the optimum, 6
    assert doc["optimal_steps"] == 6 and d["first_trial_steps"] == 6 + waits
    assert d["settled_trial"] == 1 and d["settled_share"] == 1.0
    for name in ("waterflow", "q_learning", "lrta_star_zero", "plain_apf", "random_walk"):
        assert len(rows[name]["mover_contacts"]["per_trial"]) == 2
    assert "mover_contacts" not in rows["optimal"]  # the optimum is computed, not run
    capsys.readouterr()
    assert main(["baselines", str(w), "--simulations", "1", "--trials", "2"]) == 0
    text = capsys.readouterr().out
    assert "Mover contacts" in text


def test_baselines_refuses_what_a_grid_run_with_movers_does_not_model(tmp_path):
    world = parse_world(CORRIDOR + '[knowledge]\nmap = "unknown"\n' + MOVER)
    model, field, _ = prepare(world)
    with pytest.raises(WorldError, match="known map"):
        run_baselines(
            model, field, simulations=1, trials=1, seed=0, max_steps=10, fill_speed=0.2,
            optimal=6, world=world,
        )  # fmt: skip


def test_a_world_without_movers_gives_the_rows_it_gave(corridor_runs):
    """The mover kernels are copies: without movers the rows have no mover counts, and a
    mover over the outer wall (row 0) changes no learner's steps."""
    plain = parse_world(CORRIDOR)
    far = parse_world(
        CORRIDOR + "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.1\npath = [[0.5, 0.1], [4.0, 0.1]]\n"
    )
    for world in (plain, far):
        model, field, opt = prepare(world)
        rows = [
            learner_row(r, opt)
            for r in run_baselines(
                model,
                field,
                simulations=2,
                trials=3,
                seed=1,
                max_steps=60,
                fill_speed=0.2,
                optimal=opt,
                world=world,
                engine="python",
            )  # fmt: skip
        ]
        if world is plain:
            base = rows
            assert all("mover_contacts" not in r for r in rows)
        else:
            for a, b in zip(base, rows, strict=True):
                assert a["outcomes"] == b["outcomes"] and a["steps_at"] == b["steps_at"]
                assert a["first_trial_steps"] == b["first_trial_steps"], a["method"]
            assert all(r["mover_contacts"]["total"] == 0 for r in rows[:-1])
    assert np.isfinite(base[0]["first_trial_steps"])


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba is not installed")
def test_both_engines_make_the_same_moves_among_movers_bit_for_bit():
    world = parse_world(CORRIDOR + MOVER)
    model, field, _ = prepare(world)
    got = {}
    for engine in ("python", "numba"):
        runs = run_learners_among_movers(
            world, model, field, simulations=2, trials=3, seed=5, max_steps=60, fill_speed=0.2,
            engine=engine, record_paths=True,
        )  # fmt: skip
        got[engine] = {n: r for n, _, r, _ in runs}
    for name, a in got["python"].items():
        b = got["numba"][name]
        assert b.engine == "numba"
        for key in ("steps", "mover_waits", "mover_contacts", "raised", "collisions"):
            assert np.array_equal(getattr(a, key), getattr(b, key)), (name, key)
        for pa, pb in zip(a.paths, b.paths, strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(pa, pb, strict=True)), name


def test_q_learning_updates_nothing_for_a_move_not_taken():
    """Greedy Q-learning whose table favours "right" everywhere walks east; at column 3 it
    waits 4 steps for the disc. Its update (alpha 0.5, gamma 0.9) is made once per move
    taken: every right entry of the route is 1 + 0.5 (0.9 - 1), the last one, into the goal,
    1 + 0.5 (10 - 1). Updated as stays, column 3's would be lower."""
    from apf_robot.grid.baselines import blocked_reward
    from apf_robot.grid.movers_learners import mover_tables, q_movers_many
    from apf_robot.grid.runner import Tables, run_kernel, step_limits
    from apf_robot.method import seeding

    world = parse_world(CORRIDOR + MOVER)
    model, _, _ = prepare(world)
    n, n_a = model.n_states, model.n_actions
    right = model.action_names.index("right")
    q = np.zeros((1, n * n_a))
    q[0, right::n_a] = 1.0
    limits = step_limits(1, 60)
    reward_of = np.where(model.blocked, blocked_reward(model), model.reward[model.next_state])
    before = (
        np.ascontiguousarray(model.next_state).reshape(-1),
        np.ascontiguousarray(model.blocked).reshape(-1),
        model.ends, q, reward_of.reshape(-1), np.where(model.ends != 0, 0.0, 0.9), n_a,
        int(model.start), limits, 0.5, 0.0, *mover_tables(world, model),
    )  # fmt: skip
    extra: dict = {}
    steps, reached, *_ = run_kernel(
        model, Tables("q_movers_many", before, scratch=n_a, many=q_movers_many),
        simulations=1, limits=limits, rngs=seeding.streams(0, 1, seeding.Q_LEARNING),
        engine="python", extra=extra,
    )  # fmt: skip
    assert reached[0, 0] and steps[0, 0] == 10 and extra["discovered"][0, 0] == 4  # 4 waits
    route = [9 + c for c in range(1, 7)]  # row 1 of 9 columns, columns 1 to 6
    got = [q[0, s * n_a + right] for s in route]
    assert got == pytest.approx([1 + 0.5 * (0.9 - 1)] * 5 + [1 + 0.5 * (10 - 1)], abs=1e-12)


def test_a_start_cell_covered_at_time_0_is_one_contact_for_every_learner():
    """A 0.2 m disc on the start cell (1, 1) at time 0, moving up and back at 0.05 m/s
    (0.75 m to 1.25 m, over the wall): the agent starts in contact, once a trial (the
    grid's rule: a covered start is one contact), and the disc never reaches column 2
    (x 1.0 m), so no move east waits. Each learner's contacts are those of its recorded path
    against that cover, by shapely here, and at least the one of each start."""

    def on_start(t: float, row: int, col: int) -> bool:
        s = (0.05 * t) % 1.0
        y = 0.75 + (s if s <= 0.5 else 1.0 - s)
        square = shapely.box(col * CS, row * CS, (col + 1) * CS, (row + 1) * CS)
        return square.distance(shapely.Point(0.75, y)) < 0.2

    mover = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.05\npath = [[0.75, 0.75], [0.75, 1.25]]\n"
    world = parse_world(CORRIDOR + mover)
    model, field, _ = prepare(world)
    runs = run_learners_among_movers(
        world, model, field, simulations=2, trials=2, seed=0, max_steps=40, fill_speed=0.2,
        engine="python", record_paths=True,
    )  # fmt: skip
    assert on_start(0.0, 1, 1) and not any(on_start(0.1 * k, 1, 2) for k in range(400))
    for name, _, res, _ in runs:
        if name in ("waterflow", "lrta_star_manhattan", "dstar_lite"):  # straight east
            assert (res.mover_waits == 0).all(), name
        for sim, trials in enumerate(res.paths):
            for t, states in enumerate(trials):
                cols = [int(s) % 9 for s in states]
                want = int(on_start(0.0, 1, cols[0])) + sum(
                    not on_start((k - 1) * DT, 1, cols[k - 1]) and on_start(k * DT, 1, cols[k])
                    for k in range(1, len(cols))
                )
                assert want >= 1
                assert res.mover_contacts[sim, t] == want, (name, sim, t)


@pytest.mark.parametrize(
    ("kw", "said"),
    [
        ({"trials": 0}, "trials=0: must be between 1 and"),
        ({"simulations": 0}, "simulations=0: must be between 1 and"),
        ({"max_steps": -1}, "max_steps=-1: must be between 1 and"),
        ({"fill_speed": -1.0}, "fill_speed=-1.0: [planner] fill_speed must be in"),
        ({"seed": -1}, "seed=-1: must be between 0 and"),
    ],
)
def test_run_baselines_refuses_bad_numbers_before_any_work(kw, said):
    """The Python API among movers (and without): 0 trials or simulations ran nothing and
    returned empty rows, a negative ``max_steps`` or ``fill_speed`` ran as if given; a
    negative seed was numpy's bare ValueError. Each is an `ArgumentError` naming the
    keyword, in the command line's words."""
    from apf_robot.errors import ArgumentError

    world = parse_world(CORRIDOR + MOVER)
    model, field, opt = prepare(world)
    args = {**dict(simulations=1, trials=1, seed=0, max_steps=20, fill_speed=0.2), **kw}
    with pytest.raises(ArgumentError) as got:
        run_baselines(model, field, optimal=opt, world=world, engine="python", **args)
    assert str(got.value).startswith(said)
