"""Bad input in AML projects: URDF encodings, absurd values, warnings, errors where the value was written,
urdfdom's stderr, and what `stiffmill plan` makes of them (one line, exit 2, nothing written)."""
from __future__ import annotations

import re
import shutil

import pytest

from stiffmill.aml.errors import AmlError
from stiffmill.aml.inspect import inspect_aml
from stiffmill.aml.ppr import import_aml

from .conftest import REPO, assert_same_task, shared_file

URDF_DECL = b"<?xml version='1.0' encoding='UTF-8'?>"


def _copy(project, tmp_path):
    for f in project.parent.glob("square*"):
        shutil.copy(f, tmp_path / f.name)
    return tmp_path / project.name


def _edit(path, *pairs, count=1):
    """Replace text in a file, as bytes (old and new may be str or bytes)."""
    data = path.read_bytes()
    for old, new in zip(pairs[::2], pairs[1::2]):
        old = old.encode() if isinstance(old, str) else old
        new = new.encode() if isinstance(new, str) else new
        assert old in data, old
        data = data.replace(old, new, count)
    path.write_bytes(data)


def _problems(exc) -> str:
    return " | ".join(str(p) for p in exc.value.problems)


# ---- 1. URDF encodings --------------------------------------------------------------------------------

def test_a_urdf_in_iso_8859_1_imports_as_declared(project, tmp_path):
    aml = _copy(project, tmp_path)
    urdf = tmp_path / "square_robot.urdf"
    _edit(urdf, URDF_DECL, b'<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- Roboter f\xfcr Fr\xe4sen -->',
          b'<robot name="KUKA KR 270 R2700 ultra">', b'<robot name="KUKA KR 270 R2700 ultra (Fr\xe4se)">')
    assert b"\xe4" in urdf.read_bytes()
    imp = import_aml(aml)
    assert_same_task(imp.task, import_aml(project).task)


def test_a_urdf_in_utf_16_with_a_bom_imports(project, tmp_path):
    aml = _copy(project, tmp_path)
    urdf = tmp_path / "square_robot.urdf"
    text = urdf.read_text(encoding="utf-8").replace("encoding='UTF-8'", "encoding='UTF-16'")
    urdf.write_bytes(text.replace("<robot name=\"KUKA", "<!-- \u00e4\u00f6\u00fc -->\n<robot name=\"KUKA", 1)
                     .encode("utf-16"))
    assert_same_task(import_aml(aml).task, import_aml(project).task)


def test_a_urdf_whose_bytes_are_not_its_declared_encoding_is_a_clear_error(project, tmp_path):
    aml = _copy(project, tmp_path)
    urdf = tmp_path / "square_robot.urdf"
    _edit(urdf, b'<robot name="KUKA KR 270 R2700 ultra">', b'<!-- f\xfcr -->\n<robot name="KUKA KR 270 R2700 ultra">')
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    p = exc.value.problems[0]
    assert p.file == str(urdf) and p.line == 2
    assert "not in the encoding its XML declaration names, UTF-8" in p.message and "ISO-8859-1" in p.message


# ---- 2 and 4. absurd values, named where they were written, in the user's unit ---------------------------

