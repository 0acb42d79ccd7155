"""The cell and the collision shapes in AML projects (aml/ppr.py, aml/export.py, examples/fixture): tables and
fixtures (Size + Frame, or an STL's bounding box), the Product's WorkpieceBox, the tool's capsules and cutter,
a URDF robot's link capsules; the export/import round trip; bundled robots; errors where the value was written."""
from __future__ import annotations

import importlib.util
import json
import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from lxml import etree

from stiffmill.adapters.stl import box_mesh, write_stl
from stiffmill.adapters.task_files import load_task, task_from_dict
from stiffmill.aml.caex import CAEX3_NS
from stiffmill.aml.errors import AmlError
from stiffmill.aml.export import export_aml
from stiffmill.aml.inspect import inspect_aml
from stiffmill.aml.ppr import import_aml
from stiffmill.core.collision import Box, Capsule
from stiffmill.core.errors import InputError
from stiffmill.core.frames import rpy_matrix, transform
from stiffmill.plugin.projects import load_project, zip_project

from .conftest import REPO, assert_same_task

FIXTURE = REPO / "examples" / "fixture"
AML = FIXTURE / "fixture.aml"
TASK = FIXTURE / "task.json"
TOOLPATH = REPO / "examples" / "toolpath" / "toolpath.aml"
NS = {"c": CAEX3_NS}
ROLES = {"table": "StiffmillRoleClassLib/Table", "fixture": "StiffmillRoleClassLib/Fixture"}


@pytest.fixture(scope="module")
def json_task():
    return load_task(TASK).task


@pytest.fixture()
def urdf_project(json_task, tmp_path):
    """The fixture task exported with its robot as a URDF (link capsules in the AML): ``tmp_path/cell.aml``."""
    return export_aml(json_task, None, tmp_path, "cell")


# ---- small helpers: edit a project as XML, find where a value is written ------------------------------

def _element(tree, name: str):
    e = tree.find(f".//c:InternalElement[@Name='{name}']", NS)
    assert e is not None, name
    return e


def _attribute(owner, *names):
    for n in names:
        owner = owner.find(f"c:Attribute[@Name='{n}']", NS)
        assert owner is not None, names
    return owner


def _set(owner, names: tuple, value: str) -> None:
    _attribute(owner, *names).find("c:Value", NS).text = value


def _sub(parent, tag: str, **attrs):
    """A CAEX child placed where the schema wants it (attributes first, then interfaces, elements, roles)."""
    order = ["Description", "Attribute", "ExternalInterface", "InternalElement", "SupportedRoleClass", "InternalLink",
             "RoleRequirements"]
    e = etree.Element(f"{{{CAEX3_NS}}}{tag}", {k: str(v) for k, v in attrs.items()})
    later = [i for i, c in enumerate(parent) if isinstance(c.tag, str) and
             order.index(etree.QName(c).localname) > order.index(tag)]
    parent.insert(later[0] if later else len(parent), e)
    return e


def _value_attr(parent, name: str, value, unit: str | None = None, dtype: str = "xs:double"):
    a = _sub(parent, "Attribute", Name=name, AttributeDataType=dtype, **({"Unit": unit} if unit else {}))
    etree.SubElement(a, f"{{{CAEX3_NS}}}Value").text = str(value)
    return a


def _vector(parent, name: str, values, unit: str = "mm", keys=("x", "y", "z")):
    a = _sub(parent, "Attribute", Name=name, Unit=unit)
    for k, v in zip(keys, values):
        _value_attr(a, k, v)
    return a


def _frame(parent, name: str, xyz_mm, rpy_deg):
    a = _sub(parent, "Attribute", Name=name)
    for k, v in zip(("x", "y", "z"), xyz_mm):
        _value_attr(a, k, v, "mm")
    for k, v in zip(("rx", "ry", "rz"), rpy_deg):
        _value_attr(a, k, v, "deg")
    return a


