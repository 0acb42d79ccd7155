"""Analytic inverse kinematics of ortho-parallel robots with a spherical wrist (OPW).

After Brandstötter, Angerer, Hofbaur (2014), "An analytical solution of the inverse kinematics problem
of industrial serial manipulators with an ortho-parallel basis and a spherical wrist". OPW's model, in
its own angles theta (all zero = arm pointing straight up)::

    R = Rz(t1) Ry(t2 + t3) Rz(t4) Ry(t5) Rz(t6)
    wrist centre C = Rz(t1) [a1 + c2 sin t2 + c3 sin(t2+t3) + a2 cos(t2+t3),  b,
                             c1 + c2 cos t2 + c3 cos(t2+t3) - a2 sin(t2+t3)]
    flange = C + c4 R e_z

Joint values are ``q = sign * (theta + offset)`` (:class:`~stiffmill.core.robot.OpwParameters`).

Branches are named by KUKA's Status bits (as in a KRL E6POS ``S``):

* bit 0 -- 1 if the wrist centre lies behind the A1 axis (x < 0 in the A1 frame: "overhead");
* bit 1 -- 1 if A3 >= the stretched-arm angle ``-atan2(a2, c3)`` (the elbow singularity);
* bit 2 -- 1 if A5 <= 0.

The 8 solutions of a pose are returned indexed by Status 0..7. KUKA's Turn bits (bit i set when
axis i+1 is negative) tell apart the +-360 deg variants of A1, A4 and A6 that the joint ranges allow.
"""
from __future__ import annotations

import numpy as np

from .errors import ShapeError
from .frames import rot_y, rot_z
from .robot import OpwParameters, Robot

__all__ = [
    "N_BRANCHES", "opw_forward", "inverse_kinematics", "status_of", "turn_of", "within_limits",
    "nearest_turn", "turn_variants", "elbow_threshold", "shoulder_distance_m", "wrap_angle",
]

N_BRANCHES = 8
_REACH_TOL = 1e-10


def _theta_to_q(opw: OpwParameters, theta: np.ndarray) -> np.ndarray:
    return np.asarray(opw.signs) * (theta + np.asarray(opw.offsets))


def _q_to_theta(opw: OpwParameters, q: np.ndarray) -> np.ndarray:
    return np.asarray(opw.signs) * q - np.asarray(opw.offsets)


def wrap_angle(a) -> np.ndarray:
    """Angles to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(a, dtype=float), 2 * np.pi)



def elbow_threshold(opw: OpwParameters) -> float:
    """A3 (rad) of the stretched arm, where KUKA Status bit 1 changes."""
    return float(opw.signs[2] * (-np.arctan2(opw.a2, opw.c3) + opw.offsets[2]))


def opw_forward(opw: OpwParameters, q) -> np.ndarray:
    """Flange pose from OPW's closed form (a second FK, independent of the URDF chain): (..., 6) -> (..., 4, 4)."""
    q = np.asarray(q, dtype=float)
    t = _q_to_theta(opw, q)
    t1, t2, t3, t4, t5, t6 = np.moveaxis(t, -1, 0)
    phi = t2 + t3
    r = rot_z(t1) @ rot_y(phi) @ rot_z(t4) @ rot_y(t5) @ rot_z(t6)
    x = opw.a1 + opw.c2 * np.sin(t2) + opw.c3 * np.sin(phi) + opw.a2 * np.cos(phi)
    z = opw.c1 + opw.c2 * np.cos(t2) + opw.c3 * np.cos(phi) - opw.a2 * np.sin(phi)
    c1, s1 = np.cos(t1), np.sin(t1)
    c = np.stack([c1 * x - s1 * opw.b, s1 * x + c1 * opw.b, z], axis=-1)
    out = np.zeros(q.shape[:-1] + (4, 4))
    out[..., :3, :3] = r
    out[..., :3, 3] = c + opw.c4 * r[..., :, 2]
    out[..., 3, 3] = 1.0
    return out