@pytest.mark.parametrize("file, old, new, at, message", [
    ("square_process.xml", 'name="DeepCut" unit="mm" default="1"', 'name="DeepCut" unit="mm" default="1e300"',
     "square_process.xml:5", "DeepCut = 1e300 mm: outside the plausible range 0.001..100 mm of the depth of cut"),
    ("square_process.xml", 'name="DeepCut" unit="mm" default="1"', 'name="DeepCut" unit="mm" default="2000"',
     "square_process.xml:5", "DeepCut = 2000 mm: outside the plausible range 0.001..100 mm"),
    ("square_process.xml", 'name="SpindleSpeed" unit="1/min" default="1000"',
     'name="SpindleSpeed" unit="1/min" default="1e300"',
     "square_process.xml:3", "SpindleSpeed = 1e300 1/min: outside the plausible range 1..100,000 rpm"),
    ("square_process.xml", 'name="NrToolTeeth" default="4"', 'name="NrToolTeeth" default="1e12"',
     "square_process.xml:6", "NrToolTeeth = 1e12: outside the plausible range 1..100 of the number of teeth"),
    ("square_process.xml", 'name="FeedRate" unit="mm/min" default="300"',
     'name="FeedRate" unit="mm/min" default="300000"',
     "square_process.xml:4", "FeedRate = 300000 mm/min: that is 5000 mm/s, outside the plausible range 0.01..2000 mm/s"),
    ("square_process.xml", 'name="FeedRate" unit="mm/min" default="300"',
     'name="FeedRate" unit="mm/min" default="300" max="200"', "square_process.xml:4",
     "FeedRate = 300 mm/min: is above the file's own max = 200"),
    ("square.aml", '<Attribute Name="ToolDiameter" Unit="mm" AttributeDataType="xs:double">\n          <Value>8</Value>',
     '<Attribute Name="ToolDiameter" Unit="mm" AttributeDataType="xs:double">\n          <Value>1e300</Value>',
     "square.aml:230", "Attribute 'ToolDiameter': ToolDiameter = 1e300 mm: outside the plausible range 0.1..200 mm"),
    ("square.aml", '<Attribute Name="ToolDiameter" Unit="mm"',
     '<Attribute Name="WidthOfCut" Unit="mm"><Value>9</Value></Attribute><Attribute Name="ToolDiameter" Unit="mm"',
     "square.aml:230", "WidthOfCut = 9 mm: a_e = 9 mm is wider than the tool diameter d = 8 mm"),
    ("square.aml", '<Value>-1</Value>\n            </Attribute>\n          </Attribute>\n          <RoleRequirements',
     '<Value>1</Value>\n            </Attribute>\n          </Attribute>\n          <RoleRequirements',
     "square.aml:64", "ToolDirection = (0, 0, 1): the tool points upward"),
    ("square.aml", "<Value>1343</Value>", "<Value>1257.005</Value>",
     "square.aml:27", "A-B: milling edge 1 of 4 is 0.005 mm long (StartPoint (1257.0000000000002, -43, 99) mm to "
                      "EndPoint (1257.005, -43, 99) mm), outside the plausible range 0.01 mm..20 m"),
    ("square.aml", '<Attribute Name="EdgeNormalisation" AttributeDataType="xs:double">\n          <Value>100</Value>',
     '<Attribute Name="EdgeNormalisation" AttributeDataType="xs:double">\n          <Value>1e12</Value>',
     "square.aml:12", "EdgeNormalisation = 1e12: outside the plausible range 0.1..10,000"),
    ("square.aml", "<Value>40.2</Value>", "<Value>40200</Value>",
     "square.aml:816", "Mass = 40200 kg: outside the plausible range 0..2000 kg of the tool mass"),
    ("square.aml", "<Value>1343</Value>", "<Value>1300</Value>",  # A-B ends 43 mm before B-C starts
     "square.aml:77", "B-C: edge 2 of 4 'B-C'.start = (1343, -43, 99) mm: is 43.000 mm from the end of edge 1 of 4 "
                      "'A-B': a milling path must be continuous"),
    ("square.aml", "<Value>1343</Value>", "<Value></Value>",
     "square.aml:43", "Attribute 'x': value is empty: a number is needed"),
])
def test_absurd_values_are_refused_where_they_were_written(project, tmp_path, file, old, new, at, message):
    aml = _copy(project, tmp_path)
    _edit(tmp_path / file, old, new)
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert len(exc.value.problems) == 1, _problems(exc)
    p = exc.value.problems[0]
    assert f"{p.file}:{p.line}".endswith(at), str(p)
    assert message in str(p)
    assert "array(" not in str(p) and "np.float" not in str(p)
    assert "\n" not in str(exc.value)


def test_the_upward_tool_error_says_how_to_allow_it(project, tmp_path):
    aml = _copy(project, tmp_path)
    up = ('<Value>1</Value>\n            </Attribute>\n          </Attribute>\n          <RoleRequirements '
          'RefBaseRoleClassPath="StiffmillRoleClassLib/MillingEdge"/>\n        </InternalElement>\n        '
          '<InternalElement Name="B-C"')
    _edit(aml, up.replace("<Value>1</Value>", "<Value>-1</Value>"), up)
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    text = str(exc.value.problems[0])
    assert "A-B/Attribute 'ToolDirection'" in text and "milling edge 1 of 4" in text
    assert "AllowUpwardTool = true" in text


