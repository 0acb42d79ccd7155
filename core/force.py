"""Process force of end milling: the seed's scalar (Section 4.2.1) and a mechanistic mean force vector.

Scalar model of the seed (after Tabellenbuch Metall, the seed's ref. [40]); standard symbols (the seed
swaps the labels of a_e and a_p in its text)::

    f_z  = V_f / (n z)                      feed per tooth
    V_c  = pi d n                           cutting speed
    cos(dphi) = 1 - 2 a_e / d               entry (engagement) angle dphi
    h_m  = (360 deg / (pi dphi_deg)) (a_e / d) f_z    mean chip thickness  (= 2 a_e f_z / (dphi d))
    K_c  = k_c1.1 / (h_m / 1 mm)^m_c        specific cutting force (Kienzle)
    F    = a_p h_m K_c                      process force (seed: F_Proc = a_p h_m K_c)

with n spindle speed, z number of teeth, d tool diameter, a_e radial width of cut (a full slot has
a_e = d), a_p axial depth of cut. The seed's formula is the force on one cutting tooth; with
``teeth_engaged="paper"`` it is used as is, with ``"mean"`` it is multiplied by the mean number of
teeth in the cut, ``z dphi / 360 deg``. The seed gives no direction; :class:`~.process.ProcessModel`
applies it along a fixed product-frame direction (``force_model="paper"``).

Mechanistic mean force (linear model of Altintas, *Manufacturing Automation*, ch. 2, without edge
terms) -- the default of :class:`~.process.ProcessModel`. Product frame: x = feed, z = tool axis
pointing out of the spindle towards the tool tip, y = z x x. An M03 (``"cw"``) spindle turns clockwise
seen from the spindle looking at the tip, i.e. with +Omega about +z. A tooth at angle theta (from +x,
positive about +z) sits at r = (cos t, sin t, 0), its edge moves along t_hat = (-sin t, cos t, 0), and
in the cut its chip is h(theta) = f_z cos(theta). The force ON THE TOOL of one tooth is::

    F(theta) = a_p h(theta) (-K_t t_hat - K_r r + K_a z)

tangential against the edge velocity, radial towards the axis, axial along +z: with ``axial_ratio > 0``
the tool is pulled out of the holder towards the tip, as a right-hand helix, right-hand cut end mill
does (it lifts the chip up the flute). Engagement (cw): a full slot (a_e = d) cuts over
theta in [-pi/2, pi/2]; for a_e < d up milling (chip starts at zero, material on the -y side) cuts over
[-pi/2, -pi/2 + dphi], down (climb) milling over [pi/2 - dphi, pi/2], dphi from the seed's formula.
The mean over one revolution of z teeth, F_mean = z / (2 pi) int F(theta) dtheta over [a, b], is::

    F_x = c (K_t S - K_r C),   F_y = -c (K_t C + K_r S),   F_z = c K_a (sin b - sin a)
    c = z a_p f_z / (2 pi),    S = (sin^2 b - sin^2 a) / 2,    C = (b - a) / 2 + (sin 2b - sin 2a) / 4

(full slot: S = 0, C = pi/2, so F_x = -z a_p f_z K_r / 4, F_y = -z a_p f_z K_t / 4). An M04 (``"ccw"``)
spindle is the mirror image in y: F_y changes sign and up/down milling swap sides. The coefficients are
taken at the seed's mean chip thickness: K_t = K_c(h_m), K_r = radial_ratio K_t, K_a = axial_ratio K_t.
Hence the mean tangential force (mean spindle torque / radius, z a_p f_z K_t (sin b - sin a) / (2 pi))
equals the seed's one-tooth force times the mean number of teeth engaged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import finite_scalar, fmt_number, in_range, plain, unit_vector
from .errors import InputError, RangeError

__all__ = [
    "Material", "MATERIALS", "material", "material_with", "MATERIAL_COEFFICIENTS", "CuttingParameters",
    "feed_per_tooth_m", "cutting_speed_m_s", "entry_angle_rad", "mean_chip_thickness_m",
    "specific_cutting_force_n_m2", "process_force_n", "mean_teeth_engaged", "force_direction",
    "engagement_angles_rad", "mean_cutting_force_n", "MILLING_MODES", "SPINDLE_DIRECTIONS",
]

# plausible ranges of the cutting parameters, in the units a CAM user reads (see CuttingParameters)
SPINDLE_SPEED_RPM = (1.0, 100_000.0)
FEED_RATE_MM_S = (0.01, 2000.0)
DEPTH_OF_CUT_MM = (0.001, 100.0)
TOOL_DIAMETER_MM = (0.1, 200.0)
TEETH = (1, 100)
WIDTH_OF_CUT_MIN_MM = 0.001
FEED_PER_TOOTH_MM = (1e-5, 10.0)

MILLING_MODES = ("up", "down")
SPINDLE_DIRECTIONS = ("cw", "ccw")
# accepted spellings -> canonical value
_MODE_ALIASES = {"up": "up", "conventional": "up", "down": "down", "climb": "down"}
_SPINDLE_ALIASES = {"cw": "cw", "m03": "cw", "m3": "cw", "ccw": "ccw", "m04": "ccw", "m4": "ccw"}


@dataclass(frozen=True)
class Material:
    """Cutting-force coefficients of a work material.

    ``kc1_1_n_mm2`` and ``mc`` are Kienzle's k_c1.1 (N/mm^2, at h = 1 mm, b = 1 mm) and exponent m_c;
    ``radial_ratio`` is K_r / K_t and ``axial_ratio`` K_a / K_t of the mechanistic model (see the
    module docstring); ``source`` says where the numbers come from.
    """

    name: str
    kc1_1_n_mm2: float
    mc: float
    radial_ratio: float
    source: str
    axial_ratio: float = 0.0

    def __post_init__(self):
        f = "process.material"
        if not isinstance(self.name, str) or not self.name.strip():
            raise InputError(f"{f}.name", self.name, "must be a non-empty string")
        object.__setattr__(self, "kc1_1_n_mm2", finite_scalar(f"{f}.kc1_1_n_mm2", self.kc1_1_n_mm2, positive=True))
        mc = finite_scalar(f"{f}.mc", self.mc, nonnegative=True)
        if not mc < 1.0:
            # m_c >= 1 would make the force fall as the chip gets thicker
            raise InputError(f"{f}.mc", self.mc, "must be in [0, 1)")
        object.__setattr__(self, "mc", mc)
        object.__setattr__(self, "radial_ratio", finite_scalar(f"{f}.radial_ratio", self.radial_ratio, positive=True))
        object.__setattr__(self, "axial_ratio", finite_scalar(f"{f}.axial_ratio", self.axial_ratio, nonnegative=True))
        if not isinstance(self.source, str):
            raise InputError(f"{f}.source", self.source, "must be a string")


# kc1.1/mc: S235JR/ST-37 is the seed's experiment material, its value the one of Tabellenbuch Metall
# (seed ref. [40]) used in shared/reference/robot-kr270.md; the ISCAR rows are its table of ISO 513 /
# VDI 3323 material groups ("ISO materials and grades user guide", ISCAR catalogue 2022). Radial
# ratios K_r/K_t: the aluminium ones come from identified coefficients (Table 5 of "Milling force model
# for aviation aluminum alloy", Chin. J. Mech. Eng. 2021, doi 10.1186/s10033-021-00536-9); the others
# are typical values for sharp carbide end mills, not table entries. All of it depends on the tool's
# rake and wear: check against your tool maker's data or a cutting test.
_TYPICAL = "K_r/K_t typical for carbide end mills (not a table entry)"
MATERIALS: dict[str, Material] = {
    m.name: m
    for m in (
        Material("S235JR", 1780.0, 0.17, 0.35,
                 f"kc1.1, mc: Tabellenbuch Metall (Europa Lehrmittel), St 37-2 / S235JR; {_TYPICAL}"),
        Material("C45E", 2220.0, 0.14, 0.35,
                 f"kc1.1, mc: König/Klocke, Fertigungsverfahren 1, Ck45 (typical); {_TYPICAL}"),
        Material("42CrMo4", 2500.0, 0.26, 0.35, f"kc1.1, mc: Tabellenbuch Metall, 42CrMo4 (typical); {_TYPICAL}"),
        Material("16MnCr5", 1775.0, 0.24, 0.35,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 6 (low-alloy steel, annealed); {_TYPICAL}"),
        Material("X20Cr13", 1875.0, 0.21, 0.40,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 13 (martensitic stainless); {_TYPICAL}"),
        Material("X5CrNi18-10", 2150.0, 0.20, 0.40,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 14 (austenitic stainless); {_TYPICAL}"),
        Material("EN-GJL-250", 1150.0, 0.20, 0.45,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 15 (grey cast iron, ferritic/pearlitic); {_TYPICAL}"),
        Material("EN-GJS-400-15", 1225.0, 0.25, 0.45,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 17 (nodular cast iron, ferritic); {_TYPICAL}"),
        Material("EN AW-6082", 830.0, 0.23, 0.16,
                 "kc1.1, mc: Tabellenbuch Metall, wrought Al alloy AlMgSi1 (typical); "
                 "K_r/K_t = 99/631 identified for Al6082-T6 (Chin. J. Mech. Eng. 2021, Table 5)"),
        Material("EN AW-7075", 800.0, 0.25, 0.22,
                 "kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 22 (wrought Al, hardenable); "
                 "K_r/K_t = 168.8/767 identified for Al7075-T6 (Chin. J. Mech. Eng. 2021, Table 5)"),
        Material("EN AW-5083", 700.0, 0.25, 0.20,
                 "kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 21 (wrought Al, not hardenable); "
                 "K_r/K_t typical for aluminium (not a table entry)"),
        Material("Ti-6Al-4V", 1245.0, 0.24, 0.40,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 37 (titanium alpha+beta alloy); {_TYPICAL}"),
        Material("CuZn39Pb3", 700.0, 0.27, 0.35,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 26 (free-cutting copper alloy, > 1 % Pb); {_TYPICAL}"),
        Material("Cu-ETP", 700.0, 0.27, 0.40,
                 f"kc1.1, mc: ISCAR ISO 513 / VDI 3323 group 28 (electrolytic copper); {_TYPICAL}"),
    )
}
_ALIASES = {
    "st37": "S235JR", "st-37": "S235JR", "st 37": "S235JR", "st37-2": "S235JR", "s235": "S235JR",
    "s235jr": "S235JR", "1.0038": "S235JR",
    "c45": "C45E", "ck45": "C45E", "c45e": "C45E", "1.1191": "C45E", "aisi 1045": "C45E", "1045": "C45E",
    "42crmo4": "42CrMo4", "1.7225": "42CrMo4", "aisi 4140": "42CrMo4", "4140": "42CrMo4",
    "16mncr5": "16MnCr5", "1.7131": "16MnCr5",
    "x20cr13": "X20Cr13", "1.4021": "X20Cr13", "aisi 420": "X20Cr13",
    "x5crni18-10": "X5CrNi18-10", "1.4301": "X5CrNi18-10", "aisi 304": "X5CrNi18-10", "304": "X5CrNi18-10",
    "v2a": "X5CrNi18-10",
    "en-gjl-250": "EN-GJL-250", "gjl-250": "EN-GJL-250", "gg-25": "EN-GJL-250", "gg25": "EN-GJL-250",
    "gg 25": "EN-GJL-250", "0.6025": "EN-GJL-250", "5.1301": "EN-GJL-250", "en-jl1040": "EN-GJL-250",
    "en-gjs-400-15": "EN-GJS-400-15", "gjs-400-15": "EN-GJS-400-15", "ggg-40": "EN-GJS-400-15",
    "ggg40": "EN-GJS-400-15", "0.7040": "EN-GJS-400-15", "5.3106": "EN-GJS-400-15",
    "en-js1030": "EN-GJS-400-15",
    "almgsi1": "EN AW-6082", "en aw-6082": "EN AW-6082", "aw-6082": "EN AW-6082", "6082": "EN AW-6082",
    "aluminium 6082": "EN AW-6082", "3.2315": "EN AW-6082",
    "en aw-7075": "EN AW-7075", "aw-7075": "EN AW-7075", "7075": "EN AW-7075", "alzn5.5mgcu": "EN AW-7075",
    "3.4365": "EN AW-7075", "aluminium 7075": "EN AW-7075",
    "en aw-5083": "EN AW-5083", "aw-5083": "EN AW-5083", "5083": "EN AW-5083", "almg4.5mn": "EN AW-5083",
    "3.3547": "EN AW-5083", "aluminium 5083": "EN AW-5083",
    "ti-6al-4v": "Ti-6Al-4V", "ti6al4v": "Ti-6Al-4V", "tial6v4": "Ti-6Al-4V", "3.7165": "Ti-6Al-4V",
    "ti grade 5": "Ti-6Al-4V", "grade 5": "Ti-6Al-4V",
    "cuzn39pb3": "CuZn39Pb3", "2.0401": "CuZn39Pb3", "cw614n": "CuZn39Pb3", "brass": "CuZn39Pb3",
    "ms58": "CuZn39Pb3",
    "cu-etp": "Cu-ETP", "2.0065": "Cu-ETP", "cw004a": "Cu-ETP", "copper": "Cu-ETP", "e-cu": "Cu-ETP",
}


def material(name: str) -> Material:
    """Look up a work material by name or alias (case-insensitive), e.g. ``"ST-37"`` or ``"1.4301"``."""
    key = str(name).strip().lower()
    canonical = _ALIASES.get(key) or next((m for m in MATERIALS if m.lower() == key), None)
    if canonical is None:
        known = ", ".join(sorted(MATERIALS))
        raise InputError("process.material", name, f"unknown material; known: {known} (and aliases such as ST-37)")
    return MATERIALS[canonical]


# the coefficients a user may give for a work material, and the three that make one without the table
MATERIAL_COEFFICIENTS = ("kc1_1_n_mm2", "mc", "radial_ratio", "axial_ratio")
_REQUIRED_COEFFICIENTS = MATERIAL_COEFFICIENTS[:3]


def material_with(name: str | None, given: dict, given_in: str, source: str | None = None) -> Material:
    """A work material from coefficients a file gives (``given``, keys of :data:`MATERIAL_COEFFICIENTS`).

    Where kc1.1, mc or the radial ratio is left out, the table entry of ``name`` supplies it (and the
    source says which were given in ``given_in``); without a table entry all three are needed: an
    InputError names the first one missing (field ``process.material.<key>``). ``source`` replaces the
    composed source text.
    """
    unknown = sorted(set(given) - set(MATERIAL_COEFFICIENTS))
    if unknown:
        raise InputError(f"process.material.{unknown[0]}", given[unknown[0]], "is not a material coefficient")
    base, not_found = None, None
    if name and not set(_REQUIRED_COEFFICIENTS) <= set(given):
        try:
            base = material(name)
        except InputError:
            if not given:
                raise  # a name alone: say it is not in the table
            not_found = name
    if base is None:
        missing = [k for k in _REQUIRED_COEFFICIENTS if k not in given]
        if missing:
            why = f"; {not_found!r} is not in the material table" if not_found else ""
            raise InputError(f"process.material.{missing[0]}", None,
                             f"is missing (give it, or the name of a known material){why}")
    values = {k: given[k] if k in given else (getattr(base, k) if base is not None else 0.0)
              for k in MATERIAL_COEFFICIENTS}
    if source is None:
        source = (f"{base.source}; {', '.join(sorted(given))} given in {given_in}" if base is not None and given
                  else base.source if base is not None else f"given in {given_in}")
    return Material(str(name or "custom"), values["kc1_1_n_mm2"], values["mc"], values["radial_ratio"], source,
                    values["axial_ratio"])


@dataclass(frozen=True)
class CuttingParameters:
    """Cutting parameters of one milling process (SI units).

    ``width_of_cut_m`` (a_e) defaults to the tool diameter: a full slot, as when milling along an edge
    into solid material. ``milling_mode`` is ``"up"`` (conventional) or ``"down"`` (climb; irrelevant
    for a full slot); ``spindle_direction`` is ``"cw"`` (M03) or ``"ccw"`` (M04), seen from the spindle
    looking at the tool tip. The aliases ``"conventional"``/``"climb"`` and ``"M03"``/``"M04"`` are
    accepted and stored as the canonical values.

    Plausible ranges (checked here, so every way in -- AML, JSON task, service, Python -- gets them; a
    value outside raises :class:`~._checks.RangeError` naming the field, the value and the range):

    ==================  ===========================  ==============================================
    spindle speed n     1 .. 100,000 rpm             HSC spindles reach 60,000-100,000 rpm
    feed rate V_f       0.01 .. 2000 mm/s            0.6 mm/min .. 120 m/min (SI: 1e-5 .. 2 m/s)
    depth of cut a_p    0.001 .. 100 mm              (SI: 1e-6 .. 0.1 m)
    tool diameter d     0.1 .. 200 mm                micro end mills .. large face mills
    teeth z             1 .. 100                     a whole number
    width of cut a_e    0.001 mm .. d                a_e <= d; a_e = d is a full slot
    feed per tooth f_z  0.00001 .. 10 mm             f_z = V_f / (n z); keeps the chip model finite
    ==================  ===========================  ==============================================
    """

    spindle_speed_rpm: float
    feed_rate_m_s: float
    depth_of_cut_m: float
    teeth: int
    tool_diameter_m: float
    width_of_cut_m: float | None = None
    milling_mode: str = "down"
    spindle_direction: str = "cw"

    def __post_init__(self):
        f = "process.cutting"
        lo, hi = SPINDLE_SPEED_RPM
        n = in_range(f"{f}.spindle_speed_rpm", self.spindle_speed_rpm, lo, hi, "spindle speed", unit="rpm")
        lo, hi = FEED_RATE_MM_S
        vf = in_range(f"{f}.feed_rate_m_s", self.feed_rate_m_s, lo, hi, "feed rate", unit="mm/s", scale=1e3)
        lo, hi = DEPTH_OF_CUT_MM
        in_range(f"{f}.depth_of_cut_m", self.depth_of_cut_m, lo, hi, "depth of cut a_p", unit="mm", scale=1e3)
        lo, hi = TOOL_DIAMETER_MM
        d = in_range(f"{f}.tool_diameter_m", self.tool_diameter_m, lo, hi, "tool diameter", unit="mm", scale=1e3)
        if (isinstance(self.teeth, bool) or not isinstance(self.teeth, (int, float, np.integer, np.floating))
                or not np.isfinite(self.teeth) or not float(self.teeth).is_integer() or self.teeth < 1):
            raise InputError(f"{f}.teeth", plain(self.teeth), "must be a whole number >= 1")
        lo, hi = TEETH
        in_range(f"{f}.teeth", plain(self.teeth), lo, hi, "number of teeth")
        object.__setattr__(self, "teeth", int(self.teeth))
        if self.width_of_cut_m is None:
            object.__setattr__(self, "width_of_cut_m", d)
        else:
            ae = in_range(f"{f}.width_of_cut_m", self.width_of_cut_m, WIDTH_OF_CUT_MIN_MM, TOOL_DIAMETER_MM[1],
                          "width of cut a_e", unit="mm", scale=1e3)
            if ae > d * (1 + 1e-12):
                raise InputError(f"{f}.width_of_cut_m", plain(self.width_of_cut_m),
                                 f"a_e = {fmt_number(ae * 1e3)} mm is wider than the tool diameter d = "
                                 f"{fmt_number(d * 1e3)} mm (a_e <= d; a_e = d is a full slot)")
        fz_mm = vf / (n / 60.0 * int(self.teeth)) * 1e3
        lo, hi = FEED_PER_TOOTH_MM
        if not lo <= fz_mm <= hi:
            raise RangeError(f"{f}.feed_rate_m_s", plain(self.feed_rate_m_s), "feed per tooth f_z = V_f / (n z)",
                             f"{fmt_number(lo)}..{fmt_number(hi)} mm",
                             hint="check the feed rate, spindle speed and number of teeth together",
                             context=f"gives f_z = {fmt_number(fz_mm)} mm per tooth at {fmt_number(vf * 1e3)} mm/s, "
                                     f"{fmt_number(n)} rpm and {int(self.teeth)} teeth")
        mode = _MODE_ALIASES.get(self.milling_mode.strip().lower()) if isinstance(self.milling_mode, str) else None
        if mode is None:
            raise InputError(f"{f}.milling_mode", self.milling_mode,
                             "must be 'up' or 'down' (or 'conventional'/'climb')")
        object.__setattr__(self, "milling_mode", mode)
        spin = (_SPINDLE_ALIASES.get(self.spindle_direction.strip().lower())
                if isinstance(self.spindle_direction, str) else None)
        if spin is None:
            raise InputError(f"{f}.spindle_direction", self.spindle_direction, "must be 'cw' (M03) or 'ccw' (M04)")
        object.__setattr__(self, "spindle_direction", spin)


def feed_per_tooth_m(p: CuttingParameters) -> float:
    """f_z = V_f / (n z) in m per tooth."""
    return p.feed_rate_m_s / (p.spindle_speed_rpm / 60.0 * p.teeth)


def cutting_speed_m_s(p: CuttingParameters) -> float:
    """V_c = pi d n in m/s."""
    return np.pi * p.tool_diameter_m * p.spindle_speed_rpm / 60.0


def width_of_cut_m(p: CuttingParameters) -> float:
    """a_e (m): the given width, or the tool diameter (a full slot) where none is given."""
    return p.tool_diameter_m if p.width_of_cut_m is None else float(p.width_of_cut_m)


def entry_angle_rad(p: CuttingParameters) -> float:
    """Engagement angle dphi from cos(dphi) = 1 - 2 a_e / d (rad)."""
    return float(np.arccos(np.clip(1.0 - 2.0 * width_of_cut_m(p) / p.tool_diameter_m, -1.0, 1.0)))


def mean_chip_thickness_m(p: CuttingParameters) -> float:
    """h_m = (360 deg / (pi dphi_deg)) (a_e / d) f_z in m."""
    dphi_deg = np.degrees(entry_angle_rad(p))
    return 360.0 / (np.pi * dphi_deg) * (width_of_cut_m(p) / p.tool_diameter_m) * feed_per_tooth_m(p)


def specific_cutting_force_n_m2(m: Material, h_m_m: float) -> float:
    """K_c = k_c1.1 (h_m / 1 mm)^(-m_c), returned in N/m^2."""
    h_mm = finite_scalar("h_m", h_m_m, positive=True) * 1e3
    return m.kc1_1_n_mm2 * 1e6 * h_mm ** (-m.mc)


def mean_teeth_engaged(p: CuttingParameters) -> float:
    """Mean number of teeth in the cut, z dphi / (2 pi)."""
    return p.teeth * entry_angle_rad(p) / (2 * np.pi)


def process_force_n(p: CuttingParameters, m: Material, teeth_engaged: str = "paper") -> float:
    """Magnitude of the seed's process force F = a_p h_m K_c (N).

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


