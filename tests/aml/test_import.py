"""The AML importer: the bundled project, CAEX 2.15 and 3.0, and bad input named by file, line and element."""
from __future__ import annotations

import re
import shutil
from dataclasses import replace

import numpy as np
import pytest

from stiffmill.adapters.resource_files import load_resource
from stiffmill.aml.errors import AmlError
from stiffmill.aml.ppr import import_aml
from stiffmill.core import CuttingParameters, Edge, MillingTask, ProcessModel, ProductModel, material
from stiffmill.core.process import FrameConstraint, ProcessFrameConstraints

from .conftest import assert_same_task, shared_file


def paper_square_in_code() -> MillingTask:
    """The paper's experiment (Section 6.2), written out here independently of the example's files."""
    z = 0.099  # 1 mm below the block's top face at 100 mm
    a, b, c, d = (1.257, -0.043, z), (1.343, -0.043, z), (1.343, 0.043, z), (1.257, 0.043, z)
    down = (0.0, 0.0, -1.0)
    edges = tuple(Edge(np.array(p), np.array(q), np.array(down), name=n)
                  for p, q, n in ((a, b, "A-B"), (b, c, "B-C"), (c, d, "C-D"), (d, a, "D-A")))
    cutting = CuttingParameters(spindle_speed_rpm=1000, feed_rate_m_s=0.005, depth_of_cut_m=0.001, teeth=4,
                                tool_diameter_m=0.008)
    frame = ProcessFrameConstraints(A=FrameConstraint("A", "Range", 0.0, -np.pi, np.pi))
    process = ProcessModel(cutting, material("ST-37"), frame)
    return MillingTask(ProductModel(edges, 100.0), process, load_resource())


def test_the_example_imports_as_the_paper_task(project):
    imp = import_aml(project)
    assert imp.configuration == 2
    assert_same_task(imp.task, paper_square_in_code())
    wp = imp.task.product.workpiece
    np.testing.assert_allclose(wp.bounds, [[1.2, -0.1, 0.0], [1.4, 0.1, 0.1]])
    assert len(wp.triangles) == 12
    assert sorted(imp.files) == ["geometry", "process", "urdf"]
    # Table A1 is kept as given, in its frames
    np.testing.assert_allclose(imp.task.resource.robot.masses.table_com_m[1] * 1e3, [431.54, 2.8, -235.73])


def test_the_example_matches_its_json_task(project, square):
    assert_same_task(import_aml(project).task, square.task)


def _copy_project(project, tmp_path):
    for f in project.parent.glob("square*"):
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / project.name


def to_caex_215(text: str) -> str:
    """The same project in CAEX 2.15 form: no namespace, 2.15 link syntax, no 3.0-only header."""
    ids = {}
    for m in re.finditer(r'<InternalElement Name="([^"]*)" ID="([^"]*)"', text):
        ids[m.group(2)] = m.group(1)
    # interface IDs -> ElementID:InterfaceName
    owner_of = {}
    current = []
    for line in text.splitlines():
        m = re.search(r'<InternalElement Name="[^"]*" ID="([^"]*)"', line)
        if m:
            current.append(m.group(1))
        m = re.search(r'<ExternalInterface Name="([^"]*)" ID="([^"]*)"', line)
        if m and current:
            owner_of[m.group(2)] = f"{current[-1]}:{m.group(1)}"
        if "</InternalElement>" in line and current:
            current.pop()
    out = text.replace(' xmlns="http://www.dke.de/CAEX"', "").replace('SchemaVersion="3.0"', 'SchemaVersion="2.15"')
    out = re.sub(r'xsi:schemaLocation="[^"]*"', 'xsi:noNamespaceSchemaLocation="CAEX_ClassModel_V2.15.xsd"', out)
    out = re.sub(r"\s*<SourceDocumentInformation[^>]*/>", "", out)
    out = re.sub(r"\s*<SuperiorStandardVersion>[^<]*</SuperiorStandardVersion>", "", out)
    for iid, side in owner_of.items():
        out = out.replace(f'RefPartnerSideA="{iid}"', f'RefPartnerSideA="{side}"').replace(
            f'RefPartnerSideB="{iid}"', f'RefPartnerSideB="{side}"')
    return out


def test_caex_215_form_imports_the_same(project, tmp_path):
    aml = _copy_project(project, tmp_path)
    old = tmp_path / "square_215.aml"
    old.write_text(to_caex_215(aml.read_text()))
    imp = import_aml(old)
    from stiffmill.aml.caex import parse_caex

    assert parse_caex(old).version == "2.15"
    assert_same_task(imp.task, import_aml(aml).task)
    assert imp.warnings == []  # a clean 2.15 file: no version warning, no unresolved class or link
    xsd = shared_file("schema/CAEX_ClassModel_V2.15.xsd")  # None only in a clone without ../shared
    if xsd is not None:
        from lxml import etree

        assert etree.XMLSchema(etree.parse(str(xsd))).validate(etree.parse(str(old)))