@pytest.mark.parametrize("where", ["edge", "product"])
def test_an_upward_tool_is_accepted_when_allowed(project, tmp_path, where):
    aml = _copy(project, tmp_path)
    _edit(aml, '<Value>-1</Value>\n            </Attribute>\n          </Attribute>\n          <RoleRequirements',
          '<Value>1</Value>\n            </Attribute>\n          </Attribute>\n          <RoleRequirements')
    flag = '<Attribute Name="AllowUpwardTool" AttributeDataType="xs:boolean"><Value>true</Value></Attribute>'
    if where == "edge":
        _edit(aml, '<InternalElement Name="A-B" ID="bf30f383-5fd8-55c1-aebe-47b7dcf84b62">',
              '<InternalElement Name="A-B" ID="bf30f383-5fd8-55c1-aebe-47b7dcf84b62">' + flag)
    else:
        _edit(aml, '<Attribute Name="GeometryUnit"', flag + '<Attribute Name="GeometryUnit"')
    product = import_aml(aml).task.product
    assert product.edges[0].tool_dir[2] == 1.0
    assert (product.edges[0].allow_upward_tool, product.allow_upward_tool) == (where == "edge", where == "product")


def test_a_value_given_twice_names_both_places(project, tmp_path):
    aml = _copy(project, tmp_path)
    _edit(aml, '<Attribute Name="ToolDiameter"',
          '<Attribute Name="DepthOfCut" Unit="m"><Value>2</Value></Attribute><Attribute Name="ToolDiameter"')
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert "DepthOfCut = 2 m: contradicts DeepCut = 1 mm at square_process.xml:5" in str(exc.value.problems[0])


def test_a_misspelt_required_attribute_is_pointed_at(project, tmp_path):
    aml = _copy(project, tmp_path)
    _edit(aml, '<Attribute Name="ToolDiameter" Unit="mm"', '<Attribute Name="ToolDiam" Unit="mm"')
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert "'ToolDiameter' is missing" in str(exc.value) and "is 'ToolDiam' at line 230 a misspelling" in str(exc.value)


def test_a_misspelt_listing_1_parameter_is_pointed_at_where_its_value_is_missing(project, tmp_path):
    """The unknown parameter's own warning is not shown when the import fails: the error carries the hint."""
    aml = _copy(project, tmp_path)
    _edit(tmp_path / "square_process.xml", '<Parameter name="NrToolTeeth"', '<Parameter name="NrToolTeth"')
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert str(exc.value).endswith("attribute 'NrToolTeeth' is missing (and no process description gives it); is "
                                   "the parameter 'NrToolTeth' at square_process.xml:6 a misspelling of 'NrToolTeeth'?")


@pytest.mark.parametrize("edit, said", [
    ('min="-180.0" max="180.0"', None),
    ('min="90" max="-90"', "min = 90 degree is greater than max = -90 degree"),
    ('min="-180" max="270"', "the range [-180, 270] degree spans more than a full turn"),
    ('min="-90"', "a Range needs min and max (only min is given)"),
    ('min="nan" max="90"', "min = 'nan' is not finite"),
    ('min="-90" max="inf"', "max = 'inf' is not finite"),
    ('min="abc" max="90"', "min = 'abc' is not a number"),
])
def test_a_frame_constraint_of_the_process_description_is_refused_as_written(project, tmp_path, edit, said):
    """In the file's own unit (degree), at its GeoParameter: not the core's radians at the Process element."""
    aml = _copy(project, tmp_path)
    _edit(tmp_path / "square_process.xml", 'min="-180.0" max="180.0"', edit)
    if said is None:
        assert import_aml(aml).task.process.frame_constraints.dalpha_bounds == pytest.approx((-3.141592653589793,
                                                                                              3.141592653589793))
        return
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert str(exc.value) == (f"{tmp_path / 'square_process.xml'}:11: Process/ProcessFrameConstraints/GeoParameter "
                              f"'A_FrameConstraint': {said}")


@pytest.mark.parametrize("lo, hi, said", [("90", "-90", "min = 90 deg is greater than max = -90 deg"),
                                          ("-180", "270", "the range [-180, 270] deg spans more than a full turn"),
                                          ("-180", None, "a Range needs min and max (only min is given)")])