def _cw_interval_rad(p: CuttingParameters) -> tuple[float, float]:
    """Engaged angles [a, b] (a <= b) of an M03 spindle with the same milling mode."""
    dphi = entry_angle_rad(p)
    if p.milling_mode == "up":
        return -np.pi / 2, -np.pi / 2 + dphi
    return np.pi / 2 - dphi, np.pi / 2


def engagement_angles_rad(p: CuttingParameters) -> tuple[float, float]:
    """(theta_start, theta_exit): where a tooth enters and leaves the cut (rad, product frame).

    theta is measured from +x (feed) about +z (tool axis towards the tip). The tooth passes from
    theta_start to theta_exit in its direction of rotation, so theta_start < theta_exit for ``"cw"``
    and theta_start > theta_exit for ``"ccw"`` (the mirror image in y). A full slot gives
    (-pi/2, pi/2) for cw.
    """
    a, b = _cw_interval_rad(p)
    if p.spindle_direction == "cw":
        return float(a), float(b)
    return float(-a), float(-b)


def mean_cutting_force_n(p: CuttingParameters, m: Material) -> np.ndarray:
    """Mean cutting force on the tool over one revolution, in the product frame (3,) in N.

    Linear mechanistic model without edge terms, K_t = K_c(h_m), K_r = radial_ratio K_t,
    K_a = axial_ratio K_t; closed form in the module docstring.
    """
    h_m = mean_chip_thickness_m(p)
    k_t = specific_cutting_force_n_m2(m, h_m)
    k_r = m.radial_ratio * k_t
    k_a = m.axial_ratio * k_t
    a, b = _cw_interval_rad(p)
    c = p.teeth * p.depth_of_cut_m * feed_per_tooth_m(p) / (2 * np.pi)
    s = (np.sin(b) ** 2 - np.sin(a) ** 2) / 2            # int cos sin
    cc = (b - a) / 2 + (np.sin(2 * b) - np.sin(2 * a)) / 4  # int cos^2
    f = np.array([c * (k_t * s - k_r * cc), -c * (k_t * cc + k_r * s), c * k_a * (np.sin(b) - np.sin(a))])
    if p.spindle_direction == "ccw":
        f[1] = -f[1]  # M04 is the mirror image in y of M03
    return f
