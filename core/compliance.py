"""Resource model, part 2: the piecewise joint compliance of seed Eq. (6) and Eq. (8).

For each joint n, with the joint torque tau in the table's torque unit::

    dq_n = S_c tau + S_d                        tau <  S_min
           S_e tau^3 + S_f tau^2 + S_g tau + S_h   S_min <= tau <= S_max   (backlash band)
           S_a tau + S_b                        tau >  S_max

with dq_n in the table's deflection unit. The seed's Tables 1 and 2 print neither unit, so both are
part of the data (:attr:`JointCompliance.units`, e.g. ``"N.mm/deg"``): joint torques go from N.m (SI)
into the table's torque unit, and deflections from its deflection unit back to rad, here, in one place.
The default reading is N.mm and deg, KUKA's native units; ``benchmarks/bench_compliance_units.py``
prints the physical checks that argue for it (see the README).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import finite_array
from .errors import InputError, ShapeError

__all__ = ["JointCompliance", "joint_deflections", "TORQUE_UNITS", "DEFLECTION_UNITS", "COMPLIANCE_UNITS",
           "DEFAULT_COMPLIANCE_UNITS", "COEFFICIENT_NAMES", "parse_compliance_units"]

# factor from N.m to the table's torque unit
TORQUE_UNITS = {"N.m": 1.0, "N.mm": 1000.0}
# factor from the table's deflection unit to rad
DEFLECTION_UNITS = {"rad": 1.0, "deg": np.pi / 180.0}
# the four readings of the tables, "torque/deflection"
COMPLIANCE_UNITS = tuple(f"{t}/{d}" for t in TORQUE_UNITS for d in DEFLECTION_UNITS)
DEFAULT_COMPLIANCE_UNITS = "N.mm/deg"
COEFFICIENT_NAMES = ("S_a", "S_b", "S_c", "S_d", "S_e", "S_f", "S_g", "S_h")


def parse_compliance_units(units: str, field: str = "compliance.units") -> tuple[str, str]:
    """``"N.mm/deg"`` -> ``("N.mm", "deg")``; an InputError naming ``field`` for any other pair."""
    text = str(units).strip()
    torque, _, deflection = text.partition("/")
    if torque not in TORQUE_UNITS or deflection not in DEFLECTION_UNITS:
        raise InputError(field, units, f"must be one of {', '.join(COMPLIANCE_UNITS)} (torque unit/deflection unit)")
    return torque, deflection


@dataclass(frozen=True)
class JointCompliance:
    """Compliance coefficients of the six joints (seed Tables 1 and 2).

    Attributes
    ----------
    coefficients : (6, 8) float
        S_a .. S_h per joint (row = joint A1..A6).
    s_min, s_max : (6,) float
        Limits of the backlash band per joint, in ``torque_unit``.
    torque_unit : str
        ``"N.m"`` or ``"N.mm"``: the torque unit the coefficients were identified in.
    deflection_unit : str
        ``"rad"`` or ``"deg"``: the unit of the deflections the tables give.

    Both units are required: the seed prints neither, so the data must say which reading it is
    (:data:`DEFAULT_COMPLIANCE_UNITS` is the one stiffmill argues for and ships).
    """

    coefficients: np.ndarray
    s_min: np.ndarray
    s_max: np.ndarray
    torque_unit: str
    deflection_unit: str

    def __post_init__(self):
        c = finite_array("compliance.coefficients", self.coefficients)
        lo = finite_array("compliance.s_min", self.s_min)
        hi = finite_array("compliance.s_max", self.s_max)
        if c.shape != (6, 8):
            raise ShapeError("compliance.coefficients", "(6, 8)", c.shape, "rows A1..A6, columns S_a..S_h")
        for name, arr in (("s_min", lo), ("s_max", hi)):
            if arr.shape != (6,):
                raise ShapeError(f"compliance.{name}", "(6,)", arr.shape)
        if np.any(lo > hi):
            j = int(np.argmax(lo > hi))
            raise InputError(f"compliance.s_min[A{j + 1}]", float(lo[j]), f"is above s_max = {hi[j]}")
        if self.torque_unit not in TORQUE_UNITS:
            raise InputError("compliance.torque_unit", self.torque_unit, f"must be one of {', '.join(TORQUE_UNITS)}")
        if self.deflection_unit not in DEFLECTION_UNITS:
            raise InputError("compliance.deflection_unit", self.deflection_unit,
                             f"must be one of {', '.join(DEFLECTION_UNITS)}")
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "s_min", lo)
        object.__setattr__(self, "s_max", hi)

    @property
    def units(self) -> str:
        """The reading of the tables, ``"torque unit/deflection unit"`` (e.g. ``"N.mm/deg"``)."""
        return f"{self.torque_unit}/{self.deflection_unit}"

    @property
    def torque_scale(self) -> float:
        """Factor from N.m to the tables' torque unit."""
        return TORQUE_UNITS[self.torque_unit]

    @property
    def deflection_scale(self) -> float:
        """Factor from the tables' deflection unit to rad."""
        return DEFLECTION_UNITS[self.deflection_unit]

    def with_units(self, units: str, field: str = "compliance.units") -> "JointCompliance":
        """The same tables in another reading, e.g. ``"N.m/rad"``."""
        torque, deflection = parse_compliance_units(units, field)
        return JointCompliance(self.coefficients, self.s_min, self.s_max, torque, deflection)

    def evaluate(self, tau_table) -> np.ndarray:
        """Eq. (6) for torques already in the table's unit: (..., 6) -> (..., 6) in the table's deflection unit."""
        t = np.asarray(tau_table, dtype=float)
        sa, sb, sc, sd, se, sf, sg, sh = self.coefficients.T
        low = sc * t + sd
        band = ((se * t + sf) * t + sg) * t + sh
        high = sa * t + sb
        return np.where(t < self.s_min, low, np.where(t > self.s_max, high, band))

    def linear_stiffness_nm_rad(self) -> np.ndarray:
        """(6,) joint stiffness 1 / S_a of the upper linear branch, in N.m/rad under this reading."""
        return 1.0 / (self.coefficients[:, 0] * self.torque_scale * self.deflection_scale)


def joint_deflections(compliance: JointCompliance, tau_nm) -> np.ndarray:
    """Eq. (8), dq = f_compl(tau): joint torques (..., 6) in N.m -> joint deflections (..., 6) in rad."""
    tau = np.asarray(tau_nm, dtype=float)
    if tau.shape[-1:] != (6,):
        raise ShapeError("tau_nm", "(..., 6)", tau.shape)
    return compliance.evaluate(tau * compliance.torque_scale) * compliance.deflection_scale
