"""Unit conversion at the edges: the one place where mm and deg from files become SI (and back)."""
from __future__ import annotations

import numpy as np

from stiffmill.core.frames import rpy_matrix, transform

MM = 1e-3  # m per mm
DEG = np.pi / 180.0  # rad per deg


def mm_to_m(x) -> np.ndarray:
    return np.asarray(x, dtype=float) * MM


def m_to_mm(x) -> np.ndarray:
    return np.asarray(x, dtype=float) / MM


def deg_to_rad(x) -> np.ndarray:
    return np.asarray(x, dtype=float) * DEG


def rad_to_deg(x) -> np.ndarray:
    return np.asarray(x, dtype=float) / DEG


def pose_from_xyz_mm_rpy_deg(xyz_mm, rpy_deg) -> np.ndarray:
    """(4, 4) transform from a position in mm and URDF roll-pitch-yaw in deg."""
    r = rpy_matrix(*deg_to_rad(rpy_deg))
    return transform(r, mm_to_m(xyz_mm))
