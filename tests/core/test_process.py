"""Eq. (2): the process frame and its constraints (Listing 1); the process model's force."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.force import CuttingParameters, material, mean_cutting_force_n, process_force_n
from stiffmill.core.frames import euler_zyx, euler_zyx_from_matrix
from stiffmill.core.process import FrameConstraint, ProcessFrameConstraints, ProcessModel

# Section 6.2: 8 mm, 4 teeth, 1000 rev/min, 0.005 m/s feed, 1 mm deep, full slot in ST-37
PAPER = CuttingParameters(1000, 0.005, 0.001, 4, 0.008)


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


def test_paper_force_model_is_unchanged():
    st37 = material("ST-37")
    one = ProcessModel(PAPER, st37, force_model="paper")
    # bit for bit the seed's scalar (142.5 N for the experiment, one tooth) along -x
    assert one.force_magnitude_n == process_force_n(PAPER, st37)
    assert one.force_magnitude_n == pytest.approx(142.5, abs=0.1)
    assert one.force_world(np.eye(3)).tolist() == [-one.force_magnitude_n, 0.0, 0.0]
    np.testing.assert_array_equal(one.force_product_n, [-one.force_magnitude_n, 0.0, 0.0])
    mean = ProcessModel(PAPER, st37, teeth_engaged="mean", force_model="paper")
    assert mean.force_magnitude_n == process_force_n(PAPER, st37, "mean")
    assert mean.force_magnitude_n == pytest.approx(285.1, abs=0.1)
    # a direction of its own, normalised
    d = ProcessModel(PAPER, st37, force_direction=(0, 3, 4), force_model="paper")
    np.testing.assert_allclose(d.force_product_n, one.force_magnitude_n * np.array([0, 0.6, 0.8]), rtol=1e-15)


def test_mechanistic_is_the_default_and_ignores_direction_and_teeth():
    st37 = material("ST-37")
    pm = ProcessModel(PAPER, st37)
    assert pm.force_model == "mechanistic"
    f = pm.force_product_n
    np.testing.assert_array_equal(f, mean_cutting_force_n(PAPER, st37))
    # full slot, by hand: F_y = -z a_p f_z K_t / 4 = -0.075 mm * 2985.38 N/mm^2 = -223.90 N, F_x = 0.35 F_y
    np.testing.assert_allclose(f, [-78.366, -223.904, 0.0], atol=1e-3)
    assert pm.force_magnitude_n == pytest.approx(np.hypot(78.366, 223.904), abs=1e-3)
    other = ProcessModel(PAPER, st37, force_direction=(0, 0, 1), teeth_engaged="mean")
    np.testing.assert_array_equal(other.force_product_n, f)


def test_force_world_turns_the_product_frame_vector():
    cut = CuttingParameters(1000, 0.005, 0.001, 4, 0.008, width_of_cut_m=0.004, milling_mode="up")
    pm = ProcessModel(cut, material("C45E"))
    fx, fy, fz = pm.force_product_n
    assert abs(fx) > 1 and abs(fy) > 1
    # product frame turned 90 deg about world z: product x -> world y, product y -> world -x
    rz90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    np.testing.assert_allclose(pm.force_world(rz90), [-fy, fx, fz], atol=1e-12)
    # tool axis pointing down in the world (x stays, z -> -z, so y -> -y)
    flip = np.diag([1.0, -1.0, -1.0])
    np.testing.assert_allclose(pm.force_world(flip), [fx, -fy, -fz], atol=1e-12)
    # vectorised over (..., 3, 3); the norm is kept
    stack = np.stack([np.eye(3), rz90, flip, euler_zyx(0.3, -0.2, 1.1)]).reshape(2, 2, 3, 3)
    w = pm.force_world(stack)
    assert w.shape == (2, 2, 3)
    np.testing.assert_allclose(np.linalg.norm(w, axis=-1), pm.force_magnitude_n, rtol=1e-12)
    np.testing.assert_allclose(w[1, 1], euler_zyx(0.3, -0.2, 1.1) @ [fx, fy, fz], rtol=1e-12)


@pytest.mark.parametrize("kwargs, field, value", [
    (dict(force_model="fem"), "process.force_model", "fem"),
    (dict(force_model=None), "process.force_model", None),
    (dict(teeth_engaged="all"), "process.teeth_engaged", "all"),
    (dict(teeth_engaged="all", force_model="paper"), "process.teeth_engaged", "all"),
    (dict(force_direction=(0, 0, 0)), "process.force_direction", (0, 0, 0)),
])
def test_bad_process_model(kwargs, field, value):
    with pytest.raises(InputError) as exc:
        ProcessModel(PAPER, material("ST-37"), **kwargs)
    assert exc.value.field == field and exc.value.value == value
    assert f"{field} = {value!r}" in str(exc.value)
