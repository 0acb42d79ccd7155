"""plan_task end to end: the plan, its baseline, and the plan.json contract."""
from __future__ import annotations

import json

import numpy as np
import pytest

from stiffmill.adapters.plan_json import SCHEMA_PATH, plan_to_dict
from stiffmill.core.errors import InputError
from stiffmill.core.planning import PlanOptions, plan_task


@pytest.fixture(scope="module")
def dp_plan(square):
    return plan_task(square.task, square.configuration, PlanOptions(planner="dp", objective="mean"))


def test_plan_and_baseline(dp_plan):
    p, b = dp_plan.path, dp_plan.baseline
    assert p.valid, p.violations
    # every grid step of k, plus the samples of turns at corner stops
    assert np.array_equal(np.unique(p.k), np.arange(401.0)) and set(np.diff(p.k)) <= {0.0, 1.0}
    # the baseline (delta-alpha = 0 along each edge) stops at each corner and turns the spindle by -90 deg
    assert b.valid, b.violations
    assert b.stops == ((100.0, 0.0, -90.0), (200.0, 0.0, -90.0), (300.0, 0.0, -90.0))
    assert np.all(b.dalpha[np.r_[True, np.diff(b.k) > 0]] == 0)
    assert p.mean_deviation_mm < b.mean_deviation_mm and p.max_deviation_mm < b.max_deviation_mm
    from stiffmill.core.planning.plan import improvement_pct

    assert improvement_pct(2.0, 1.5) == pytest.approx(25.0) and np.isnan(improvement_pct(0.0, 1.0))
    # the headline is against the best constant heading, a stronger reference than delta-alpha = 0 here
    c = dp_plan.baselines["constant_heading"]
    assert b.mean_deviation_mm > c.mean_deviation_mm > p.mean_deviation_mm
    assert dp_plan.improvement_over("delta_alpha_zero")["mean_deviation"] > dp_plan.improvement["mean_deviation"] > 0
    # the nominal TCP frames are where FK puts the tool
    from stiffmill.core.robot import tcp_pose

    np.testing.assert_allclose(tcp_pose(dp_plan.task.resource.robot, dp_plan.task.resource.tool, p.q), p.tcp_frames,
                               atol=1e-9)


def test_a_turn_at_a_stop_across_the_ends_of_a_full_turn_goes_the_short_way():
    """-179 to 179 deg on a full-turn range is a 2 deg turn: listed as it is, never through 0 deg. On a
    range that is not a circle it is the 358 deg the numbers say, in steps."""
    from stiffmill.core.planning.path import MAX_TURN_STEP_DEG
    from stiffmill.core.planning.plan import _turns_in_steps

    k = np.array([99.0, 100.0, 100.0, 100.0, 101.0])
    da = np.radians([-175.0, -177.0, -179.0, 177.0, 177.0])
    ks, das = _turns_in_steps(k, da, -np.pi)
    np.testing.assert_array_equal(ks, [99.0, 100.0, 100.0, 100.0, 100.0, 101.0])  # 4 deg in two 2 deg steps
    np.testing.assert_allclose(np.degrees(das), [-175.0, -177.0, -179.0, 179.0, 177.0, 177.0], atol=1e-9)
    ks, das = _turns_in_steps(k, da)
    assert np.count_nonzero(ks == 100.0) == 3 + int(np.ceil(356 / MAX_TURN_STEP_DEG)) - 1
    assert np.abs(np.degrees(das)).min() < 1.0  # the long way passes 0 deg


@pytest.mark.parametrize("objective", ["max", "mean"])
def test_a_free_end_plan_is_never_worse_than_the_best_constant_heading_by_its_own_measure(square, objective):
    """Evaluated exactly, as the user sees it: a max plan's corner turn across +-180 deg once took the long
    way through the worst states, 1.000 mm against the constant heading's 0.741 mm."""
    plan = plan_task(square.task, square.configuration, PlanOptions(objective=objective))
    c = plan.baselines["constant_heading"]
    mine, theirs = ((plan.path.max_deviation_mm, c.max_deviation_mm) if objective == "max" else
                    (plan.path.mean_deviation_mm, c.mean_deviation_mm))
    steps = np.abs(np.diff(np.unwrap(plan.path.dalpha)))
    at_stop = np.diff(plan.path.k) == 0
    assert at_stop.any() and np.degrees(steps[at_stop]).max() <= 2.0 + 1e-9
    # each stop's whole turn is at most half a turn (the long way around was 394 deg in 2 deg steps)
    stop_of = plan.path.k[:-1][at_stop]
    per_stop = np.bincount(np.unique(stop_of, return_inverse=True)[1], weights=steps[at_stop])
    assert np.degrees(per_stop).max() <= 180.0 + 1e-9, np.degrees(per_stop)
    assert plan.path.valid and mine <= theirs + 1e-9, (mine, theirs)


