"""Regenerate the paper's Fig. 3 and Table 1 on the reconstructed key-and-door maze.

Writes, under ``docs/`` (or ``--out``):
  fig3a_first_trial.png, fig3b_longest_trial.png, fig3c_first_optimal_trial.png
      the paths of simulation 1's first trial, longest trial and first optimal trial;
  fig3d_steps_per_trial.png
      steps per trial against trial number over all simulations: median, quartiles, range;
  generated/table1.md  Table 1 (computed rows and the paper's published rows);
  reproduction.json   every number the README quotes, with the command that made it;
  baselines.png, generated/baselines.md
      the method against Q-learning, LRTA*, plain descent and the random walk on key_door
      (the ``apf-robot baselines`` table and plot, same seed), plus longer runs of the
      learners that have not settled within 100 trials (about 1.5 minutes more).

    pip install -e '.[figures]'
    python scripts/reproduce_paper.py            # 100 simulations, 100 trials, seed 0
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from apf_robot.files.results import write_atomic, write_json
from apf_robot.grid.table1 import table1
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.method.model import shortest_path_length
from apf_robot.outcomes import converged_trial
from apf_robot.report import table1_markdown


def draw_maze(ax, world, space, path=None, title=""):
    import matplotlib.colors as mcolors

    rows, cols = world.shape
    img = np.ones((rows, cols, 3))
    img[world.walls] = 0.0
    img[world.door_mask] = mcolors.to_rgb("#b0b0b0")
    ax.imshow(img, interpolation="nearest")
    for (r, c), label, colour in (
        (world.start, "S", "#1f77b4"),
        (world.key, "K", "#d4a017"),
        (world.goal, "G", "#2ca02c"),
    ):
        ax.text(c, r, label, ha="center", va="center", fontsize=9, fontweight="bold", color=colour)
    if path is not None:
        r, c, k = space.cell(path)
        for plane, colour, name in ((0, "#d62728", "without key"), (1, "#1f77b4", "with key")):
            sel = k == plane
            if sel.any():
                ax.plot(c[sel], r[sel], ".", ms=3, color=colour, alpha=0.6, label=name)
        ax.plot(c, r, "-", lw=0.6, color="#555555", alpha=0.5)
        ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    ax.set_title(title, fontsize=10)
    ax.set_xticks([])
    ax.set_yticks([])


def write_baselines(out: Path, simulations: int, seed: int) -> None:
    """docs/baselines.png and docs/generated/baselines.md: ``apf-robot baselines key_door``
    with this seed and number of simulations (100 trials), then longer runs beyond its table."""
    from apf_robot.grid.baselines import run_lrta_star, run_q_learning
    from apf_robot.grid.compare_learners import (
        LearnerRun,
        baselines_document,
        learner_row,
        run_baselines,
    )
    from apf_robot.plots import learning_curves
    from apf_robot.report import baselines_markdown
    from apf_robot.runs import prepare

    load = os.getloadavg()[0]  # decisions/s depend on it: the table says it
    world = load_world("key_door")
    model, field, optimal = prepare(world)
    fp = world.table("field")
    trials, long_trials = 100, 1000
    runs = run_baselines(
        model,
        field,
        simulations=simulations,
        trials=trials,
        seed=seed,
        max_steps=10000,
        fill_speed=world.param("planner", "fill_speed"),
        optimal=optimal,
        field_parameters={"rho0": fp.rho0, "quadratic_radius": fp.quadratic_radius},
    )
    doc = baselines_document(
        world.name, seed, simulations, trials, optimal, [learner_row(r, optimal) for r in runs]
    )
    learning_curves(
        out / "baselines.png",
        {r.method: r.steps for r in runs if r.method != "optimal"},
        {r.method: float(r.reached.mean()) for r in runs},
        optimal,
        f"{world.name}: steps per trial, {simulations} simulations, seed {seed}",
    )
    common = dict(simulations=simulations, max_steps=10000, seed=seed)
    longer = []
    for label, fn, kw in (
        (f"q_learning, {long_trials} trials", run_q_learning, dict(trials=long_trials)),
        (
            f"lrta_star_zero, {long_trials} trials",
            run_lrta_star,
            dict(heuristic="zero", trials=long_trials),
        ),
        (
            "lrta_star_manhattan_route (Manhattan via the key)",
            run_lrta_star,
            dict(heuristic="manhattan_route", trials=trials),
        ),
    ):
        t = time.perf_counter()
        res = fn(model, **common, **kw)
        longer.append(learner_row(LearnerRun.of(label, kw, res, time.perf_counter() - t), optimal))
    command = f"python scripts/reproduce_paper.py --simulations {simulations} --seed {seed}"
    text = "\n".join(
        [
            f"<!-- generated by: {command} -->",
            f"`apf-robot baselines key_door --simulations {simulations} --seed {seed}`: "
            f"{simulations} simulations of {trials} trials, each trial limited to 10000 steps; "
            f"optimal path {optimal} steps. Steps are medians over simulations; decisions/s "
            f"are this machine's ({os.cpu_count()} cores, load average {load:.1f} when the "
            "runs began: they scale with the share of a core each run had).",
            "",
            baselines_markdown(doc),
            "",
            "Beyond that table, same seed and simulations: longer runs of the learners that "
            "had not settled, and LRTA* with the Manhattan length of the route via the key "
            '(`heuristic="manhattan_route"`) instead of the distance to the next sub-goal:',
            "",
            baselines_markdown({"methods": longer}),
            "",
        ]
    )
    (out / "generated").mkdir(exist_ok=True)
    write_atomic(out / "generated" / "baselines.md", text.encode())
    print(text)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="key_door")
    ap.add_argument("--simulations", type=int, default=100)
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent.parent / "docs")
    a = ap.parse_args()
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    a.out.mkdir(parents=True, exist_ok=True)
    world = load_world(a.world)
    model = maze_model(world)
    field = potential(model, world.param("field", "rho0"), world.param("field", "quadratic_radius"))
    optimal = shortest_path_length(model)
    rows, flow = table1(
        model,
        field,
        simulations=a.simulations,
        trials=a.trials,
        max_steps=10000,
        test_step_limit=100,
        seed=a.seed,
        fill_speed=world.param("planner", "fill_speed"),
        optimal=optimal,
        record_paths=True,
    )
    steps = flow.steps[:, : a.trials]
    reached = flow.reached[:, : a.trials]
    s1 = steps[0]
    longest = int(np.argmax(s1))
    optimal_trials = np.flatnonzero(reached[0] & (s1 == optimal))
    first_opt = int(optimal_trials[0]) if optimal_trials.size else None

    conv1 = converged_trial(s1, reached[0], optimal)
    for name, t, what in (
        ("fig3a_first_trial", 0, "1st trial"),
        ("fig3b_longest_trial", longest, f"{longest + 1}th trial (longest)"),
        (
            "fig3c_first_optimal_trial",
            first_opt,
            f"{(first_opt or 0) + 1}th trial (first optimal; settled from {conv1})",
        ),
    ):
        if t is None:
            continue
        fig, ax = plt.subplots(figsize=(4.6, 4.4))
        draw_maze(ax, world, model.space, flow.paths[0][t], f"{what}: {s1[t]} steps")
        fig.tight_layout()
        fig.savefig(a.out / f"{name}.png", dpi=130)
        plt.close(fig)

    trial_no = np.arange(1, a.trials + 1)
    fig, ax = plt.subplots(figsize=(6.4, 3.8))
    q = np.percentile(steps, [0, 25, 50, 75, 100], axis=0)
    ax.fill_between(trial_no, q[0], q[4], color="#1f77b4", alpha=0.15, label="min-max")
    ax.fill_between(trial_no, q[1], q[3], color="#1f77b4", alpha=0.35, label="quartiles")
    ax.plot(trial_no, q[2], color="#1f77b4", lw=1.5, label="median")
    ax.plot(trial_no, s1, color="#d62728", lw=0.8, alpha=0.8, label="simulation 1")
    ax.axhline(optimal, color="k", ls="--", lw=0.8, label=f"optimal ({optimal})")
    ax.set_yscale("log")
    ax.set_xlabel("trial")
    ax.set_ylabel("steps")
    ax.set_title(f"Steps per trial, {a.simulations} simulations ({world.name})", fontsize=10)
    ax.legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(a.out / "fig3d_steps_per_trial.png", dpi=130)
    plt.close(fig)

    conv = [converged_trial(steps[i], reached[i], optimal) for i in range(a.simulations)]
    done = [c for c in conv if c is not None]
    command = (
        f"python scripts/reproduce_paper.py --world {a.world} --simulations "
        f"{a.simulations} --trials {a.trials} --seed {a.seed}"
    )
    table = table1_markdown(rows)
    (a.out / "generated").mkdir(exist_ok=True)
    text = f"<!-- generated by: {command} -->\n{table}\n"
    write_atomic(a.out / "generated" / "table1.md", text.encode())
    summary = {
        "command": command,
        "world": world.name,
        "optimal_steps": optimal,
        "simulation_1": {
            "first_trial_steps": int(s1[0]),
            "longest_trial": longest + 1,
            "longest_trial_steps": int(s1[longest]),
            "first_optimal_trial": None if first_opt is None else first_opt + 1,
            "converged_trial": conv[0],
        },
        "all_simulations": {
            "first_trial_steps_median": float(np.median(steps[:, 0])),
            "first_trial_steps_range": [int(steps[:, 0].min()), int(steps[:, 0].max())],
            "longest_trial_steps_median": float(np.median(steps.max(axis=1))),
            "longest_trial_steps_max": int(steps.max()),
            "converged": len(done),
            "converged_trial_median": float(np.median(done)) if done else None,
            "converged_trial_max": int(max(done)) if done else None,
            "converged_by_trial_45": int(sum(c <= 45 for c in done)),
        },
        "table1": rows,
    }
    write_json(a.out / "reproduction.json", summary)
    print(json.dumps(summary["simulation_1"]), json.dumps(summary["all_simulations"]))
    print(table)
    write_baselines(a.out, a.simulations, a.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
