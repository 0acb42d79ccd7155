"""AML projects whose Product references a CAM toolpath and whose Resource names a bundled robot
(aml/toolpath_project.py, examples/toolpath)."""
from __future__ import annotations

import importlib.util
import io
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from stiffmill.adapters.resource_files import load_resource
from stiffmill.adapters.toolpaths import read_toolpath
from stiffmill.aml.errors import AmlError
from stiffmill.aml.ppr import import_aml
from stiffmill.core.errors import InputError
from stiffmill.core.path_product import PathProduct
from stiffmill.plugin.projects import load_project, zip_project

from .conftest import PROJECT as SQUARE, REPO, assert_same_task

EXAMPLE = REPO / "examples" / "toolpath"
AML = EXAMPLE / "toolpath.aml"
CL = EXAMPLE / "contour_pocket.cl"
NS = {"c": "http://www.dke.de/CAEX"}


@pytest.fixture(scope="module")
def imported():
    return import_aml(AML)


def _project(tmp_path: Path, aml=lambda s: s, cl=lambda s: s, cl_name: str = "contour_pocket.cl") -> Path:
    """A copy of the example in ``tmp_path``, its AML and CL text passed through the edits given."""
    (tmp_path / cl_name).write_text(cl(CL.read_text()))
    out = tmp_path / "toolpath.aml"
    out.write_text(aml(AML.read_text()))
    return out


def _set(text: str, name: str, value: str) -> str:
    """``text`` with the value of the (first) attribute ``name`` replaced."""
    new, n = re.subn(rf'(<Attribute Name="{name}"[^>]*><Value>)[^<]*(</Value>)', rf"\g<1>{value}\g<2>", text, count=1)
    assert n == 1, name
    return new


def _frame_of(aml: Path) -> tuple[np.ndarray, np.ndarray]:
    """(R, t in m) of the Product's Frame, computed by hand from the numbers in the file: x, y, z in mm,
    R = Rz(rz) Ry(ry) Rx(rx) with the angles in deg (the AML Frame convention the importer states)."""
    frame = etree.parse(str(aml)).find(".//c:InternalElement[@Name='Part']/c:Attribute[@Name='Frame']", NS)
    v = {a.get("Name"): float(a.find("c:Value", NS).text) for a in frame.findall("c:Attribute", NS)}
    assert {a.get("Unit") for a in frame.findall("c:Attribute", NS)} == {"mm", "deg"}
    rx, ry, rz = np.radians([v["rx"], v["ry"], v["rz"]])
    c, s = np.cos, np.sin
    r_x = np.array([[1, 0, 0], [0, c(rx), -s(rx)], [0, s(rx), c(rx)]])
    r_y = np.array([[c(ry), 0, s(ry)], [0, 1, 0], [-s(ry), 0, c(ry)]])
    r_z = np.array([[c(rz), -s(rz), 0], [s(rz), c(rz), 0], [0, 0, 1]])
    return r_z @ r_y @ r_x, np.array([v["x"], v["y"], v["z"]]) * 1e-3


def _first_cut(cl_text: str) -> tuple[int, np.ndarray]:
    """(line, point as written) where the first cut starts: the end of the first plunge, i.e. the first
    GOTO after the first FEDRAT (the moves before it are rapids)."""
    lines = cl_text.splitlines()
    fedrat = next(n for n, x in enumerate(lines) if x.startswith("FEDRAT"))
    n = next(n for n in range(fedrat, len(lines)) if lines[n].startswith("GOTO/"))
    return n + 1, np.array([float(x) for x in lines[n][5:].split(",")[:3]])


# ---- the example --------------------------------------------------------------------------------------
def test_the_example_validates_and_is_short(caex3_schema):
    assert caex3_schema.validate(etree.parse(str(AML))), caex3_schema.error_log
    assert len(AML.read_text().splitlines()) < 150