def test_without_corner_stops_the_baseline_fails_at_the_corners(square):
    from stiffmill.core.planning import ValidityThresholds

    plan = plan_task(square.task, square.configuration,
                     PlanOptions(objective="mean", thresholds=ValidityThresholds(corner_stops=False)))
    assert plan.path.valid
    b = plan.baseline
    assert np.all(b.dalpha == 0) and not b.valid
    # the spindle would have to turn 90 deg about the tool axis within one step of the feed
    assert [v.split(":")[0] for v in b.violations] == [
        f"joint speed too high between k {c} and {c + 1}" for c in (100, 200, 300)]


def test_plan_json_follows_the_schema(dp_plan):
    jsonschema = pytest.importorskip("jsonschema")
    doc = json.loads(json.dumps(plan_to_dict(dp_plan), allow_nan=False))
    schema = json.loads(SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(doc, schema)
    assert doc["schema"] == "stiffmill.plan/1"
    assert len(doc["rmp_path"]) == len(doc["joint_path_deg"]) == len(doc["tcp_frames"]) == dp_plan.path.k.size
    # mm and deg at the edge: the first TCP frame sits at corner A of the square
    np.testing.assert_allclose(doc["tcp_frames"][0][0][3], 1257.0, atol=1e-6)
    np.testing.assert_allclose(np.array(doc["joint_path_deg"]), np.degrees(dp_plan.path.q), atol=1e-6)
    assert doc["summary"]["baseline"]["valid_motion"] is True
    assert len(doc["summary"]["baseline"]["stops"]) == 3
    assert doc["configuration"]["status"] == 2
    assert "cost_map" not in doc  # the grid is costmap.npz, its own file
    assert len(doc["baseline_path"]["rmp_path"]) == 401 + 3 * 90  # the turns at the three corner stops
    bad = dict(doc, rmp_path=[[0.0]])
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, schema)


def test_trrt_plan_end_to_end(square):
    plan = plan_task(square.task, square.configuration, PlanOptions(planner="trrt", seed=3, time_limit_s=20))
    assert plan.path.valid, plan.path.violations
    assert plan.planning_time_s > 0 and plan.options.planner == "trrt"


@pytest.mark.parametrize("kwargs, field", [
    (dict(planner="rrt"), "planner"), (dict(objective="fast"), "objective"),
    (dict(planner="trrt", objective="max"), "objective"), (dict(seed=-1), "seed"),
    (dict(time_limit_s=0), "time_limit_s"), (dict(epsilon=-1.0), "epsilon"),
])
def test_bad_options(kwargs, field):
    with pytest.raises(InputError, match=field):
        PlanOptions(**kwargs)


def test_constant_heading_values_by_brute_force(square, straight_space, synthetic_grid):
    """On a made-up map, the grid figure of every constant heading equals a loop written here."""
    from stiffmill.core.planning.plan import constant_heading_values

    space = straight_space(0.2, 100.0)  # one edge: a constant heading is a constant delta-alpha column
    k = space.task.product.k_grid(1.0)
    a_deg = np.arange(-180.0, 180.5, 1.0)
    rng = np.random.default_rng(3)
    cost = 1.0 + rng.uniform(0, 1, size=(k.size, a_deg.size))
    cost[:, -1] = cost[:, 0]  # a full turn: the last column is the first
    cost[40, 200] = np.nan  # heading 20 deg meets an invalid state
    g = synthetic_grid(space, 1.0, 1.0, cost)
    for objective in ("mean", "max"):
        v = constant_heading_values(g, objective)
        assert v.shape == (360,) and np.isinf(v[200])
        for j in (0, 17, 199, 359):
            col = cost[:, j]
            expected = col.max() if objective == "max" else sum((col[i] + col[i + 1]) / 2 for i in range(k.size - 1))
            assert v[j] == pytest.approx(expected, rel=1e-12)


def test_constant_heading_values_through_corners_by_brute_force(grid):
    """On the example (corners of -90 deg), heading j meets column j + 90 q of edge q + 1 (mod 360)."""
    from stiffmill.core.planning.plan import constant_heading_values

    v = constant_heading_values(grid, "mean")
    cost = grid.cost_mm
    edge = np.clip(np.ceil(grid.k / 100.0).astype(int) - 1, 0, 3)  # Algorithm 1's intervals
    for j in (0, 45, 159 + 180, 300):
        col = cost[np.arange(grid.k.size), (j + 90 * edge) % 360]
        assert v[j] == pytest.approx(np.sum((col[1:] + col[:-1]) / 2), rel=1e-12)


