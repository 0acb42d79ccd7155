"""Rotations and homogeneous transforms, vectorised over a leading batch axis.

Conventions used throughout stiffmill:

* A homogeneous transform ``T_A_B`` (4, 4) maps coordinates in frame B to frame A.
* The Euler convention of the process model (seed Eq. 2) is KUKA's A, B, C: intrinsic Z-Y'-X'',
  ``R_eul(A, B, C) = Rz(A) @ Ry(B) @ Rx(C)``, angles in rad.
* URDF ``rpy`` is extrinsic X-Y-Z, i.e. ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
"""
from __future__ import annotations

import numpy as np

__all__ = [
    "rot_x", "rot_y", "rot_z", "euler_zyx", "euler_zyx_from_matrix", "rpy_matrix", "rpy_from_matrix",
    "axis_angle", "transform", "invert", "frame_from_axes",
]


def _rot(angle, i: int, j: int) -> np.ndarray:
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    r = np.zeros(a.shape + (3, 3))
    k = 3 - i - j
    r[..., k, k] = 1.0
    r[..., i, i] = c
    r[..., j, j] = c
    r[..., i, j] = -s
    r[..., j, i] = s
    return r


def rot_x(angle) -> np.ndarray:
    """Rotation about x by ``angle`` (rad); (...) -> (..., 3, 3)."""
    return _rot(angle, 1, 2)


def rot_y(angle) -> np.ndarray:
    """Rotation about y by ``angle`` (rad); (...) -> (..., 3, 3)."""
    return _rot(angle, 2, 0)


def rot_z(angle) -> np.ndarray:
    """Rotation about z by ``angle`` (rad); (...) -> (..., 3, 3)."""
    return _rot(angle, 0, 1)


def euler_zyx(a, b, c) -> np.ndarray:
    """KUKA A, B, C angles (rad) to a rotation: ``Rz(a) @ Ry(b) @ Rx(c)``; broadcasts -> (..., 3, 3)."""
    return rot_z(a) @ rot_y(b) @ rot_x(c)


def euler_zyx_from_matrix(r) -> np.ndarray:
    """Inverse of :func:`euler_zyx`: (..., 3, 3) -> (..., 3) angles A, B, C (rad), B in [-pi/2, pi/2]."""
    r = np.asarray(r, dtype=float)
    b = np.arcsin(np.clip(-r[..., 2, 0], -1.0, 1.0))
    a = np.arctan2(r[..., 1, 0], r[..., 0, 0])
    c = np.arctan2(r[..., 2, 1], r[..., 2, 2])
    # At B = +-90 deg only A -+ C is defined; put it all in A.
    gimbal = np.abs(np.cos(b)) < 1e-9
    a = np.where(gimbal, np.arctan2(-r[..., 0, 1], r[..., 1, 1]), a)
    c = np.where(gimbal, 0.0, c)
    return np.stack([a, b, c], axis=-1)


def rpy_matrix(roll, pitch, yaw) -> np.ndarray:
    """URDF roll-pitch-yaw (rad) to a rotation: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


def rpy_from_matrix(r) -> np.ndarray:
    """Inverse of :func:`rpy_matrix`: (..., 3, 3) -> (..., 3) roll, pitch, yaw (rad)."""
    abc = euler_zyx_from_matrix(r)
    return abc[..., ::-1]


def axis_angle(axis, angle) -> np.ndarray:
    """Rotation about a unit ``axis`` (3,) by ``angle`` (...) rad (Rodrigues); -> (..., 3, 3)."""
    u = np.asarray(axis, dtype=float)
    a = np.asarray(angle, dtype=float)[..., None, None]
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + np.sin(a) * k + (1.0 - np.cos(a)) * (k @ k)


def transform(rotation=None, translation=None) -> np.ndarray:
    """Homogeneous transform(s) from rotation (..., 3, 3) and translation (..., 3)."""
    r = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
    p = np.zeros(3) if translation is None else np.asarray(translation, dtype=float)
    batch = np.broadcast_shapes(r.shape[:-2], p.shape[:-1])
    t = np.zeros(batch + (4, 4))
    t[..., :3, :3] = r
    t[..., :3, 3] = p
    t[..., 3, 3] = 1.0
    return t


def invert(t) -> np.ndarray:
    """Inverse of rigid transform(s) (..., 4, 4)."""
    t = np.asarray(t, dtype=float)
    rt = np.swapaxes(t[..., :3, :3], -1, -2)
    out = np.zeros_like(t)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -(rt @ t[..., :3, 3, None])[..., 0]
    out[..., 3, 3] = 1.0
    return out


def frame_from_axes(x, z) -> np.ndarray:
    """Right-handed rotation whose z is ``z`` and whose x is ``x`` made orthogonal to it.

    (..., 3), (..., 3) -> (..., 3, 3), columns x, y = z cross x, z. ``x`` must not be parallel to ``z``
    (callers check; see :mod:`stiffmill.core.product`).
    """
    z = np.asarray(z, dtype=float)
    z = z / np.linalg.norm(z, axis=-1, keepdims=True)
    x = np.asarray(x, dtype=float)
    x = x - np.sum(x * z, axis=-1, keepdims=True) * z
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-1)