def _solve(opw: OpwParameters, r: np.ndarray, p: np.ndarray, overhead, elbow_up, flip):
    """One OPW branch per broadcast element. r (..., 3, 3), p (..., 3); flags broadcast to the batch.

    Returns theta (..., 6) and reachable (...).
    """
    a1, a2, b, c1, c2, c3, c4 = opw.a1, opw.a2, opw.b, opw.c1, opw.c2, opw.c3, opw.c4
    c = p - c4 * r[..., :, 2]
    cx, cy, cz = c[..., 0], c[..., 1], c[..., 2]
    rho2 = cx * cx + cy * cy - b * b
    reach = rho2 >= 0.0
    nx1 = np.sqrt(np.maximum(rho2, 0.0)) - a1
    k2 = a2 * a2 + c3 * c3
    k = np.sqrt(k2)
    dz = cz - c1
    # front (bit 0 = 0) uses nx1, overhead uses nx1 + 2 a1 on the far side of the A1 axis
    nx = np.where(overhead, nx1 + 2.0 * a1, nx1)
    s2 = nx * nx + dz * dz
    s = np.sqrt(s2)
    arg2 = (s2 + c2 * c2 - k2) / (2.0 * np.maximum(s, 1e-300) * c2)
    arg3 = (s2 - c2 * c2 - k2) / (2.0 * c2 * k)
    reach = reach & (np.abs(arg2) <= 1.0 + _REACH_TOL) & (np.abs(arg3) <= 1.0 + _REACH_TOL) & (s > 0)
    acos2 = np.arccos(np.clip(arg2, -1.0, 1.0))
    acos3 = np.arccos(np.clip(arg3, -1.0, 1.0))
    pm = np.where(elbow_up, 1.0, -1.0)  # A3 >= threshold <=> +acos in theta3, -acos in theta2
    base1 = np.arctan2(cy, cx)
    off1 = np.arctan2(b, nx1 + a1)
    t1 = np.where(overhead, base1 + off1 - np.pi, base1 - off1)
    t2 = np.where(overhead, -pm * acos2 - np.arctan2(nx, dz), -pm * acos2 + np.arctan2(nx, dz))
    t3 = pm * acos3 - np.arctan2(a2, c3)

    s1, co1 = np.sin(t1), np.cos(t1)
    s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
    e = r
    e11, e12, e13 = e[..., 0, 0], e[..., 0, 1], e[..., 0, 2]
    e21, e22, e23 = e[..., 1, 0], e[..., 1, 1], e[..., 1, 2]
    e31, e32, e33 = e[..., 2, 0], e[..., 2, 1], e[..., 2, 2]
    m = e13 * s23 * co1 + e23 * s23 * s1 + e33 * c23
    t4 = np.arctan2(e23 * co1 - e13 * s1, e13 * c23 * co1 + e23 * c23 * s1 - e33 * s23)
    t5 = np.arctan2(np.sqrt(np.maximum(1.0 - m * m, 0.0)), m)
    t6 = np.arctan2(e12 * s23 * co1 + e22 * s23 * s1 + e32 * c23,
                    -e11 * s23 * co1 - e21 * s23 * s1 - e31 * c23)
    t4 = np.where(flip, t4 + np.pi, t4)
    t5 = np.where(flip, -t5, t5)
    t6 = np.where(flip, t6 - np.pi, t6)
    theta = np.stack(np.broadcast_arrays(t1, t2, t3, t4, t5, t6), axis=-1)
    return theta, np.broadcast_to(reach, theta.shape[:-1])


def inverse_kinematics(robot: Robot, flange, status: int | None = None):
    """All OPW solutions (or the one of a given Status) for flange poses in the base frame.

    Parameters
    ----------
    flange : (..., 4, 4) float
        Desired flange poses ($FLANGE in the base frame).
    status : int, optional
        KUKA Status 0..7 of the single branch wanted.

    Returns
    -------
    q : (..., 8, 6) float, or (..., 6) with ``status``
        Joint values (rad), A1..A6 wrapped into (-pi, pi]; index = Status. Not limit-filtered:
        use :func:`within_limits`.
    reachable : (..., 8) bool, or (...) with ``status``
        False where the pose is out of reach for that branch (its q is then meaningless).
    """
    t = np.asarray(flange, dtype=float)
    if t.shape[-2:] != (4, 4):
        raise ShapeError("flange", "(..., 4, 4)", t.shape)
    opw = robot.opw
    if status is None:
        st = np.arange(N_BRANCHES)
        r, p = t[..., None, :3, :3], t[..., None, :3, 3]
    else:
        if status not in range(N_BRANCHES):
            raise ShapeError("status", "an int in 0..7", (status,))
        st = np.asarray(status)
        r, p = t[..., :3, :3], t[..., :3, 3]
    overhead = (st & 1).astype(bool)
    elbow_up = ((st >> 1) & 1).astype(bool)
    flip = ((st >> 2) & 1).astype(bool)
    # A5 = s5 (t5 + o5): the flipped branch has t5 <= 0, i.e. A5 <= 0 when s5 = +1
    if opw.signs[4] < 0:
        flip = ~flip
    theta, reach = _solve(opw, r, p, overhead, elbow_up, flip)
    q = wrap_angle(_theta_to_q(opw, theta))
    return q, reach


