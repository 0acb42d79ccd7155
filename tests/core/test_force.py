"""Section 4.2.1: process force for the paper's experiment, against a hand calculation; the mechanistic
mean force vector against hand-evaluated closed forms and a brute-force integration over a revolution."""
from __future__ import annotations

import math

import numpy as np
import pytest

from stiffmill.core.errors import InputError
from stiffmill.core.force import (MATERIALS, CuttingParameters, Material, cutting_speed_m_s,
                                  engagement_angles_rad, entry_angle_rad, feed_per_tooth_m, material,
                                  mean_chip_thickness_m, mean_cutting_force_n, mean_teeth_engaged,
                                  process_force_n, specific_cutting_force_n_m2)

# Section 6.2: 8 mm, 4 teeth, 1000 rev/min, 0.005 m/s feed, 1 mm deep, full slot in ST-37
PAPER = CuttingParameters(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4,
                          tool_diameter_m=0.008)


def test_paper_experiment_by_hand():
    # by hand, in mm: f_z = 300 mm/min / (1000 * 4) = 0.075 mm; full slot: cos dphi = 1 - 2 = -1 -> 180 deg
    fz = 300.0 / (1000 * 4)
    hm = 360.0 / (math.pi * 180.0) * 1.0 * fz  # = 2 fz / pi = 0.04775 mm
    kc = 1780.0 / hm ** 0.17  # N/mm^2
    force = 1.0 * hm * kc  # a_p = 1 mm
    assert feed_per_tooth_m(PAPER) == pytest.approx(0.075e-3, rel=1e-12)
    assert math.degrees(entry_angle_rad(PAPER)) == pytest.approx(180.0)
    assert mean_chip_thickness_m(PAPER) == pytest.approx(0.0477465e-3, rel=1e-6)
    assert specific_cutting_force_n_m2(material("ST-37"), mean_chip_thickness_m(PAPER)) / 1e6 == pytest.approx(kc, rel=1e-12)
    assert kc == pytest.approx(2985, abs=1)
    assert process_force_n(PAPER, material("ST-37")) == pytest.approx(force, rel=1e-12)
    assert force == pytest.approx(142.5, abs=0.1)
    # two teeth in a full slot on average
    assert mean_teeth_engaged(PAPER) == pytest.approx(2.0)
    assert process_force_n(PAPER, material("S235JR"), "mean") == pytest.approx(2 * force, rel=1e-12)
    assert cutting_speed_m_s(PAPER) * 60 == pytest.approx(math.pi * 0.008 * 1000, rel=1e-12)  # 25.1 m/min


def test_partial_engagement_by_hand():
    p = CuttingParameters(1000, 0.005, 0.001, 4, 0.008, width_of_cut_m=0.002)
    # a_e / d = 1/4: cos dphi = 0.5 -> dphi = 60 deg; h_m = 360 / (pi 60) * 0.25 * 0.075 mm = 0.0358 mm
    assert math.degrees(entry_angle_rad(p)) == pytest.approx(60.0)
    assert mean_chip_thickness_m(p) * 1e3 == pytest.approx(6 / math.pi * 0.25 * 0.075, rel=1e-12)


def test_materials_and_aliases():
    assert material("st37").name == material("S235JR").name == material("1.0038").name == "S235JR"
    al = material("EN AW-6082")
    assert al.kc1_1_n_mm2 < material("S235JR").kc1_1_n_mm2
    with pytest.raises(InputError, match="unknown material"):
        material("unobtainium")
    s235 = material("S235JR")
    assert (s235.kc1_1_n_mm2, s235.mc, s235.axial_ratio) == (1780.0, 0.17, 0.0)  # the seed's value stays
    for alias, name in [("1.4301", "X5CrNi18-10"), ("3.7165", "Ti-6Al-4V"), ("EN-GJL-250", "EN-GJL-250"),
                        ("5.1301", "EN-GJL-250"), ("GG-25", "EN-GJL-250"), ("GGG-40", "EN-GJS-400-15"),
                        ("ck45", "C45E"), ("1.7225", "42CrMo4"), ("AW-7075", "EN AW-7075"),
                        ("2.0401", "CuZn39Pb3"), ("x20cr13", "X20Cr13")]:
        assert material(alias).name == name, alias
    assert len(MATERIALS) >= 12
    for m in MATERIALS.values():
        assert m.source and 0 < m.radial_ratio < 1 and 0 <= m.mc < 1 and m.kc1_1_n_mm2 > 0


