"""Eq. (3)-(5): joint torques against Pinocchio's gravity and Jacobian-transpose, and Eq. (3) by hand."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from stiffmill.core.errors import ShapeError
from stiffmill.core.robot import to_pinocchio
from stiffmill.core.statics import joint_torques, wrench_transform


def test_torques_equal_pinocchio(resource, rng):
    model, tcp = to_pinocchio(resource.robot, resource.tool, resource.gravity_base)
    data = model.createData()
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(300, 6))
    force = rng.normal(0.0, 300.0, size=(300, 3))
    tau = joint_torques(resource, q, force)
    for i in range(len(q)):
        # load torque = -(torque the motors need against gravity) + J^T F for a force on the tool at the TCP
        g = pin.computeGeneralizedGravity(model, data, q[i])
        pin.computeJointJacobians(model, data, q[i])
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, tcp, pin.LOCAL_WORLD_ALIGNED)
        expected = -g + jac[:3].T @ force[i]
        np.testing.assert_allclose(tau[i], expected, rtol=0, atol=1e-9)


def test_process_force_enters_linearly_and_a_force_through_the_axes_makes_no_torque(resource, rng):
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(50, 6))
    f = rng.normal(0, 100, size=(50, 3))
    t0, t1, t2 = (joint_torques(resource, q, s * f) for s in (0.0, 1.0, 2.0))
    np.testing.assert_allclose(t2 - t1, t1 - t0, atol=1e-9)
    # a force along the line from the TCP to joint 2's origin has no moment about A2's axis
    from stiffmill.core.robot import joint_frames, tcp_pose

    p2 = joint_frames(resource.robot, q)[1][:, 1]
    tcp = tcp_pose(resource.robot, resource.tool, q)[:, :3, 3]
    d = tcp - p2
    dt = joint_torques(resource, q, 500.0 * d / np.linalg.norm(d, axis=1, keepdims=True)) - t0
    np.testing.assert_allclose(dt[:, 1], 0.0, atol=1e-9)


def test_stretched_arm_a2_torque_by_hand(resource):
    """All-zero pose: arm horizontal along +x; the A2 torque is the sum of weight x lever arm about +y."""
    robot, tool = resource.robot, resource.tool
    q = np.zeros(6)
    g = 9.80665
    m = robot.masses.masses_kg
    com = robot.masses.com_m  # in link frames, which are parallel to the base at q = 0
    origins = np.cumsum(robot.kinematics.placements[:, :3, 3], axis=0)
    a2 = origins[1]
    moment_y = 0.0
    # weight (0, 0, -m g) at point r: moment about +y through A2 is (r - a2)_z * 0 - (r - a2)_x * (-m g) = m g dx
    for i in range(1, 6):
        r = origins[i] + com[i]
        moment_y += m[i] * g * (r[0] - a2[0])
    flange = robot.kinematics.flange
    r_ee = origins[5] + flange[:3, :3] @ tool.com_m
    moment_y += tool.mass_kg * g * (r_ee[0] - a2[0])
    tau = joint_torques(resource, q, np.zeros(3))
    assert tau[1] == pytest.approx(moment_y, rel=1e-12)
    # gravity pulls a horizontal arm down, and positive A2 lowers the arm: the load torque is positive
    assert tau[1] > 0


def test_wrench_transform_eq3_by_hand():
    # frame B turned 90 deg about z and placed at (1, 0, 0) in A; a force (1, 0, 0)_B = (0, 1, 0)_A
    r = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    w = wrench_transform(r, [1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0, 0.0, 2.0])
    # F_A = (0, 1, 0); tau_A = (1, 0, 0) x (0, 1, 0) + R (0, 0, 2) = (0, 0, 1) + (0, 0, 2)
    np.testing.assert_allclose(w, [0.0, 1.0, 0.0, 0.0, 0.0, 3.0], atol=1e-15)
    with pytest.raises(ShapeError):
        wrench_transform(r, [0, 0, 0], [1, 2, 3])


def test_counterbalance_adds_its_torque_on_a2_as_pinocchio_with_an_extra_torque(resource, rng):
    from dataclasses import replace

    from stiffmill.core.resource import Counterbalance

    # a spring-like counterbalance: 4 kN.m against the weight at the horizontal arm, less towards vertical
    angles = np.radians([-140.0, -90.0, -5.0])
    torques = np.array([-1500.0, -2600.0, -4000.0])
    with_cb = replace(resource, counterbalance=Counterbalance(angles, torques, "made up for the test"))
    model, tcp = to_pinocchio(resource.robot, resource.tool, resource.gravity_base)
    data = model.createData()
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(100, 6))
    force = rng.normal(0.0, 300.0, size=(100, 3))
    tau = joint_torques(with_cb, q, force)
    for i in range(len(q)):
        g = pin.computeGeneralizedGravity(model, data, q[i])
        pin.computeJointJacobians(model, data, q[i])
        pin.updateFramePlacements(model, data)
        jac = pin.getFrameJacobian(model, data, tcp, pin.LOCAL_WORLD_ALIGNED)
        extra = np.zeros(6)
        extra[1] = np.interp(q[i, 1], angles, torques)  # the table by hand: linear between its points
        np.testing.assert_allclose(tau[i], -g + jac[:3].T @ force[i] + extra, rtol=0, atol=1e-9)
    # at a table point exactly, and held beyond the ends
    q0 = np.zeros((3, 6))
    q0[:, 1] = np.radians([-90.0, -170.0, 10.0])
    d = joint_torques(with_cb, q0, np.zeros(3)) - joint_torques(resource, q0, np.zeros(3))
    np.testing.assert_allclose(d[:, 1], [-2600.0, -1500.0, -4000.0], atol=1e-9)
    np.testing.assert_allclose(np.delete(d, 1, axis=1), 0.0, atol=1e-12)


def test_bad_counterbalance():
    from stiffmill.core.errors import InputError
    from stiffmill.core.resource import Counterbalance

    with pytest.raises(InputError, match="increase strictly"):
        Counterbalance(np.radians([-90.0, -100.0]), [1.0, 2.0])
    with pytest.raises(InputError, match="counterbalance.torques"):
        Counterbalance(np.radians([-90.0, -10.0]), [1.0, 2.0, 3.0])
