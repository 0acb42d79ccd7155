"""Eq. (2): the process frame and its constraints (Listing 1)."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.frames import euler_zyx, euler_zyx_from_matrix
from stiffmill.core.process import FrameConstraint, ProcessFrameConstraints


def test_listing_1_defaults_give_full_turn_bounds():
    c = ProcessFrameConstraints()
    assert c.dof == 1
    assert c.dalpha_bounds == pytest.approx((-np.pi, np.pi))


def test_process_frame_is_a_rotation_about_the_tool_axis():
    c = ProcessFrameConstraints()
    t = c.process_frame(np.radians(90))
    np.testing.assert_allclose(t[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    np.testing.assert_allclose(t[:3, 3], 0)
    assert c.process_frame(np.zeros((3, 4))).shape == (3, 4, 4, 4)


def test_euler_convention_by_hand():
    # A = 90 about z, then B = 90 about the new y: x -> z_world? R = Rz(90) Ry(90)
    r = euler_zyx(np.pi / 2, np.pi / 2, 0.0)
    # Ry(90) e_x = (0, 0, -1); Rz(90) leaves it: the new x points down
    np.testing.assert_allclose(r @ [1, 0, 0], [0, 0, -1], atol=1e-15)
    # Ry(90) e_z = (1, 0, 0); Rz(90) turns it to (0, 1, 0)
    np.testing.assert_allclose(r @ [0, 0, 1], [0, 1, 0], atol=1e-15)
    abc = np.array([0.3, -0.4, 1.1])
    np.testing.assert_allclose(euler_zyx_from_matrix(euler_zyx(*abc)), abc, atol=1e-12)


def test_offsets_and_ranges():
    c = ProcessFrameConstraints(
        x=FrameConstraint("x", "Fixed", 0.002),
        A=FrameConstraint("A", "Range", np.radians(10), np.radians(-30), np.radians(60)),
        B=FrameConstraint("B", "Fixed", np.radians(5)),
    )
    assert c.dalpha_bounds == pytest.approx((np.radians(-40), np.radians(50)))
    t = c.process_frame(np.radians(20))
    np.testing.assert_allclose(t[:3, :3], euler_zyx(np.radians(30), np.radians(5), 0.0), atol=1e-15)
    np.testing.assert_allclose(t[:3, 3], [0.002, 0, 0])
    fixed = ProcessFrameConstraints(A=FrameConstraint("A"))
    assert fixed.dof == 0 and fixed.dalpha_bounds == (0.0, 0.0)
    # a zero-width Range (Listing 1's Z) is as good as Fixed
    ProcessFrameConstraints(z=FrameConstraint("z", "Range", 0.0, 0.0, 0.0))


@pytest.mark.parametrize("make, match", [
    (lambda: FrameConstraint("Q"), "axis"),
    (lambda: FrameConstraint("A", "Free"), "Fixed' or 'Range"),
    (lambda: FrameConstraint("A", "Range", 0.0, 1.0, -1.0), "greater than max"),
    (lambda: FrameConstraint("A", "Range", 0.0, None, 1.0), "needs min and max"),
    (lambda: FrameConstraint("A", "Range", 0.0, -4.0, 4.0), "full turn"),
    (lambda: FrameConstraint("x", "Fixed", float("nan")), "finite"),
    (lambda: ProcessFrameConstraints(B=FrameConstraint("B", "Range", 0.0, -0.1, 0.1)), "only the rotation"),
])
def test_bad_constraints(make, match):
    with pytest.raises(InputError, match=match):
        make()
