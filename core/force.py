"""Process force of end milling, seed Section 4.2.1 (after Tabellenbuch Metall, the seed's ref. [40]).

Symbols (standard naming; the seed swaps the labels of a_e and a_p in its text)::

    f_z  = V_f / (n z)                      feed per tooth
    V_c  = pi d n                           cutting speed
    cos(dphi) = 1 - 2 a_e / d               entry (engagement) angle dphi
    h_m  = (360 deg / (pi dphi_deg)) (a_e / d) f_z    mean chip thickness  (= 2 a_e f_z / (dphi d))
    K_c  = k_c1.1 / (h_m / 1 mm)^m_c        specific cutting force (Kienzle)
    F    = a_p h_m K_c                      process force (seed: F_Proc = a_p h_m K_c)

with n spindle speed, z number of teeth, d tool diameter, a_e radial width of cut (a full slot has
a_e = d), a_p axial depth of cut. The seed's formula is the force on one cutting tooth; with
``teeth_engaged="mean"`` it is multiplied by the mean number of teeth in the cut, ``z dphi / 360 deg``.

Direction: the seed gives only a magnitude. stiffmill applies the force at the TCP along a fixed
direction of the *product* frame (x = feed, y = z x x, z = tool axis); the default ``(-1, 0, 0)`` is a
force against the feed, the cutting resistance the workpiece puts on the tool. Because it is tied to the
product frame, it turns with each edge and does not depend on delta_alpha.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import finite_scalar, unit_vector
from .errors import InputError

__all__ = [
    "Material", "MATERIALS", "material", "CuttingParameters",
    "feed_per_tooth_m", "cutting_speed_m_s", "entry_angle_rad", "mean_chip_thickness_m",
    "specific_cutting_force_n_m2", "process_force_n", "mean_teeth_engaged",
]


@dataclass(frozen=True)
class Material:
    """Kienzle coefficients of a work material: k_c1.1 (N/mm^2, at h = 1 mm, b = 1 mm) and m_c."""

    name: str
    kc1_1_n_mm2: float
    mc: float
    source: str


# Values as tabulated for milling/turning with carbide (Kienzle form). S235JR/ST-37 is the seed's
# experiment material; its value is the one of Tabellenbuch Metall (seed ref. [40]) used in
# shared/reference/robot-kr270.md. The others are typical textbook values (Tabellenbuch Metall;
# König/Klocke, Fertigungsverfahren 1) -- check them against your tool maker's data.
MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material("S235JR", 1780.0, 0.17, "Tabellenbuch Metall (Europa Lehrmittel), St 37-2 / S235JR"),
        Material("C45E", 2220.0, 0.14, "König/Klocke, Fertigungsverfahren 1, Ck45 (typical)"),
        Material("42CrMo4", 2500.0, 0.26, "Tabellenbuch Metall, 42CrMo4 (typical)"),
        Material("EN AW-6082", 830.0, 0.23, "Tabellenbuch Metall, wrought Al alloy AlMgSi1 (typical)"),
    )
}
_ALIASES = {
    "st37": "S235JR", "st-37": "S235JR", "st 37": "S235JR", "st37-2": "S235JR", "s235": "S235JR",
    "s235jr": "S235JR", "1.0038": "S235JR",
    "c45": "C45E", "ck45": "C45E", "c45e": "C45E", "1.1191": "C45E",
    "42crmo4": "42CrMo4", "1.7225": "42CrMo4",
    "almgsi1": "EN AW-6082", "en aw-6082": "EN AW-6082", "aw-6082": "EN AW-6082", "6082": "EN AW-6082",
    "aluminium 6082": "EN AW-6082",
}


def material(name: str) -> Material:
    """Look up a work material by name or alias (case-insensitive), e.g. ``"ST-37"``."""
    key = str(name).strip().lower()
    canonical = _ALIASES.get(key) or next((m for m in MATERIALS if m.lower() == key), None)
    if canonical is None:
        known = ", ".join(sorted(MATERIALS))
        raise InputError("process.material", name, f"unknown material; known: {known} (and aliases such as ST-37)")
    return MATERIALS[canonical]


@dataclass(frozen=True)
class CuttingParameters:
    """Cutting parameters of one milling process (SI units).

    ``width_of_cut_m`` (a_e) defaults to the tool diameter: a full slot, as when milling along an edge
    into solid material.
    """

    spindle_speed_rpm: float
    feed_rate_m_s: float
    depth_of_cut_m: float
    teeth: int
    tool_diameter_m: float
    width_of_cut_m: float | None = None

    def __post_init__(self):
        f = "process.cutting"
        finite_scalar(f"{f}.spindle_speed_rpm", self.spindle_speed_rpm, positive=True)
        finite_scalar(f"{f}.feed_rate_m_s", self.feed_rate_m_s, positive=True)
        finite_scalar(f"{f}.depth_of_cut_m", self.depth_of_cut_m, positive=True)
        d = finite_scalar(f"{f}.tool_diameter_m", self.tool_diameter_m, positive=True)
        if isinstance(self.teeth, bool) or not float(self.teeth).is_integer() or self.teeth < 1:
            raise InputError(f"{f}.teeth", self.teeth, "must be a whole number >= 1")
        object.__setattr__(self, "teeth", int(self.teeth))
        if self.width_of_cut_m is None:
            object.__setattr__(self, "width_of_cut_m", d)
        else:
            ae = finite_scalar(f"{f}.width_of_cut_m", self.width_of_cut_m, positive=True)
            if ae > d * (1 + 1e-12):
                raise InputError(f"{f}.width_of_cut_m", ae, f"exceeds the tool diameter {d} m")


def feed_per_tooth_m(p: CuttingParameters) -> float:
    """f_z = V_f / (n z) in m per tooth."""
    return p.feed_rate_m_s / (p.spindle_speed_rpm / 60.0 * p.teeth)


def cutting_speed_m_s(p: CuttingParameters) -> float:
    """V_c = pi d n in m/s."""
    return np.pi * p.tool_diameter_m * p.spindle_speed_rpm / 60.0


def entry_angle_rad(p: CuttingParameters) -> float:
    """Engagement angle dphi from cos(dphi) = 1 - 2 a_e / d (rad)."""
    return float(np.arccos(np.clip(1.0 - 2.0 * p.width_of_cut_m / p.tool_diameter_m, -1.0, 1.0)))


def mean_chip_thickness_m(p: CuttingParameters) -> float:
    """h_m = (360 deg / (pi dphi_deg)) (a_e / d) f_z in m."""
    dphi_deg = np.degrees(entry_angle_rad(p))
    return 360.0 / (np.pi * dphi_deg) * (p.width_of_cut_m / p.tool_diameter_m) * feed_per_tooth_m(p)


def specific_cutting_force_n_m2(m: Material, h_m_m: float) -> float:
    """K_c = k_c1.1 (h_m / 1 mm)^(-m_c), returned in N/m^2."""
    h_mm = finite_scalar("h_m", h_m_m, positive=True) * 1e3
    return m.kc1_1_n_mm2 * 1e6 * h_mm ** (-m.mc)


def mean_teeth_engaged(p: CuttingParameters) -> float:
    """Mean number of teeth in the cut, z dphi / (2 pi)."""
    return p.teeth * entry_angle_rad(p) / (2 * np.pi)


def process_force_n(p: CuttingParameters, m: Material, teeth_engaged: str = "paper") -> float:
    """Magnitude of the process force F = a_p h_m K_c (N).

    ``teeth_engaged="paper"`` is the seed's formula (one tooth); ``"mean"`` multiplies by
    :func:`mean_teeth_engaged`.
    """
    h_m = mean_chip_thickness_m(p)
    f = p.depth_of_cut_m * h_m * specific_cutting_force_n_m2(m, h_m)
    if teeth_engaged == "paper":
        return f
    if teeth_engaged == "mean":
        return f * mean_teeth_engaged(p)
    raise InputError("process.teeth_engaged", teeth_engaged, "must be 'paper' or 'mean'")


def force_direction(direction) -> np.ndarray:
    """Validate a force direction given in the product frame (3,) -> unit (3,)."""
    return unit_vector("process.force_direction", direction)