# ---- mechanistic mean force ----------------------------------------------------------------------

def _cut(ae=None, mode="down", spindle="cw"):
    return CuttingParameters(1000, 0.005, 0.001, 4, 0.008, width_of_cut_m=ae, milling_mode=mode,
                             spindle_direction=spindle)


def test_full_slot_vector_by_hand():
    # in mm and N: f_z = 0.075 mm, full slot -> h_m = 2 f_z / pi = 0.0477465 mm,
    # K_t = 1780 / 0.0477465^0.17 = 2985.38 N/mm^2, K_r = 0.35 K_t (S235JR's radial ratio)
    m = material("S235JR")
    assert m.radial_ratio == 0.35
    fz, ap, z = 0.075, 1.0, 4
    hm = 2 * fz / math.pi
    kt = 1780.0 * hm ** -0.17
    assert kt == pytest.approx(2985.38, abs=0.01)
    # full slot: F_x = -z a_p f_z K_r / 4, F_y = -z a_p f_z K_t / 4, F_z = 0 (axial ratio 0)
    fy = -z * ap * fz * kt / 4
    fx = -z * ap * fz * 0.35 * kt / 4
    f = mean_cutting_force_n(PAPER, m)
    assert f.shape == (3,)
    np.testing.assert_allclose(f, [fx, fy, 0.0], rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(f, [-78.366, -223.904, 0.0], atol=1e-3)
    assert engagement_angles_rad(PAPER) == pytest.approx((-math.pi / 2, math.pi / 2))
    # the milling mode does not matter for a full slot
    np.testing.assert_allclose(mean_cutting_force_n(_cut(mode="up"), m), f, rtol=1e-12, atol=1e-9)
    # mean tangential force (mean torque / radius) = z a_p f_z K_t / pi = the seed's force x 2 teeth = 285 N
    assert z * ap * fz * kt / math.pi == pytest.approx(process_force_n(PAPER, m, "mean"), rel=1e-12)
    assert z * ap * fz * kt / math.pi == pytest.approx(285.08, abs=0.01)


def _brute_force(p, kt, kr, ka, n=36000):
    """Mean force on the tool from instantaneous per-tooth forces over a finely sampled revolution.

    Engagement from geometry only: a tooth cuts where its point on the circle lies ahead of the axis
    (uncut material, x > 0) and inside the material strip of width a_e. The strip is on the side where
    the edge moves along the feed for up milling (against it for down milling). The cases' entry and
    exit angles (multiples of 30 deg) fall between the 0.01 deg midpoint samples, hence the tight match.
    """
    r, z, ae = p.tool_diameter_m / 2, p.teeth, p.width_of_cut_m
    fz = p.feed_rate_m_s / (p.spindle_speed_rpm / 60 * z)
    omega = np.array([0.0, 0.0, 1.0 if p.spindle_direction == "cw" else -1.0])
    v_at = {side: np.cross(omega, [0.0, side * r, 0.0]) for side in (-1, 1)}  # edge velocity at y = +-r
    along_feed = [side for side in (-1, 1) if v_at[side][0] > 0][0]
    side = along_feed if p.milling_mode == "up" else -along_feed
    phi = (np.arange(n) + 0.5) * 2 * np.pi / n
    theta = (phi[:, None] + 2 * np.pi * np.arange(z)[None, :] / z).ravel()
    rad = np.stack([np.cos(theta), np.sin(theta), np.zeros_like(theta)], axis=-1)
    tan = np.cross(omega, rad)
    y = r * rad[:, 1]
    in_strip = (y <= -r + ae + 1e-15) if side < 0 else (y >= r - ae - 1e-15)
    cut = (rad[:, 0] > 0) & in_strip
    h = np.where(cut, fz * rad[:, 0], 0.0)
    f = p.depth_of_cut_m * h[:, None] * (-kt * tan - kr * rad + ka * np.array([0.0, 0.0, 1.0]))
    mean_tangential = np.sum(p.depth_of_cut_m * h * kt) / n
    return f.sum(axis=0) / n, mean_tangential


# hand-evaluated closed forms: c = z a_p f_z / (2 pi); S = int cos sin, C = int cos^2 over the engagement
#   a_e = d/2 (dphi = 90 deg): up [-90, 0] deg: S = -1/2, C = pi/4;   down [0, 90] deg: S = +1/2, C = pi/4
#   a_e = d/4 (dphi = 60 deg): up [-90, -30] deg: S = -3/8, C = pi/6 - sqrt(3)/8;   down [30, 90]: S = +3/8
#   sin b - sin a (axial): 1 for a_e = d/2, 1/2 for a_e = d/4
CASES = [
    (0.004, "up", -0.5, math.pi / 4, 1.0, math.pi / 2),
    (0.004, "down", 0.5, math.pi / 4, 1.0, math.pi / 2),
    (0.002, "up", -3 / 8, math.pi / 6 - math.sqrt(3) / 8, 0.5, math.pi / 3),
    (0.002, "down", 3 / 8, math.pi / 6 - math.sqrt(3) / 8, 0.5, math.pi / 3),
]


@pytest.mark.parametrize("ae, mode, s, c2, c1, dphi", CASES)
def test_partial_engagement_closed_form_and_brute_force(ae, mode, s, c2, c1, dphi):
    m = Material("test steel", 1780.0, 0.17, 0.35, "test", axial_ratio=0.3)
    p = _cut(ae, mode)
    fz_mm = 0.075
    hm_mm = 2 * (ae * 1e3) * fz_mm / (dphi * 8.0)  # 2 a_e f_z / (dphi d)
    kt = 1780e6 * hm_mm ** -0.17  # N/m^2
    kr, ka = 0.35 * kt, 0.3 * kt
    c = 4 * 1e-3 * 0.075e-3 / (2 * math.pi)
    hand = np.array([c * (kt * s - kr * c2), -c * (kt * c2 + kr * s), c * ka * c1])
    got = mean_cutting_force_n(p, m)
    np.testing.assert_allclose(got, hand, rtol=1e-12)
    brute, tangential = _brute_force(p, kt, kr, ka)
    np.testing.assert_allclose(got, brute, rtol=1e-6, atol=1e-6 * np.linalg.norm(hand))
    # mean tangential force = the seed's one-tooth force x mean teeth engaged
    assert tangential == pytest.approx(process_force_n(p, m, "mean"), rel=1e-6)
    # the exit (up) or entry (down) angle lies on the strip's inner edge: y = -+(r - a_e)
    start, exit_ = engagement_angles_rad(p)
    inner = exit_ if mode == "up" else start
    assert 0.004 * abs(math.sin(inner)) == pytest.approx(0.004 - ae, abs=1e-15)


def test_up_and_down_differ_as_expected():
    m = material("S235JR")
    up, down = mean_cutting_force_n(_cut(0.004, "up"), m), mean_cutting_force_n(_cut(0.004, "down"), m)
    # cw, half immersion: up milling pushes the tool back against the feed harder than down milling does
    # (F_x = c(-K_t/2 - K_r pi/4) vs c(K_t/2 - K_r pi/4)); down milling has the larger |F_y|
    assert up[0] < 0 < down[0]
    assert abs(down[1]) > abs(up[1])
    assert engagement_angles_rad(_cut(0.004, "up")) == pytest.approx((-math.pi / 2, 0.0))
    assert engagement_angles_rad(_cut(0.004, "down")) == pytest.approx((0.0, math.pi / 2))


@pytest.mark.parametrize("ae", [None, 0.004, 0.002])
@pytest.mark.parametrize("mode", ["up", "down"])
def test_ccw_spindle_is_the_mirror_image_in_y(ae, mode):
    m = Material("test", 1780.0, 0.17, 0.35, "test", axial_ratio=0.2)
    cw, ccw = _cut(ae, mode, "cw"), _cut(ae, mode, "ccw")
    mirror = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(mean_cutting_force_n(ccw, m), mirror @ mean_cutting_force_n(cw, m), rtol=1e-12)
    a, b = engagement_angles_rad(cw)
    assert engagement_angles_rad(ccw) == pytest.approx((-a, -b))
    # mirroring swaps the sides of up and down milling: ccw-up cuts the angles cw-down cuts
    other = _cut(ae, "down" if mode == "up" else "up", "cw")
    assert sorted(engagement_angles_rad(ccw)) == pytest.approx(sorted(engagement_angles_rad(other)))
    # and the brute force (geometry only) agrees for ccw too
    h = mean_chip_thickness_m(ccw)
    kt = specific_cutting_force_n_m2(m, h)
    brute, _ = _brute_force(ccw, kt, 0.35 * kt, 0.2 * kt)
    np.testing.assert_allclose(mean_cutting_force_n(ccw, m), brute, rtol=1e-6,
                               atol=1e-6 * np.linalg.norm(brute))


def test_mode_and_spindle_aliases():
    p = CuttingParameters(1000, 0.005, 0.001, 4, 0.008, 0.002, "Climb", "M04")
    assert (p.milling_mode, p.spindle_direction) == ("down", "ccw")
    q = CuttingParameters(1000, 0.005, 0.001, 4, 0.008, 0.002, "conventional", "m03")
    assert (q.milling_mode, q.spindle_direction) == ("up", "cw")
    assert (PAPER.milling_mode, PAPER.spindle_direction) == ("down", "cw")  # defaults


@pytest.mark.parametrize("field, kwargs, value", [
    ("kc1_1_n_mm2", dict(kc1_1_n_mm2=0.0), 0.0),
    ("kc1_1_n_mm2", dict(kc1_1_n_mm2=-1780.0), -1780.0),
    ("kc1_1_n_mm2", dict(kc1_1_n_mm2=None), None),
    ("kc1_1_n_mm2", dict(kc1_1_n_mm2=float("nan")), "nan"),
    ("mc", dict(mc=1.0), 1.0),
    ("mc", dict(mc=-0.1), -0.1),
    ("radial_ratio", dict(radial_ratio=0.0), 0.0),
    ("radial_ratio", dict(radial_ratio=-0.3), -0.3),
    ("radial_ratio", dict(radial_ratio=float("inf")), "inf"),
    ("axial_ratio", dict(axial_ratio=-0.1), -0.1),
    ("name", dict(name=""), ""),
])
def test_bad_material(field, kwargs, value):
    args = dict(name="X", kc1_1_n_mm2=1780.0, mc=0.17, radial_ratio=0.35, source="test")
    args.update(kwargs)
    with pytest.raises(InputError) as exc:
        Material(**args)
    assert exc.value.field == f"process.material.{field}"
    if isinstance(value, str) and value in ("nan", "inf"):
        assert str(exc.value).startswith(f"process.material.{field} = {value}")
    else:
        assert exc.value.value == value and f"process.material.{field} = {value!r}" in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_material_positional_order():
    m = Material("X", 1500.0, 0.2, 0.3, "src")
    assert (m.kc1_1_n_mm2, m.mc, m.radial_ratio, m.source, m.axial_ratio) == (1500.0, 0.2, 0.3, "src", 0.0)


@pytest.mark.parametrize("field, kwargs", [
    ("spindle_speed_rpm", dict(spindle_speed_rpm=-1000)),
    ("feed_rate_m_s", dict(feed_rate_m_s=0.0)),
    ("depth_of_cut_m", dict(depth_of_cut_m=float("nan"))),
    ("tool_diameter_m", dict(tool_diameter_m=float("inf"))),
    ("teeth", dict(teeth=2.5)),
    ("teeth", dict(teeth=0)),
    ("width_of_cut_m", dict(width_of_cut_m=0.009)),
    ("milling_mode", dict(milling_mode="sideways")),
    ("milling_mode", dict(milling_mode=None)),
    ("spindle_direction", dict(spindle_direction="M05")),
    ("spindle_direction", dict(spindle_direction=1)),
])
def test_bad_cutting_parameters(field, kwargs):
    args = dict(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4, tool_diameter_m=0.008)
    args.update(kwargs)
    with pytest.raises(InputError, match=field) as exc:
        CuttingParameters(**args)
    assert isinstance(exc.value, ValueError)
    assert exc.value.field == f"process.cutting.{field}"
    assert repr(next(iter(kwargs.values()))) in str(exc.value)


# ---- plausible ranges ------------------------------------------------------------------------------

_OK = dict(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4, tool_diameter_m=0.008)


@pytest.mark.parametrize("field, value, shown, limits", [
    ("spindle_speed_rpm", 1e300, None, "1..100,000 rpm"),
    ("spindle_speed_rpm", 0.5, None, "1..100,000 rpm"),
    ("spindle_speed_rpm", -1000, None, "1..100,000 rpm"),
    ("feed_rate_m_s", 3.0, "3000 mm/s", "0.01..2000 mm/s"),
    ("feed_rate_m_s", 1e-6, "0.001 mm/s", "0.01..2000 mm/s"),
    ("depth_of_cut_m", 2.0, "2000 mm", "0.001..100 mm"),
    ("depth_of_cut_m", 1e300, "1e+303 mm", "0.001..100 mm"),
    ("depth_of_cut_m", 1e-7, "0.0001 mm", "0.001..100 mm"),
    ("tool_diameter_m", 1e297, "1e+300 mm", "0.1..200 mm"),
    ("tool_diameter_m", 0.5, "500 mm", "0.1..200 mm"),
    ("teeth", 1e12, None, "1..100"),
    ("teeth", 101, None, "1..100"),
])
def test_absurd_cutting_parameters_name_field_value_and_range(field, value, shown, limits):
    from stiffmill.core.errors import RangeError

    with pytest.raises(RangeError) as exc:
        CuttingParameters(**{**_OK, field: value})
    e = exc.value
    assert isinstance(e, InputError) and e.field == f"process.cutting.{field}" and e.value == value
    assert str(e).startswith(f"process.cutting.{field} = {value!r}: ")
    assert f"outside the plausible range {limits}" in str(e) and e.limits == limits
    if shown:
        assert f"is {shown}, " in str(e)
    assert e.detail.startswith("outside the plausible range") and repr(value) not in e.detail


def test_the_ranges_hold_their_ends():
    for kw in (dict(spindle_speed_rpm=100_000, feed_rate_m_s=2.0, teeth=100), dict(spindle_speed_rpm=1, feed_rate_m_s=1e-5,
                                                                                   teeth=1),
               dict(depth_of_cut_m=0.1, tool_diameter_m=0.2), dict(depth_of_cut_m=1e-6, tool_diameter_m=1e-4),
               dict(width_of_cut_m=1e-6)):
        CuttingParameters(**{**_OK, **kw})


def test_an_absurd_feed_per_tooth_is_refused():
    from stiffmill.core.errors import RangeError

    with pytest.raises(RangeError, match=r"gives f_z = 30,000 mm per tooth at 2000 mm/s, 1 rpm and 4 teeth, outside "
                                         r"the plausible range 0.00001..10 mm of the feed per tooth") as exc:
        CuttingParameters(**{**_OK, "feed_rate_m_s": 2.0, "spindle_speed_rpm": 1})
    assert exc.value.field == "process.cutting.feed_rate_m_s"
    with pytest.raises(RangeError, match="feed per tooth"):
        CuttingParameters(**{**_OK, "feed_rate_m_s": 1e-5, "spindle_speed_rpm": 100_000, "teeth": 100})


def test_width_of_cut_beyond_the_diameter_is_said_in_mm():
    with pytest.raises(InputError, match=r"a_e = 9 mm is wider than the tool diameter d = 8 mm \(a_e <= d") as exc:
        CuttingParameters(**{**_OK, "width_of_cut_m": 0.009})
    assert "array(" not in str(exc.value)


def test_material_with_completes_given_coefficients_from_the_table():
    from stiffmill.core.force import material_with

    m = material_with("ST-37", {"radial_ratio": 0.5}, "t.json")
    assert (m.name, m.kc1_1_n_mm2, m.mc, m.radial_ratio, m.axial_ratio) == ("ST-37", 1780.0, 0.17, 0.5, 0.0)
    assert "Tabellenbuch" in m.source and "radial_ratio given in t.json" in m.source
    own = material_with("mine", {"kc1_1_n_mm2": 2000.0, "mc": 0.25, "radial_ratio": 0.3}, "t.json", "lab test")
    assert (own.kc1_1_n_mm2, own.mc, own.radial_ratio, own.source) == (2000.0, 0.25, 0.3, "lab test")
    with pytest.raises(InputError, match=r"process.material.kc1_1_n_mm2 = None: is missing .*'mine' is not in"):
        material_with("mine", {"mc": 0.2}, "t.json")
    with pytest.raises(InputError, match="unknown material"):
        material_with("mine", {}, "t.json")
