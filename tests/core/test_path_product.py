"""The toolpath product: frames that follow the points, the reference carried along the tool axes, links
between segments, and the seed's square as a toolpath giving the same physics as its edge model."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stiffmill.core.cost import state_cost
from stiffmill.core.errors import InputError
from stiffmill.core.frames import euler_zyx
from stiffmill.core.path_product import DEFAULT_RAPID_M_S, LINK_K_MM, PathProduct
from stiffmill.core.planning.plan import PlanOptions, plan_task
from stiffmill.core.planning.rmp import RmpSpace, ValidityThresholds
from stiffmill.core.toolpath import CuttingSegment, Toolpath

DOWN = (0.0, 0.0, -1.0)


def _segment(points, dirs=DOWN, feed=0.005, first_line=1, operation="op"):
    p = np.asarray(points, dtype=float)
    d = np.broadcast_to(np.asarray(dirs, dtype=float), p.shape)
    return CuttingSegment(p, d, np.full(len(p), feed), np.arange(first_line, first_line + len(p)), operation)


@pytest.fixture(scope="module")
def square_path(square):
    e = square.task.product.edges
    pts = np.array([e[0].start] + [x.end for x in e])
    return replace(square.task, product=PathProduct(Toolpath((_segment(pts),), "square.cl")))


def test_the_square_as_a_toolpath_has_the_edge_models_state_costs(square, square_path, rng):
    """k in mm along the 4 x 86 mm path against k = 100 per edge; delta-alpha about the first edge's feed
    direction against each edge's own: delta-alpha_edge = delta-alpha - theta (the corners passed)."""
    assert square_path.product.k_max == pytest.approx(344.0)
    k_mm = rng.uniform(0, 344, 200)
    da = rng.uniform(-np.pi, np.pi, 200)
    k_edge = k_mm / 86.0 * 100.0
    theta = RmpSpace(square.task, 2, ValidityThresholds()).heading_offset(k_edge)
    da_edge = np.mod(da - theta + np.pi, 2 * np.pi) - np.pi
    a = state_cost(square_path, k_mm, da, 2)
    b = state_cost(square.task, k_edge, da_edge, 2)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.cost_m, b.cost_m, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(a.deviation_product_m, b.deviation_product_m, atol=1e-15)  # feed, contour, depth
    np.testing.assert_allclose(a.force_base_n, b.force_base_n, atol=1e-9)


def test_planning_the_square_as_a_toolpath(square, square_path):
    p = plan_task(square_path, 2, PlanOptions(k_step=1.0))
    e = plan_task(square.task, 2, PlanOptions())
    assert p.path.valid, p.path.violations
    # the same physics on a 0.86 mm finer k grid: the same constant heading, the plan within 0.5 %
    assert p.constant_heading_deg == e.constant_heading_deg == pytest.approx(159.0)
    assert p.path.mean_deviation_mm == pytest.approx(e.path.mean_deviation_mm, rel=5e-3)
    assert p.path.stops == ()  # no stop to turn the spindle: the reference does not jump at the corners
    np.testing.assert_allclose(p.path.tcp_frames[:, :3, 3], (square.task.resource.world_in_base
                                                            @ square_path.product.frame(p.path.k))[:, :3, 3])


