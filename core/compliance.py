"""Resource model, part 2: the piecewise joint compliance of seed Eq. (6) and Eq. (8).

For each joint n, with the joint torque tau in the table's torque unit::

    dq_n = S_c tau + S_d                        tau <  S_min
           S_e tau^3 + S_f tau^2 + S_g tau + S_h   S_min <= tau <= S_max   (backlash band)
           S_a tau + S_b                        tau >  S_max

dq is in rad. The seed's Tables 1 and 2 do not print the torque unit; the unit is part of the data
(:attr:`JointCompliance.torque_unit`), and joint torques are converted from N.m (SI) to it here, in
one place. See the README for the two readings and the default.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import finite_array
from .errors import InputError, ShapeError

__all__ = ["JointCompliance", "joint_deflections", "TORQUE_UNITS", "COEFFICIENT_NAMES"]

# factor from N.m to the table's unit
TORQUE_UNITS = {"N.m": 1.0, "N.mm": 1000.0}
COEFFICIENT_NAMES = ("S_a", "S_b", "S_c", "S_d", "S_e", "S_f", "S_g", "S_h")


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
        ``"N.m"`` or ``"N.mm"``: the unit of torque the coefficients were identified in.
    """

    coefficients: np.ndarray
    s_min: np.ndarray
    s_max: np.ndarray
    torque_unit: str = "N.m"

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
            raise InputError("compliance.torque_unit", self.torque_unit, f"must be one of {sorted(TORQUE_UNITS)}")
        object.__setattr__(self, "coefficients", c)
        object.__setattr__(self, "s_min", lo)
        object.__setattr__(self, "s_max", hi)

    def with_torque_unit(self, unit: str) -> "JointCompliance":
        """The same tables read in another torque unit (the other reading of the seed's tables)."""
        return JointCompliance(self.coefficients, self.s_min, self.s_max, unit)

    def evaluate(self, tau_table) -> np.ndarray:
        """Eq. (6) for torques already in the table's unit: (..., 6) -> (..., 6) rad."""
        t = np.asarray(tau_table, dtype=float)
        sa, sb, sc, sd, se, sf, sg, sh = self.coefficients.T
        low = sc * t + sd
        band = ((se * t + sf) * t + sg) * t + sh
        high = sa * t + sb
        return np.where(t < self.s_min, low, np.where(t > self.s_max, high, band))


def joint_deflections(compliance: JointCompliance, tau_nm) -> np.ndarray:
    """Eq. (8), dq = f_compl(tau): joint torques (..., 6) in N.m -> joint deflections (..., 6) in rad."""
    tau = np.asarray(tau_nm, dtype=float)
    if tau.shape[-1:] != (6,):
        raise ShapeError("tau_nm", "(..., 6)", tau.shape)
    return compliance.evaluate(tau * TORQUE_UNITS[compliance.torque_unit])