def test_a_frame_constraint_attribute_is_refused_as_written(tmp_path, lo, hi, said):
    src = REPO / "examples" / "fixture"
    for f in src.iterdir():
        if f.is_file():
            shutil.copy(f, tmp_path / f.name)
    aml = tmp_path / "fixture.aml"
    max_element = "" if hi is None else f"<RequiredMaxValue>{hi}</RequiredMaxValue>\n                "
    _edit(aml, "<RequiredMaxValue>180</RequiredMaxValue>\n                <RequiredMinValue>-180</RequiredMinValue>",
          f"{max_element}<RequiredMinValue>{lo}</RequiredMinValue>")
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    assert len(exc.value.problems) == 1, exc.value.problems
    assert re.fullmatch(rf".*fixture\.aml:\d+: MillingCell/MillingTask/Milling/Attribute 'ProcessFrameConstraints'/"
                        rf"Attribute 'A_FrameConstraint': {re.escape(said)}", str(exc.value)), str(exc.value)


# ---- 3. warnings ---------------------------------------------------------------------------------------

def test_the_example_imports_without_warnings(project):
    assert import_aml(project).warnings == []


def test_import_warnings_name_file_line_and_element(project, tmp_path):
    aml = _copy(project, tmp_path)
    _edit(aml,
          'SchemaVersion="3.0"', 'SchemaVersion="2.15"',  # a 2.15 header on 3.0 content
          # the STL reference gets the ID of the robot's URDF reference (data references are not found by ID)
          'ID="f1fc6c1b-dda6-5ac1-86f7-6d1b44360670"', 'ID="27f972cd-bc74-53a4-9dac-bd8c5e245173"',
          '<Attribute Name="Sequence" AttributeDataType="xs:double">\n            <Value>2</Value>',
          '<Attribute Name="Sequnce" AttributeDataType="xs:double">\n            <Value>2</Value>',
          '<Attribute Name="TeethEngaged"', '<Attribute Name="Colour"><Value>orange</Value></Attribute>'
                                            '<Attribute Name="TeethEngaged"',
          "DiscManufacturingEquipment/Tool\"/>", "DiscManufacturingEquipment/Tol\"/>")
    _edit(tmp_path / "square_process.xml", '<Parameter name="NrToolTeeth"',
          '<Parameter name="SpindelSpeed" unit="1/min" default="1000"/>\n  <Parameter name="NrToolTeeth"')
    imp = import_aml(aml)
    assert_same_task(imp.task, import_aml(project).task)  # warnings do not change the task
    w = imp.warnings
    assert all(isinstance(x, str) for x in w)

    def one(pattern):
        hits = [x for x in w if re.search(pattern, x)]
        assert len(hits) == 1, (pattern, w)
        return hits[0]

    one(r"/square\.aml:2: CAEXFile: declares SchemaVersion 2\.15 but uses the CAEX 3\.0 namespace")
    one(r"/square\.aml:\d+: MillingCell/MillingTask/KUKA KR 270 R2700 ultra/ExternalInterface 'Kinematics': "
        r"interface ID 27f972cd-bc74-53a4-9dac-bd8c5e245173 is used twice \(first by "
        r"MillingCell/MillingTask/Workpiece/ExternalInterface 'Geometry' at line \d+\)")
    one(r"/square\.aml:\d+: MillingCell/MillingTask/Workpiece/B-C/Attribute 'Sequnce': unknown attribute of the "
        r"milling edge, not read; did you mean 'Sequence'\?")
    one(r"/square\.aml:\d+: MillingCell/MillingTask/Milling/Attribute 'Colour': unknown attribute of the milling "
        r"process, not read \(stiffmill reads SpindleSpeed, ")
    one(r"spindle_across_a6: role class path 'AutomationMLDMIRoleClassLib/DiscManufacturingEquipment/Tol' names "
        r"no class of the library 'AutomationMLDMIRoleClassLib' in this file; matched by its last name only; "
        r"did you mean 'AutomationMLDMIRoleClassLib/DiscManufacturingEquipment/Tool'\?")
    one(r"square_process\.xml:6: Process/Parameter 'SpindelSpeed': unknown parameter, not read; did you mean "
        r"'SpindleSpeed'\?")
    # inspect shows them too: the reader's first, the importer's under the milling task
    text = inspect_aml(aml)
    for x in w:
        assert f"  warning: {x}" in text, x
    assert text.count("warning:") == len(w)


