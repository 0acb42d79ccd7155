"""Workpiece placement: the moved task is the task moved (frames, workpiece, fixtures; not the table), the
coarse-to-fine search finds the minimum of a landscape it is given, and on the real example the planner's
landscape says what the arm's statics say: closer to the base is stiffer."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.task_files import task_from_dict
from stiffmill.core.cost import tcp_frames
from stiffmill.core.placement import Candidate, Placement, Region, evaluate_placement, part_centre, placed, search
from stiffmill.core.planning import PlanOptions

REPO = Path(__file__).resolve().parents[2]
FIXTURE = REPO / "examples" / "fixture" / "task.json"


@pytest.fixture(scope="module")
def fixture_task():
    return task_from_dict(json.loads(FIXTURE.read_text()), str(FIXTURE), FIXTURE.parent).task


def _turn(deg: float, about: np.ndarray, offset) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    t = np.eye(4)
    t[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    t[:3, 3] = about - t[:3, :3] @ about + np.asarray(offset)
    return t


def test_a_placed_task_is_the_task_moved(fixture_task):
    p = Placement(0.12, -0.05, 0.01, 30.0)
    moved = placed(fixture_task, p)
    t = _turn(30.0, part_centre(fixture_task), [0.12, -0.05, 0.01])
    k = np.linspace(0, 400, 23)
    a = np.radians(np.linspace(-170, 170, 23))
    np.testing.assert_allclose(tcp_frames(moved, k, a), t @ tcp_frames(fixture_task, k, a), atol=1e-12)
    np.testing.assert_allclose(moved.product.workpiece.vertices,
                               fixture_task.product.workpiece.vertices @ t[:3, :3].T + t[:3, 3], atol=1e-12)
    for before, after in zip(fixture_task.resource.obstacles, moved.resource.obstacles):
        want = before.pose if before.kind == "table" else t @ before.pose  # the fixtures hold the part
        np.testing.assert_allclose(after.pose, want, atol=1e-12)
    assert {b.kind for b in moved.resource.obstacles} >= {"table", "fixture"}
    np.testing.assert_allclose(part_centre(moved), part_centre(fixture_task) + [0.12, -0.05, 0.01], atol=1e-12)


def test_a_toolpath_part_frame_moves_with_its_placement():
    from stiffmill.adapters.toolpath_task import ToolpathOptions, load_toolpath_task

    rect = load_toolpath_task(REPO / "tests" / "data" / "rect.nc",
                              ToolpathOptions(part_frame_mm_deg=(1250.0, -20.0, 100.0, 30.0, 0.0, 0.0),
                                              depth_of_cut_mm=1.0, teeth=4, tool_diameter_mm=8.0)).task
    p = Placement(-0.2, 0.1, 0.0, -45.0)
    moved = placed(rect, p)
    t = _turn(-45.0, part_centre(rect), [-0.2, 0.1, 0.0])
    np.testing.assert_allclose(moved.product.part_in_world, t @ rect.product.part_in_world, atol=1e-12)
    np.testing.assert_allclose(moved.product.points, rect.product.points @ t[:3, :3].T + t[:3, 3], atol=1e-12)


def test_the_search_finds_the_minimum_of_a_landscape_it_is_given():
    """A smooth bowl with its bottom at (-120, 80) mm and a forbidden corner: the coarse grid (100 mm) and
    three halvings find the bottom to the last step (12.5 mm), report the forbidden ones with their reason,
    and the same inputs give the same ranking."""
    calls = []

    def bowl(batch):
        calls.append(len(batch))
        out = []
        for p in batch:
            if p.dx_m > 0.25 and p.dy_m > 0.25:
                out.append(Candidate(p, math.inf, reason="out of reach"))
                continue
            v = 0.4 + 3.0 * ((p.dx_m + 0.12) ** 2 + (p.dy_m - 0.08) ** 2)
            out.append(Candidate(p, v, v, 2 * v, v + 0.05, True))
        return out

    region = Region((-0.3, 0.3), (-0.3, 0.3), step_m=0.1, levels=3, refine_best=2)
    a, b = search(region, bowl), search(region, bowl)
    best = a.best.placement
    assert abs(best.dx_m + 0.12) <= 0.0125 + 1e-9 and abs(best.dy_m - 0.08) <= 0.0125 + 1e-9
    assert [c.placement for c in a.ranking] == [c.placement for c in b.ranking]
    assert a.reference is not None and a.reference.placement == Placement()
    failed = [c for c in a.ranking if not c.ok]
    assert failed and all(c.reason == "out of reach" for c in failed) and a.ranking[-1] in failed
    assert a.evaluated == len({c.placement.key() for c in a.ranking}) < 49 + 3 * 2 * 8 + 1


def test_on_the_example_closer_to_the_base_is_stiffer_and_failures_say_why(fixture_task):
    """The planner's own landscape: 200 mm nearer the robot the arm is stretched less and the plan deviates
    less than where the part is (1.5 m farther it still reaches, stretched: 3.1 mm); 2.5 m farther it is out of reach, and the candidate says so."""
    opts = PlanOptions(dalpha_step_deg=5)
    here = evaluate_placement(fixture_task, Placement(), opts)
    near = evaluate_placement(fixture_task, Placement(-0.2, 0.0), opts)
    far = evaluate_placement(fixture_task, Placement(2.5, 0.0), opts)
    assert here.ok and near.ok and near.mean_mm < here.mean_mm - 0.05
    assert not far.ok and far.objective == math.inf and far.reason
    assert "UNREACHABLE" in far.reason or "reach" in far.reason


def test_a_hand_made_compliance_makes_the_search_go_where_the_robot_is_stiff(fixture_task):
    """A resource whose A1 is made 30 times as compliant: the deviation A1 adds grows with the part's
    distance from the A1 axis squared (its torque times its lever), so the region near the base becomes
    clearly the stiffest. The search over x finds the nearest placement that plans, and the gain there
    is larger than with the real tables: in mm, what A1's compliance adds and moving nearer removes (as a
    fraction of each robot's own deviation the two are alike: 33 % and 35 %)."""
    from dataclasses import replace

    comp = fixture_task.resource.compliance
    soft = comp.coefficients.copy()
    soft[0] *= 30.0
    soft_task = replace(fixture_task, resource=replace(fixture_task.resource,
                                                       compliance=replace(comp, coefficients=soft)))
    region = Region((-0.3, 0.1), (0.0, 0.0), step_m=0.1, levels=0)
    opts = PlanOptions(dalpha_step_deg=5)

    def evaluator(task):
        return lambda batch: [evaluate_placement(task, p, opts) for p in batch]

    soft_result = search(region, evaluator(soft_task))
    real_result = search(region, evaluator(fixture_task))
    ok = [c for c in soft_result.ranking if c.ok]
    nearest = min(c.placement.dx_m for c in ok)
    assert soft_result.best.placement.dx_m == nearest  # the stiff region wins
    # along x the soft robot's deviation rises monotonically away from the base
    by_x = sorted(ok, key=lambda c: c.placement.dx_m)
    assert all(a.mean_mm < b.mean_mm for a, b in zip(by_x, by_x[1:]))
    gain_mm = lambda r: r.reference.mean_mm - r.best.mean_mm  # noqa: E731
    assert gain_mm(soft_result) > 2 * gain_mm(real_result) > 0
