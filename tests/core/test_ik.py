"""OPW inverse kinematics: round trips, branch identity (KUKA Status/Turn), limits."""
from __future__ import annotations

import numpy as np
import pytest

from stiffmill.core.ik import (elbow_threshold, inverse_kinematics, nearest_turn, status_of, turn_of,
                               turn_variants, within_limits)
from stiffmill.core.robot import flange_pose


def _away_from_singularities(robot, q):
    """Samples at least ~0.6 deg from the wrist, elbow and shoulder singularities (branches merge there)."""
    wrist = np.abs(np.sin(q[:, 4])) > 1e-2
    elbow = np.abs(np.sin(q[:, 2] - elbow_threshold(robot.opw))) > 1e-2
    from stiffmill.core.robot import joint_frames

    wc = joint_frames(robot, q)[1][:, 4]
    shoulder = np.hypot(wc[:, 0], wc[:, 1]) > 1e-2
    return wrist & elbow & shoulder


def test_round_trip_2000_random_configurations(robot, rng):
    kin = robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(2400, 6))
    q = q[_away_from_singularities(robot, q)][:2000]
    assert len(q) == 2000
    target = flange_pose(robot, q)
    q_all, reach = inverse_kinematics(robot, target)
    assert q_all.shape == (2000, 8, 6) and reach.shape == (2000, 8)
    # every reachable branch reproduces the pose
    back = flange_pose(robot, q_all)
    err_pos = np.abs(back[..., :3, 3] - target[:, None, :3, 3]).max(axis=-1)
    err_rot = np.abs(back[..., :3, :3] - target[:, None, :3, :3]).max(axis=(-1, -2))
    assert np.all(err_pos[reach] < 1e-9)
    assert np.all(err_rot[reach] < 1e-9)
    # the branch named by the original's Status is reachable and is the original (up to whole turns)
    st = status_of(robot, q)
    assert np.all(reach[np.arange(2000), st])
    recovered = nearest_turn(robot, q_all[np.arange(2000), st], q)
    np.testing.assert_allclose(recovered, q, atol=1e-9)
    # each reachable branch carries the Status it is indexed by
    assert np.all(status_of(robot, q_all)[reach] == np.broadcast_to(np.arange(8), reach.shape)[reach])


def test_single_status_equals_the_all_branch_solution(robot, rng):
    kin = robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(300, 6))
    t = flange_pose(robot, q)
    q_all, reach_all = inverse_kinematics(robot, t)
    for s in range(8):
        q_s, reach_s = inverse_kinematics(robot, t, status=s)
        np.testing.assert_array_equal(reach_s, reach_all[:, s])
        np.testing.assert_allclose(q_s[reach_s], q_all[reach_s, s], atol=1e-12)


def test_home_is_status_6_turn_0_and_typical_pose_status_2(robot):
    # KUKA home has A5 = 0 (bit 2 set: A5 <= 0) and A3 = 90 deg above the elbow threshold (bit 1)
    assert status_of(robot, np.radians([0, -90, 90, 0, 0, 0])) == 6
    assert status_of(robot, np.radians([0, -90, 90, 0, 30, 0])) == 2
    # upper arm leaning forward, forearm raised above the stretched line: elbow bit clear
    assert status_of(robot, np.radians([0, -45, -30, 0, 30, 0])) == 0
    # A2 = -90, A3 = -30: forearm tilted back past vertical, wrist centre behind A1 (x = 350 - 600 mm)
    assert status_of(robot, np.radians([0, -90, -30, 0, 30, 0])) == 1
    # wrist centre behind the A1 axis: overhead, bit 0
    assert status_of(robot, np.radians([0, -100, -80, 0, 30, 0])) & 1 == 1
    assert turn_of(np.radians([-10, -90, 90, -5, 30, 0])) == 0b001001 | 0b000010


def test_unreachable_pose(robot):
    t = np.eye(4)
    t[:3, 3] = [4.0, 0.0, 1.0]  # 4 m away: beyond the 2.7 m reach
    q, reach = inverse_kinematics(robot, t)
    assert not reach.any()


def test_turn_variants_stay_in_limits_and_keep_the_pose(robot):
    q = np.radians([170, -60, 40, 100, 50, -120])
    variants = turn_variants(robot, q)
    # A1 170 (alone: 170-360 < -185), A4 100 / -260, A6 -120 / 240
    assert len(variants) == 4
    assert np.all(within_limits(robot, variants))
    np.testing.assert_allclose(flange_pose(robot, variants), np.broadcast_to(flange_pose(robot, q), (4, 4, 4)), atol=1e-12)
    assert len(set(turn_of(variants).tolist())) == 4


def test_within_limits_with_margin(robot):
    q = np.radians([0, -90, 90, 0, 120, 0])
    assert within_limits(robot, q)
    assert not within_limits(robot, q, margin_rad=np.radians(5))


def test_solutions_equal_an_independent_opw_implementation(robot, rng):
    """rs-opw-kinematics (Rust, via py-opw-kinematics) with the reference's KUKA parameters."""
    opw = pytest.importorskip("py_opw_kinematics")
    p = robot.opw
    model = opw.KinematicModel(a1=p.a1 * 1e3, a2=p.a2 * 1e3, b=p.b * 1e3, c1=p.c1 * 1e3, c2=p.c2 * 1e3,
                               c3=p.c3 * 1e3, c4=p.c4 * 1e3, offsets=(0, -np.pi / 2, 0, 0, 0, 0),
                               flip_axes=(True, False, False, True, False, True))
    other = opw.Robot(model, degrees=False)
    kin = robot.kinematics
    q = rng.uniform(kin.lower, kin.upper, size=(300, 6))
    q = q[_away_from_singularities(robot, q)]
    ours, reach = inverse_kinematics(robot, flange_pose(robot, q))
    for i in range(len(q)):
        theirs = np.array(other.inverse(other.forward(tuple(q[i]))))
        np.testing.assert_allclose(other.forward(tuple(q[i])).as_matrix()[:3, 3], flange_pose(robot, q[i])[:3, 3] * 1e3,
                                   atol=1e-9)
        assert len(theirs) == reach[i].sum()
        mine = ours[i][reach[i]]
        for s in theirs:
            d = np.abs(np.mod(mine - s + np.pi, 2 * np.pi) - np.pi).max(axis=1)
            assert d.min() < 1e-9
