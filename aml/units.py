"""Units of AML attributes: the one table that turns a ``Unit`` string into SI (CAEX units are free text)."""
from __future__ import annotations

import math

__all__ = ["UNITS", "to_si", "quantity_of"]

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
        raise ValueError(f"unit {unit!r} is a {q[0]}, but a {quantity} is expected here")
    return value * q[1]