def test_make_project_writes_the_bundled_file():
    spec = importlib.util.spec_from_file_location("toolpath_make_project", EXAMPLE / "make_project.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.document() == AML.read_text(encoding="utf-8")


def test_the_cl_file_is_what_the_example_says():
    text = CL.read_text()
    assert sum(x.startswith("GOTO/") for x in text.splitlines()) in range(40, 81)
    for record in ("UNITS/MM", "CIRCLE/", "RAPID", "FEDRAT/MMPM", "SPINDL/"):
        assert record in text
    tp = read_toolpath(CL)
    assert tp.operations == ["CONTOUR", "POCKET"] and tp.length_unit == "mm"
    span = np.ptp(np.concatenate([s.points_m for s in tp.segments]), axis=0) * 1e3
    assert span[:2] == pytest.approx([80, 60])
    assert all(np.allclose(s.tool_dirs, [0, 0, -1]) for s in tp.segments)


def test_the_example_imports_with_the_toolpath_placed_by_the_frame(imported):
    product = imported.task.product
    assert isinstance(product, PathProduct)
    assert imported.files == {"toolpath": CL.resolve()}
    assert product.toolpath.source == "contour_pocket.cl"
    assert product.toolpath.operations == ["CONTOUR", "POCKET"]
    r, t = _frame_of(AML)
    line, p = _first_cut(CL.read_text())
    assert product.lines[0] == line
    np.testing.assert_allclose(product.points[0], r @ (p * 1e-3) + t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(product.tool_dirs[0], r @ [0, 0, -1], atol=1e-12)
    # where the KR 270 reaches it, as the square of examples/square: x 1.25..1.35 m, |y| <= 0.05 m, z 0.1 m
    lo, hi = product.points.min(axis=0), product.points.max(axis=0)
    assert 1.2 < lo[0] and hi[0] < 1.4 and -0.05 <= lo[1] and hi[1] <= 0.05 and lo[2] == pytest.approx(0.099)
    assert imported.task.name == "Contour and pocket from APT CL data (examples/toolpath)"
    assert any("units: mm (from UNITS/MM" in w for w in imported.warnings)


def test_every_angle_of_the_frame_is_read(tmp_path):
    def turn(s):
        for k, v in (("x", "1280.5"), ("y", "-12.25"), ("z", "95"), ("rx", "3"), ("ry", "-4"), ("rz", "30")):
            s = re.sub(rf'(<Attribute Name="{k}" Unit="(?:mm|deg)"[^>]*><Value>)[^<]*', rf"\g<1>{v}", s, count=1)
        return s

    aml = _project(tmp_path, turn)
    product = import_aml(aml).task.product
    r, t = _frame_of(aml)
    assert t == pytest.approx([1.2805, -0.01225, 0.095])
    pts = np.concatenate([s.points_m for s in read_toolpath(CL).segments])
    np.testing.assert_allclose(product.points, pts @ r.T + t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(product.tool_dirs[0], r @ [0, 0, -1], atol=1e-12)


def test_the_process_values_come_from_the_process_and_the_feed_from_the_toolpath(imported):
    c = imported.task.process.cutting
    assert c.depth_of_cut_m == pytest.approx(1e-3) and c.width_of_cut_m == pytest.approx(4e-3) and c.teeth == 4
    assert c.spindle_speed_rpm == 1000 and c.spindle_direction == "cw" and c.milling_mode == "down"
    assert c.tool_diameter_m == pytest.approx(8e-3)  # TLDATA/MILL,8
    assert c.feed_rate_m_s == pytest.approx(300 / 60e3)  # FEDRAT/MMPM,300 (the plunges' 150 are links)
    assert imported.task.process.material.name == "S235JR"
    assert any("the feed is the toolpath's: 300 mm/min" in w for w in imported.warnings)


def test_process_values_win_over_the_toolpath_with_a_warning(tmp_path):
    def edit(s):
        s = _set(s, "SpindleSpeed", "1200")
        return s.replace('<Attribute Name="Material"', '<Attribute Name="FeedRate" Unit="mm/min" AttributeDataType='
                         '"xs:double"><Value>500</Value></Attribute>\n        <Attribute Name="ToolDiameter" Unit="mm" '
                         'AttributeDataType="xs:double"><Value>10</Value></Attribute>\n        <Attribute Name="Material"')

    imp = import_aml(_project(tmp_path, edit))
    c = imp.task.process.cutting
    assert c.spindle_speed_rpm == 1200 and c.tool_diameter_m == pytest.approx(0.010)
    assert c.feed_rate_m_s == pytest.approx(300 / 60e3)
    text = "\n".join(imp.warnings)
    assert re.search(r"toolpath\.aml:\d+: .*SpindleSpeed = 1200 1/min: used instead of the toolpath's SPINDL = 1000 rpm "
                     r"at contour_pocket\.cl:14", text)
    assert re.search(r"ToolDiameter = 10 mm: used instead of the toolpath.s tool diameter = 8 mm at contour_pocket\.cl:14",
                     text)
    assert re.search(r"FeedRate = 500 mm/min: not read: the feed is the toolpath's \(feed = 300 mm/min "
                     r"at contour_pocket\.cl:16", text)


def test_the_toolpath_may_leave_out_nothing_the_process_must_give(tmp_path):
    aml = _project(tmp_path, lambda s: re.sub(r'\s*<Attribute Name="NrToolTeeth".*?</Attribute>', "", s))
    with pytest.raises(AmlError, match=r"toolpath\.aml:\d+: MillingCell/MillingTask/Milling: attribute 'NrToolTeeth' "
                                       r"is missing \(and neither a process description nor the toolpath gives it\)"):
        import_aml(aml)


# ---- units ---------------------------------------------------------------------------------------------
INCH_CL = """TOOL PATH/SLOT,TOOL,EM
TLDATA/MILL,0.3150,0.0000,2.0000,0.0000,0.0000
SPINDL/RPM,1000,CLW
RAPID
GOTO/0.0000,0.0000,0.5000,0.0000000,0.0000000,1.0000000
FEDRAT/12.0000
GOTO/0.0000,0.0000,-0.0400
GOTO/1.0000,0.0000,-0.0400
GOTO/2.0000,0.5000,-0.0400
"""


def test_the_length_unit_comes_from_the_reference_when_the_file_states_none(tmp_path):
    imp = import_aml(_project(tmp_path, lambda s: _set(s, "LengthUnit", "inch"), lambda s: INCH_CL))
    product = imp.task.product
    assert product.toolpath.length_unit == "inch"
    r, t = _frame_of(tmp_path / "toolpath.aml")
    line, p = _first_cut(INCH_CL)
    assert product.lines[0] == line == 7
    np.testing.assert_allclose(product.points[0], r @ (p * 0.0254) + t, rtol=0, atol=1e-9)
    np.testing.assert_allclose(product.points[-1], r @ (np.array([2.0, 0.5, -0.04]) * 0.0254) + t, rtol=0, atol=1e-9)
    c = imp.task.process.cutting
    assert c.feed_rate_m_s == pytest.approx(12 * 0.0254 / 60) and c.tool_diameter_m == pytest.approx(0.315 * 0.0254)


def test_a_missing_or_contradicting_or_unknown_length_unit_is_reported(tmp_path):
    no_unit = _project(tmp_path, lambda s: re.sub(r'\s*<Attribute Name="LengthUnit".*?</Attribute>', "", s),
                       lambda s: INCH_CL)
    with pytest.raises(AmlError) as err:
        import_aml(no_unit)
    p = err.value.problems[0]
    assert p.file == str((tmp_path / "contour_pocket.cl").resolve()) and p.line is None
    assert "states no length unit" in p.message
    assert re.search(r"state it in the file or with the attribute LengthUnit on the ExternalDataReference at "
                     r"toolpath\.aml:\d+ \(mm or inch\)", p.message)

    against = _project(tmp_path, lambda s: _set(s, "LengthUnit", "inch"))
    with pytest.raises(AmlError) as err:
        import_aml(against)
    p = err.value.problems[0]
    assert (Path(p.file).name, p.line) == ("contour_pocket.cl", 4)
    assert re.search(r"the file is in mm, but the attribute LengthUnit at toolpath\.aml:\d+ gives 'inch'", p.message)

    unknown = _project(tmp_path, lambda s: _set(s, "LengthUnit", "cm"))
    with pytest.raises(AmlError, match=r"toolpath\.aml:\d+: .*ExternalInterface 'Toolpath'/Attribute 'LengthUnit': "
                                       r"value 'cm' is not a length unit of a toolpath \(mm or inch\)"):
        import_aml(unknown)


# ---- bundled robots ------------------------------------------------------------------------------------
def _same_resource(a, b):
    ka, kb = a.robot.kinematics, b.robot.kinematics
    for f in ("placements", "axes", "flange", "lower", "upper", "velocity"):
        np.testing.assert_array_equal(getattr(ka, f), getattr(kb, f))
    np.testing.assert_array_equal(a.robot.masses.masses_kg, b.robot.masses.masses_kg)
    np.testing.assert_array_equal(a.compliance.coefficients, b.compliance.coefficients)
    assert a.compliance.units == b.compliance.units
    np.testing.assert_array_equal(a.tool.flange_to_tcp, b.tool.flange_to_tcp)
    assert a.tool.name == b.tool.name and a.tool.mass_kg == b.tool.mass_kg
    np.testing.assert_array_equal(a.base_in_world, b.base_in_world)


def test_the_resource_is_the_bundled_robot(imported):
    _same_resource(imported.task.resource, load_resource("kuka_kr270_r2700_ultra", "spindle_across_a6"))
    assert imported.configuration == 2


def _square_with_bundled_robot(tmp_path: Path, robot_attrs: str) -> Path:
    """examples/square/square.aml with its robot element's data replaced by ``robot_attrs``."""
    for f in SQUARE.parent.glob("square_*"):
        shutil.copy(f, tmp_path / f.name)
    text = SQUARE.read_text()
    start = text.index('<InternalElement Name="KUKA KR 270 R2700 ultra"')
    body = text.index(">", start) + 1
    ppr = re.search(r'\s*<ExternalInterface Name="ProcessConnector"[^>]*/>', text[body:])
    end = text.index('<RoleRequirements RefBaseRoleClassPath="AutomationMLDMIRoleClassLib/DiscManufacturingEquipment/Robot"/>',
                     body)
    out = tmp_path / "square.aml"
    out.write_text(text[:body] + robot_attrs + ppr.group(0) + "\n        " + text[end:])
    return out


BUNDLED = ('\n        <Attribute Name="BundledRobot" AttributeDataType="xs:string"><Value>kuka_kr270_r2700_ultra</Value>'
           '</Attribute>\n        <Attribute Name="Configuration" AttributeDataType="xs:double"><Value>2</Value></Attribute>')


def test_an_edge_project_may_name_a_bundled_robot(tmp_path, caex3_schema):
    aml = _square_with_bundled_robot(tmp_path, BUNDLED)
    assert len(aml.read_text().splitlines()) < len(SQUARE.read_text().splitlines()) - 500  # the robot data
    assert caex3_schema.validate(etree.parse(str(aml))), caex3_schema.error_log
    imp = import_aml(aml)
    assert "urdf" not in imp.files and imp.configuration == 2
    assert_same_task(imp.task, import_aml(SQUARE).task)  # the square's robot data is the bundled robot's


def test_a_bundled_robot_takes_a_base_frame_and_a_tool_element(tmp_path):
    base = ('\n        <Attribute Name="BaseFrame">' + "".join(
        f'<Attribute Name="{k}" Unit="{u}" AttributeDataType="xs:double"><Value>{v}</Value></Attribute>'
        for k, u, v in (("x", "mm", 10), ("y", "mm", 0), ("z", "mm", 0), ("rx", "deg", 0), ("ry", "deg", 0),
                        ("rz", "deg", 90))) + "</Attribute>")
    tool = ('\n        <InternalElement Name="MySpindle" ID="t1"><Attribute Name="FlangeToTCP">' + "".join(
        f'<Attribute Name="{k}" Unit="{u}" AttributeDataType="xs:double"><Value>{v}</Value></Attribute>'
        for k, u, v in (("x", "mm", 0), ("y", "mm", 0), ("z", "mm", 300), ("rx", "deg", 0), ("ry", "deg", 0),
                        ("rz", "deg", 0))) + '</Attribute><Attribute Name="Mass" Unit="kg" AttributeDataType="xs:double">'
        '<Value>30</Value></Attribute><Attribute Name="CenterOfMass" Unit="mm"><Attribute Name="x" AttributeDataType='
        '"xs:double"><Value>0</Value></Attribute><Attribute Name="y" AttributeDataType="xs:double"><Value>0</Value>'
        '</Attribute><Attribute Name="z" AttributeDataType="xs:double"><Value>100</Value></Attribute></Attribute>'
        '<RoleRequirements RefBaseRoleClassPath="AutomationMLDMIRoleClassLib/DiscManufacturingEquipment/Tool"/>'
        '</InternalElement>')
    res = import_aml(_square_with_bundled_robot(tmp_path, BUNDLED + base + tool)).task.resource
    np.testing.assert_allclose(res.base_in_world[:3, 3], [0.010, 0, 0], atol=1e-15)
    np.testing.assert_allclose(res.base_in_world[:3, :3], [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-15)
    assert res.tool.name == "MySpindle" and res.tool.mass_kg == 30
    np.testing.assert_allclose(res.tool.flange_to_tcp[:3, 3], [0, 0, 0.3])


def test_a_wrong_bundled_robot_or_tool_is_reported(tmp_path):
    aml = _project(tmp_path, lambda s: _set(s, "BundledRobot", "kuka_kr270_r2700_ultr"))
    with pytest.raises(AmlError, match=r"toolpath\.aml:\d+: .*Attribute 'BundledRobot': value 'kuka_kr270_r2700_ultr' "
                                       r"is not a bundled robot; did you mean 'kuka_kr270_r2700_ultra'\?"):
        import_aml(aml)
    aml = _project(tmp_path, lambda s: _set(s, "Tool", "spindle_on_a7"))
    with pytest.raises(AmlError, match=r"Attribute 'Tool': the bundled robot kuka_kr270_r2700_ultra has no tool "
                                       r"'spindle_on_a7'; did you mean 'spindle_on_a6'\?"):
        import_aml(aml)


def test_a_bundled_robot_and_a_urdf_robot_are_refused(tmp_path):
    for f in SQUARE.parent.glob("square_*"):
        shutil.copy(f, tmp_path / f.name)
    text = SQUARE.read_text().replace('<Attribute Name="Configuration"', BUNDLED.strip() + '\n        <Attribute '
                                      'Name="Configuration"', 1)
    (tmp_path / "square.aml").write_text(text)
    with pytest.raises(AmlError, match=r"Attribute 'BundledRobot': names a bundled robot, and .*KUKA KR 270 R2700 ultra "
                                       r"at line \d+ describes one by its URDF: give one robot"):
        import_aml(tmp_path / "square.aml")


# ---- errors --------------------------------------------------------------------------------------------
def test_a_missing_toolpath_file_is_reported(tmp_path):
    aml = _project(tmp_path)
    (tmp_path / "contour_pocket.cl").unlink()
    with pytest.raises(AmlError, match=r"toolpath\.aml:\d+: MillingCell/MillingTask/Part/ExternalInterface 'Toolpath': "
                                       r"refURI names .*contour_pocket\.cl, which does not exist"):
        import_aml(aml)


POINTS_CSV = "x_mm,y_mm,z_mm\n0,0,-1\n20,0,-1\n40,10,-1\n"  # no feed column


def _csv_project(tmp_path: Path, feed_rate: str | None) -> Path:
    """The example with its toolpath replaced by POINTS_CSV and, if given, a FeedRate (mm/min) on the Process."""
    def edit(s):
        s = s.replace("<Value>contour_pocket.cl</Value>", "<Value>points.csv</Value>").replace(
            "<Value>text/x-apt</Value>", "<Value>text/csv</Value>")
        if feed_rate is not None:
            s = s.replace('<Attribute Name="Material"', '<Attribute Name="FeedRate" Unit="mm/min" AttributeDataType='
                          f'"xs:double"><Value>{feed_rate}</Value></Attribute>\n        <Attribute Name="Material"')
        return s.replace('<Attribute Name="Material"', '<Attribute Name="ToolDiameter" Unit="mm" AttributeDataType='
                         '"xs:double"><Value>10</Value></Attribute>\n        <Attribute Name="Material"', 1)

    (tmp_path / "points.csv").write_text(POINTS_CSV)
    return _project(tmp_path, edit)


def test_a_point_list_without_a_feed_column_moves_at_the_process_feed_rate(tmp_path):
    imp = import_aml(_csv_project(tmp_path, "500"))
    feed_m_s = 500 / 60 / 1000  # 500 mm/min
    assert imp.task.process.cutting.feed_rate_m_s == pytest.approx(feed_m_s, rel=1e-12)
    seg = imp.task.product.toolpath.segments
    assert len(seg) == 1 and np.allclose(seg[0].feed_m_s[1:], feed_m_s, rtol=1e-12, atol=0)
    text = "\n".join(imp.warnings)
    assert re.search(r"toolpath\.aml:\d+: .*FeedRate = 500 mm/min: the feed of every move of points\.csv, which has no "
                     r"feed column", text), text
    assert "not read" not in text and "the feed is the toolpath's" not in text


def test_a_point_list_without_a_feed_column_moves_at_the_process_descriptions_feed_rate(tmp_path):
    """The FeedRate of the Listing-1 file the Process references counts as its attribute does."""
    aml = _csv_project(tmp_path, None)
    (tmp_path / "milling.xml").write_text('<?xml version="1.0"?>\n<Process name="Milling" type="Milling">\n'
                                          '  <Parameter name="FeedRate" unit="mm/min" default="240"/>\n</Process>\n')
    ref = ('<ExternalInterface Name="Description" ID="0b7c8a5e-3f0e-4c59-9f51-6d6f3f2e0a11" RefBaseClassPath='
           '"AutomationMLInterfaceClassLib/AutomationMLBaseInterface/ExternalDataConnector/ExternalDataReference">'
           '<Attribute Name="refURI" AttributeDataType="xs:anyURI"><Value>milling.xml</Value></Attribute>'
           '<Attribute Name="MIMEType" AttributeDataType="xs:string"><Value>text/xml</Value></Attribute>'
           '</ExternalInterface>\n        <ExternalInterface Name="ProductConnector"')
    text = aml.read_text()
    assert text.count('<ExternalInterface Name="ProductConnector"') == 1
    aml.write_text(text.replace('<ExternalInterface Name="ProductConnector"', ref))
    imp = import_aml(aml)
    assert imp.task.process.cutting.feed_rate_m_s == pytest.approx(240 / 60 / 1000, rel=1e-12)
    assert any(re.search(r"milling\.xml:3: .*FeedRate = 240 mm/min: the feed of every move of points\.csv", w)
               for w in imp.warnings), imp.warnings


def test_a_point_list_without_a_feed_column_or_feed_rate_names_the_attribute_to_give(tmp_path):
    with pytest.raises(AmlError) as err:
        import_aml(_csv_project(tmp_path, None))
    p = err.value.problems[0]
    assert (p.file, p.line) == (str((tmp_path / "points.csv").resolve()), 1)
    assert p.message == ("x_mm,y_mm,z_mm: no feed column (feed_mm_min, feed_in_min, feed_mm_s): add one, or give the "
                         "process 'Milling' a FeedRate (one feed for all moves; the attribute or the parameter of its "
                         "process description)")
    for bad, said in (("0", "FeedRate = 0 mm/min: must be greater than zero: it is the feed of every move of points.csv"),
                      ("fast", "value 'fast' is not a number")):
        with pytest.raises(AmlError) as err:
            import_aml(_csv_project(tmp_path, bad))
        assert len(err.value.problems) == 1, err.value.problems
        assert re.fullmatch(r".*toolpath\.aml:\d+: MillingCell/MillingTask/Milling/Attribute 'FeedRate': " + re.escape(said),
                            str(err.value)), str(err.value)


def test_a_bad_cl_line_comes_through_with_its_file_and_line(tmp_path):
    bad = lambda s: s.replace("GOTO/20.0000,-30.0000,-1.0000\n", "GOTO/20.0000,-30.0000\n", 1)  # noqa: E731
    cl_text = bad(CL.read_text())
    with pytest.raises(InputError) as own:
        read_toolpath(text=cl_text, source="contour_pocket.cl")
    assert own.value.field == "contour_pocket.cl:20"
    with pytest.raises(AmlError) as err:
        import_aml(_project(tmp_path, cl=bad))
    p = err.value.problems[0]
    assert (p.file, p.line) == (str((tmp_path / "contour_pocket.cl").resolve()), 20)
    assert p.message == f"GOTO/20.0000,-30.0000: {own.value.problem}"
    assert str(err.value).startswith(f"{tmp_path.resolve()}/contour_pocket.cl:20: GOTO/20.0000,-30.0000: GOTO needs 3 or 6")


def test_edges_and_a_toolpath_on_one_product_are_refused(tmp_path):
    for f in SQUARE.parent.glob("square_*"):
        shutil.copy(f, tmp_path / f.name)
    shutil.copy(CL, tmp_path / CL.name)
    ref = ('<ExternalInterface Name="Toolpath" ID="tp1" RefBaseClassPath="AutomationMLInterfaceClassLib/AutomationML'
           'BaseInterface/ExternalDataConnector/ExternalDataReference"><Attribute Name="refURI" AttributeDataType='
           '"xs:anyURI"><Value>contour_pocket.cl</Value></Attribute></ExternalInterface>\n        ')
    text = SQUARE.read_text().replace('<ExternalInterface Name="ProcessConnector"', ref + '<ExternalInterface '
                                      'Name="ProcessConnector"', 1)
    (tmp_path / "square.aml").write_text(text)
    with pytest.raises(AmlError, match=r"square\.aml:\d+: MillingCell/MillingTask/Workpiece: has both milling edges "
                                       r"\(4, the first 'A-B' at line \d+\) and a toolpath \(ExternalInterface "
                                       r"'Toolpath' at line \d+\): a product's path is given one way"):
        import_aml(tmp_path / "square.aml")


def test_a_missing_frame_or_an_upward_tool_is_reported(tmp_path):
    aml = _project(tmp_path, lambda s: re.sub(r'\s*<Attribute Name="Frame".*?\n        </Attribute>', "", s, flags=re.S))
    with pytest.raises(AmlError, match=r"MillingCell/MillingTask/Part: attribute 'Frame' is missing: where the "
                                       r"toolpath's origin is in the world"):
        import_aml(aml)
    aml = _project(tmp_path, lambda s: re.sub(r'(<Attribute Name="rx" Unit="deg"[^>]*><Value>)0', r"\g<1>180", s))
    with pytest.raises(AmlError, match=r"Attribute 'Frame': the tool points upward in the world \(z component 1 > 0.1 "
                                       r"at contour_pocket\.cl:14\).*AllowUpwardTool = true"):
        import_aml(aml)


# ---- zipped projects and the command line --------------------------------------------------------------
def test_a_zipped_project_carries_the_toolpath_and_gives_the_same_task(imported):
    data = zip_project(AML)
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        assert sorted(zf.namelist()) == ["contour_pocket.cl", "toolpath.aml"]
        assert zf.read("contour_pocket.cl") == CL.read_bytes()
    task, ref = load_project(data, "application/zip"), imported.task
    assert task.name == ref.name and task.configuration == ref.configuration
    assert task.product.toolpath.source == ref.product.toolpath.source == "contour_pocket.cl"
    for f in ("points", "tool_dirs", "k_nodes", "part_in_world"):
        np.testing.assert_array_equal(getattr(task.product, f), getattr(ref.product, f))
    assert task.process.cutting == ref.process.cutting and task.process.material == ref.process.material
    _same_resource(task.resource, ref.resource)


def test_the_command_line_plans_the_example(tmp_path):
    cmd = [sys.executable, "-m", "stiffmill.plugin.cli", "plan", "examples/toolpath/toolpath.aml", "--out",
           str(tmp_path), "--dalpha-step-deg", "5"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=REPO)
    assert run.returncode == 0, run.stderr
    plan = json.loads((tmp_path / "plan.json").read_text())
    tp = plan["task"]["toolpath"]
    assert tp["operations"] == ["CONTOUR", "POCKET"] and tp["source"] == "contour_pocket.cl"
    assert tp["part_frame_mm_deg"] == pytest.approx([1300, 0, 100, 90, 0, 0], abs=1e-9)


def test_an_aml_toolpath_project_gives_each_operation_its_own_process(tmp_path):
    """Without ToolDiameter and SpindleSpeed in the AML Process, each operation cuts with the cutter and
    spindle its own TLDATA/SPINDL state; with them, the project's values hold for all operations."""
    import re
    import shutil

    from stiffmill.aml.ppr import import_aml

    src = Path(__file__).resolve().parents[2] / "examples" / "toolpath"
    shutil.copytree(src, tmp_path / "p")
    cl = (tmp_path / "p" / "contour_pocket.cl")
    text = cl.read_text()
    # the pocket with a 6 mm cutter at 2000 rpm
    pocket = text.index("TOOL PATH/POCKET")
    text = text[:pocket] + re.sub(r"TLDATA/MILL,[0-9.]+", "TLDATA/MILL,6.0000", text[pocket:], count=1)
    text = text[:pocket] + re.sub(r"SPINDL/RPM,[0-9.]+", "SPINDL/RPM,2000", text[pocket:], count=1)
    cl.write_text(text)
    aml = tmp_path / "p" / "toolpath.aml"
    task = import_aml(aml).task
    ops = {task.product.toolpath.segments[i].operation: p for i, p in enumerate(task.segment_processes)}
    assert len(task.segment_processes) == task.product.n
    given = aml.read_text()
    if 'Name="ToolDiameter"' in given:  # the example's project gives the cutter: it holds everywhere
        assert ops["POCKET"].cutting.tool_diameter_m == ops["CONTOUR"].cutting.tool_diameter_m
    stripped = re.sub(r'<Attribute Name="(ToolDiameter|SpindleSpeed)"[^>]*?(/>|>.*?</Attribute>)', "", given, flags=re.S)
    aml.write_text(stripped)
    task = import_aml(aml).task
    ops = {task.product.toolpath.segments[i].operation: p for i, p in enumerate(task.segment_processes)}
    assert ops["POCKET"].cutting.tool_diameter_m == pytest.approx(0.006)
    assert ops["POCKET"].cutting.spindle_speed_rpm == 2000
    assert ops["CONTOUR"].cutting.tool_diameter_m != pytest.approx(0.006)


def test_a_width_of_cut_is_clamped_to_each_operations_cutter_as_on_the_command_line(tmp_path):
    """The example's POCKET cut with a 20 mm cutter, its CONTOUR with the 8 mm one: a WidthOfCut of 12 mm
    is the 8 mm cutter's full slot (said so) and 12 mm on the 20 mm cutter; one of 25 mm is each cutter's
    full slot, not an error against the cutter the project's process was built with (as the command line
    clamps it); without a WidthOfCut each operation cuts a full slot of its own cutter."""
    def pocket_20(cl):
        head, pocket = cl.split("TOOL PATH/POCKET", 1)
        return head + "TOOL PATH/POCKET" + pocket.replace("TLDATA/MILL,8.0000", "TLDATA/MILL,20.0000", 1)

    cases = (("12", {"CONTOUR": 0.008, "POCKET": 0.012}, ["CONTOUR"]),
             ("25", {"CONTOUR": 0.008, "POCKET": 0.020}, ["CONTOUR", "POCKET"]),  # wider than every cutter
             (None, {"CONTOUR": 0.008, "POCKET": 0.020}, []))
    for width, expected, noted in cases:
        aml = (lambda s: _set(s, "WidthOfCut", width)) if width else (
            lambda s: re.sub(r'\s*<Attribute Name="WidthOfCut"[^>]*><Value>[^<]*</Value></Attribute>', "", s))
        imp = import_aml(_project(tmp_path, aml=aml, cl=pocket_20))
        task = imp.task
        got = {s.operation: p.cutting.width_of_cut_m for s, p in zip(task.product.toolpath.segments, task.segment_processes)}
        assert got == pytest.approx(expected), width
        assert {s.operation: p.cutting.tool_diameter_m for s, p in zip(task.product.toolpath.segments,
                                                                       task.segment_processes)} == pytest.approx(
            {"CONTOUR": 0.008, "POCKET": 0.020})
        clamped = [str(w) for w in imp.warnings if "more than its" in str(w)]
        assert [re.search(r"operation '(\w+)'", w).group(1) for w in clamped] == noted, clamped