def test_duplicate_element_ids_and_unresolved_links_are_warned_about(project, tmp_path):
    aml = _copy(project, tmp_path)
    _edit(aml, 'ID="9738d3dc-f636-563a-8f9b-c57947754071"', 'ID="bf30f383-5fd8-55c1-aebe-47b7dcf84b62"',
          '<InternalLink Name="MillingToRobot"',
          '<InternalLink Name="Dangling" RefPartnerSideA="nowhere" RefPartnerSideB="f28d9d00-74c6-5612-8878-014221d881f6"/>'
          '<InternalLink Name="MillingToRobot"')
    w = import_aml(aml).warnings
    assert any("Workpiece/B-C: ID bf30f383-5fd8-55c1-aebe-47b7dcf84b62 is used twice" in x for x in w), w
    assert any("InternalLink 'Dangling': partner side 'nowhere' names no interface" in x for x in w), w


# ---- 5. urdfdom's messages stay off the terminal ---------------------------------------------------------

def test_urdfdom_messages_go_into_the_error_not_to_stderr(project, tmp_path, capfd):
    aml = _copy(project, tmp_path)
    urdf = tmp_path / "square_robot.urdf"
    text = urdf.read_text()
    start = text.index('<joint name="joint_a2"')
    limit = text.index("<limit", start)
    urdf.write_text(text[:limit] + text[text.index("/>", limit) + 2:])  # a revolute joint without limits
    capfd.readouterr()
    with pytest.raises(AmlError) as exc:
        import_aml(aml)
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    p = exc.value.problems[0]
    assert p.file == str(urdf)
    assert "Joint [joint_a2] is of type REVOLUTE but it does not specify limits" in p.message
    assert "\n" not in str(exc.value)


# ---- the command line: one line, exit 2, nothing written ----------------------------------------------

@pytest.mark.parametrize("file, old, new, message", [
    ("square_process.xml", 'name="DeepCut" unit="mm" default="1"', 'name="DeepCut" unit="mm" default="1e300"',
     "DeepCut = 1e300 mm"),
    ("square_robot.urdf", '<robot name="KUKA KR 270 R2700 ultra">', b'<!-- f\xfcr -->\n<robot name="x">',
     "not in the encoding its XML declaration names"),
    ("square.aml", "<Value>40.2</Value>", "<Value>40200</Value>", "Mass = 40200 kg"),
])
@pytest.mark.parametrize("command", ["plan", "inspect"])
def test_the_cli_says_it_in_one_line_and_writes_nothing(project, tmp_path, capfd, command, file, old, new, message):
    from stiffmill.plugin.cli import main

    aml = _copy(project, tmp_path)
    _edit(tmp_path / file, old, new)
    out_dir = tmp_path / "out"
    capfd.readouterr()
    if command == "plan":
        assert main(["plan", str(aml), "--out", str(out_dir)]) == 2
        out, err = capfd.readouterr()
        assert out == "" and not out_dir.exists()
        assert err.startswith("stiffmill: error: ") and err.count("\n") == 1 and message in err, err
        assert "Traceback" not in err
    else:  # inspect prints the structure and says why the task cannot be imported
        assert main(["inspect", str(aml)]) == 0
        out, err = capfd.readouterr()
        assert err == "" and "milling task: found, but it cannot be imported: " in out and message in out


def test_shared_files_skip_only_without_the_shared_folder(tmp_path):
    """A clone without ../shared skips; a shared folder that lacks the file fails (a skip would hide it)."""
    assert shared_file("schema/x.xsd", tmp_path / "absent") is None
    (tmp_path / "shared" / "schema").mkdir(parents=True)
    with pytest.raises(pytest.fail.Exception, match="x.xsd is missing"):
        shared_file("schema/x.xsd", tmp_path / "shared")
    (tmp_path / "shared" / "schema" / "x.xsd").write_text("<x/>")
    assert shared_file("schema/x.xsd", tmp_path / "shared") == tmp_path / "shared" / "schema" / "x.xsd"
