"""T-RRT (OMPL, mechanical work) in its child process: valid, reproducible, never better than DP."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.ik import status_of
from stiffmill.core.planning import evaluate_path, plan_dp
from stiffmill.core.planning.trrt import Chart, plan_trrt



@pytest.fixture(scope="module")
def trrt_seed_5(grid):
    return plan_trrt(grid, seed=5, time_limit_s=20.0)


def test_same_seed_same_plan(grid, trrt_seed_5):
    again = plan_trrt(grid, seed=5, time_limit_s=20.0)
    np.testing.assert_array_equal(again.waypoints, trrt_seed_5.waypoints)
    np.testing.assert_array_equal(again.dalpha_on_grid, trrt_seed_5.dalpha_on_grid)


def test_trrt_plan_is_a_valid_motion_and_not_better_than_dp(grid, space, trrt_seed_5):
    r = trrt_seed_5
    assert np.all(np.diff(r.waypoints[:, 0]) >= 0)  # T-RRT itself only moved forward
    path = evaluate_path(space, grid.k, r.dalpha_on_grid)
    assert path.valid, path.violations
    assert np.all(status_of(space.task.resource.robot, path.q) == space.configuration)
    dp = evaluate_path(space, grid.k, grid.dalpha[plan_dp(grid).columns])
    # DP is optimal on the grid: T-RRT's path, sampled on the same grid, cannot do better
    assert dp.mechanical_work <= path.mechanical_work + 1e-9
    # and the start and goal are those of Eq. 15
    assert r.dalpha_on_grid[0] == pytest.approx(dp.dalpha[0], abs=1e-9)


def test_trrt_follows_a_hand_made_valley(straight_space, synthetic_grid):
    space = straight_space(0.344, 400.0)
    k = space.task.product.k_grid(1.0)
    a_deg = np.arange(-180.0, 180.5, 1.0)
    valley = 60.0 * np.sin(2 * np.pi * k / 400.0)
    cost = 1.0 + ((a_deg[None, :] - valley[:, None]) / 30.0) ** 2
    g = synthetic_grid(space, 1.0, 1.0, cost)
    r = plan_trrt(g, seed=2, time_limit_s=20.0)
    off = np.degrees(r.dalpha_on_grid) - valley
    assert np.mean(np.abs(off)) < 15.0  # approximately along the valley (DP: exactly on it)
    mean_cost = np.mean(1.0 + (off / 30.0) ** 2)
    assert mean_cost < 1.3


def test_chart_reads_the_grid_across_corners(grid):
    chart = Chart(grid)
    # on grid nodes the chart returns the grid's cost; psi = delta-alpha + theta(k)
    for i, j in ((0, 0), (50, 100), (100, 297), (101, 10), (250, 359)):
        k = grid.k[i]
        psi = np.degrees(grid.dalpha[j]) + np.degrees(grid.space.heading_offset(k))
        valid, cost, q = chart.lookup(k, psi)
        assert valid[0]
        assert cost[0] == pytest.approx(grid.cost_mm[i, j], rel=1e-12)
        np.testing.assert_allclose(q[0], grid.q[i, j], atol=1e-12)
    # a motion at constant heading across the corner at k = 100 is smooth; a constant delta-alpha is not
    psi = np.degrees(grid.dalpha[200])
    assert chart.segment_ok(99.0, psi, 102.0, psi, 0.5)
    # keeping delta-alpha (heading -90 deg at the corner) is a jump the wrist cannot make at the feed rate
    assert not chart.segment_ok(99.0, psi, 102.0, psi - 90.0, 0.5)
    assert not chart.segment_ok(102.0, psi, 99.0, psi, 0.5)  # backwards


def test_bad_options(grid):
    with pytest.raises(InputError, match="cost_source"):
        plan_trrt(grid, cost_source="fast")
