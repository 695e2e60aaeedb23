"""The transform (eqs. 5-7) against hand-computed values and the plain per-source sum."""

import math

import numpy as np
import pytest
from helpers import world_from

from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world
from apf_robot.method.field import (
    attractive_potential,
    potential,
    repulsive_potential,
    repulsive_potential_direct,
)

TINY = """
#####
#S.G#
#####
"""


def firas(rho, rho0=3.0, k=1.0):
    return 0.5 * k * (1 / rho - 1 / rho0) ** 2 if rho <= rho0 else 0.0


def test_tiny_world_by_hand():
    w = world_from(TINY)
    m = maze_model(w)
    u = potential(m, rho0=3.0)
    # walls of a 3x5 map; the goal at (1, 3) with gain 10
    walls = [(r, c) for r in range(3) for c in range(5) if (r, c) not in ((1, 1), (1, 2), (1, 3))]

    def by_hand(r, c):
        att = 0.5 * 10 * ((r - 1) ** 2 + (c - 3) ** 2)
        rep = sum(firas(math.hypot(r - wr, c - wc)) for wr, wc in walls)
        return att + rep

    for cell in ((1, 1), (1, 2), (1, 3)):
        assert u[m.space.index(*cell)] == pytest.approx(by_hand(*cell), rel=1e-12)
    # two spot values written out in full: S at (1,1) is 2 cells from the goal
    # walls seen from (1,1): three at 1, four at sqrt 2, two at sqrt 5, (1,4) at exactly
    # rho0 = 3 (contributes 0) and two at sqrt 10 (beyond rho0)
    rep_s = 3 * firas(1) + 4 * firas(math.sqrt(2)) + 2 * firas(math.sqrt(5))
    assert u[m.space.index(1, 1)] == pytest.approx(20.0 + rep_s, rel=1e-12)
    assert np.isinf(u[m.space.index(0, 0)])


def test_key_plane_distance_includes_has_key():
    w = world_from("""
    #######
    #S.K..#
    ###D###
    #....G#
    #######
    """)
    m = maze_model(w)
    u_att = attractive_potential(m.coords, m.coords[m.attractive_sources], np.array([10.0]))
    goal = np.array([3, 5, 1])
    for s in (m.space.index(1, 1, 0), m.space.index(1, 1, 1)):
        d2 = ((m.coords[s] - goal) ** 2).sum()
        assert u_att[s] == pytest.approx(5.0 * d2)
    # the keyless plane sees the goal one unit further away: 5 * (4 + 16 + 1)
    assert u_att[m.space.index(1, 1, 0)] == pytest.approx(105.0)


def test_quadratic_radius_both_branches():
    coords = np.array([[0.0], [1.0], [2.0], [5.0]])
    u = attractive_potential(coords, np.array([[0.0]]), np.array([4.0]), quadratic_radius=2.0)
    # rho <= d: 1/2 k rho^2; rho > d: d k rho (eq. 5 as printed)
    assert u.tolist() == [0.0, 2.0, 8.0, 2.0 * 4.0 * 5.0]


def test_obstacle_states_are_infinite():
    m = maze_model(load_world("key_door"))
    u = potential(m)
    assert np.all(np.isinf(u[m.obstacle]))
    assert np.all(np.isfinite(u[~m.obstacle]))


@pytest.mark.parametrize("world", ["key_door", "u_trap", "open_room"])
@pytest.mark.parametrize("rho0", [1.0, 2.5, 3.0, 4.2])
def test_fast_repulsive_sum_equals_plain_sum(world, rho0):
    m = maze_model(load_world(world))
    rep = m.repulsive_sources
    gains = np.abs(m.reward[rep])
    fast = repulsive_potential(m.coords, m.coords[rep], gains, rho0)
    plain = repulsive_potential_direct(m.coords, m.coords[rep], gains, rho0)
    assert np.array_equal(np.isinf(fast), np.isinf(plain))
    fin = np.isfinite(plain)
    np.testing.assert_allclose(fast[fin], plain[fin], rtol=1e-12, atol=0)


