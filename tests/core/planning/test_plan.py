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
    assert p.k.size == 401 and np.all(np.diff(p.k) == 1.0)  # resampled at every grid step of k
    # the baseline (delta-alpha = 0 along each edge) stops at each corner and turns the spindle by -90 deg
    assert b.valid, b.violations
    assert b.stops == ((100.0, 0.0, -90.0), (200.0, 0.0, -90.0), (300.0, 0.0, -90.0))
    assert np.all(b.dalpha[np.r_[True, np.diff(b.k) > 0]] == 0)
    assert p.mean_deviation_mm < b.mean_deviation_mm and p.max_deviation_mm < b.max_deviation_mm
    imp = dp_plan.improvement
    assert imp["mean_deviation"] == pytest.approx((1 - p.mean_deviation_mm / b.mean_deviation_mm) * 100)
    # the nominal TCP frames are where FK puts the tool
    from stiffmill.core.robot import tcp_pose

    np.testing.assert_allclose(tcp_pose(dp_plan.task.resource.robot, dp_plan.task.resource.tool, p.q), p.tcp_frames,
                               atol=1e-9)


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
    doc = json.loads(json.dumps(plan_to_dict(dp_plan, include_cost_map=True), allow_nan=False))
    schema = json.loads(SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(doc, schema)
    assert doc["schema"] == "stiffmill.plan/1"
    assert len(doc["rmp_path"]) == len(doc["joint_path_deg"]) == len(doc["tcp_frames"]) == 401
    # mm and deg at the edge: the first TCP frame sits at corner A of the square
    np.testing.assert_allclose(doc["tcp_frames"][0][0][3], 1257.0, atol=1e-6)
    np.testing.assert_allclose(np.array(doc["joint_path_deg"]), np.degrees(dp_plan.path.q), atol=1e-6)
    assert doc["summary"]["baseline"]["valid_motion"] is True
    assert len(doc["summary"]["baseline"]["stops"]) == 3
    assert doc["configuration"]["status"] == 2
    assert len(doc["cost_map"]["state_cost_mm"]) == 401 and len(doc["cost_map"]["state_cost_mm"][0]) == 361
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
