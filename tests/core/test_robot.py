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


# ---- URDF bytes and encodings, urdfdom's stderr, tool ranges --------------------------------------------

def test_urdf_bytes_are_decoded_by_their_declaration(urdf_text):
    body = urdf_text.split("?>", 1)[1]  # without its XML declaration
    latin1 = '<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- für Fräsen -->' + body
    kin = kinematics_from_urdf(latin1.encode("iso-8859-1"))
    ref = kinematics_from_urdf(urdf_text)
    np.testing.assert_array_equal(kin.placements, ref.placements)
    # a link named with a non-ASCII letter, in UTF-16 with a BOM
    renamed = '<?xml version="1.0" encoding="UTF-16"?>' + body.replace("tool0", "flänsch")
    assert kinematics_from_urdf(renamed.encode("utf-16"), "flänsch").joint_names == ref.joint_names


@pytest.mark.parametrize("data, message", [
    (b"<?xml version='1.0' encoding='UTF-8'?>\n<robot>\n<!-- f\xfcr --></robot>",
     r"r.urdf = <\d+ bytes>: byte 0xfc at line 3 is not valid UTF-8 \(the declared encoding\)"),
    (b"<robot>\n<!-- f\xfcr --></robot>", r"byte 0xfc at line 2 is not valid utf-8 \(the assumed \(no encoding declaration\)"),
    (b"<?xml version='1.0' encoding='klingon'?><robot/>", "names an encoding Python does not know"),
    (b'<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]><robot>&x;</robot>',
     "document type declaration"),
])
def test_undecodable_or_hostile_urdf_bytes_are_clear_errors(data, message):
    with pytest.raises(InputError, match=message):
        kinematics_from_urdf(data, source="r.urdf")


def test_urdfdom_messages_do_not_reach_stderr(capfd):
    no_limits = ("<robot name='x'><link name='a'/><link name='b'/><joint name='j' type='revolute'>"
                 "<parent link='a'/><child link='b'/></joint></robot>")
    capfd.readouterr()
    with pytest.raises(InputError) as exc:
        kinematics_from_urdf(no_limits, source="x.urdf")
    assert capfd.readouterr() == ("", "")
    assert str(exc.value).startswith("x.urdf = <urdf>: Pinocchio could not read it")
    assert "(urdfdom: Joint [j] is of type REVOLUTE but it does not specify limits" in str(exc.value)
    assert "\n" not in str(exc.value)
    with pytest.raises(InputError, match="urdfdom: Error=XML_ERROR"):
        kinematics_from_urdf("this is not xml")
    assert capfd.readouterr() == ("", "")
    # and after it, fd 2 is the terminal's again
    import os

    os.write(2, b"still here\n")
    assert capfd.readouterr().err == "still here\n"


def test_tool_ranges(resource):
    from dataclasses import replace

    from stiffmill.core.errors import RangeError

    tool = resource.tool
    with pytest.raises(RangeError, match=r"tool.mass_kg = 40200.0: outside the plausible range 0..2000 kg"):
        replace(tool, mass_kg=40200.0)
    far = tool.flange_to_tcp.copy()
    far[:3, 3] = [6.0, 0.0, 0.0]
    with pytest.raises(RangeError, match="6000 mm from the flange: outside the plausible range 0..5000 mm of the TCP offset"):
        replace(tool, flange_to_tcp=far)
    with pytest.raises(RangeError, match="centre of mass"):
        replace(tool, com_m=np.array([0.0, 0.0, 7.0]))