def _mutated(project, tmp_path, old, new, count=1):
    aml = _copy_project(project, tmp_path)
    text = aml.read_text()
    assert old in text
    aml.write_text(text.replace(old, new, count))
    return aml


@pytest.mark.parametrize("old, new, message", [
    ('<Attribute Name="ToolDiameter" Unit="mm"', '<Attribute Name="ToolDiam" Unit="mm"', "'ToolDiameter' is missing"),
    ('Unit="mm"', 'Unit="furlong"', "unknown unit 'furlong'"),
    ('<Attribute Name="Mass" Unit="kg"', '<Attribute Name="Mass" Unit="mm"', "unit 'mm' is a length, but a mass is expected"),
    ('<Attribute Name="ToolDiameter" Unit="mm"', '<Attribute Name="ToolDiameter"',
     "Attribute 'ToolDiameter': has no unit: a length needs one (cm, in, inch, m, mm, um, µm)"),
    ("<Value>S235JR</Value>", "<Value>Unobtainium</Value>", "unknown material"),
    ("<Value>square_robot.urdf</Value>", "<Value>../../etc/passwd.urdf</Value>", "outside the project folder"),
    ("<Value>square_robot.urdf</Value>", "<Value>http://example.invalid/robot.urdf</Value>", "not a local file"),
    ("<Value>square_robot.urdf</Value>", "<Value>missing.urdf</Value>", "does not exist"),
    ('<Attribute Name="Configuration" AttributeDataType="xs:double">\n          <Value>2</Value>',
     '<Attribute Name="Configuration" AttributeDataType="xs:double">\n          <Value>9</Value>', "KUKA Status"),
    ("<Value>N.mm</Value>", "<Value>lbf.in</Value>", "torque_unit = 'lbf.in'"),
    ("<Value>deg</Value>", "<Value>grad</Value>", "deflection_unit = 'grad'"),
    ('<Attribute Name="DeflectionUnit"', '<Attribute Name="DeflUnit"', "'DeflectionUnit' is missing"),
    ("<Value>mechanistic</Value>", "<Value>magic</Value>", "force_model = 'magic'"),
    ('<Attribute Name="ForceModel" AttributeDataType="xs:string">',
     '<Attribute Name="CuttingCoefficients"><Attribute Name="kc1_1" Unit="N/mm^2"><Value>1800</Value></Attribute>'
     '<Attribute Name="mc"><Value>0.2</Value></Attribute>'
     '<Attribute Name="RadialRatio"><Value>-0.3</Value></Attribute></Attribute>'
     '<Attribute Name="ForceModel" AttributeDataType="xs:string">', "radial_ratio = -0.3"),
])
def test_bad_projects_name_file_line_and_element(project, tmp_path, old, new, message):
    aml = _mutated(project, tmp_path, old, new)
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    text = str(exc.value) + " ".join(str(p) for p in exc.value.problems)
    assert message in text
    p = exc.value.problems[0]
    assert p.file == str(aml)
    assert isinstance(exc.value, ValueError)


def test_problems_are_collected_not_stopped_at(project, tmp_path):
    aml = _mutated(project, tmp_path, 'Unit="mm"', 'Unit="parsec"', count=-1)
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert len(exc.value.problems) > 10
    assert all(p.line and p.path for p in exc.value.problems)


@pytest.mark.parametrize("text, message", [
    ("<CAEXFile><Unclosed></CAEXFile>", "not well-formed"),
    ('<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;">]>'
     '<CAEXFile SchemaVersion="2.15">&lol2;</CAEXFile>', "document type declaration"),
    ('<?xml version="1.0"?><!DOCTYPE x [<!ENTITY xxe SYSTEM "file:///etc/passwd">]><CAEXFile>&xxe;</CAEXFile>',
     "document type declaration"),
    ("<NotCaex/>", "not a CAEX file"),
    ('<CAEXFile SchemaVersion="2.15" FileName="x"><InstanceHierarchy Name="I"/></CAEXFile>', "holds no milling task"),
])
def test_hostile_and_broken_xml(tmp_path, text, message):
    f = tmp_path / "bad.aml"
    f.write_text(text)
    with pytest.raises(AmlError, match=message):
        import_aml(f)


