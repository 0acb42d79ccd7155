"""Static joint torques from the process force and the link and end-effector weights, seed Eq. (3)-(5).

Eq. (3), the force-moment transform of a wrench from frame B to frame A::

    [F_A]   [ R_B^A              0    ] [F_B]
    [t_A] = [ V_BORG^A x R_B^A   R_B^A] [t_B]

Eq. (4) accumulates the wrenches from the TCP down to joint 1: the process force at the TCP, the
end-effector weight at its centre of mass and each link's weight at its centre of mass, each link's
weight entering the joints up to and including its own. Eq. (5): the joint torque is the moment
component along the joint's positive axis. Here the recursion is written in base-frame-aligned frames at
each joint origin (R = I, so the transform reduces to ``t_A = t_B + V x F_B``): the axis component of a
moment does not depend on the frame it is expressed in.

An optional A2 counterbalance (:class:`~stiffmill.core.resource.Counterbalance`) adds its torque
tau_cb(q2) to A2's; it belongs to the static loads, with the weights.

Sign: tau is the torque the loads exert on the joint about its positive axis -- the direction the joint
deflects in. (A motor must supply -tau to hold the pose: Pinocchio's gravity term g(q) equals -tau of
the weights.) Joints are ordered A1..A6 (the seed lists them A6..A1).
"""
from __future__ import annotations

import numpy as np

from . import _kernel
from .errors import ShapeError
from .resource import Resource
from .robot import joint_frames

__all__ = ["wrench_transform", "tcp_in_joint6", "torques_soa", "joint_torques", "joint_torques_from_frames",
           "add_counterbalance"]


def wrench_transform(rotation_a_b, origin_b_in_a, wrench_b) -> np.ndarray:
    """Eq. (3): wrench [F, tau] (..., 6) in frame B -> frame A, with R_B^A (..., 3, 3) and V_BORG^A (..., 3)."""
    r = np.asarray(rotation_a_b, dtype=float)
    v = np.asarray(origin_b_in_a, dtype=float)
    w = np.asarray(wrench_b, dtype=float)
    if w.shape[-1:] != (6,):
        raise ShapeError("wrench_b", "(..., 6)", w.shape, "[Fx, Fy, Fz, tx, ty, tz]")
    f = (r @ w[..., :3, None])[..., 0]
    t = np.cross(v, f) + (r @ w[..., 3:, None])[..., 0]
    return np.concatenate([f, t], axis=-1)


def tcp_in_joint6(resource: Resource) -> np.ndarray:
    """(3,) the TCP in joint frame 6."""
    return (resource.robot.kinematics.flange @ resource.tool.flange_to_tcp)[:3, 3]


def _load_points_soa(resource: Resource, rots, orgs):
    robot, tool = resource.robot, resource.tool
    flange = robot.kinematics.flange
    coms = [_kernel.vadd(orgs[i], _kernel.matvec(rots[i], _kernel.const_vector(robot.masses.com_m[i])))
            for i in range(6)]
    ee = _kernel.vadd(orgs[5], _kernel.matvec(rots[5], _kernel.const_vector(flange[:3, :3] @ tool.com_m + flange[:3, 3])))
    tcp = _kernel.vadd(orgs[5], _kernel.matvec(rots[5], _kernel.const_vector(tcp_in_joint6(resource))))
    return coms, ee, tcp


def torques_soa(resource: Resource, rots, orgs, force) -> list:
    """Eq. (4)-(5) in structure-of-arrays form (see :mod:`stiffmill.core._kernel`); returns 6 torque rows.

    Without the counterbalance, which needs q2 (:func:`add_counterbalance`)."""
    k = _kernel
    robot, tool = resource.robot, resource.tool
    g = [float(x) for x in resource.gravity_base]
    coms, ee, tcp = _load_points_soa(resource, rots, orgs)
    w_links = [k.vscale(float(robot.masses.masses_kg[i]), g) for i in range(6)]
    w_ee = k.vscale(float(tool.mass_kg), g)
    axes = [k.matvec(rots[i], k.const_vector(robot.kinematics.axes[i])) for i in range(6)]
    tau = [None] * 6
    # wrench at joint 6: process force at the TCP + end-effector and link-6 weights (Eq. 4, first row)
    p6 = orgs[5]
    f = k.vadd(k.vadd(force, w_ee), w_links[5])
    m = k.vadd(k.vadd(k.cross(k.vsub(tcp, p6), force), k.cross(k.vsub(ee, p6), w_ee)),
               k.cross(k.vsub(coms[5], p6), w_links[5]))
    tau[5] = k.dot(axes[5], m)
    for i in range(4, -1, -1):
        pi = orgs[i]
        # carry joint i+1's wrench to joint i (Eq. 3 with R = I) and add link i's weight
        m = k.vadd(k.vadd(m, k.cross(k.vsub(orgs[i + 1], pi), f)), k.cross(k.vsub(coms[i], pi), w_links[i]))
        f = k.vadd(f, w_links[i])
        tau[i] = k.dot(axes[i], m)
    return tau


def _to_soa(rot: np.ndarray, org: np.ndarray):
    rot = np.asarray(rot, dtype=float).reshape(-1, 6, 3, 3)
    org = np.asarray(org, dtype=float).reshape(-1, 6, 3)
    rots = [[[rot[:, i, r, c] for c in range(3)] for r in range(3)] for i in range(6)]
    orgs = [[org[:, i, r] for r in range(3)] for i in range(6)]
    return rots, orgs, rot.shape[0]


def joint_torques_from_frames(resource: Resource, rot, org, force_tcp_base) -> np.ndarray:
    """Eq. (4)-(5) given the joint frames in the base frame.

    Parameters
    ----------
    rot, org : (..., 6, 3, 3), (..., 6, 3) float
        Joint frames (from :func:`stiffmill.core.robot.joint_frames`).
    force_tcp_base : (..., 3) float
        Process force acting on the tool at the TCP, base frame (N).

    Returns
    -------
    (..., 6) float: joint torques A1..A6 (N.m), without the A2 counterbalance (it needs q2:
    :func:`add_counterbalance`, or :func:`joint_torques`, which adds it).
    """
    shape = np.shape(org)[:-2]
    rots, orgs, n = _to_soa(rot, org)
    f = np.broadcast_to(np.asarray(force_tcp_base, dtype=float), shape + (3,)).reshape(-1, 3)
    tau = torques_soa(resource, rots, orgs, [f[:, 0], f[:, 1], f[:, 2]])
    return np.stack([_kernel.materialise(t, n) for t in tau], axis=-1).reshape(shape + (6,))


def add_counterbalance(resource: Resource, q, tau_nm: np.ndarray) -> np.ndarray:
    """tau (..., 6) with the counterbalance torque tau_cb(q2) added to A2 (unchanged if there is none)."""
    cb = resource.counterbalance
    if cb is None:
        return tau_nm
    out = np.array(tau_nm, dtype=float)
    out[..., 1] += cb.torque_nm(np.asarray(q, dtype=float)[..., 1])
    return out


def joint_torques(resource: Resource, q, force_tcp_base) -> np.ndarray:
    """Joint torques (..., 6) N.m for joint values q (..., 6) rad and the process force (..., 3) N at the TCP,
    with the counterbalance torque on A2 if the resource has one."""
    rot, org = joint_frames(resource.robot, q)
    return add_counterbalance(resource, q, joint_torques_from_frames(resource, rot, org, force_tcp_base))