def test_frames_follow_the_points_and_tool_axes_through_the_part_frame():
    pts = np.array([[0, 0, 0], [0.01, 0, 0], [0.02, 0.005, 0.001], [0.03, 0.005, 0.002]])
    dirs = np.array([[0, 0, -1], [0.1, 0, -1], [0.2, 0.1, -1], [0.2, 0.2, -1]])
    part = np.eye(4)
    part[:3, :3] = euler_zyx(*np.radians([30.0, 10.0, -5.0]))
    part[:3, 3] = [1.2, -0.3, 0.4]
    prod = PathProduct(Toolpath((_segment(pts, dirs),), "t.cl"), part)
    t = prod.frame(prod.k_nodes)
    world = pts @ part[:3, :3].T + part[:3, 3]
    np.testing.assert_allclose(t[:, :3, 3], world, atol=1e-12)
    z = dirs / np.linalg.norm(dirs, axis=1, keepdims=True) @ part[:3, :3].T
    np.testing.assert_allclose(t[:, :3, 2], z, atol=1e-12)
    # k is the path length in mm
    np.testing.assert_allclose(np.diff(prod.k_nodes), np.linalg.norm(np.diff(pts, axis=0), axis=1) * 1e3)
    for r in t[:, :3, :3]:
        np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_the_reference_does_not_turn_about_the_tool_axis():
    """Tool axes tilting about a fixed world axis: the frame's angular velocity has no part along the tool
    axis (rotation-minimising), and where the axis stays constant the reference does not change at all."""
    n = 200
    ang = np.radians(np.linspace(0, 40, n))
    tilt = np.stack([np.sin(ang), np.zeros(n), -np.cos(ang)], axis=1)  # tilts about world y
    dirs = np.concatenate([tilt, np.tile(tilt[-1], (50, 1))])
    pts = np.stack([np.zeros(n + 50), np.linspace(0, 0.25, n + 50), np.zeros(n + 50)], axis=1)
    prod = PathProduct(Toolpath((_segment(pts, dirs),), "t.cl"))
    r = prod.rotation(prod.k_nodes)
    rel = np.swapaxes(r[:-1], -1, -2) @ r[1:]
    twist = (rel[:, 1, 0] - rel[:, 0, 1]) / 2  # rotation about the tool axis between neighbours
    assert np.max(np.abs(twist)) < 1e-5  # O(step^2) of the 0.2 deg steps, against 3.5e-3 rad per step
    np.testing.assert_allclose(r[n:, :, 0], np.broadcast_to(r[n, :, 0], (50, 3)), atol=1e-15)
    # the feed frame carries the path tangent (here world y), the product frame the reference
    f = prod.feed_rotation(prod.k_nodes[1:])
    np.testing.assert_allclose(f[:, :3, 0] @ [0, 1, 0], 1.0, atol=1e-12)


def test_links_between_segments_take_no_k_and_the_rapids_time():
    a = _segment([[0, 0, 0], [0.05, 0, 0]], operation="rough")
    b = _segment([[0.05, 0.03, 0], [0.05, 0.08, 0]], first_line=10, operation="finish")
    prod = PathProduct(Toolpath((a, b), "t.cl"))
    assert prod.n == 2 and prod.k_max == pytest.approx(100.0 + LINK_K_MM)
    np.testing.assert_allclose(prod.segment_k, [[0, 50], [50 + LINK_K_MM, 100 + LINK_K_MM]])
    mid = 50 + LINK_K_MM / 2
    assert prod.is_link([mid]).tolist() == [True] and prod.is_link([25.0, 75.0]).tolist() == [False, False]
    assert prod.cutting([mid, 75.0]).tolist() == [0.0, 1.0]
    # the link lasts its 30 mm at the rapid speed, a cut its length at the programmed feed
    link_s = prod.seconds_per_k([50 + LINK_K_MM])[0] * LINK_K_MM
    assert link_s == pytest.approx(0.030 / DEFAULT_RAPID_M_S)
    assert prod.seconds_per_k([75.0])[0] == pytest.approx(1e-3 / 0.005)
    assert prod.edge_index([25.0, 50.0, 50 + LINK_K_MM, 75.0]).tolist() == [0, 0, 1, 1]  # a segment's first point is its own
    rows = prod.k_grid(10.0)
    assert rows.tolist() == pytest.approx([0, 10, 20, 30, 40, 50, 50 + LINK_K_MM, 60, 70, 80, 90, 100])


def test_a_plan_across_a_link_is_the_two_cuts_planned_alone(square):
    """Two cuts in opposite directions joined by a 0.5 m rapid: the spindle may re-orient freely there
    (the robot slows the link down to its joint speeds where it must), so the optimum over both -- one DP
    across the link -- is the two cuts' own optima put together, whatever the rapid speed."""
    e = square.task.product.edges
    p0, p1 = e[0].start, e[0].end
    a = _segment([p0, p1])
    b = _segment([p1 + [0, 0.5, 0], p0 + [0, 0.5, 0]], first_line=5)
    opts = PlanOptions(k_step=2.0, dalpha_step_deg=2.0)

    def planned(*segs, rapid_m_s=DEFAULT_RAPID_M_S):
        return plan_task(replace(square.task, product=PathProduct(Toolpath(segs, "t.cl"), rapid_m_s=rapid_m_s)), 2, opts)

    both, only_a, only_b = planned(a, b), planned(a), planned(b)
    assert both.path.valid, both.path.violations
    assert both.path.mean_deviation_mm == pytest.approx(
        (only_a.path.mean_deviation_mm + only_b.path.mean_deviation_mm) / 2, rel=1e-6)  # 86 mm each
    fast = planned(a, b, rapid_m_s=5.0)
    assert fast.path.valid and fast.path.mean_deviation_mm == both.path.mean_deviation_mm
    # the link is reported: 0.5 m at 0.25 m/s = 2 s is enough; at 5 m/s (0.1 s) the joints need longer
    (k_link, rapid_s, joints_s, turn_deg), = both.path.links
    assert k_link == pytest.approx(86 + LINK_K_MM) and rapid_s == pytest.approx(2.0) and joints_s == rapid_s
    (_, rapid_s, joints_s, _), = fast.path.links
    assert rapid_s == pytest.approx(0.1) and joints_s > 0.1
    k = both.path.k
    at_link = int(np.flatnonzero(np.isclose(k, 86.0))[0])
    np.testing.assert_allclose(both.path.dalpha[:at_link + 1], only_a.path.dalpha, atol=1e-12)
    # the second cut alone refers delta-alpha to its own feed direction, opposite to the first cut's
    half_turn_off = np.mod(both.path.dalpha[at_link + 1:] - only_b.path.dalpha, 2 * np.pi) - np.pi  # 0: pi apart
    np.testing.assert_allclose(half_turn_off, 0.0, atol=1e-9)