def test_a_billion_laughs_is_refused_quickly(tmp_path):
    import time

    ents = "".join(f'<!ENTITY e{i} "{"&e%d;" % (i - 1) * 10 if i else "ha"}">' for i in range(10))
    f = tmp_path / "bomb.aml"
    f.write_text(f'<?xml version="1.0"?><!DOCTYPE b [{ents}]><CAEXFile>&e9;</CAEXFile>')
    t0 = time.perf_counter()
    with pytest.raises(AmlError, match="document type declaration"):
        import_aml(f)
    assert time.perf_counter() - t0 < 5.0


def test_size_limit(tmp_path, monkeypatch):
    import stiffmill.aml.caex as caex

    monkeypatch.setattr(caex, "MAX_BYTES", 100)
    f = tmp_path / "big.aml"
    f.write_text("<CAEXFile>" + " " * 200 + "</CAEXFile>")
    with pytest.raises(AmlError, match="byte limit"):
        import_aml(f)


def test_listing_1_units_are_kept_honest(project, tmp_path):
    aml = _copy_project(project, tmp_path)
    proc = tmp_path / "square_process.xml"
    proc.write_text(proc.read_text().replace('name="DeepCut" unit="mm"', 'name="DeepCut" unit="mm/min"'))
    with pytest.raises(AmlError, match="DeepCut.*a speed, but a length is expected") as exc:
        import_aml(aml)
    assert exc.value.problems[0].file == str(proc)


def test_attributes_must_agree_with_the_process_description(project, tmp_path):
    aml = _copy_project(project, tmp_path)
    text = aml.read_text().replace('<Attribute Name="ToolDiameter"',
                                   '<Attribute Name="SpindleSpeed" AttributeDataType="xs:double" Unit="1/min">'
                                   '<Value>1200</Value></Attribute><Attribute Name="ToolDiameter"', 1)
    aml.write_text(text)
    with pytest.raises(AmlError, match="contradicts"):
        import_aml(aml)


def test_process_attributes_without_a_listing_file(project, tmp_path):
    """The process given as AML attributes only (no Listing-1 file) imports to the same task."""
    from stiffmill.aml.export import export_aml

    task = import_aml(project).task
    out = export_aml(task, 2, tmp_path, "inline", process_file=False)
    assert not (tmp_path / "inline_process.xml").exists()
    assert_same_task(import_aml(out).task, task)
    assert replace(task, name="x").name == "x"


def test_a_urdf_with_entities_is_refused(project, tmp_path):
    aml = _copy_project(project, tmp_path)
    urdf = tmp_path / "square_robot.urdf"
    text = urdf.read_text().replace("<?xml version='1.0' encoding='UTF-8'?>",
                                    '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY x SYSTEM "file:///etc/passwd">]>')
    assert "DOCTYPE" in text
    urdf.write_text(text)
    with pytest.raises(AmlError, match="document type declaration") as exc:
        import_aml(aml)
    assert exc.value.problems[0].file == str(urdf)


def test_cutting_coefficients_in_aml(project, tmp_path):
    aml = _mutated(project, tmp_path, '<Attribute Name="ForceModel" AttributeDataType="xs:string">',
                   '<Attribute Name="CuttingCoefficients"><Attribute Name="kc1_1" Unit="MPa"><Value>1800</Value></Attribute>'
                   '<Attribute Name="mc"><Value>0.2</Value></Attribute>'
                   '<Attribute Name="RadialRatio"><Value>0.3</Value></Attribute></Attribute>'
                   '<Attribute Name="ForceModel" AttributeDataType="xs:string">')
    m = import_aml(aml).task.process.material
    assert (m.kc1_1_n_mm2, m.mc, m.radial_ratio, m.axial_ratio) == pytest.approx((1800, 0.2, 0.3, 0.0))
    assert "CuttingCoefficients" in m.source


def test_cutting_coefficients_left_out_come_from_the_material_table(project, tmp_path):
    partial = ('<Attribute Name="CuttingCoefficients"><Attribute Name="RadialRatio"><Value>0.5</Value></Attribute>'
               '</Attribute><Attribute Name="ForceModel" AttributeDataType="xs:string">')
    aml = _mutated(project, tmp_path, '<Attribute Name="ForceModel" AttributeDataType="xs:string">', partial)
    m = import_aml(aml).task.process.material
    assert (m.name, m.kc1_1_n_mm2, m.mc, m.radial_ratio) == ("S235JR", pytest.approx(1780.0), 0.17, 0.5)
    # a material the table does not know needs all of them: the error names the attribute and the material
    text = aml.read_text().replace("<Value>S235JR</Value>", "<Value>Unobtainium</Value>")
    aml.write_text(text)
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    msg = " ".join(str(p) for p in exc.value.problems)
    assert "'kc1_1' is missing" in msg and "'Unobtainium' is not in the material table" in msg
    assert exc.value.problems[0].file == str(aml) and exc.value.problems[0].line
