"""Eq. (13)-(15) and the validity of states and motions."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from stiffmill.core.errors import InputError, PlanningError
from stiffmill.core.planning import RmpSpace, Validity, ValidityThresholds, evaluate_grid, invalid_k_ranges
from stiffmill.core.planning.dp import transition_shifts
from stiffmill.core.planning.grid import start_goal_columns
from stiffmill.core.planning.rmp import joint_difference, joint_step_ok, state_validity
from stiffmill.core.process import FrameConstraint, ProcessFrameConstraints
from stiffmill.core.product import Edge, ProductModel


def test_dimension_bounds_and_corners(space):
    assert space.dimension == 2  # Eq. 13: k and delta-alpha
    (k0, k1), (a0, a1) = space.bounds  # Eq. 14
    assert (k0, k1) == (0.0, 400.0)
    assert (a0, a1) == pytest.approx((-np.pi, np.pi))
    # A->B feeds +x, B->C +y, C->D -x, D->A -y: about the tool axis (pointing down) each corner turns -90 deg
    np.testing.assert_allclose(np.degrees(space.corner_angles), [-90, -90, -90])
    np.testing.assert_allclose(np.degrees(space.heading_offset([0, 100, 100.5, 250, 400])), [0, 0, -90, -180, -270])
    # 86 mm per 100 units of k at 5 mm/s: 0.172 s per unit
    assert space.seconds_per_k(50.0) == pytest.approx(0.086 / 100 / 0.005)


def test_start_and_goal_are_the_least_cost_valid_states(grid):
    """Eq. 15, against a plain search over the two rows."""
    s, g = start_goal_columns(grid)
    for row, col in ((0, s), (-1, g)):
        best = min((c, j) for j, c in enumerate(grid.cost_mm[row]) if grid.valid[row, j])
        assert col == best[1]


def test_corner_shift_keeps_the_heading(grid):
    shifts = transition_shifts(grid)
    assert set(np.flatnonzero(shifts).tolist()) == {100, 200, 300}
    assert np.all(shifts[[100, 200, 300]] == 90)  # +90 columns of 1 deg
    # the TCP frame just past the corner with delta-alpha + 90 deg equals the frame at the corner
    from stiffmill.core.cost import tcp_frames

    t = tcp_frames(grid.space.task, [100.0, 100.0 + 1e-9], np.radians([10.0, 100.0]))
    np.testing.assert_allclose(t[0], t[1], atol=1e-9)


def test_state_validity_margins(square):
    task = square.task
    q = np.radians([[0, -90, 90, 0, 30, 0],      # valid
                    [0, -90, 90, 0, 2, 0],       # wrist: |A5| < 5 deg
                    [0, -90, -1, 0, 30, 0],      # elbow: A3 near -1.957 deg
                    [0, -90, 90, 0, 122.0, 0],   # within 1 deg of the A5 limit 122.5
                    [0, -90, -30, 0, 30, 0]])    # wrist centre 0.25 m behind A1: fine for shoulder_m = 0.1
    reach = np.array([True, True, True, True, False])
    v = state_validity(task, q, reach, ValidityThresholds())
    assert v.tolist() == [Validity.VALID, Validity.WRIST_SINGULARITY, Validity.ELBOW_SINGULARITY,
                          Validity.JOINT_LIMIT, Validity.UNREACHABLE]
    shoulder = np.radians([0, -90, -16.96, 0, 30, 0])  # wrist centre ~0 m from the A1 axis
    assert state_validity(task, shoulder, True, ValidityThresholds()) == Validity.SHOULDER_SINGULARITY


def test_joint_speed_budget(square):
    task = square.task
    v = task.resource.robot.kinematics.velocity  # rad/s
    q0 = np.zeros(6)
    step = v * 0.1
    assert joint_step_ok(task, q0, q0 + 0.99 * step, 0.1, ValidityThresholds())
    assert not joint_step_ok(task, q0, q0 + 1.01 * step * np.eye(6)[3], 0.1, ValidityThresholds())
    assert not joint_step_ok(task, q0, q0 + 0.99 * step, 0.1, ValidityThresholds(joint_speed_fraction=0.5))
    # A6 from 179 to -179 deg is a 2 deg move, not 358
    np.testing.assert_allclose(np.degrees(joint_difference(np.radians([0, 0, 0, 0, 0, 179]),
                                                           np.radians([0, 0, 0, 0, 0, -179])))[5], 2.0)


def test_unreachable_stretch_is_reported(square):
    # a straight path that leaves the reach of the arm in its middle edge
    far = ProductModel((Edge([1.3, 0, 0.1], [1.3, 0.4, 0.1], [0, 0, -1]),
                        Edge([1.3, 0.4, 0.1], [3.6, 0.4, 0.1], [0, 0, -1]),
                        Edge([3.6, 0.4, 0.1], [3.6, 0.5, 0.1], [0, 0, -1])), l=20)
    task = replace(square.task, product=far)
    grid = evaluate_grid(RmpSpace(task, 2, ValidityThresholds()), 1.0, 5.0)
    ranges = invalid_k_ranges(grid)
    assert ranges and ranges[-1][1] == 60.0
    assert ranges[0][0] > 20.0 and ranges[0][2] == "UNREACHABLE"
    from stiffmill.core.planning import PlanOptions, plan_task

    with pytest.raises(PlanningError) as exc:
        plan_task(task, 2, PlanOptions(k_step=1.0, dalpha_step_deg=5.0))
    assert exc.value.k_ranges == ranges
    assert "UNREACHABLE" in str(exc.value)


def test_bad_spaces(square):
    with pytest.raises(InputError, match=r"^edge 2 of 2\.start = \(1360, 0, 100\) mm: is 10\.000 mm from the end of "
                                         r"edge 1 of 2: a milling path must be continuous$") as exc:
        ProductModel((Edge([1.3, 0, 0.1], [1.35, 0, 0.1], [0, 0, -1]), Edge([1.36, 0, 0.1], [1.4, 0, 0.1], [0, 0, -1])))
    assert exc.value.edge_number == 2
    fixed = replace(square.task.process, frame_constraints=ProcessFrameConstraints(A=FrameConstraint("A")))
    with pytest.raises(PlanningError, match="nothing to plan"):
        RmpSpace(replace(square.task, process=fixed), 2, ValidityThresholds())
    with pytest.raises(InputError, match="joint_speed_fraction"):
        ValidityThresholds(joint_speed_fraction=1.5)
    with pytest.raises(InputError, match="dalpha_step_deg"):
        evaluate_grid(RmpSpace(square.task, 2, ValidityThresholds()), 1.0, 7.0)
