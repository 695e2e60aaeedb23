"""The paper's Table 1: the test-trial protocol, computed rows beside the published ones."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from apf_robot import engine as E
from apf_robot.budget import check_budget
from apf_robot.grid.baselines import QLearningParams, run_lrta_star, run_q_learning, run_random_walk
from apf_robot.grid.runner import BatchResult, run_waterflow
from apf_robot.method.model import TabularModel

# The paper's Table 1 (100 simulations each), quoted for comparison. Never computed here.
PUBLISHED_TABLE1 = (
    {"method": "Random (paper)", "step_limit": 10000, "L1": 9310, "P1": 19, "L2": 6370, "P2": 0},
    {
        "method": "HQ-learning, 3 agents (paper)",
        "step_limit": 1000,
        "L1": 224,
        "P1": 85,
        "L2": 87,
        "P2": 8,
    },
    {
        "method": "HQ-learning, 4 agents (paper)",
        "step_limit": 1000,
        "L1": 126,
        "P1": 96,
        "L2": 90,
        "P2": 9,
    },
    {
        "method": "HQ-learning, 6 agents (paper)",
        "step_limit": 1000,
        "L1": 127,
        "P1": 96,
        "L2": 91,
        "P2": 8,
    },
    {
        "method": "HQ-learning, 8 agents (paper)",
        "step_limit": 1000,
        "L1": 101,
        "P1": 99,
        "L2": 92,
        "P2": 6,
    },
    {
        "method": "APF + water flow (paper)",
        "step_limit": 100,
        "L1": 83,
        "P1": 100,
        "L2": 83,
        "P2": 100,
    },
)


def table1_trials(simulations: int, trials: int, baselines: bool = False) -> int:
    """The trials `table1` runs, for a progress display's total: the random walk's one per
    simulation, then ``trials + 1`` per simulation for this method and, with ``baselines``,
    for each of its three baselines. `table1`'s ``progress`` is told of each as it ends."""
    return simulations * (1 + (4 if baselines else 1) * (trials + 1))


def table1_row(
    method: str, step_limit: int, steps: np.ndarray, reached: np.ndarray, optimal: int | None
) -> dict:
    """Table 1's figures for one method from its test trials (one per simulation).

    L1: mean steps of the test trial (a failed trial counts its step limit); P1: % of test
    trials that reach the goal; L2: mean steps of those that do (None if none does); P2: % of
    test trials that reach it in the optimal number of steps.
    """
    hit = steps[reached]
    return {
        "method": method,
        "step_limit": int(step_limit),
        "L1": float(steps.mean()),
        "P1": 100.0 * float(reached.mean()),
        "L2": float(hit.mean()) if hit.size else None,
        "P2": 100.0 * float((reached & (steps == optimal)).mean()),
        "published": False,
    }


@E.takes_engine
def table1(
    model: TabularModel,
    field: np.ndarray,
    *,
    simulations: int,
    trials: int,
    max_steps: int,
    test_step_limit: int,
    seed: int,
    fill_speed: float,
    optimal: int | None,
    random_step_limit: int = 10000,
    progress: Callable[[int], None] | None = None,
    record_paths: bool = False,
    baselines: bool = False,
    q_params: QLearningParams | None = None,
    engine: E.Engine = "auto",
) -> tuple[list[dict], BatchResult]:
    """The paper's Table 1 on ``model``: computed rows, then the published ones.

    Random walk: one trial of at most ``random_step_limit`` steps per simulation. This method:
    ``trials`` learning trials (each at most ``max_steps``), then one test trial under
    ``test_step_limit``, per simulation. With ``baselines``, Q-learning and LRTA* (both
    heuristics; `apf_robot.grid.baselines`) follow this method's row under the same
    protocol, seed and limits; Q-learning's test trial is greedy. ``engine`` chooses the
    kernels' copy for every learner (`apf_robot.engine`). ``progress`` is called with the
    number of trials that ended since its last call, `table1_trials` in all, the random
    walk's included.
    """
    check_budget(model.n_states, simulations, trials + 1)  # both, before either runs
    check_budget(model.n_states, simulations, 1, fields=False)
    # the walk runs first (10,000 steps a trial): its trials are told too, so a progress
    # bar's total is every trial run and its count moves when the walk's trials end
    walk = run_random_walk(model, simulations=simulations, max_steps=random_step_limit, seed=seed,
                           progress=progress, engine=engine)  # fmt: skip
    flow = run_waterflow(
        model,
        field,
        simulations=simulations,
        trials=trials,
        max_steps=max_steps,
        seed=seed,
        fill_speed=fill_speed,
        test_step_limit=test_step_limit,
        progress=progress,
        record_paths=record_paths,
        engine=engine,
    )
    rows = [
        table1_row("Random walk", random_step_limit, walk.steps[:, 0], walk.reached[:, 0], optimal),
        table1_row(
            f"APF + water flow ({trials} learning trials)",
            test_step_limit,
            flow.steps[:, -1],
            flow.reached[:, -1],
            optimal,
        ),
    ]
    if baselines:
        protocol: dict[str, Any] = dict(
            simulations=simulations,
            trials=trials,
            max_steps=max_steps,
            seed=seed,
            test_step_limit=test_step_limit,
            progress=progress,
            engine=engine,
        )
        learners = [("Q-learning", run_q_learning(model, params=q_params, **protocol))]
        for heuristic, label in (("manhattan", "Manhattan"), ("zero", "zero")):
            res = run_lrta_star(model, heuristic=heuristic, **protocol)
            learners.append((f"LRTA*, {label} heuristic", res))
        rows += [
            table1_row(
                f"{name} ({trials} learning trials)",
                test_step_limit,
                res.steps[:, -1],
                res.reached[:, -1],
                optimal,
            )
            for name, res in learners
        ]
    rows += [dict(r, published=True) for r in PUBLISHED_TABLE1]
    return rows, flow