def _box_element(parent, name: str, kind: str, size_mm=None, xyz_mm=(0, 0, 0), rpy_deg=(0, 0, 0)):
    e = _sub(parent, "InternalElement", Name=name, ID=f"test-{kind}-{name}")
    if size_mm is not None:
        _vector(e, "Size", size_mm)
    _frame(e, "Frame", xyz_mm, rpy_deg)
    _sub(e, "RoleRequirements", RefBaseRoleClassPath=ROLES[kind])
    return e


def _save(tree, path: Path) -> Path:
    tree.write(str(path), xml_declaration=True, encoding="UTF-8")
    return path


def _line_of(path: Path, element: str, *attrs: str) -> int:
    """The source line of an element (by Name) or of its attribute path, in the file as written."""
    e = _element(etree.parse(str(path)), element)
    return (_attribute(e, *attrs) if attrs else e).sourceline


def _problems(call) -> list:
    with pytest.raises(AmlError) as exc:
        call()
    return exc.value.problems


def _one(problems, text: str):
    found = [p for p in problems if text in p.message]
    assert len(found) == 1, (text, [str(p) for p in problems])
    return found[0]


def _same_boxes(a, b, tol=1e-9):
    assert [(x.name, x.kind) for x in a] == [(y.name, y.kind) for y in b]
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.half_m, y.half_m, rtol=0, atol=tol)
        np.testing.assert_allclose(x.pose, y.pose, rtol=0, atol=tol)


def _same_capsules(a, b, tol=1e-9):
    assert [c.name for c in a] == [c.name for c in b]
    for x, y in zip(a, b):
        np.testing.assert_allclose([x.a, x.b], [y.a, y.b], rtol=0, atol=tol)
        assert abs(x.radius_m - y.radius_m) <= tol


def _same_shapes(a, b, tol=1e-9):
    """Two tasks carry the same cell and collision shapes (to ``tol`` m)."""
    ra, rb = a.resource, b.resource
    _same_boxes(ra.obstacles, rb.obstacles, tol)
    _same_capsules(ra.tool.collision, rb.tool.collision, tol)
    for f in ("cutter_length_m", "cutting_length_m"):
        assert getattr(ra.tool, f) == pytest.approx(getattr(rb.tool, f), abs=tol)
    assert (ra.robot.collision is None) == (rb.robot.collision is None)
    if ra.robot.collision is not None:
        for ca, cb in zip(ra.robot.collision, rb.robot.collision):
            _same_capsules(ca, cb, tol)
        assert {frozenset(p) for p in ra.robot.collision_allowed} == {frozenset(p) for p in rb.robot.collision_allowed}
    ma, mb = a.collision_model(0.005), b.collision_model(0.005)
    _same_boxes(ma.obstacles, mb.obstacles, tol)
    _same_capsules(ma.tool, mb.tool, tol)


# ---- 5. the fixture example -----------------------------------------------------------------------------

def test_the_fixture_project_validates(caex3_schema):
    assert caex3_schema.validate(etree.parse(str(AML))), caex3_schema.error_log


