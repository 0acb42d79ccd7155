"""Units at the edges: the one module where the user's units become SI and SI becomes the user's units.

Two parts: unit *texts* as files write them (AML attributes, Listing-1 process files: ``"mm"``,
``"mm/min"``, ``"N/mm^2"``, ...) through :data:`UNITS`, :func:`to_si` and :func:`from_si`; and the fixed
units of stiffmill's own formats (JSON task, resource files, plan.json, KRL: mm and deg) through the
named helpers below. ``core`` is SI throughout; its one named exception is the planning chart of
``core/planning`` (state costs in mm, the heading in deg, so that one unit of k is comparable to one
degree, as on the paper's 400 x 360 grid).
"""
from __future__ import annotations

import math

import numpy as np

from stiffmill.core.frames import rpy_matrix, transform

__all__ = ["UNITS", "to_si", "from_si", "quantity_of", "MM", "DEG", "mm_to_m", "m_to_mm", "deg_to_rad",
           "rad_to_deg", "mm_min_to_m_s", "m_s_to_mm_min", "m_s_to_m_min", "n_mm2_to_pa", "pa_to_n_mm2", "pose_from_xyz_mm_rpy_deg"]

MM = 1e-3  # m per mm
DEG = np.pi / 180.0  # rad per deg

# unit text (case-sensitive first, then lower-case) -> (quantity, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    # length -> m
    "m": ("length", 1.0), "mm": ("length", 1e-3), "cm": ("length", 1e-2), "um": ("length", 1e-6),
    "µm": ("length", 1e-6), "in": ("length", 0.0254), "inch": ("length", 0.0254),
    # angle -> rad
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180), "degree": ("angle", math.pi / 180),
    "degrees": ("angle", math.pi / 180), "°": ("angle", math.pi / 180),
    # linear speed -> m/s
    "m/s": ("speed", 1.0), "mm/s": ("speed", 1e-3), "mm/min": ("speed", 1e-3 / 60), "m/min": ("speed", 1 / 60),
    # rotational speed -> rev/min (the domain's unit for spindles; kept as such, named *_rpm inside)
    "1/min": ("rotational speed", 1.0), "rpm": ("rotational speed", 1.0), "min-1": ("rotational speed", 1.0),
    "min^-1": ("rotational speed", 1.0), "rev/min": ("rotational speed", 1.0), "1/s": ("rotational speed", 60.0),
    "hz": ("rotational speed", 60.0),
    # mass -> kg
    "kg": ("mass", 1.0), "g": ("mass", 1e-3),
    # force -> N
    "n": ("force", 1.0), "kn": ("force", 1e3),
    # torque -> N.m
    "n.m": ("torque", 1.0), "nm": ("torque", 1.0), "n·m": ("torque", 1.0), "n*m": ("torque", 1.0),
    "n.mm": ("torque", 1e-3), "nmm": ("torque", 1e-3), "n·mm": ("torque", 1e-3), "n*mm": ("torque", 1e-3),
    # specific cutting force -> N/m^2
    "n/mm^2": ("stress", 1e6), "n/mm2": ("stress", 1e6), "mpa": ("stress", 1e6), "pa": ("stress", 1.0),
    # dimensionless
    "": ("none", 1.0), "1": ("none", 1.0), "-": ("none", 1.0),
}


def quantity_of(unit: str | None) -> tuple[str, float] | None:
    """(quantity, factor to SI) of a unit string, or None if unknown."""
    u = (unit or "").strip()
    return UNITS.get(u) or UNITS.get(u.lower())


def to_si(value: float, unit: str | None, quantity: str) -> float:
    """``value`` in ``unit`` as SI for the expected ``quantity``; raises ValueError naming the unit."""
    q = quantity_of(unit)
    if q is None:
        known = sorted({k for k, (qq, _) in UNITS.items() if qq == quantity and k})
        raise ValueError(f"unknown unit {unit!r} (for a {quantity}, use one of {', '.join(known)})")
    if q[0] != quantity and not (q[0] == "none" and quantity == "none"):
        if q[0] == "none" and not unit:  # no unit at all, where one is needed
            known = sorted({k for k, (qq, _) in UNITS.items() if qq == quantity and k})
            raise ValueError(f"has no unit: a {quantity} needs one ({', '.join(known)})")
        article = "an" if q[0][0] in "aeiou" else "a"
        raise ValueError(f"unit {unit!r} is {article} {q[0]}, but a {quantity} is expected here")
    return value * q[1]


def from_si(value_si: float, unit: str, quantity: str) -> float:
    """``value_si`` (SI) expressed in ``unit`` for the expected ``quantity``; raises ValueError naming the unit."""
    return value_si / to_si(1.0, unit, quantity)


def _out(a: np.ndarray):
    """A plain float for a scalar, the array otherwise (JSON and f-strings take floats)."""
    return float(a) if a.ndim == 0 else a


def mm_to_m(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * MM)


def m_to_mm(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * 1e3)  # a multiplication: 1.257 m gives 1257.0 mm, not 1256.9999999999998


def deg_to_rad(x) -> np.ndarray:
    return _out(np.radians(np.asarray(x, dtype=float)))


def rad_to_deg(x) -> np.ndarray:
    return _out(np.degrees(np.asarray(x, dtype=float)))


def mm_min_to_m_s(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * (MM / 60.0))


def m_s_to_mm_min(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * 6e4)


def m_s_to_m_min(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * 60.0)


def n_mm2_to_pa(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) * 1e6)


def pa_to_n_mm2(x) -> np.ndarray:
    return _out(np.asarray(x, dtype=float) / 1e6)


def pose_from_xyz_mm_rpy_deg(xyz_mm, rpy_deg) -> np.ndarray:
    """(4, 4) transform from a position in mm and URDF roll-pitch-yaw in deg."""
    r = rpy_matrix(*deg_to_rad(rpy_deg))
    return transform(r, mm_to_m(xyz_mm))