def test_fast_sum_on_random_lattice_with_mixed_gains():
    rng = np.random.default_rng(5)
    coords = (
        np.stack(np.meshgrid(np.arange(9), np.arange(7), np.arange(3), indexing="ij"), -1)
        .reshape(-1, 3)
        .astype(float)
    )
    src = coords[rng.choice(len(coords), 25, replace=False)]
    gains = rng.uniform(0.1, 5.0, 25)
    fast = repulsive_potential(coords, src, gains, 2.7)
    plain = repulsive_potential_direct(coords, src, gains, 2.7)
    fin = np.isfinite(plain)
    np.testing.assert_allclose(fast[fin], plain[fin], rtol=1e-12)
    assert np.array_equal(np.isinf(fast), np.isinf(plain))


def test_off_lattice_coordinates_fall_back_to_plain_sum():
    coords = np.array([[0.0, 0.0], [0.5, 0.25], [3.0, 1.0]])
    src = np.array([[0.0, 1.0]])
    u = repulsive_potential(coords, src, np.array([2.0]), 3.0)
    expect = [
        firas(1.0, 3.0, 2.0),
        firas(math.hypot(0.5, 0.75), 3.0, 2.0),
        firas(math.hypot(3.0, 0.0), 3.0, 2.0),
    ]
    np.testing.assert_allclose(u, expect, rtol=1e-12)


@pytest.mark.parametrize("world", ["key_door", "open_room", "big_maze"])
@pytest.mark.parametrize("rho0", [3.0, 6.5])
def test_bounded_memory_paths_give_the_same_bits(monkeypatch, world, rho0):
    # the scatter in chunks and the shifted adds without their product cache (what a large
    # rho0 on a large world falls back to) add the same numbers in the same order
    from apf_robot.method import field as F

    m = maze_model(load_world(world))
    rep = m.repulsive_sources
    gains = np.abs(m.reward[rep])
    default = repulsive_potential(m.coords, m.coords[rep], gains, rho0)
    monkeypatch.setattr(F, "SCATTER_BYTES", 1)
    monkeypatch.setattr(F, "PRODUCTS_BYTES", 0)
    assert np.array_equal(repulsive_potential(m.coords, m.coords[rep], gains, rho0), default)
    monkeypatch.setattr(F, "_lattice_box", lambda coords: None)  # the scatter: whole, chunks
    monkeypatch.setattr(F, "SCATTER_BYTES", 1 << 40)
    whole = repulsive_potential(m.coords, m.coords[rep], gains, rho0)
    dims = m.coords.shape[1]
    k = len(F.lattice_offsets(dims, rho0, np.ptp(m.coords, axis=0).astype(np.int64)))
    monkeypatch.setattr(F, "SCATTER_BYTES", 3 * k * (dims * 24 + 32))  # chunks of 3 sources
    scattered = repulsive_potential(m.coords, m.coords[rep], gains, rho0)
    assert np.array_equal(scattered, whole)
    plain = repulsive_potential_direct(m.coords, m.coords[rep], gains, rho0)
    fin = np.isfinite(plain)
    assert np.array_equal(np.isinf(scattered), np.isinf(plain))
    np.testing.assert_allclose(scattered[fin], plain[fin], rtol=1e-12, atol=0)


def test_the_shifted_adds_keep_their_products_within_the_cap(monkeypatch):
    # a large rho0 has hundreds of distinct distances; caching one product per distance
    # for the whole block would take about half a gigabyte here
    import tracemalloc

    from apf_robot.method import field as F

    n = 300
    r, c = (a.ravel() for a in np.indices((n, n)))
    coords = np.stack([r, c], axis=1).astype(float)
    border = (r == 0) | (c == 0) | (r == n - 1) | (c == n - 1)
    src = coords[border]
    monkeypatch.setattr(F, "PRODUCTS_BYTES", 8 << 20)
    tracemalloc.start()
    try:
        u = repulsive_potential(coords, src, np.ones(len(src)), 40.0)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 64 << 20, f"{peak / 1e6:.0f} MB"
    # and the field is right: the centre cell is beyond every wall's reach, a cell next to
    # the middle of a wall has it at distance 1
    assert u[(n // 2) * n + n // 2] == 0.0
    assert u[1 * n + n // 2] > 0.5 * (1 - 1 / 40) ** 2
