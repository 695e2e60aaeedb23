"""The field's obstacles and defaults (issue 14: one home for defaults; the surviving
mutation of ``u[model.obstacle] = np.inf``)."""

from __future__ import annotations

import numpy as np
import pytest

from apf_robot import params as P
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.generate import pillars_text
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import potential
from apf_robot.method.model import TabularModel
from apf_robot.method.planner import WaterFlowPlanner


def corridor_with_a_rewardless_obstacle() -> TabularModel:
    """Five states in a row; state 2 is an obstacle whose reward is 0 (a model built by
    hand, not a maze: its obstacle is no repulsive source), the goal is state 4."""
    n = 5
    nxt = np.array([[min(s + 1, n - 1), max(s - 1, 0)] for s in range(n)])
    blocked = np.zeros((n, 2), dtype=bool)
    blocked[1, 0] = blocked[3, 1] = True  # into the obstacle
    nxt[1, 0], nxt[3, 1] = 1, 3
    reward = np.array([0.0, 0.0, 0.0, 0.0, 10.0])
    obstacle = np.array([False, False, True, False, False])
    terminal = np.array([False, False, False, False, True])
    coords = np.arange(n, dtype=float)[:, None]
    return TabularModel(
        coords, nxt, blocked, reward, obstacle, terminal, 0,
        action_names=("right", "left"), coord_names=("x",),
    )  # fmt: skip


def test_an_obstacle_is_infinite_even_without_a_negative_reward():
    m = corridor_with_a_rewardless_obstacle()
    u = potential(m)
    # by hand: 1/2 x 10 x (4 - x)^2 at x = 0, 1, 3, 4; the obstacle +inf
    assert u.tolist() == [80.0, 45.0, np.inf, 5.0, 0.0]
    assert np.array_equal(potential(m, direct=True), u)


def test_the_defaults_come_from_params():
    m = maze_model(load_world("key_door"))
    f = P.FieldParams()
    assert np.array_equal(potential(m), potential(m, f.rho0, f.quadratic_radius))
    assert WaterFlowPlanner.from_model(m).fill_speed == P.PlannerParams().fill_speed
    kw = dict(simulations=1, trials=3, max_steps=2000, seed=1)
    a = run_waterflow(m, potential(m), **kw)
    b = run_waterflow(m, potential(m), fill_speed=P.PlannerParams().fill_speed, **kw)
    assert np.array_equal(a.steps, b.steps) and a.potentials.equal(b.potentials)


@pytest.mark.parametrize("frac, rho0", [(0.08, 3.0), (0.02, 4.5), (0.3, 2.0)])
def test_the_local_field_is_the_plain_per_source_sum_bit_for_bit(monkeypatch, frac, rho0):
    from apf_robot.maze.world import parse_world
    from apf_robot.method import field as F

    m = maze_model(parse_world(pillars_text(60, frac, 3), source="pillars"))
    rep = m.repulsive_sources
    args = (m.coords, m.coords[rep], np.abs(m.reward[rep]), rho0)
    direct = F.repulsive_potential_direct(*args)
    monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", 1.0)  # the offset scatter
    local = F.repulsive_potential(*args)
    monkeypatch.setattr(F, "SPARSE_SHIFT_FRACTION", 0.0)  # the shifted adds
    shifted = F.repulsive_potential(*args)
    assert np.array_equal(local, direct) and np.array_equal(shifted, direct)
    assert (
        np.isinf(local[rep]).all()
        and np.isfinite(local[~np.isin(np.arange(m.n_states), rep)]).all()
    )
