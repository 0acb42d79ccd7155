"""The toolpath readers (APT CL, G-code, CSV): hand-written snippets with numbers worked out by hand.

Arcs are checked against the circle they should follow: every point on it, the chord error (the
largest distance of the true arc from the polyline) within the tolerance, the direction of travel by the
midpoint of a quarter arc, and the end point exact. The real NX file in /work/shared is read last.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pytest

from stiffmill.adapters.toolpaths import TOOLPATH_MIME, TOOLPATH_SUFFIXES, read_toolpath
from stiffmill.adapters.toolpaths import apt as apt_module
from stiffmill.adapters.toolpaths.arcs import arc_frame, centre_from_radius, interpolate_arc, max_step_angle
from stiffmill.core.errors import InputError

MM = 1e-3
INCH = 0.0254
TOL_MM = 0.01
S2 = math.sqrt(0.5)  # cos 45 deg
SHARED = Path(__file__).resolve().parents[3] / "shared"
REAL_CL = SHARED / "toolpaths" / "apt_project2_inch.cl"


def apt(text: str, **kw):
    return read_toolpath(text=text, kind="apt", source="t.cl", **kw)


def gcode(text: str, **kw):
    return read_toolpath(text=text, kind="gcode", source="t.nc", **kw)


def pcsv(text: str, **kw):
    return read_toolpath(text=text, kind="csv", source="p.csv", **kw)


def cl(*records: str) -> str:
    return "\n".join(records) + "\n"


def mm(a) -> np.ndarray:
    return np.asarray(a) / MM


def dist_to_polyline(q: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """(m,) distances of the points q (m, 3) from the polyline pts (n, 3)."""
    a, b = pts[:-1], pts[1:]
    ab = b - a
    t = np.einsum("mnk,nk->mn", q[:, None, :] - a[None], ab) / np.einsum("nk,nk->n", ab, ab)
    t = np.clip(t, 0, 1)
    foot = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(q[:, None, :] - foot, axis=2).min(axis=1)


def check_arc(pts_m, centre_mm, axis, r_mm, start_mm, mid_mm, end_mm, tol_mm=TOL_MM):
    """The polyline (start point first) of a planar arc: on the circle, chord error, direction, end."""
    pts = mm(pts_m)
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    rel = pts - centre_mm
    radial = rel - np.outer(rel @ a, a)
    assert np.abs(np.linalg.norm(radial, axis=1) - r_mm).max() <= tol_mm  # every point on the circle
    np.testing.assert_allclose(pts[0], start_mm, atol=1e-9)
    np.testing.assert_allclose(pts[-1], end_mm, atol=1e-9)  # the end point exactly
    # the true arc, sampled finely between consecutive points, stays within tol of the chords
    ang = np.unwrap(np.arctan2(radial @ np.cross(a, radial[0] / r_mm), radial @ (radial[0] / r_mm)))
    fine = np.linspace(ang[0], ang[-1], 4001)
    u = radial[0] / np.linalg.norm(radial[0])
    v = np.cross(a, u)
    true = centre_mm + r_mm * (np.cos(fine)[:, None] * u + np.sin(fine)[:, None] * v)
    assert dist_to_polyline(true, pts).max() <= tol_mm * (1 + 1e-9)
    # direction of travel: the quarter arc passes through the expected midpoint (the other way round is far)
    assert dist_to_polyline(np.atleast_2d(mid_mm), pts)[0] <= tol_mm


# ---- arcs module --------------------------------------------------------------------------------------
def test_step_angle_from_the_sagitta():
    # r = 10 mm, tol = 0.01 mm: 1 - cos(d/2) = 0.001 -> d = 2 acos(0.999) ~ 2 sqrt(0.002) (1 + 0.001/12) = 0.0894502
    assert max_step_angle(10.0, 0.01) == pytest.approx(0.0894502, abs=1e-7)
    assert max_step_angle(0.005, 0.01) == pytest.approx(math.pi / 2)  # tolerance beyond the radius: capped
    # a quarter turn at r = 10: ceil(1.570796 / 0.089450) = ceil(17.56) = 18 chords
    f = arc_frame([10, 0, 0], [0, 10, 0], [0, 0, 0], [0, 0, 1])
    t, pts = interpolate_arc(f, [0, 10, 0], math.pi / 2, 0.01)
    assert len(pts) == 18 and t[-1] == 1.0
    np.testing.assert_allclose(pts[8], [10 * S2, 10 * S2, 0], atol=1e-12)  # t = 9/18: the midpoint


def test_centre_from_radius_short_and_long():
    # chord (0,0)-(10,0), |R| = 10: centre at (5, -+8.660); clockwise = right-handed about -z
    c_short = centre_from_radius([0, 0, 0], [10, 0, 0], [0, 0, -1], 10.0, 1e-6)
    c_long = centre_from_radius([0, 0, 0], [10, 0, 0], [0, 0, -1], -10.0, 1e-6)
    np.testing.assert_allclose(c_short, [5, -math.sqrt(75), 0], atol=1e-12)
    np.testing.assert_allclose(c_long, [5, math.sqrt(75), 0], atol=1e-12)


# ---- APT: units, feeds, records -------------------------------------------------------------------------
def test_apt_mm_points_feed_lines_and_units_note():
    tp = apt(cl("UNITS/MM", "FEDRAT/MMPM,600", "GOTO/0,0,0", "GOTO/10,0,0", "GOTO/10,20,0"))
    (s,) = tp.segments
    np.testing.assert_allclose(s.points_m, [[0, 0, 0], [0.010, 0, 0], [0.010, 0.020, 0]])
    np.testing.assert_allclose(s.feed_m_s, [0.01] * 3)  # 600 mm/min = 0.01 m/s
    assert s.lines.tolist() == [3, 4, 5]
    np.testing.assert_allclose(s.tool_dirs, [[0, 0, -1]] * 3)  # default APT vector (0,0,1), negated
    assert tp.length_unit == "mm" and tp.warnings == ("units: mm (from UNITS/MM at t.cl:1)",)


def test_apt_inch_from_fedrat_ipm():
    tp = apt(cl("FEDRAT/IPM,10", "GOTO/1,2,3", "GOTO/2,2,3"))
    (s,) = tp.segments
    np.testing.assert_allclose(s.points_m, [[0.0254, 0.0508, 0.0762], [0.0508, 0.0508, 0.0762]])
    np.testing.assert_allclose(s.feed_m_s, 10 * 0.0254 / 60)  # 4.2333 mm/s
    assert tp.length_unit == "inch"
    assert [w for w in tp.warnings if w.startswith("units:")] == ["units: inch (from FEDRAT/IPM at t.cl:1)"]


@pytest.mark.parametrize("record, feed", [("FEDRAT/600", 0.01), ("FEDRAT/600,MMPM", 0.01), ("FEDRAT/MMPM,600", 0.01),
                                          ("FEDRAT/IPM,10", 10 * 0.0254 / 60), ("FEDRAT/10,IPM", 10 * 0.0254 / 60)])
def test_apt_fedrat_forms(record, feed):
    tp = apt(cl("UNITS/MM", record, "GOTO/0,0,0", "GOTO/10,0,0"))
    assert tp.segments[0].feed_m_s[1] == pytest.approx(feed)
    assert tp.length_unit == "mm"  # UNITS decides the lengths; an IPM feed is converted as stated
    assert any("FEDRAT in inch" in w for w in tp.warnings) == ("IPM" in record)


def test_apt_units_errors():
    with pytest.raises(InputError, match=r"t\.cl.*no length unit.*or with the units argument \(mm or inch\)"):
        apt(cl("FEDRAT/600", "GOTO/0,0,0", "GOTO/1,0,0"))
    tp = apt(cl("FEDRAT/600", "GOTO/0,0,0", "GOTO/1,0,0"), units="inch")
    assert tp.length_unit == "inch" and tp.segments[0].length_m == pytest.approx(0.0254)
    assert tp.warnings[0].startswith("units: inch (from the units argument")
    with pytest.raises(InputError, match=r"t\.cl:1.*in inch, but the units argument gives 'mm'"):
        apt(cl("FEDRAT/IPM,10", "GOTO/0,0,0", "GOTO/1,0,0"), units="mm")
    with pytest.raises(InputError, match=r"t\.cl:2.*contradicts UNITS"):
        apt(cl("UNITS/MM", "UNITS/INCHES", "FEDRAT/1", "GOTO/0,0,0", "GOTO/1,0,0"))
    with pytest.raises(InputError, match=r"t\.cl:2.*FEDRAT/MMPM contradicts"):
        apt(cl("FEDRAT/IPM,1", "FEDRAT/MMPM,1", "GOTO/0,0,0", "GOTO/1,0,0"))


def test_apt_tool_vector_is_negated_and_persists():
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/0,0,0,0,0.6,0.8", "GOTO/10,0,0", "GOTO/20,0,0,0,0,2"))
    (s,) = tp.segments
    # i,j,k = (0, 0.6, 0.8) points from the tip to the spindle: the tool points along (0, -0.6, -0.8)
    np.testing.assert_allclose(s.tool_dirs, [[0, -0.6, -0.8], [0, -0.6, -0.8], [0, 0, -1]])


def test_apt_malformed_records_name_file_line_and_text():
    cases = [("GOTO/1,2", "t.cl:3", "GOTO/1,2", "3 or 6 numbers"), ("GOTO/1,a,3", "t.cl:3", "GOTO/1,a,3", "'a' is not a number; GOTO needs 3 or 6"),
             ("GOTO/1,3O.0,3", "t.cl:3", "GOTO/1,3O.0,3", "'3O.0' is not a number"),
             ("FEDRAT/6OO", "t.cl:3", "FEDRAT/6OO", "'6OO' is neither a number nor a unit word"),
             ("GOTO/1,2,3,4", "t.cl:3", "GOTO/1,2,3,4", "3 or 6"), ("FEDRAT/IPM", "t.cl:3", "FEDRAT/IPM", "one number"),
             ("CIRCLE/0,0,0,0,0,1", "t.cl:3", "CIRCLE/0,0,0,0,0,1", "7 numbers"),
             ("MSYS/0,0,0,1,0,0", "t.cl:3", "MSYS/0,0,0,1,0,0", "9 numbers"),
             ("GOTO 1,2,3", "t.cl:3", "GOTO 1,2,3", "malformed GOTO")]
    for record, field, shown, problem in cases:
        with pytest.raises(InputError) as e:
            apt(cl("UNITS/MM", "FEDRAT/600", record, "GOTO/0,0,0", "GOTO/1,0,0"))
        assert e.value.field == field and repr(e.value.value) == shown, record
        assert problem in str(e.value) and f"{field} = {shown}:" in str(e.value)


def test_apt_unknown_records_one_warning_and_known_ones_silent():
    tp = apt(cl("UNITS/MM", "PARTNO/X", "FOO/1", "PAINT/COLOR,3", "FEDRAT/600", "GOTO/0,0,0", "FOO/2", "BAR",
                "PPRINT/HELLO", "INSERT/G4 P1", "COOLNT/ON", "SELCTL/1", "CUTCOM/OFF", "MULTAX/ON", "MULTAX",
                "GOTO/1,0,0", "STOP", "FINI"))
    unknown = [w for w in tp.warnings if "not understood" in w]
    assert unknown == ["t.cl:3: 3 record(s) not understood, ignored: FOO x2 (first at line 3), "
                       "BAR x1 (first at line 8)"]
    assert len(tp.warnings) == 2  # the units note and that one


def test_apt_listing_text_is_skipped_with_one_warning():
    text = ("Information listing created by\tme\nDate\t18-Dec-2021\n\nUNITS/MM\nFEDRAT/600\nGOTO/0,0,0\n"
            "GOTO/1,0,0\nTool Path Listing has 5 lines.\n")
    tp = apt(text)
    assert tp.warnings[1] == "t.cl:1: 3 line(s) of listing text, not CL records, skipped (lines 1-2, 8)"


def test_apt_continuation_lines_and_comments():
    tp = apt(cl("UNITS/MM $$ a comment", "$$ whole-line comment", "TOOL PATH/OP$", "1,TOOL,$",
                "EM10", "FEDRAT/$", "MMPM,600", "GOTO/0,0,0", "GOTO/10,$", "$$ a comment inside the record",
                "  20,$", "30 $$ x", "GOTO/15,20,30 $$ not continued $"))
    (s,) = tp.segments
    np.testing.assert_allclose(mm(s.points_m), [[0, 0, 0], [10, 20, 30], [15, 20, 30]])
    assert s.lines.tolist() == [8, 9, 13]  # a continued record has the line where it starts
    assert s.operation == "OP1" and s.tool.name == "EM10"
    with pytest.raises(InputError, match=r"t\.cl:3.*past the end"):
        apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/1,$"))


def test_apt_msys_rotation_and_origin():
    # MSYS origin (10,20,30), x = (1,0,0), y = (0,0.6,0.8): z = x cross y = (0,-0.8,0.6)
    # GOTO/1,2,3 -> (10,20,30) + 1 x + 2 y + 3 z = (11, 20 + 1.2 - 2.4, 30 + 1.6 + 1.8) = (11, 18.8, 33.4)
    # GOTO/2,0,0 -> (12, 20, 30); the default tool vector (0,0,1) of the MSYS is z: tool_dir (0, 0.8, -0.6)
    # GOTO/...,1,0,0: the vector (1,0,0) of the MSYS is x: tool_dir (-1, 0, 0)
    tp = apt(cl("UNITS/MM", "MSYS/10,20,30,1,0,0,0,0.6,0.8", "FEDRAT/600", "GOTO/1,2,3", "GOTO/2,0,0",
                "GOTO/2,5,0,1,0,0"))
    (s,) = tp.segments
    np.testing.assert_allclose(mm(s.points_m), [[11, 18.8, 33.4], [12, 20, 30], [12, 23, 34]], atol=1e-9)
    np.testing.assert_allclose(s.tool_dirs, [[0, 0.8, -0.6], [0, 0.8, -0.6], [-1, 0, 0]], atol=1e-12)
    with pytest.raises(InputError, match=r"t\.cl:2.*orthogonal"):
        apt(cl("UNITS/MM", "MSYS/0,0,0,1,0,0,0.5,0.5,0", "FEDRAT/600", "GOTO/0,0,0", "GOTO/1,0,0"))


def test_apt_msys_rotated_circle():
    # MSYS x = (0,1,0), y = (-1,0,0), z = (0,0,1): a quarter turn about z. In the MSYS the arc runs from
    # (10,0) to (0,10) about the origin, axis (0,0,-1) (counter-clockwise seen from +z); in the absolute
    # frame from (0,10) to (-10,0), through (-7.07, 7.07).
    tp = apt(cl("UNITS/MM", "MSYS/0,0,0,0,1,0,-1,0,0", "FEDRAT/600", "GOTO/10,0,0",
                "CIRCLE/0,0,0,0,0,-1,10", "GOTO/0,10,0"))
    check_arc(tp.segments[0].points_m, [0, 0, 0], [0, 0, 1], 10, [0, 10, 0], [-10 * S2, 10 * S2, 0], [-10, 0, 0])


def test_apt_tool_and_spindle_records():
    tp = apt(cl("UNITS/MM", "TOOL PATH/ROUGH,TOOL,EM10", "TLDATA/MILL,10,1,50,0,0", "LOAD/TOOL,3,ADJUST,3",
                "SPINDL/RPM,8000,CLW", "FEDRAT/600", "GOTO/0,0,0", "GOTO/1,0,0", "SPINDL/OFF", "GOTO/2,0,0",
                "END-OF-PATH", "TOOL PATH/FIN,TOOL,EM6", "CUTTER/6,0.5", "LOADTL/4", "SPINDL/12000,CCLW",
                "GOTO/3,0,0"))
    a, b, c = tp.segments
    assert a.operation == "ROUGH" and (a.spindle_rpm, a.spindle_direction) == (8000, "cw")
    t = a.tool
    assert (t.name, t.number) == ("EM10", 3)
    assert (t.diameter_m, t.corner_radius_m, t.length_m) == pytest.approx((0.010, 0.001, 0.050))
    assert b.operation == "ROUGH" and b.spindle_rpm is None and b.spindle_direction is None  # spindle off
    assert c.operation == "FIN" and (c.spindle_rpm, c.spindle_direction) == (12000, "ccw")
    assert (c.tool.name, c.tool.number, c.tool.diameter_m, c.tool.corner_radius_m, c.tool.length_m) == \
        ("EM6", 4, pytest.approx(0.006), pytest.approx(0.0005), None)
    assert tp.operations == ["ROUGH", "FIN"]


def test_apt_segments_split_at_rapid_tool_change_operation_and_plunge():
    tp = apt(cl("UNITS/MM",                       # 1
                "TOOL PATH/OP1,TOOL,EM10",        # 2
                "LOADTL/1",                       # 3
                "RAPID",                          # 4
                "GOTO/0,0,10",                    # 5  rapid
                "GOTO/0,0,0",                     # 6  plunge along the tool axis: linking (no feed needed)
                "FEDRAT/600",                     # 7
                "GOTO/10,0,0",                    # 8  cut
                "GOTO/10,10,0",                   # 9  cut
                "GOTO/10,10,5",                   # 10 retract: linking
                "GOTO/20,10,5",                   # 11 cut
                "RAPID",                          # 12
                "GOTO/30,10,5",                   # 13 rapid
                "GOTO/40,10,5",                   # 14 cut
                "LOADTL/2",                       # 15 tool change
                "GOTO/50,10,5",                   # 16 cut
                "END-OF-PATH",                    # 17
                "TOOL PATH/OP2,TOOL,EM10",        # 18 another operation
                "GOTO/60,10,5",                   # 19 cut
                "GOTO/60,10.5,0",                 # 20 (0, 0.5, -5): 5.7 deg off the axis: linking
                "GOTO/61,10.5,0",                 # 21 cut
                "GOTO/61,13.18,-10"))             # 22 (0, 2.68, -10): 15.0 deg off the axis: a cut
    got = [(s.operation, s.tool.number, mm(s.points_m).round(6).tolist(), s.lines.tolist()) for s in tp.segments]
    assert got == [
        ("OP1", 1, [[0, 0, 0], [10, 0, 0], [10, 10, 0]], [6, 8, 9]),
        ("OP1", 1, [[10, 10, 5], [20, 10, 5]], [10, 11]),
        ("OP1", 1, [[30, 10, 5], [40, 10, 5]], [13, 14]),
        ("OP1", 2, [[40, 10, 5], [50, 10, 5]], [14, 16]),
        ("OP2", 2, [[50, 10, 5], [60, 10, 5]], [16, 19]),
        ("OP2", 2, [[60, 10.5, 0], [61, 10.5, 0], [61, 13.18, -10]], [20, 21, 22]),
    ]


def test_apt_zero_length_moves_skipped_and_feed_needed_for_cuts():
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/0,0,0", "GOTO/0,0,0", "GOTO/5,0,0", "GOTO/5,0,0"))
    assert tp.segments[0].lines.tolist() == [3, 5]
    assert "t.cl:4: 2 move(s) of zero length skipped (first at line 4)" in tp.warnings
    with pytest.raises(InputError, match=r"t\.cl:3 = GOTO/1,0,0: a cutting move before any FEDRAT"):
        apt(cl("UNITS/MM", "GOTO/0,0,0", "GOTO/1,0,0"))


def test_apt_from_and_godlta():
    # FROM sets the start (no cut); GODLTA/5,0,0 moves by (5,0,0); GODLTA/-2 moves 2 along the tool vector
    # (0,0,1): a plunge, so a linking move; the next cut starts at (15, 0, -2)
    tp = apt(cl("UNITS/MM", "FROM/0,0,0", "FEDRAT/600", "GOTO/10,0,0", "GODLTA/5,0,0", "GODLTA/-2", "GOTO/20,0,-2"))
    a, b = tp.segments
    np.testing.assert_allclose(mm(a.points_m), [[0, 0, 0], [10, 0, 0], [15, 0, 0]])
    np.testing.assert_allclose(mm(b.points_m), [[15, 0, -2], [20, 0, -2]])
    assert a.lines.tolist() == [2, 4, 5] and b.lines.tolist() == [6, 7]


# ---- APT: CIRCLE ---------------------------------------------------------------------------------------
def test_apt_circle_axis_minus_z_is_counter_clockwise_seen_from_plus_z():
    # NX: the axis is given "assuming a clockwise direction" about it; (0,0,-1) -> counter-clockwise from +z
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,-1,10,0.01,0.5,10,0", "GOTO/0,10,0"))
    (s,) = tp.segments
    check_arc(s.points_m, [0, 0, 0], [0, 0, 1], 10, [10, 0, 0], [10 * S2, 10 * S2, 0], [0, 10, 0])
    assert len(s.points_m) == 1 + 18  # the start and 18 chords (see test_step_angle_from_the_sagitta)
    assert s.lines.tolist() == [3] + [4] * 17 + [5]  # arc points: the CIRCLE's line; the end: its GOTO's


def test_apt_circle_axis_plus_z_is_clockwise_seen_from_plus_z():
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,1,10", "GOTO/0,-10,0"))
    check_arc(tp.segments[0].points_m, [0, 0, 0], [0, 0, 1], 10, [10, 0, 0], [10 * S2, -10 * S2, 0], [0, -10, 0])


def test_apt_circle_oblique_axis():
    # axis a = (1,1,1)/sqrt3, start r u with u = (1,-1,0)/sqrt2, r = 10. Travel is right-handed about -a:
    # w = (-a) x u = (-1,-1,2)/sqrt6. Quarter end: 10 w = (-4.0825, -4.0825, 8.1650);
    # midpoint 10 (u + w) / sqrt2 = (2.1132, -7.8868, 5.7735).
    a = 1 / math.sqrt(3)
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/7.0710678,-7.0710678,0", f"CIRCLE/0,0,0,{a:.9f},{a:.9f},{a:.9f},10",
                "GOTO/-4.0824829,-4.0824829,8.1649658"))
    check_arc(tp.segments[0].points_m, [0, 0, 0], [1, 1, 1], 10, [7.0710678, -7.0710678, 0],
              [2.1132487, -7.8867513, 5.7735027], [-4.0824829, -4.0824829, 8.1649658])


def test_apt_circle_in_inch_and_helix():
    # r = 1 inch, tol 0.01 mm -> in m; a helical quarter from z = 0 to z = -0.2 inch: z linear in the angle
    tp = apt(cl("FEDRAT/IPM,10", "GOTO/1,0,0", "CIRCLE/0,0,-0.2,0,0,-1,1", "GOTO/0,1,-0.2"))
    p = tp.segments[0].points_m / INCH
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), 1.0, atol=TOL_MM * MM / INCH)
    ang = np.arctan2(p[:, 1], p[:, 0])
    np.testing.assert_allclose(p[:, 2], -0.2 * ang / (math.pi / 2), atol=1e-12)
    np.testing.assert_allclose(p[-1], [0, 1, -0.2], atol=1e-12)
    # the chord bound in the file's unit: 1 - cos(step / 2) <= 0.01 mm / 25.4 mm
    steps = np.diff(ang)
    assert np.all(steps > 0) and 1 - math.cos(steps.max() / 2) <= TOL_MM / 25.4 * (1 + 1e-9)


def test_apt_full_circle_and_times():
    # end point = start point: one full turn; TIMES,2 with a drop of 1 mm: two turns, z falling linearly
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,-1,10", "GOTO/10,0,0"))
    n = len(tp.segments[0].points_m) - 1
    assert n == math.ceil(2 * math.pi / max_step_angle(10, 0.01))  # 71 chords
    assert tp.segments[0].length_m == pytest.approx(n * 2 * 10 * math.sin(math.pi / n) * MM)
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,1", "CIRCLE/0,0,0,0,0,-1,10,0.01,TIMES,2", "GOTO/10,0,0"))
    assert tp.segments[0].length_m == pytest.approx(math.hypot(2 * 2 * math.pi * 10, 1) * MM, rel=1e-3)
    # TIMES on a partial arc: the quarter plus one whole turn
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,-1,10,TIMES,1", "GOTO/0,10,0"))
    assert tp.segments[0].length_m == pytest.approx(2.5 * math.pi * 10 * MM, rel=1e-3)


def test_apt_circle_errors_at_the_circle_line():
    with pytest.raises(InputError) as e:
        apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,1,10", "GODLTA/0,0,1"))
    assert e.value.field == "t.cl:4" and "followed by the GOTO" in str(e.value) and "GODLTA at line 5" in str(e.value)
    with pytest.raises(InputError, match=r"t\.cl:4 = CIRCLE/0,0,0,0,0,1,10: .*the file ends"):
        apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,1,10"))
    # r = 10 but the end point is 10.5 from the axis: more than max(0.001 mm, 1 % of r = 0.1 mm)
    with pytest.raises(InputError, match=r"t\.cl:4 = CIRCLE/0,0,0,0,0,1,10: the radius 10 disagrees .*end"):
        apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,1,10", "GOTO/0,-10.5,0"))
    # 0.05 mm off is within 1 % of r: accepted, the radius blends from 10 to 10.05
    tp = apt(cl("UNITS/MM", "FEDRAT/600", "GOTO/10,0,0", "CIRCLE/0,0,0,0,0,1,10", "GOTO/0,-10.05,0"))
    np.testing.assert_allclose(mm(tp.segments[0].points_m[-1]), [0, -10.05, 0])


# ---- G-code --------------------------------------------------------------------------------------------
GHEAD = "G21 G90 G94\nF600\n"


def test_gcode_g17_arcs_both_ways():
    # G2 (clockwise seen from +z) from (10,0) about (0,0) to (0,-10), via (7.07,-7.07)
    tp = gcode(GHEAD + "G17 G0 X10 Y0 Z0\nG2 X0 Y-10 I-10 J0\nG3 X-10 Y-20 I0 J-10\n")
    (s,) = tp.segments
    np.testing.assert_allclose(s.tool_dirs, np.tile([0, 0, -1], (len(s.points_m), 1)))
    first = s.lines == 4
    pts = s.points_m[np.r_[True, first[1:]]]
    check_arc(pts, [0, 0, 0], [0, 0, 1], 10, [10, 0, 0], [10 * S2, -10 * S2, 0], [0, -10, 0])
    # G3 about (0,-20) from (0,-10) to (-10,-20): counter-clockwise through (-7.07, -20 + 7.07)
    second = np.r_[np.flatnonzero(first)[-1], np.flatnonzero(s.lines == 5)]
    check_arc(s.points_m[second], [0, -20, 0], [0, 0, 1], 10, [0, -10, 0], [-10 * S2, -20 + 10 * S2, 0], [-10, -20, 0])


def test_gcode_g18_arc_and_tool_axis():
    # G18: the ZX plane, seen from +Y. G2 (clockwise) from X10 Z0 about the origin to X0 Z10, via (7.07, 0, 7.07)
    tp = gcode(GHEAD + "G18 G0 X10 Y0 Z0\nG2 X0 Z10 I-10 K0\n")
    (s,) = tp.segments
    check_arc(s.points_m, [0, 0, 0], [0, 1, 0], 10, [10, 0, 0], [10 * S2, 0, 10 * S2], [0, 0, 10])
    np.testing.assert_allclose(s.tool_dirs[0], [0, -1, 0])  # the tool axis is the plane normal +Y: points -Y


def test_gcode_g19_arc_and_tool_axis():
    # G19: the YZ plane, seen from +X. G3 (counter-clockwise: Y towards Z) from Y10 Z0 to Y0 Z10 via (0, 7.07, 7.07)
    tp = gcode(GHEAD + "G19 G0 X0 Y10 Z0\nG3 Y0 Z10 J-10 K0\n")
    (s,) = tp.segments
    check_arc(s.points_m, [0, 0, 0], [1, 0, 0], 10, [0, 10, 0], [0, 10 * S2, 10 * S2], [0, 0, 10])
    np.testing.assert_allclose(s.tool_dirs[0], [-1, 0, 0])


def test_gcode_r_format_short_and_long():
    # G2 from (0,0) to (10,0), R10: centre (5,-8.660), 60 deg, via (5, 1.340); R-10: centre (5, 8.660),
    # 300 deg, via (5, 18.660)
    short = gcode(GHEAD + "G0 X0 Y0 Z0\nG2 X10 Y0 R10\n").segments[0]
    check_arc(short.points_m, [5, -math.sqrt(75), 0], [0, 0, 1], 10, [0, 0, 0], [5, 10 - math.sqrt(75), 0], [10, 0, 0])
    long_ = gcode(GHEAD + "G0 X0 Y0 Z0\nG2 X10 Y0 R-10\n").segments[0]
    check_arc(long_.points_m, [5, math.sqrt(75), 0], [0, 0, 1], 10, [0, 0, 0], [5, 10 + math.sqrt(75), 0], [10, 0, 0])
    assert long_.length_m == pytest.approx(10 * 5 * math.pi / 3 * MM, rel=1e-3)  # 300 deg of r = 10 (chords)
    with pytest.raises(InputError, match=r"t\.nc:4.*too small"):
        gcode(GHEAD + "G0 X0 Y0 Z0\nG2 X10 Y0 R4\n")


def test_gcode_helix_full_circle_and_turns():
    # G3 a full circle (end = start) dropping 2 mm, P2: two turns, z linear
    tp = gcode(GHEAD + "G0 X10 Y0 Z0\nG3 X10 Y0 Z-2 I-10 J0 P2\n")
    s = tp.segments[0]
    assert s.length_m == pytest.approx(math.hypot(4 * math.pi * 10, 2) * MM, rel=1e-3)
    p = mm(s.points_m)
    assert np.all(np.diff(p[:, 2]) < 0) and p[-1, 2] == pytest.approx(-2)
    np.testing.assert_allclose(np.hypot(p[:, 0], p[:, 1]), 10, atol=1e-9)


def test_gcode_inch_units_feed_and_incremental():
    with pytest.raises(InputError, match="no cutting segment"):  # incremental from an unknown position
        gcode("G20 G91 F10\nG1 X1 Y1 Z0\nX1\n")
    tp = gcode("G20 G90\nG0 X1 Y1 Z0\nG91 G1 X1 F10\nX1 Y1\n")
    (s,) = tp.segments
    np.testing.assert_allclose(s.points_m / INCH, [[1, 1, 0], [2, 1, 0], [3, 2, 0]])
    np.testing.assert_allclose(s.feed_m_s, 10 * INCH / 60)
    assert tp.length_unit == "inch" and tp.warnings[0] == "units: inch (from G20 at t.nc:1)"


def test_gcode_units_and_feed_errors():
    with pytest.raises(InputError, match=r"t\.nc:1.*no G20 \(inch\) or G21 \(mm\).*with the units argument"):
        gcode("G0 X0 Y0 Z0\nG1 X1 F100\n")
    tp = gcode("G0 X0 Y0 Z0\nG1 X1 F100\n", units="inch")
    assert tp.warnings[0] == "units: inch (from the units argument; t.nc has no G20/G21)"
    assert tp.length_unit == "inch" and tp.segments[0].length_m == pytest.approx(0.0254)
    with pytest.raises(InputError, match=r"t\.nc:1.*in inch, but the units argument gives 'mm'"):
        gcode("G20\nG0 X0 Y0 Z0\n", units="mm")
    with pytest.raises(InputError, match=r"t\.nc:3 = G1 X1: G1 before any feed rate F"):
        gcode("G21\nG0 X0 Y0 Z0\nG1 X1\n")
    for code in ("G93", "G95"):
        with pytest.raises(InputError, match=rf"t\.nc:1 = {code}: .*not supported"):
            gcode(f"{code}\nG21\n")


def test_gcode_segments_split_at_g0_tool_change_and_plunge_and_named_by_comments():
    prog = ("%\n"                              # 1
            "O1000\n"                          # 2
            "(OPERATION: ROUGH)\n"             # 3
            "G21 G17 G90 G94\n"                # 4
            "T1 M6\n"                          # 5
            "S10000 M3\n"                      # 6
            "G0 X0 Y0 Z5\n"                    # 7
            "G1 Z0 F300\n"                     # 8  plunge: linking
            "G1 X10\n"                         # 9  cut
            "N10 G1 Y10 ; side\n"              # 10 cut
            "G0 Z5\n"                          # 11 rapid
            "(second pass)\n"                  # 12 comment: names the next segment
            "G0 X20 Y0\n"                      # 13
            "G1 Z0\n"                          # 14 plunge
            "G1 X30 (inline, not a name)\n"    # 15 cut
            "T2 M6\n"                          # 16 tool change
            "G1 X40\n"                         # 17 cut, tool 2
            "M5\n"                             # 18 spindle off: another context
            "G1 X50\n"                         # 19
            "M30\n"                            # 20
            "G1 X60\n")                        # 21 after the end: not read
    tp = gcode(prog)
    got = [(s.operation, s.tool.number, s.spindle_rpm, s.spindle_direction, mm(s.points_m).round(9).tolist(),
            s.lines.tolist()) for s in tp.segments]
    assert got == [
        ("ROUGH", 1, 10000, "cw", [[0, 0, 0], [10, 0, 0], [10, 10, 0]], [8, 9, 10]),
        ("second pass", 1, 10000, "cw", [[20, 0, 0], [30, 0, 0]], [14, 15]),
        ("second pass", 2, 10000, "cw", [[30, 0, 0], [40, 0, 0]], [15, 17]),
        ("second pass", 2, None, None, [[40, 0, 0], [50, 0, 0]], [17, 19]),
    ]
    np.testing.assert_allclose(tp.segments[0].feed_m_s, 0.005)  # 300 mm/min
    assert "t.nc:20: 1 line(s) after the program end (M2/M30 at line 20) not read" in tp.warnings


def test_gcode_comment_during_a_cut_names_the_next_segment_without_splitting():
    tp = gcode("G21 F100\n(FACE)\nG0 X0 Y0 Z0\nG1 X1\n(FINISH)\nG1 X2\nG0 Z5\nG0 X5\nG1 Z0\nG1 X6\n")
    assert [(s.operation, s.lines.tolist()) for s in tp.segments] == [("FACE", [3, 4, 6]), ("FINISH", [9, 10])]
    # an (OPERATION: ...) comment is a change of operation: the cut ends there, the next starts where it was
    tp = gcode("G21 F100\n(OPERATION: A)\nG0 X0 Y0 Z0\nG1 X1\n(OPERATION: B)\nG1 X2\n")
    assert [(s.operation, s.lines.tolist()) for s in tp.segments] == [("A", [3, 4]), ("B", [4, 6])]


def test_gcode_unknown_codes_one_warning_and_malformed_blocks():
    tp = gcode("G21 G54 G40 G49 G80 G64 P0.01 G61\nG43 H1\nG0 X0 Y0 Z0 M8\nG1 X1 F100\nG43 H2\nM62 P1\nG1 X2\n")
    assert [w for w in tp.warnings if "codes" in w] == [
        "t.nc:2: codes not understood, ignored: G43 x2 (first at line 2), M62 x1 (first at line 6)"]
    for block, problem in (("G1 X#1", "cannot read 'X#1'"), ("G1 X[1+2]", "cannot read"),
                           ("G1 A10", "rotary"), ("G1 X1 X2", "twice"), ("G1 X1 (open", "unbalanced")):
        with pytest.raises(InputError) as e:
            gcode(f"G21 F100\nG0 X0 Y0 Z0\n{block}\n")
        assert e.value.field == "t.nc:3" and repr(e.value.value) == block and problem in str(e.value)
    with pytest.raises(InputError, match=r"t\.nc:3.*K is not an arc-centre word in the G17 plane"):
        gcode("G21 F100\nG0 X0 Y0 Z0\nG2 X1 I1 K1\n")
    with pytest.raises(InputError, match=r"t\.nc:3.*the end point is"):
        gcode("G21 F100\nG0 X0 Y0 Z0\nG2 X30 Y0 I10 J0\n")


def test_operations_the_file_does_not_name_are_named_after_their_tool_or_the_file():
    tp = gcode("G21 F100\nT1 M6\nG0 X0 Y0 Z0\nG1 X10\nG0 Z5\nT2 M6\nG0 X0 Y10 Z0\nG1 X10\n")
    assert [s.operation for s in tp.segments] == ["T1", "T2"] and tp.operations == ["T1", "T2"]
    named = gcode("G21 F100\n(ROUGH)\nT1 M6\nG0 X0 Y0 Z0\nG1 X10\n")
    assert named.operations == ["ROUGH"]
    assert pcsv("x_mm,y_mm,z_mm,feed_mm_min\n0,0,0,600\n1,0,0,600\n").operations == ["p"]
    # cutters known by their diameter only stay apart: each operation has its own cutter
    two = apt(cl("UNITS/MM", "CUTTER/8", "FEDRAT/600", "GOTO/0,0,0", "GOTO/10,0,0", "RAPID", "GOTO/0,0,50",
                 "CUTTER/20", "RAPID", "GOTO/0,20,0", "GOTO/10,20,0"))
    assert [(s.operation, s.tool.diameter_m) for s in two.segments] == [("t D8mm", 0.008), ("t D20mm", 0.02)]


def test_gcode_canned_cycle_skipped_and_position_forgotten():
    tp = gcode("G21 F100\nG0 X0 Y0 Z5\nG1 X10\nG81 X20 Y0 Z-3 R2\nX30\nG80\nG0 X40 Y0 Z5\nG1 X50\n")
    assert [s.lines.tolist() for s in tp.segments] == [[2, 3], [7, 8]]
    assert any("G81 (canned cycle, skipped) x2" in w for w in tp.warnings)


# ---- CSV -----------------------------------------------------------------------------------------------
def test_csv_mm_vectors_segments_and_rapids():
    text = ("# a point list\n"
            "x_mm,y_mm,z_mm,i,j,k,feed_mm_min,segment,rapid\n"  # 2
            "0,0,0,0,0,1,600,a,0\n"                             # 3
            "10,0,0,0,0.6,0.8,600,a,0\n"                        # 4
            "20,0,0,0,0,1,1200,a,0\n"                           # 5
            "30,0,0,0,0,1,600,b,0\n"                            # 6 new segment starts here
            "40,0,0,0,0,1,600,b,0\n"                            # 7
            "50,5,0,0,0,1,600,b,1\n"                            # 8 rapid
            "60,5,0,0,0,1,600,b,0\n")                           # 9
    tp = pcsv(text)
    a, b, c = tp.segments
    np.testing.assert_allclose(mm(a.points_m), [[0, 0, 0], [10, 0, 0], [20, 0, 0]])
    np.testing.assert_allclose(a.tool_dirs, [[0, 0, -1], [0, -0.6, -0.8], [0, 0, -1]])
    np.testing.assert_allclose(a.feed_m_s, [0.01, 0.01, 0.02])
    assert (a.operation, b.operation, c.operation) == ("a", "b", "b")
    assert b.lines.tolist() == [6, 7] and c.lines.tolist() == [8, 9]
    assert tp.warnings == ("units: mm (from the columns x_mm,y_mm,z_mm at p.csv:2)",)


def test_csv_plunge_is_a_linking_move():
    tp = pcsv("x_mm,y_mm,z_mm,feed_mm_min\n0,0,5,600\n0,0,0,600\n10,0,0,600\n10,0,5,600\n20,0,5,600\n30,0,5,600\n")
    assert [s.lines.tolist() for s in tp.segments] == [[3, 4], [5, 6, 7]]


def test_csv_inch_feed_argument_and_errors():
    tp = pcsv("X_IN,Y_IN,Z_IN\n0,0,0\n1,0,0\n", feed_mm_min=254)
    np.testing.assert_allclose(tp.segments[0].points_m[-1], [0.0254, 0, 0])
    np.testing.assert_allclose(tp.segments[0].feed_m_s, 254e-3 / 60)
    assert tp.length_unit == "inch"
    tp = pcsv("x_mm,y_mm,z_mm,feed_mm_s\n0,0,0,5\n1,0,0,5\n")
    np.testing.assert_allclose(tp.segments[0].feed_m_s, 0.005)
    with pytest.raises(InputError, match=r"p\.csv:1.*no feed column.*give one feed for all moves \(--feed-mm-min"):
        pcsv("x_mm,y_mm,z_mm\n0,0,0\n1,0,0\n")
    with pytest.raises(InputError) as e:
        pcsv("x_mm,y_mm,z_mm,feed_mm_min\n0,0,0,600\n1,zz,0,600\n")
    assert e.value.field == "p.csv:3" and "column y_mm: 'zz' is not a number" in str(e.value)
    with pytest.raises(InputError, match=r"p\.csv:1.*x,y,z state no unit"):
        pcsv("x,y,z,feed_mm_min\n0,0,0,600\n1,0,0,600\n")
    assert pcsv("x,y,z,feed_mm_min\n0,0,0,600\n1,0,0,600\n", units="inch").length_unit == "inch"
    with pytest.raises(InputError, match=r"p\.csv:1.*in mm, but the units argument gives 'inch'"):
        pcsv("x_mm,y_mm,z_mm,feed_mm_min\n0,0,0,600\n1,0,0,600\n", units="inch")
    with pytest.raises(InputError, match=r"p\.csv:3.*3 field\(s\), the header 4"):
        pcsv("x_mm,y_mm,z_mm,feed_mm_min\n0,0,0,600\n1,0,0\n")


# ---- read_toolpath -------------------------------------------------------------------------------------
def test_read_toolpath_dispatch_and_encoding(tmp_path):
    assert TOOLPATH_SUFFIXES[".cls"] == "apt" and TOOLPATH_SUFFIXES[".tap"] == "gcode"
    assert TOOLPATH_MIME == {"text/x-apt": "apt", "text/x-gcode": "gcode", "text/csv": "csv"}
    (tmp_path / "a.cl").write_text(cl("UNITS/MM", "FEDRAT/600", "GOTO/0,0,0", "GOTO/1,0,0"), encoding="utf-8")
    (tmp_path / "b.ngc").write_bytes("G21 (caf\xe9)\nG0 X0 Y0 Z0\nG1 X1 F100\n".encode("latin-1"))
    (tmp_path / "c.txt").write_text("x_mm,y_mm,z_mm,feed_mm_min\n0,0,0,60\n1,0,0,60\n", encoding="utf-8")
    assert read_toolpath(tmp_path / "a.cl").source == "a.cl"
    tp = read_toolpath(str(tmp_path / "b.ngc"))
    assert tp.warnings[0] == "b.ngc: not UTF-8 (byte 8); read as latin-1"
    assert read_toolpath(tmp_path / "c.txt", "text/csv").segments[0].length_m == pytest.approx(0.001)
    with pytest.raises(InputError, match=r"c\.txt: kind.*suffix '\.txt'"):
        read_toolpath(tmp_path / "c.txt")
    with pytest.raises(InputError, match="text="):
        read_toolpath("UNITS/MM\nGOTO/0,0,0\n")
    with pytest.raises(InputError, match="cannot read"):
        read_toolpath(tmp_path / "missing.cl")
    with pytest.raises(InputError, match="kind"):
        read_toolpath(text="x", kind="step")


# ---- the real NX file ----------------------------------------------------------------------------------
@pytest.mark.skipif(not REAL_CL.exists(), reason=f"the shared sample {REAL_CL} is not here (no /work/shared)")
def test_real_nx_file(monkeypatch):
    """apt_project2_inch.cl (NX listing, inch). Independent counts, e.g.

    grep -c '^GOTO' apt_project2_inch.cl                                        -> 10585
    sed 's/ *[$][$].*//' apt_project2_inch.cl | grep '^GOTO' | awk -F, 'NF==6' | wc -l   -> 5514
    grep -c '^CIRCLE' -> 146, grep -c '^RAPID' -> 98, grep -c '^TOOL PATH' -> 15

    The straight GOTO-to-GOTO polyline over all moves (rapids too) is the 29.72 m of SOURCES.md; the cutting
    segments (arcs interpolated, rapids and plunges/retracts left out) are 26.52 m.
    """
    text = REAL_CL.read_text(encoding="utf-8")
    t0 = time.perf_counter()
    tp = read_toolpath(REAL_CL)
    assert time.perf_counter() - t0 < 5.0  # generous for a loaded CI machine; ~0.2 s measured
    assert tp.length_unit == "inch" and tp.warnings[0] == "units: inch (from FEDRAT/IPM at apt_project2_inch.cl:21)"
    assert tp.warnings[1].startswith("apt_project2_inch.cl:2: 5 line(s) of listing text")  # 4 header + 1 trailer
    assert len(tp.warnings) == 2
    assert len(tp.operations) == 15 and tp.operations[0] == "CAVITY_MILL" and tp.operations[-1] == "ROTARY_FLOOR"

    # an independent walk over the GOTOs: rapid (after RAPID), arc end (after CIRCLE), plunge/retract
    # (within 10 deg of the tool vector), or a straight cut
    lines = text.splitlines()
    kind, vec, cur, rapid, arc, n_vec = {}, np.array([0.0, 0.0, 1.0]), None, False, False, 0
    for n, line in enumerate(lines, 1):
        body = line.split("$$")[0].strip()
        if body == "RAPID":
            rapid = True
        elif body.startswith("CIRCLE/"):
            arc = True
        elif body.startswith("GOTO/"):
            v = np.array([float(x) for x in body[5:].split(",")])
            if len(v) == 6:
                vec, n_vec = v[3:], n_vec + 1
            d = None if cur is None else v[:3] - cur
            kind[n] = ("rapid" if rapid or cur is None else "arc" if arc else
                       "axial" if abs(d @ vec) >= math.cos(math.radians(10)) * np.linalg.norm(d) else "cut")
            cur, rapid, arc = v[:3], False, False
    assert len(kind) == 10585 and n_vec == 5514
    counts = {k: list(kind.values()).count(k) for k in ("rapid", "axial", "cut", "arc")}
    assert counts == {"rapid": 98, "axial": 46, "cut": 10295, "arc": 146}

    seg_lines = np.concatenate([s.lines for s in tp.segments])
    starts = {int(s.lines[0]) for s in tp.segments}
    inside = set(seg_lines.tolist()) & set(kind)
    # every straight cut and arc end is a point of a segment; every segment starts where a rapid or a
    # plunge/retract ended; the other rapids and linking moves are in no segment
    assert {n for n in inside if n not in starts} == {n for n, k in kind.items() if k in ("cut", "arc")}
    assert all(kind[n] in ("rapid", "axial") for n in starts)
    assert len(tp.segments) == 36 and len(inside) == 10441 + 36
    circle_lines = {n for n, line in enumerate(lines, 1) if line.startswith("CIRCLE/")}
    assert tp.points == 10441 + 36 + int(np.isin(seg_lines, list(circle_lines)).sum())

    for s in tp.segments:
        np.testing.assert_allclose(np.linalg.norm(s.tool_dirs, axis=1), 1.0, atol=1e-12)
    cut = sum(s.length_m for s in tp.segments)
    assert cut == pytest.approx(26.52, rel=0.01)
    # the straight polyline over every GOTO: the 29.7 m of SOURCES.md
    gotos = np.array([[float(x) for x in ln.split("$$")[0][5:].split(",")[:3]]
                      for ln in lines if ln.startswith("GOTO/")])
    assert np.linalg.norm(np.diff(gotos, axis=0), axis=1).sum() * INCH == pytest.approx(29.7, rel=0.01)
    feeds_ipm = {round(f, 4) for s in tp.segments for f in s.feed_m_s / INCH * 60}
    assert feeds_ipm == {9.8425, 10.0}
    tools = {(s.tool.name, s.tool.number, round(s.tool.diameter_m / INCH, 4)) for s in tp.segments}
    assert tools == {("MILL_0.120RAD", 1, 0.75), ("MILL_0RAD", 2, 0.375), ("BALL_MILL_0.24DIA", 3, 0.24)}
    # NX's CIRCLE direction: no arc starts back against the move before it; read by the right-hand rule
    # about (i,j,k) instead, most of them would (their 90-degree corners become 270-degree loops)
    assert _arc_reversals(tp, circle_lines) == 0
    monkeypatch.setattr(apt_module, "CIRCLE_AXIS_SENSE", 1.0)
    assert _arc_reversals(read_toolpath(REAL_CL), circle_lines) > 80  # 91 of the 146


def _arc_reversals(tp, circle_lines: set[int]) -> int:
    """How many arcs leave their start point at more than 120 degrees to the move that came before."""
    count = 0
    for s in tp.segments:
        is_arc = np.isin(s.lines, list(circle_lines))
        for i in np.flatnonzero(is_arc[1:] & ~is_arc[:-1]) + 1:  # the first point of each arc
            if i >= 2:
                a, b = s.points_m[i - 1] - s.points_m[i - 2], s.points_m[i] - s.points_m[i - 1]
                count += int(a @ b < -0.5 * np.linalg.norm(a) * np.linalg.norm(b))
    return count
