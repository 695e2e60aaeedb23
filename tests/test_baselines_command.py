"""``apf-robot baselines`` and ``table1 --baselines``: the rows, the document, the plot, and
the method's row against what ``run`` and ``table1`` give for the same seed."""

import json
import sys

import numpy as np
import pytest

from apf_robot import report
from apf_robot.cli import main
from apf_robot.grid.baselines import run_lrta_star, run_q_learning
from apf_robot.grid.compare_learners import (
    METHODS,
    learner_row,
    median_settled_trial,
    run_baselines,
)
from apf_robot.grid.table1 import table1, table1_row
from apf_robot.maze.world import load_world
from apf_robot.outcomes import converged_trial
from apf_robot.runs import prepare, run_grid

ROW_KEYS = {
    "method",
    "parameters",
    "first_trial_steps",
    "settled_trial",
    "settled_share",
    "steps_at",
    "outcomes",
    "decisions_per_s",
}


def run_cli(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_median_settled_trial_by_hand():
    assert median_settled_trial([3]) == 3
    assert median_settled_trial([None]) is None
    assert median_settled_trial([7, None, 2]) == 7  # 2 of 3 by trial 7
    assert median_settled_trial([None, None, 2]) is None
    assert median_settled_trial([5, 1, None, 9]) == 5  # half of 4 by trial 5
    assert median_settled_trial([None, 9, None, 4]) == 9


def stats(steps, reached, optimal):
    """The row's figures, computed here from per-trial arrays."""
    settled = [converged_trial(steps[i], reached[i], optimal) for i in range(len(steps))]
    done = sorted(t for t in settled if t is not None)
    half = -(-len(steps) // 2)
    return {
        "first_trial_steps": float(np.median(steps[:, 0])),
        "settled_trial": done[half - 1] if len(done) >= half else None,
        "settled_share": len(done) / len(steps),
        "steps_at": {
            str(t): float(np.median(steps[:, t - 1])) if t <= steps.shape[1] else None
            for t in (10, 45, 100)
        },
    }


def test_waterflow_row_is_run_and_table1_for_the_same_seed():
    world = load_world("u_trap")
    model, field, optimal = prepare(world)
    sims, trials, seed = 4, 24, 3
    runs = run_baselines(
        model,
        field,
        simulations=sims,
        trials=trials,
        seed=seed,
        max_steps=10000,
        fill_speed=2.0,
        optimal=optimal,
    )
    assert [r.method for r in runs] == list(METHODS)
    flow = runs[0]
    grid = run_grid(world, trials=trials, simulations=sims, seed=seed)
    _, t1 = table1(
        model,
        field,
        simulations=sims,
        trials=trials,
        max_steps=10000,
        test_step_limit=100,
        seed=seed,
        fill_speed=2.0,
        optimal=optimal,
    )
    assert np.array_equal(flow.steps, grid.steps)
    assert np.array_equal(flow.steps, t1.steps[:, :trials])
    row = learner_row(flow, optimal)
    assert {k: row[k] for k in stats(grid.steps, grid.result.reached, optimal)} == stats(
        grid.steps, grid.result.reached, optimal
    )
    assert row["outcomes"]["reached"] == int(grid.result.reached.sum())
    # every other row from its own per-trial arrays, the same way
    for run in runs[1:]:
        expected = stats(run.steps, run.reached, optimal)
        assert {k: learner_row(run, optimal)[k] for k in expected} == expected, run.method
    shares = {r.method: learner_row(r, optimal)["settled_share"] for r in runs}
    assert shares["q_learning"] == 0 and shares["optimal"] == 1  # q_learning reaches, unsettled


def test_rows_of_every_method(tmp_path, capsys):
    out = tmp_path / "b.json"
    code, text, err = run_cli(
        capsys,
        "baselines",
        "u_trap",
        "--simulations",
        "4",
        "--trials",
        "12",
        "--seed",
        "2",
        "--out",
        str(out),
    )
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert set(doc) == {
        "world",
        "seed",
        "apf_robot_version",
        "simulations",
        "trials",
        "optimal_steps",
        "knowledge",
        "methods",
    }
    assert (doc["world"], doc["seed"], doc["simulations"], doc["trials"]) == ("u_trap", 2, 4, 12)
    assert doc["optimal_steps"] == 29
    assert [m["method"] for m in doc["methods"]] == [
        "waterflow",
        "q_learning",
        "lrta_star_manhattan",
        "lrta_star_zero",
        "dstar_lite",
        "plain_apf",
        "random_walk",
        "optimal",
    ]
    for m in doc["methods"]:
        assert set(m) == ROW_KEYS
        assert set(m["steps_at"]) == {"10", "45", "100"}
        assert m["steps_at"]["45"] is None  # only 12 trials
        assert sum(m["outcomes"].values()) == 4 * 12
    by = {m["method"]: m for m in doc["methods"]}
    assert by["plain_apf"]["outcomes"] == {
        "reached": 0,
        "step_limit": 0,
        "local_minimum": 48,
        "failed": 0,
    }
    assert by["plain_apf"]["first_trial_steps"] == 15  # the cup's bottom, straight ahead
    assert by["optimal"]["first_trial_steps"] == 29 and by["optimal"]["settled_trial"] == 1
    assert by["optimal"]["decisions_per_s"] is None
    assert all(by[m]["decisions_per_s"] > 0 for m in METHODS if m != "optimal")
    assert by["q_learning"]["parameters"]["alpha"] == 1.0
    assert by["lrta_star_zero"]["parameters"]["heuristic"] == "zero"
    # the printed table has a row per method
    for name in METHODS:
        assert f"| {name} |" in text
    assert "| plain_apf | 15 | 0 % (rest: local minimum) |" in text


def test_one_simulation_is_the_run_command(tmp_path, capsys):
    b, r = tmp_path / "b.json", tmp_path / "r.json"
    args = ["--trials", "20", "--seed", "5"]
    assert (
        run_cli(capsys, "baselines", "u_trap", "--simulations", "1", *args, "--out", str(b))[0] == 0
    )
    assert run_cli(capsys, "run", "u_trap", *args, "--out", str(r), "--quiet")[0] == 0
    flow = json.loads(b.read_text())["methods"][0]
    run = json.loads(r.read_text())
    assert flow["first_trial_steps"] == run["trials"][0]["steps"]
    assert flow["settled_trial"] == run["converged_trial"]
    assert flow["steps_at"]["10"] == run["trials"][9]["steps"]
    assert flow["outcomes"]["reached"] == sum(t["outcome"] == "reached" for t in run["trials"])


def test_plot_is_written(tmp_path, capsys):
    png = tmp_path / "b.png"
    code, _, err = run_cli(
        capsys, "baselines", "u_trap", "--simulations", "2", "--trials", "5", "--plot", str(png)
    )
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_without_matplotlib_is_refused_before_any_work(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # what find_spec sees when missing
    out, png = tmp_path / "b.json", tmp_path / "b.png"
    code, text, err = run_cli(capsys, "baselines", "u_trap", "--out", str(out), "--plot", str(png))
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "'figures' extra" in err
    assert "Traceback" not in err and not out.exists() and not png.exists() and not text


@pytest.mark.parametrize("option", ["--out", "--plot"])
def test_outputs_into_missing_folders_are_refused_before_any_work(tmp_path, capsys, option):
    target = tmp_path / "nope" / "x"
    code, text, err = run_cli(capsys, "baselines", "key_door", option, str(target))
    assert code == 2 and "does not exist" in err and not text


def test_table1_baselines_rows_follow_the_test_protocol(tmp_path, capsys):
    world = load_world("u_trap")
    model, field, optimal = prepare(world)
    kw = dict(simulations=4, trials=30, max_steps=10000, seed=1)
    rows, _ = table1(
        model, field, test_step_limit=100, fill_speed=2.0, optimal=optimal, baselines=True, **kw
    )
    computed = [r for r in rows if not r["published"]]
    assert [r["method"] for r in computed] == [
        "Random walk",
        "APF + water flow (30 learning trials)",
        "Q-learning (30 learning trials)",
        "LRTA*, Manhattan heuristic (30 learning trials)",
        "LRTA*, zero heuristic (30 learning trials)",
    ]
    q = run_q_learning(model, test_step_limit=100, **kw)
    lz = run_lrta_star(model, heuristic="zero", test_step_limit=100, **kw)
    assert q.steps.shape == (4, 31) and (q.steps[:, -1] <= 100).all()
    assert computed[2] == table1_row(
        computed[2]["method"], 100, q.steps[:, -1], q.reached[:, -1], optimal
    )
    assert computed[4] == table1_row(
        computed[4]["method"], 100, lz.steps[:, -1], lz.reached[:, -1], optimal
    )
    # the published HQ-learning rows are still there, still marked as quoted
    assert sum("HQ-learning" in r["method"] and r["published"] for r in rows) == 4
    out = tmp_path / "t.json"
    code, text, _ = run_cli(
        capsys,
        "table1",
        "u_trap",
        "--simulations",
        "3",
        "--trials",
        "20",
        "--baselines",
        "--out",
        str(out),
    )
    assert code == 0 and "LRTA*, zero heuristic (20 learning trials)" in text
    assert len(json.loads(out.read_text())["rows"]) == 5 + 6


@pytest.mark.slow
def test_key_door_100_simulations_one_command(tmp_path, capsys):
    out, png, r = tmp_path / "b.json", tmp_path / "b.png", tmp_path / "r.json"
    code, text, err = run_cli(
        capsys, "baselines", "key_door", "--out", str(out), "--plot", str(png), "--quiet"
    )
    assert code == 0, err
    doc = json.loads(out.read_text())
    assert (doc["simulations"], doc["trials"], doc["optimal_steps"]) == (100, 100, 83)
    assert png.stat().st_size > 10_000
    flow = doc["methods"][0]
    world = load_world("key_door")
    grid = run_grid(world, trials=100, simulations=100, seed=0)
    assert {k: flow[k] for k in ("first_trial_steps", "settled_trial", "settled_share")} == {
        k: v for k, v in stats(grid.steps, grid.result.reached, 83).items() if k != "steps_at"
    }
    assert flow["steps_at"] == stats(grid.steps, grid.result.reached, 83)["steps_at"]
    model, field, optimal = prepare(world)
    _, t1 = table1(
        model,
        field,
        simulations=100,
        trials=100,
        max_steps=10000,
        test_step_limit=100,
        seed=0,
        fill_speed=2.0,
        optimal=optimal,
    )
    assert np.array_equal(t1.steps[:, :100], grid.steps)
    assert run_cli(capsys, "run", "key_door", "--trials", "100", "--out", str(r), "--quiet")[0] == 0
    assert [t["steps"] for t in json.loads(r.read_text())["trials"]] == grid.steps[0].tolist()


def test_baselines_table_text():
    row = {
        "method": "q_learning",
        "first_trial_steps": 5857.0,
        "settled_trial": None,
        "settled_share": 0.25,
        "steps_at": {"10": 2118.0, "45": 446.0, "100": 194.5},
        "decisions_per_s": 1.5e6,
        "outcomes": {"reached": 3, "step_limit": 1, "local_minimum": 0, "failed": 0},
    }
    best = dict(row, method="optimal", settled_trial=1, settled_share=1.0, decisions_per_s=None)
    best["outcomes"] = {"reached": 4, "step_limit": 0, "local_minimum": 0, "failed": 0}
    plain = dict(row, method="plain_apf", first_trial_steps=28.0)
    plain["outcomes"] = {"reached": 0, "step_limit": 0, "local_minimum": 100, "failed": 0}
    almost = dict(row, method="almost")
    almost["outcomes"] = {"reached": 9997, "step_limit": 3, "local_minimum": 0, "failed": 0}
    rare = dict(row, method="rare")
    rare["outcomes"] = {"reached": 1, "step_limit": 9999, "local_minimum": 0, "failed": 0}
    methods = [row, best, plain, almost, rare]
    lines = report.baselines_markdown({"methods": methods}).splitlines()
    assert lines[0].startswith("| Method | First trial | Reached | Settles (median simulation) |")
    assert lines[1].count("|") == lines[0].count("|")
    assert lines[2] == (
        "| q_learning | 5,857 | 75 % (rest: step limit) | never | 2,118 | 446 | 194.5 | 25 % "
        "| 1.50 M |"
    )
    assert lines[3].startswith("| optimal | 5,857 | 100 % | trial 1 |") and lines[3].endswith(
        "| n/a |"
    )
    # plain descent's short first trial is one that stopped at a local minimum
    assert lines[4].startswith("| plain_apf | 28 | 0 % (rest: local minimum) |")
    # 9,997 of 10,000 is not shown as all, 1 of 10,000 not as none
    assert lines[5].startswith("| almost | 5,857 | 99.9 % (rest: step limit) |")
    assert lines[6].startswith("| rare | 5,857 | <0.1 % (rest: step limit) |")


@pytest.mark.parametrize("baselines", [False, True])
def test_table1_progress_counts_the_random_walk_too(capsys, baselines):
    """table1's progress is told of every trial as it ends, the random walk's (run first, one
    per simulation) included, so its last line reads 100 % of all of them: 3 simulations x
    (1 walk trial + 5 trials per learner: 4 learning, 1 test), 1 learner or 4."""
    n = 3 * (1 + (4 if baselines else 1) * 5)  # 18 or 63, by hand
    calls: list[int] = []
    world = load_world("u_trap")
    model, field, optimal = prepare(world)
    table1(
        model, field, simulations=3, trials=4, max_steps=10000, test_step_limit=100, seed=2,
        fill_speed=2.0, optimal=optimal, progress=calls.append, baselines=baselines,
    )  # fmt: skip
    assert sum(calls) == n and len(calls) > 1, calls
    argv = ["table1", "u_trap", "--simulations", "3", "--trials", "4", "--seed", "2"]
    assert main(argv + ["--baselines"] * baselines) == 0
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert f"{n}/{n} trials (100 %)" in last, last