def test_a_cut_along_the_tool_axis_is_refused_with_its_line():
    seg = _segment([[0, 0, 0], [0.01, 0, 0], [0.01, 0, -0.01]], first_line=7)
    with pytest.raises(InputError, match=r"t.cl:9 .*moves along the tool axis"):
        PathProduct(Toolpath((seg,), "t.cl"))


def test_the_reference_survives_an_axis_that_turns_onto_it():
    """A top-face cut along x, then a side wall with the tool along x (3+2): the reference is carried by
    the least rotation that takes one axis to the other, and stays a unit vector normal to the axis."""
    a = _segment([[0, 0, 0], [0.05, 0, 0]])
    b = _segment([[0.06, -0.02, -0.01], [0.06, 0.03, -0.01]], dirs=(1.0, 0.0, 0.0), first_line=5)
    prod = PathProduct(Toolpath((a, b), "t.cl"))
    x = prod.x_ref
    assert np.all(np.isfinite(x))
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.einsum("ij,ij->i", x, prod.tool_dirs), 0.0, atol=1e-12)
    # the least rotation from -z to +x (about y) takes the reference +x to +z
    np.testing.assert_allclose(x[-1], [0, 0, 1], atol=1e-12)


def test_interpolated_columns_keep_the_exact_ones(square):
    """Evaluated exactly every 6 deg and interpolated: at the exact columns the grid is the exact grid, also
    beside invalid states (configuration 1 of the square has some)."""
    from stiffmill.core.planning.grid import evaluate_grid

    space = RmpSpace(square.task, 1, ValidityThresholds())
    exact = evaluate_grid(space, 4.0, 1.0)
    coarse = evaluate_grid(space, 4.0, 1.0, exact_dalpha_step_deg=6.0)
    cols = np.arange(0, exact.dalpha.size, 6)
    assert (~exact.valid).any() and exact.valid.any()
    np.testing.assert_array_equal(coarse.validity[:, cols], exact.validity[:, cols])
    np.testing.assert_allclose(coarse.cost_mm[:, cols], exact.cost_mm[:, cols], rtol=1e-12)
    ok = exact.valid[:, cols]
    np.testing.assert_allclose(coarse.q[:, cols][ok], exact.q[:, cols][ok], atol=1e-6)  # single precision
    between = coarse.valid & exact.valid
    assert np.nanmax(np.abs(coarse.cost_mm - exact.cost_mm)[between] / exact.cost_mm[between]) < 2e-3


def test_a_plan_keeps_a_re_orientation_at_a_link_within_a_range(square):
    """delta-alpha limited to +-150 deg: a link from -140 to +140 deg is kept as planned (not unwrapped
    out of the range and clipped)."""
    from stiffmill.core.planning.plan import on_samples
    from stiffmill.core.process import FrameConstraint

    a = _segment([[1.25, -0.04, 0.099], [1.30, -0.04, 0.099]])
    b = _segment([[1.25, 0.04, 0.099], [1.30, 0.04, 0.099]], first_line=5)
    fc = replace(square.task.process.frame_constraints, A=FrameConstraint("A", "Range", 0.0, -np.radians(150), np.radians(150)))
    task = replace(square.task, product=PathProduct(Toolpath((a, b), "t.cl")),
                   process=replace(square.task.process, frame_constraints=fc))
    space = RmpSpace(task, 2, ValidityThresholds())
    k = task.product.k_grid(25.0)
    da = np.radians([-140, -140, -140, 140, 140, 140])
    ks, das = on_samples(space, k, da)
    np.testing.assert_allclose(das[np.searchsorted(ks, k)], da, atol=1e-12)