def test_the_fixture_project_is_what_make_project_writes(tmp_path):
    """examples/fixture/fixture.aml is generated; it must not drift from the code that generates it."""
    spec = importlib.util.spec_from_file_location("make_fixture_project", FIXTURE / "make_project.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.HERE = tmp_path
    shutil.copy(TASK, tmp_path / "task.json")
    assert mod.main() == tmp_path / "fixture.aml"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fixture.aml", "task.json"]  # no URDF, STL, process file
    assert (tmp_path / "fixture.aml").read_bytes() == AML.read_bytes()


def test_the_fixture_project_is_the_json_task(json_task):
    imp = import_aml(AML)
    assert imp.warnings == [] and imp.files == {}
    assert_same_task(imp.task, json_task)
    _same_shapes(imp.task, json_task, tol=0)
    np.testing.assert_array_equal(imp.task.product.workpiece.vertices, json_task.product.workpiece.vertices)
    assert [b.name for b in imp.task.collision_model(0.005).obstacles] == ["table", "clamp", "block"]


def test_planning_the_aml_project_and_the_json_task_gives_the_same_grid_validity(json_task):
    """The same COLLISION states (and every other validity code) on a coarse grid, and the same plan."""
    from stiffmill.core.planning import PlanOptions, Validity, plan_task

    opts = PlanOptions(k_step=10.0, dalpha_step_deg=6.0)
    warnings: list = []
    aml_plan = plan_task(load_project(AML, warnings=warnings), options=opts)
    json_plan = plan_task(json_task, options=opts)
    assert warnings == []
    va, vj = aml_plan.grid.validity, json_plan.grid.validity
    assert va.shape == vj.shape and va.size > 1000
    np.testing.assert_array_equal(va, vj)
    assert (va == Validity.COLLISION).sum() > 20 and (va == Validity.VALID).any()
    np.testing.assert_array_equal(aml_plan.path.dalpha, json_plan.path.dalpha)
    assert aml_plan.path.clearance.min_mm == pytest.approx(json_plan.path.clearance.min_mm, abs=1e-9)  # edges via mm
    assert aml_plan.path.clearance.pair == json_plan.path.clearance.pair


def test_without_the_clamp_the_aml_project_has_fewer_collisions(tmp_path):
    """The grid tells the clamp's collisions apart: take the Fixture out and they go (the test can fail)."""
    from stiffmill.core.planning import RmpSpace, Validity, ValidityThresholds, evaluate_grid

    tree = etree.parse(str(AML))
    clamp = _element(tree, "clamp")
    clamp.getparent().remove(clamp)
    counts = []
    for path in (AML, _save(tree, tmp_path / "no_clamp.aml")):
        task = import_aml(path).task
        grid = evaluate_grid(RmpSpace(task, task.configuration, ValidityThresholds()), 10.0, 6.0)
        counts.append(int((grid.validity == Validity.COLLISION).sum()))
    assert counts[0] > counts[1]


def test_inspect_lists_the_cell_and_the_collision_shapes():
    text = inspect_aml(AML)
    assert "MillingCell/MillingTask/Cell/clamp  (line" in text and "; Fixture)" in text and "; Table)" in text
    assert ("cell: table 'table' 1000 x 1000 x 50 mm at (1300, 0, -25) mm; fixture 'clamp' 100 x 120 x 280 mm at "
            "(930, 180, 140) mm; workpiece 'block' 200 x 200 x 100 mm at (1300, 0, 50) mm") in text
    assert "collision shapes: 6 link capsules, 1 allowed link pair; tool 3 parts, cutter 40 mm (20 mm cutting)" in text


# ---- 4. export and import round trip --------------------------------------------------------------------

def test_export_import_keeps_the_cell_and_the_shapes_with_a_urdf_robot(json_task, urdf_project, caex3_schema):
    assert caex3_schema.validate(etree.parse(str(urdf_project))), caex3_schema.error_log
    assert sorted(p.name for p in urdf_project.parent.iterdir()) == ["cell.aml", "cell_process.xml", "cell_robot.urdf"]
    imp = import_aml(urdf_project)
    assert imp.warnings == []
    assert_same_task(imp.task, json_task)
    _same_shapes(imp.task, json_task)
    assert imp.task.collision_model(0.005) is not None


def test_turned_boxes_and_odd_shapes_survive_export_and_import(json_task, tmp_path, caex3_schema):
    """Turned table, fixtures and workpiece box, a base frame, a tool of other parts and cutter: all to 1e-9 m."""
    res = json_task.resource
    turn = transform(rpy_matrix(*np.radians([10.0, -20.0, 125.0])), [1.1, 0.2, 0.3])
    cell = (Box("table", np.array([0.6, 0.45, 0.02]), transform(rpy_matrix(0, 0, 0.3), [1.2, 0, -0.02]), "table"),
            Box("vice", np.array([0.08, 0.05, 0.061]), turn, "fixture"),
            Box("stop", np.array([0.01, 0.2, 0.03]), np.eye(4), "fixture"),
            Box("part", np.array([0.1, 0.07, 0.05]), transform(rpy_matrix(0, 0, np.radians(33.0)), [1.3, 0, 0.05]),
                "workpiece"))
    tool = replace(res.tool, collision=(Capsule("body", np.array([0.01, -0.02, -0.35]), np.array([0.0, 0.0, -0.09]),
                                                0.0555),), cutter_length_m=0.0625, cutting_length_m=0.0125)
    base = transform(rpy_matrix(0, 0, np.radians(30.0)), [-0.2, 0.1, 0.0])
    task = replace(json_task, resource=replace(res, obstacles=cell, tool=tool, base_in_world=base))
    out = export_aml(task, None, tmp_path, "turned")
    assert caex3_schema.validate(etree.parse(str(out))), caex3_schema.error_log
    again = import_aml(out).task
    _same_shapes(again, task)
    assert again.product.workpiece.name == "Workpiece"  # the JSON mesh of the old box: written as an STL
    assert (tmp_path / "turned_workpiece.stl").is_file()


def test_a_bundled_robot_is_named_in_the_export_and_a_changed_one_is_refused(json_task, tmp_path):
    out = export_aml(json_task, None, tmp_path / "b", "b", bundled_robot="kuka_kr270_r2700_ultra")
    text = out.read_text()
    assert "<Value>kuka_kr270_r2700_ultra</Value>" in text and "JointCompliance" not in text
    assert '"Tool" AttributeDataType="xs:string">' in text and "CollisionCapsule\"/>" not in text
    _same_shapes(import_aml(out).task, json_task, tol=0)
    # a tool of the robot's that differs from the bundled one: written out as an element, capsules and all
    tool = replace(json_task.resource.tool, cutting_length_m=0.015)
    task = replace(json_task, resource=replace(json_task.resource, tool=tool))
    out = export_aml(task, None, tmp_path / "t", "t", bundled_robot="kuka_kr270_r2700_ultra")
    assert 'Name="Tool" AttributeDataType' not in out.read_text()
    _same_shapes(import_aml(out).task, task)
    robot = replace(json_task.resource.robot, collision=None)
    other = replace(json_task, resource=replace(json_task.resource, robot=robot))
    with pytest.raises(InputError, match="differs from this bundled robot in its link capsules; export it with its URDF"):
        export_aml(other, None, tmp_path / "c", "c", bundled_robot="kuka_kr270_r2700_ultra")
    with pytest.raises(InputError, match="is not a bundled robot"):
        export_aml(json_task, None, tmp_path / "d", "d", bundled_robot="kuka_kr270")


# ---- 3. bundled robots in AML toolpath projects ------------------------------------------------------------

def test_a_toolpath_project_naming_the_bundled_robot_gets_its_shapes_and_the_cell(tmp_path):
    """examples/toolpath with a table and a clamp below its Resource and the robot's base moved: the task's
    collision model has the robot's capsules and the boxes, moved into the robot's base frame."""
    shutil.copy(TOOLPATH.parent / "contour_pocket.cl", tmp_path)
    plain = import_aml(TOOLPATH).task
    assert plain.collision_model(0.005) is not None and plain.resource.obstacles == ()
    tree = etree.parse(str(TOOLPATH))
    robot = _element(tree, "KUKA KR 270 R2700 ultra")
    _frame(robot, "BaseFrame", (100, -50, 20), (0, 0, 90))
    _box_element(robot, "table", "table", (1000, 800, 40), (1300, 0, 60))
    _box_element(robot, "clamp", "fixture", (60, 60, 150), (1250, 120, 155), (0, 0, 30))
    part = _element(tree, "Part")
    box = _sub(part, "Attribute", Name="WorkpieceBox")
    _vector(box, "Size", (100, 80, 20))
    _frame(box, "Frame", (1300, 0, 90), (0, 0, 90))
    imp = import_aml(_save(tree, tmp_path / "toolpath.aml"))
    # nothing new to warn about, but that the file does not carry the StiffmillRoleClassLib it names
    roles = [w for w in imp.warnings if "names the library 'StiffmillRoleClassLib'" in w]
    assert len(roles) == 2 and all("matched by its last name only" in w for w in roles)
    assert len(imp.warnings) - len(roles) == len(import_aml(TOOLPATH).warnings)
    task = imp.task
    model = task.collision_model(0.005)
    assert model is not None and sum(len(c) for c in model.links) == 6 and len(model.tool) == 5  # 3 parts + cutter
    world = {b.name: b for b in task.resource.obstacles}
    assert [(b.name, b.kind) for b in task.resource.obstacles] == [("table", "table"), ("clamp", "fixture"),
                                                                   ("Part", "workpiece")]
    np.testing.assert_allclose(world["clamp"].half_m * 2e3, [60, 60, 150], atol=1e-9)
    np.testing.assert_allclose(world["clamp"].pose[:3, :3], rpy_matrix(0, 0, np.radians(30)), atol=1e-12)
    base = task.resource.base_in_world
    np.testing.assert_allclose(base[:3, 3], [0.1, -0.05, 0.02], atol=1e-12)
    for b in model.obstacles:  # moved into the base: the base frame's inverse times the world pose
        np.testing.assert_allclose(b.pose, np.linalg.inv(base) @ world[b.name].pose, atol=1e-12)
    np.testing.assert_allclose(model.obstacles[0].pose[:3, 3], [0.05, -1.2, 0.04], atol=1e-12)


def test_link_capsules_below_a_bundled_robot_are_refused(tmp_path):
    tree = etree.parse(str(AML))
    robot = _element(tree, "KUKA KR 270 R2700 ultra")
    cap = _sub(robot, "InternalElement", Name="extra", ID="extra-capsule")
    _value_attr(cap, "Link", "link_1", dtype="xs:string")
    _vector(cap, "PointA", (0, 0, 0))
    _vector(cap, "PointB", (0, 0, 100))
    _value_attr(cap, "Radius", 50, "mm")
    _sub(cap, "RoleRequirements", RefBaseRoleClassPath="StiffmillRoleClassLib/CollisionCapsule")
    path = _save(tree, tmp_path / "fixture.aml")
    p = _one(_problems(lambda: import_aml(path)), "is a link capsule below the bundled robot (1 in all)")
    assert (p.line, p.path) == (_line_of(path, "extra"), "MillingCell/MillingTask/Cell/KUKA KR 270 R2700 ultra/extra")


# ---- 1. fixtures by STL, stray cell elements, unknown attributes ------------------------------------------

def test_a_fixture_given_by_an_stl_is_its_bounding_box_in_its_frame(tmp_path):
    """An L-shaped clamp (two boxes) in cm, turned 90 deg: the box is the mesh's bounding box in the element's
    Frame, with a warning that says so; the STL is one of the project's files (and zipped with it)."""
    v1, t1 = box_mesh((-5, -6, 0), (5, 6, 28))
    v2, t2 = box_mesh((5, -6, 0), (9, 6, 4))
    (tmp_path / "clamp.stl").write_bytes(write_stl(np.vstack([v1, v2]), np.vstack([t1, t2 + len(v1)]), "clamp"))
    tree = etree.parse(str(AML))
    clamp = _element(tree, "clamp")
    clamp.remove(_attribute(clamp, "Size"))
    _set(clamp, ("Frame", "rz"), "90")
    _value_attr(clamp, "GeometryUnit", "cm", dtype="xs:string")
    ref = _sub(clamp, "ExternalInterface", Name="Geometry", ID="clamp-stl",
               RefBaseClassPath="AutomationMLInterfaceClassLib/AutomationMLBaseInterface/ExternalDataConnector/"
                                "ExternalDataReference")
    _value_attr(ref, "refURI", "clamp.stl", dtype="xs:anyURI")
    _value_attr(ref, "MIMEType", "model/stl", dtype="xs:string")
    path = _save(tree, tmp_path / "fixture.aml")
    imp = import_aml(path)
    (box,) = [b for b in imp.task.resource.obstacles if b.name == "clamp"]
    np.testing.assert_allclose(box.half_m * 2, [0.14, 0.12, 0.28], atol=1e-12)
    np.testing.assert_allclose(box.pose[:3, :3], rpy_matrix(0, 0, np.pi / 2), atol=1e-12)
    # the mesh's centre (2, 0, 14) cm, turned with the frame, at the frame's origin (930, 180, 140) mm
    np.testing.assert_allclose(box.pose[:3, 3], [0.93, 0.18 + 0.02, 0.14 + 0.14], atol=1e-12)
    (w,) = [w for w in imp.warnings if "clamp.stl" in w]
    assert w.startswith(f"{path}:{_line_of(path, 'clamp')}: MillingCell/MillingTask/Cell/clamp: geometry clamp.stl: "
                        "checked as its axis-aligned bounding box in the element's Frame, 140 x 120 x 280 mm")
    assert imp.files == {"cell:MillingCell/MillingTask/Cell/clamp": (tmp_path / "clamp.stl").resolve()}
    import zipfile
    import io

    assert "clamp.stl" in zipfile.ZipFile(io.BytesIO(zip_project(path))).namelist()
    (tmp_path / "clamp.stl").unlink()
    p = _one(_problems(lambda: import_aml(path)), "which does not exist")
    assert p.path.endswith("clamp/ExternalInterface 'Geometry'")


def test_a_table_outside_the_resource_and_unknown_attributes_are_warned_about(tmp_path):
    tree = etree.parse(str(AML))
    _box_element(_element(tree, "MillingTask"), "side table", "table", (500, 500, 30), (0, 900, -15))
    _value_attr(_element(tree, "clamp"), "Colour", "red", dtype="xs:string")
    _vector(_element(tree, "clamp"), "Sise", (1, 2, 3))
    path = _save(tree, tmp_path / "fixture.aml")
    imp = import_aml(path)
    assert [b.name for b in imp.task.resource.obstacles] == ["table", "clamp", "block"]
    text = "\n".join(imp.warnings)
    assert (f"{path}:{_line_of(path, 'side table')}: MillingCell/MillingTask/side table: a table outside the resource "
            "'MillingCell/MillingTask/Cell': not part of the cell") in text
    assert (f"{path}:{_line_of(path, 'clamp', 'Sise')}: MillingCell/MillingTask/Cell/clamp/Attribute 'Sise': unknown "
            "attribute of the fixture, not read; did you mean 'Size'?") in text
    assert "Attribute 'Colour': unknown attribute of the fixture, not read (stiffmill reads Size, Frame, GeometryUnit)" in text


# ---- errors: file, line, element path, attribute and value -------------------------------------------------

@pytest.mark.parametrize("element, attrs, value, at, message", [
    ("clamp", ("Size", "x"), "0", ("Size",), "Size = (0, 120, 280) mm: must be positive in x, y and z"),
    ("clamp", ("Size", "x"), "-100", ("Size",), "Size = (-100, 120, 280) mm: must be positive in x, y and z"),
    ("clamp", ("Size", "z"), "abc", ("Size", "z"), "value 'abc' is not a number"),
    ("table", ("Frame", "rz"), "inf", ("Frame", "rz"), "value 'inf' is not finite"),
])
def test_a_bad_box_is_reported_where_it_was_written(tmp_path, element, attrs, value, at, message):
    """At the file, the line and the element path of the attribute (the vector for a box's size), with the
    value as written in its unit."""
    tree = etree.parse(str(AML))
    _set(_element(tree, element), attrs, value)
    path = _save(tree, tmp_path / "fixture.aml")
    p = _one(_problems(lambda: import_aml(path)), message)
    assert (p.file, p.line) == (str(path), _line_of(path, element, *at))
    assert p.path == f"MillingCell/MillingTask/Cell/{element}/" + "/".join(f"Attribute {a!r}" for a in at)


def test_a_box_in_a_wrong_unit_or_without_geometry_or_with_two_is_refused(tmp_path):
    tree = etree.parse(str(AML))
    _attribute(_element(tree, "clamp"), "Size").set("Unit", "deg")
    table = _element(tree, "table")
    table.remove(_attribute(table, "Size"))
    path = _save(tree, tmp_path / "fixture.aml")
    problems = _problems(lambda: import_aml(path))
    unit = [p for p in problems if "unit 'deg' is an angle, but a length is expected here" in p.message]
    assert [p.path.rsplit("/", 1)[-1] for p in unit] == ["Attribute 'x'", "Attribute 'y'", "Attribute 'z'"]
    assert unit[0].path == "MillingCell/MillingTask/Cell/clamp/Attribute 'Size'/Attribute 'x'"
    assert unit[0].line == _line_of(path, "clamp", "Size", "x")
    p = _one(problems, "the table has no geometry: give the attribute Size")
    assert (p.line, p.path) == (_line_of(path, "table"), "MillingCell/MillingTask/Cell/table")
    tree = etree.parse(str(AML))
    clamp = _element(tree, "clamp")
    ref = _sub(clamp, "ExternalInterface", Name="Geometry", ID="clamp-stl",
               RefBaseClassPath="AutomationMLInterfaceClassLib/AutomationMLBaseInterface/ExternalDataConnector/"
                                "ExternalDataReference")
    _value_attr(ref, "refURI", "clamp.stl", dtype="xs:anyURI")
    path = _save(tree, tmp_path / "two.aml")
    p = _one(_problems(lambda: import_aml(path)), "the fixture has a Size and an STL geometry: give one of them")
    assert p.path == "MillingCell/MillingTask/Cell/clamp/Attribute 'Size'"


def test_a_bad_workpiece_box_is_reported_where_it_was_written(tmp_path):
    tree = etree.parse(str(AML))
    _set(_element(tree, "Workpiece"), ("WorkpieceBox", "Size", "y"), "-200")
    path = _save(tree, tmp_path / "fixture.aml")
    p = _one(_problems(lambda: import_aml(path)), "Size = (200, -200, 100) mm: must be positive")
    assert p.line == _line_of(path, "Workpiece", "WorkpieceBox", "Size")
    assert p.path == "MillingCell/MillingTask/Workpiece/Attribute 'WorkpieceBox'/Attribute 'Size'"


def test_bad_tool_shapes_are_reported_where_they_were_written(urdf_project):
    tree = etree.parse(str(urdf_project))
    tool = _element(tree, "spindle_across_a6")
    _set(_element(tree, "holder"), ("Radius",), "-25")
    _set(_element(tree, "bracket"), ("PointB", "y"), "nan")
    _set(tool, ("CuttingLength",), "45")
    path = _save(tree, urdf_project)
    problems = _problems(lambda: import_aml(path))
    p = _one(problems, "Radius = -25 mm: must be greater than zero")
    assert (p.line, p.path) == (_line_of(path, "holder", "Radius"),
                                "MillingCell/MillingTask/Cell/KUKA KR 270 R2700 ultra/spindle_across_a6/holder/"
                                "Attribute 'Radius'")
    p = _one(problems, "value 'nan' is not finite")
    assert p.line == _line_of(path, "bracket", "PointB", "y")
    p = _one(problems, "CuttingLength = 45 mm: must be within the cutter's length, 0 .. 40 mm (CutterLength at line")
    assert p.line == _line_of(path, "spindle_across_a6", "CuttingLength")


def test_a_cutting_length_needs_a_cutter_length_and_the_cutter_must_be_long(urdf_project):
    tree = etree.parse(str(urdf_project))
    tool = _element(tree, "spindle_across_a6")
    tool.remove(_attribute(tool, "CutterLength"))
    path = _save(tree, urdf_project.with_name("no_cutter.aml"))
    p = _one(_problems(lambda: import_aml(path)), "needs the tool's CutterLength")
    assert p.path.endswith("spindle_across_a6/Attribute 'CuttingLength'")
    tree = etree.parse(str(urdf_project))
    _set(_element(tree, "spindle_across_a6"), ("CutterLength",), "0")
    path = _save(tree, urdf_project.with_name("short_cutter.aml"))
    _one(_problems(lambda: import_aml(path)), "CutterLength = 0 mm: must be positive")


def test_bad_link_capsules_are_reported_where_they_were_written(urdf_project):
    tree = etree.parse(str(urdf_project))
    _set(_element(tree, "forearm"), ("Link",), "link_44")
    _set(_attribute(_element(tree, "KUKA KR 270 R2700 ultra"), "AllowedContacts"), ("Pair1", "LinkB"), "link_2")
    wrist = _element(tree, "wrist")
    wrist.remove(_attribute(wrist, "Link"))
    path = _save(tree, urdf_project)
    problems = _problems(lambda: import_aml(path))
    p = _one(problems, "value 'link_44' is not one of the six links of the URDF chain of cell_robot.urdf (link_1, "
                       "link_2, link_3, link_4, link_5, link_6); did you mean 'link_4'?")
    assert (p.line, p.path) == (_line_of(path, "forearm", "Link"),
                                "MillingCell/MillingTask/Cell/KUKA KR 270 R2700 ultra/forearm/Attribute 'Link'")
    p = _one(problems, "LinkA and LinkB both name 'link_2': a pair is two different links")
    assert p.path.endswith("Attribute 'AllowedContacts'/Attribute 'Pair1'")
    p = _one(problems, "attribute 'Link' is missing")
    assert (p.line, p.path) == (_line_of(path, "wrist"), "MillingCell/MillingTask/Cell/KUKA KR 270 R2700 ultra/wrist")


def test_a_urdf_robot_without_link_capsules_stays_unchecked(urdf_project):
    """Take the link capsules out: the robot is not checked (collision model None), AllowedContacts is warned
    about as not read, and the tool keeps its parts."""
    tree = etree.parse(str(urdf_project))
    robot = _element(tree, "KUKA KR 270 R2700 ultra")
    for c in robot.findall("c:InternalElement", NS):
        if c.find("c:Attribute[@Name='Link']", NS) is not None:
            robot.remove(c)
    path = _save(tree, urdf_project)
    imp = import_aml(path)
    assert imp.task.resource.robot.collision is None and imp.task.collision_model(0.005) is None
    assert len(imp.task.resource.tool.collision) == 3 and len(imp.task.resource.obstacles) == 3
    (w,) = [w for w in imp.warnings if "AllowedContacts" in w]
    assert f"{path}:{_line_of(path, 'KUKA KR 270 R2700 ultra', 'AllowedContacts')}:" in w and "not read" in w


def test_a_json_task_and_its_aml_export_agree_for_a_second_cell(tmp_path):
    """Another cell (two fixtures, a turned workpiece): the JSON task and its exported AML give one model."""
    doc = json.loads(TASK.read_text())
    doc["resource"]["cell"]["fixtures"].append({"name": "stop", "size_mm": [40, 300, 60], "xyz_mm": [1450, 0, 30],
                                                "rpy_deg": [0, 0, 15]})
    doc["product"]["workpiece"]["rpy_deg"] = [0, 0, 45]
    task = task_from_dict(doc, "second", FIXTURE).task
    out = export_aml(task, None, tmp_path, "second", bundled_robot="kuka_kr270_r2700_ultra")
    assert not (tmp_path / "second_workpiece.stl").exists()  # the workpiece is its box
    again = import_aml(out).task
    _same_shapes(again, task)
    assert [b.name for b in again.resource.obstacles] == ["table", "clamp", "stop", "block"]