def test_best_constant_heading_beats_every_heading_tried_by_hand(square, grid):
    """The heading chosen over the whole grid is at least as good, exactly evaluated, as every 15th heading."""
    from stiffmill.core.planning import evaluate_path
    from stiffmill.core.planning.path import constant_heading_samples
    from stiffmill.core.planning.plan import best_constant_heading

    psi, best = best_constant_heading(grid, "mean")
    assert best.valid
    space = grid.space
    for psi_deg in range(-180, 180, 15):
        p = evaluate_path(space, *constant_heading_samples(space, grid.k, np.radians(psi_deg)))
        if p.valid:
            assert best.mean_deviation_mm <= p.mean_deviation_mm + 1e-12
    # the spindle keeps its direction in the world: the TCP x axis is the same at every sample
    x_axes = best.tcp_frames[:, :3, 0]
    np.testing.assert_allclose(x_axes, np.broadcast_to(x_axes[0], x_axes.shape), atol=1e-9)


@pytest.mark.parametrize("objective", ["mean", "contour", "depth", "process"])
def test_dp_is_never_worse_than_the_best_constant_heading(square, objective):
    plan = plan_task(square.task, square.configuration, PlanOptions(objective=objective))
    const = plan.baselines["constant_heading"]
    assert plan.path.valid and const.valid
    assert plan.path.objective_value(objective) <= const.objective_value(objective) + 1e-9
    assert plan.improvement["objective"] >= 0.0
    # the three baselines are reported; the headline is against the constant heading
    assert set(plan.baselines) == {"delta_alpha_zero", "constant_heading", "input_orientation"}
    assert plan.improvement == plan.improvement_over("constant_heading")


def test_objectives_work_on_their_own_state_cost(square, straight_space, synthetic_grid):
    """A hand-made map whose contour and depth errors have their valleys at different headings."""
    from dataclasses import replace

    space = straight_space(0.2, 100.0)
    k = space.task.product.k_grid(1.0)
    a_deg = np.arange(-180.0, 180.5, 1.0)
    contour = np.abs(np.broadcast_to(np.sin(np.radians(a_deg - 40.0)), (k.size, a_deg.size)))
    depth = np.abs(np.broadcast_to(np.sin(np.radians(a_deg + 60.0)), (k.size, a_deg.size)))
    dev = np.stack([np.zeros_like(contour), contour, depth], axis=-1)
    g = replace(synthetic_grid(space, 1.0, 1.0, np.linalg.norm(dev, axis=-1) + 0.1), deviation_product_mm=dev)
    from stiffmill.core.planning import plan_dp

    cols = {o: set(np.degrees(g.dalpha[plan_dp(g, o).columns]).round().astype(int) % 180) for o in ("contour", "depth")}
    assert cols == {"contour": {40}, "depth": {120}}
    with pytest.raises(InputError, match="deviation parts"):
        plan_dp(g, "process")


@pytest.mark.parametrize("objective", ["mean", "contour"])
def test_never_worse_than_the_best_constant_heading_on_a_triangle(square, objective):
    """Corners of 120 deg (not a quarter turn) and three edges of another length."""
    from dataclasses import replace

    from stiffmill.core.product import Edge, ProductModel

    c, r = np.array([1.30, 0.0, 0.099]), 0.1 / np.sqrt(3)  # 100 mm sides around the square's centre
    pts = [c + r * np.array([np.cos(a), np.sin(a), 0.0]) for a in np.radians([210.0, 330.0, 90.0])]
    edges = tuple(Edge(pts[i], pts[(i + 1) % 3], [0, 0, -1]) for i in range(3))
    task = replace(square.task, product=ProductModel(edges, 100.0))
    plan = plan_task(task, square.configuration, PlanOptions(objective=objective))
    const = plan.baselines["constant_heading"]
    assert plan.path.valid and const.valid
    assert plan.path.objective_value(objective) <= const.objective_value(objective) + 1e-9


def test_a_grid_refined_from_exact_columns_pickles_and_refines_its_product_frame_deviation_on_demand(space):
    """T-RRT sends the grid to its child process: a refined grid must pickle; its deviation in the product
    frame (refined only when an objective asks) equals the exact one on the exact columns."""
    import pickle

    from stiffmill.core.planning import evaluate_grid

    coarse = evaluate_grid(space, 10.0, 1.0, exact_dalpha_step_deg=12.0)
    exact = evaluate_grid(space, 10.0, 12.0)
    assert coarse.deviation_product_mm is None  # not refined until asked
    back = pickle.loads(pickle.dumps(coarse))
    np.testing.assert_array_equal(back.deviation_product(), coarse.deviation_product())
    np.testing.assert_allclose(coarse.deviation_product()[:, ::12], exact.deviation_product_mm, atol=1e-9)
    np.testing.assert_allclose(coarse.state_cost_of("contour")[:, ::12], exact.state_cost_of("contour"), atol=1e-9)