def _wrist_x_in_a1(opw: OpwParameters, q: np.ndarray) -> np.ndarray:
    t = _q_to_theta(opw, q)
    phi = t[..., 1] + t[..., 2]
    return opw.a1 + opw.c2 * np.sin(t[..., 1]) + opw.c3 * np.sin(phi) + opw.a2 * np.cos(phi)


def shoulder_distance_m(robot: Robot, q) -> np.ndarray:
    """Distance of the wrist centre from the A1 axis (m): (..., 6) -> (...); 0 is the shoulder singularity."""
    return np.hypot(_wrist_x_in_a1(robot.opw, np.asarray(q, dtype=float)), robot.opw.b)


def status_of(robot: Robot, q) -> np.ndarray:
    """KUKA Status (0..7) of joint values (..., 6) -> (...) int."""
    q = np.asarray(q, dtype=float)
    opw = robot.opw
    bit0 = _wrist_x_in_a1(opw, q) < 0
    bit1 = wrap_angle(q[..., 2] - elbow_threshold(opw)) >= 0
    bit2 = q[..., 4] <= 0
    return bit0.astype(int) | (bit1.astype(int) << 1) | (bit2.astype(int) << 2)


def turn_of(q) -> np.ndarray:
    """KUKA Turn bits of joint values (..., 6) -> (...) int: bit i set when axis i+1 is negative."""
    q = np.asarray(q, dtype=float)
    return np.sum((q < 0).astype(int) << np.arange(6), axis=-1)


def within_limits(robot: Robot, q, margin_rad: float = 0.0) -> np.ndarray:
    """True where all joints lie within their limits shrunk by ``margin_rad``: (..., 6) -> (...)."""
    kin = robot.kinematics
    q = np.asarray(q, dtype=float)
    return np.all((q >= kin.lower + margin_rad) & (q <= kin.upper - margin_rad), axis=-1)


_TURNABLE = (0, 3, 5)  # A1, A4, A6 may take values beyond +-180 deg


def nearest_turn(robot: Robot, q, reference) -> np.ndarray:
    """Shift A1, A4, A6 of ``q`` by whole turns to lie nearest ``reference`` within the joint limits.

    (..., 6), (..., 6) -> (..., 6). Used to hold one continuous configuration along a path.
    """
    q = np.array(q, dtype=float)
    ref = np.asarray(reference, dtype=float)
    kin = robot.kinematics
    for j in _TURNABLE:
        base = q[..., j] + 2 * np.pi * np.round((ref[..., j] - q[..., j]) / (2 * np.pi))
        cands = base[..., None] + 2 * np.pi * np.array([-1.0, 0.0, 1.0])
        ok = (cands >= kin.lower[j]) & (cands <= kin.upper[j])
        dist = np.where(ok, np.abs(cands - ref[..., j][..., None]), np.inf)
        pick = np.take_along_axis(cands, np.argmin(dist, axis=-1)[..., None], axis=-1)[..., 0]
        q[..., j] = np.where(np.any(ok, axis=-1), pick, q[..., j])
    return q


def turn_variants(robot: Robot, q) -> np.ndarray:
    """All whole-turn variants of one configuration (6,) within the limits -> (m, 6), m >= 0."""
    q = np.asarray(q, dtype=float)
    if q.shape != (6,):
        raise ShapeError("q", "(6,)", q.shape)
    kin = robot.kinematics
    options = []
    for j in range(6):
        vals = [q[j]] if j not in _TURNABLE else [q[j] + 2 * np.pi * n for n in (-2, -1, 0, 1, 2)]
        options.append([v for v in vals if kin.lower[j] <= v <= kin.upper[j]])
    grids = np.meshgrid(*options, indexing="ij")
    return np.stack([g.ravel() for g in grids], axis=-1)
