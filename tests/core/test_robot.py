"""Forward kinematics of the KR 270 model against the reference check poses and Pinocchio."""
from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.ik import opw_forward
from stiffmill.core.robot import OpwParameters, Robot, flange_pose, joint_frames, kinematics_from_urdf, tcp_pose

# shared/reference/robot-kr270.md: A1..A6 (deg) -> flange x, y, z (mm)
CHECK_POSES = [
    ((0, -90, 90, 0, 0, 0), (1790, 0, 1784)),
    ((0, 0, 0, 0, 0, 0), (2940, 0, 634)),
    ((90, -90, 90, 0, 0, 0), (0, -1790, 1784)),
    ((0, -90, 90, 0, 90, 0), (1550, 0, 1544)),
    ((0, -90, 90, 90, 90, 0), (1550, -240, 1784)),
]


@pytest.mark.parametrize("q_deg, flange_mm", CHECK_POSES)
def test_check_poses(robot, q_deg, flange_mm):
    t = flange_pose(robot, np.radians(q_deg))
    np.testing.assert_allclose(t[:3, 3] * 1e3, flange_mm, atol=1e-6)
    # and by OPW's closed form, the second FK
    np.testing.assert_allclose(opw_forward(robot.opw, np.radians(q_deg))[:3, 3] * 1e3, flange_mm, atol=1e-6)


def test_home_orientation_and_wrist_centre(robot):
    home = np.radians([0, -90, 90, 0, 0, 0])
    t = flange_pose(robot, home)
    # at home the flange faces +x (z out of the flange), wrist centre 240 mm behind it
    np.testing.assert_allclose(t[:3, 2], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(joint_frames(robot, home)[1][4] * 1e3, [1550, 0, 1784], atol=1e-9)


def test_fk_equals_pinocchio_on_the_urdf(robot, rng, urdf_text):
    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    fid = model.getFrameId("tool0")
    kin = robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(200, 6))
    ours = flange_pose(robot, q)
    for i in range(len(q)):
        pin.framesForwardKinematics(model, data, q[i])
        np.testing.assert_allclose(ours[i], data.oMf[fid].homogeneous, atol=1e-12)


def test_tcp_pose_composes_the_tool(resource, rng):
    kin = resource.robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(10, 6))
    np.testing.assert_allclose(tcp_pose(resource.robot, resource.tool, q),
                               flange_pose(resource.robot, q) @ resource.tool.flange_to_tcp, atol=1e-14)


def test_joint_limits_and_speeds_from_urdf(robot):
    kin = robot.kinematics
    np.testing.assert_allclose(np.degrees(kin.lower), [-185, -140, -120, -350, -122.5, -350], atol=1e-4)
    np.testing.assert_allclose(np.degrees(kin.upper), [185, -5, 155, 350, 122.5, 350], atol=1e-4)
    np.testing.assert_allclose(np.degrees(kin.velocity), [105, 101, 107, 122, 113, 175], atol=1e-4)


def test_opw_parameters_that_disagree_with_the_urdf_are_rejected(robot):
    wrong = OpwParameters(0.35, 0.041, 0.0, 0.675, 1.15, 1.25, 0.24)
    with pytest.raises(InputError, match="different robots"):
        Robot("wrong", robot.kinematics, wrong, robot.masses)


def test_bad_urdf_is_a_clear_error(urdf_text):
    with pytest.raises(InputError, match="robot.urdf"):
        kinematics_from_urdf("<robot name='x'><link name='a'/></robot>")
    with pytest.raises(InputError, match="robot.urdf"):
        kinematics_from_urdf("this is not xml")
    with pytest.raises(InputError, match="no link named 'flange'"):
        kinematics_from_urdf(urdf_text, flange_frame="flange")


def test_wrong_q_shape(robot):
    with pytest.raises(InputError, match=r"expected shape \(\.\.\., 6\)"):
        flange_pose(robot, np.zeros(5))
