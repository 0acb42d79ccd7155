"""The JSON task format and the bundled robot resource: what they build, and errors that name file and field."""
from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from stiffmill.adapters.resource_files import ROBOTS_DIR, bundled_robots, load_resource, load_tool
from stiffmill.adapters.task_files import load_task
from stiffmill.core.errors import InputError


def test_example_square(square):
    task = square.task
    assert task.product.n == 4 and task.product.l == 100
    # the 86 mm square, closed: D-A ends where A-B starts
    assert [e.length for e in task.product.edges] == pytest.approx([0.086] * 4)
    np.testing.assert_allclose(task.product.edges[-1].end, task.product.edges[0].start)
    c = task.process.cutting
    assert (c.spindle_speed_rpm, c.feed_rate_m_s, c.depth_of_cut_m, c.teeth, c.tool_diameter_m) == \
        pytest.approx((1000, 0.005, 0.001, 4, 0.008))
    assert task.process.material.name == "S235JR"
    assert task.process.frame_constraints.dalpha_bounds == pytest.approx((-np.pi, np.pi))
    assert square.configuration == 2


def test_bundled_resource():
    assert "kuka_kr270_r2700_ultra" in bundled_robots()
    res = load_resource()
    assert res.tool.mass_kg == pytest.approx(40.2)
    # the spindle lies across A6: the tool axis is perpendicular to the flange axis
    assert abs(res.tool.flange_to_tcp[:3, 2] @ [0, 0, 1]) < 1e-12
    assert load_tool(tool="spindle_on_a6").flange_to_tcp[:3, 2] @ [0, 0, 1] == pytest.approx(1.0)
    assert res.robot.masses.masses_kg.sum() == pytest.approx(395.72 + 239.75 + 178.30 + 17.60 + 57.93 + 3.29)


def _write(tmp_path, doc):
    p = tmp_path / "task.json"
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


@pytest.fixture()
def doc(square_path):
    return json.loads(square_path.read_text())


@pytest.mark.parametrize("mutate, field", [
    (lambda d: d["process"].pop("teeth"), "process.teeth"),
    (lambda d: d["process"].__setitem__("material", "Kryptonite"), "process.material"),
    (lambda d: d["process"].__setitem__("spindle_speed_rpm", -5), "spindle_speed_rpm"),
    (lambda d: d["process"].__setitem__("depth_of_cut_mm", "deep"), "process.depth_of_cut_mm"),
    (lambda d: d["product"]["edges"][1].__setitem__("end_mm", [1343, -43, 99]), "zero length"),
    (lambda d: d["product"]["edges"][2].__setitem__("tool_dir", [1, 0, 0]), "parallel"),
    (lambda d: d["product"]["edges"][0].__setitem__("start_mm", [1, 2]), r"edges\[0\].start_mm"),
    (lambda d: d["process"]["frame_constraints"]["A"].__setitem__("min_deg", 200), "min"),
    (lambda d: d["process"]["frame_constraints"].__setitem__("W", {}), "unknown axis"),
    (lambda d: d["resource"].__setitem__("tool", "laser"), "unknown tool"),
    (lambda d: d["resource"].__setitem__("robot", "kr5"), "resource.robot"),
    (lambda d: d["resource"].__setitem__("configuration", 9), "configuration"),
    (lambda d: d["resource"].__setitem__("torque_unit", "N.mm"), "replaced by compliance_units"),
    (lambda d: d["resource"].__setitem__("compliance_units", "N.mm/grad"), r"resource.compliance_units = 'N.mm/grad'"),
    (lambda d: d["process"].__setitem__("material", {"name": "mine", "kc1_1_n_mm2": 1800, "mc": 0.2, "radial_ratio": 0}),
     "radial_ratio = 0"),
    (lambda d: d["process"].__setitem__("material", {"name": "mine", "mc": 0.2, "radial_ratio": 0.3}),
     r"process.material.kc1_1_n_mm2 = None: is missing .*'mine' is not in the material table"),
    (lambda d: d["process"].__setitem__("milling_mode", None), "milling_mode = None"),
    (lambda d: d["process"].__setitem__("material", {"name": "S235JR", "kc": 1}), r"process.material.kc = 1: unknown field"),
    (lambda d: d["process"].__setitem__("force_model", "magic"), "force_model = 'magic'"),
    (lambda d: d["process"].__setitem__("milling_mode", "sideways"), "milling_mode = 'sideways'"),
    (lambda d: d.__setitem__("schema", "other/1"), "schema"),
])
def test_bad_task_files_name_file_and_field(tmp_path, doc, mutate, field):
    mutate(doc)
    p = _write(tmp_path, doc)
    with pytest.raises(InputError, match=field) as exc:
        load_task(p)
    assert str(p) in str(exc.value)


def test_nan_in_json_and_broken_json(tmp_path, doc):
    text = json.dumps(doc).replace('"feed_rate_mm_s": 5', '"feed_rate_mm_s": NaN')
    with pytest.raises(InputError, match="feed_rate"):
        load_task(_write(tmp_path, text))
    with pytest.raises(InputError, match="not valid JSON"):
        load_task(_write(tmp_path, "{ broken"))
    with pytest.raises(InputError, match="cannot be read"):
        load_task(tmp_path / "missing.json")


def test_a_key_given_twice_is_an_error_and_a_byte_order_mark_is_read_past(tmp_path, doc):
    """json.loads keeps the last of two equal keys silently (a task with "teeth": 4, "teeth": 40 cut at ten
    times the force): here it is an error at the line of the second. A UTF-8 BOM (Windows editors) is no
    error. The same holds for a robot folder's resource.json."""
    text = json.dumps(doc, indent=1).replace('"teeth": 4,', '"teeth": 4,\n  "teeth": 40,')
    assert text.count('"teeth"') == 2
    second = text.index('"teeth": 40')
    with pytest.raises(InputError) as exc:
        load_task(_write(tmp_path, text))
    assert str(exc.value) == f"{tmp_path / 'task.json'}:{text.count(chr(10), 0, second) + 1} = 'teeth': is given a " \
                             "second time in its object: give it once"
    spaced = text.replace('"teeth": 40', '"teeth"' + " " * 40 + "\n\t : 40")  # however far its colon is
    with pytest.raises(InputError) as exc:
        load_task(_write(tmp_path, spaced))
    assert str(exc.value).startswith(f"{tmp_path / 'task.json'}:{text.count(chr(10), 0, second) + 1} = 'teeth': ")
    top = json.dumps(doc, indent=1).rstrip()[:-1] + ',\n "schema": "stiffmill.task/1"\n}'  # the top object's key, on its last line
    with pytest.raises(InputError) as exc:
        load_task(_write(tmp_path, top))
    assert str(exc.value).startswith(f"{tmp_path / 'task.json'}:{top.count(chr(10))} = 'schema': ")
    p = tmp_path / "bom.json"
    p.write_bytes(b"\xef\xbb\xbf" + json.dumps(doc).encode())
    assert load_task(p).task.process.cutting.teeth == doc["process"]["teeth"]
    robot = tmp_path / "robot"
    shutil.copytree(ROBOTS_DIR / "kuka_kr270_r2700_ultra", robot)
    res = (robot / "resource.json").read_bytes()
    (robot / "resource.json").write_bytes(b"\xef\xbb\xbf" + res)
    assert load_resource(robot).robot.name == load_resource("kuka_kr270_r2700_ultra").robot.name
    twice = res.decode().replace('"name":', '"name": "x", "name":', 1)
    (robot / "resource.json").write_text(twice)
    with pytest.raises(InputError) as exc:
        load_resource(robot)
    line = twice[:twice.index('"name": "x"')].count("\n") + 1
    assert str(exc.value).startswith(f"{robot / 'resource.json'}:{line} = 'name': is given a second time in its object")


def test_material_coefficients_and_force_model_in_the_task_file(tmp_path, doc):
    doc["process"]["material"] = {"name": "my steel", "kc1_1_n_mm2": 2000, "mc": 0.25, "radial_ratio": 0.3}
    doc["process"]["force_model"] = "paper"
    doc["resource"]["compliance_units"] = "N.m/rad"
    t = load_task(_write(tmp_path, doc)).task
    m = t.process.material
    assert (m.name, m.kc1_1_n_mm2, m.mc, m.radial_ratio, m.axial_ratio) == ("my steel", 2000, 0.25, 0.3, 0.0)
    assert "task.json" in m.source
    assert t.process.force_model == "paper"
    assert t.resource.compliance.units == "N.m/rad"
    # a table name with one coefficient replaced keeps the others from the table
    doc["process"]["material"] = {"name": "S235JR", "radial_ratio": 0.5}
    m = load_task(_write(tmp_path, doc)).task.process.material
    assert (m.kc1_1_n_mm2, m.mc, m.radial_ratio) == (1780.0, 0.17, 0.5)
    assert "Tabellenbuch" in m.source and "radial_ratio given in" in m.source


def test_resource_file_states_both_units(tmp_path):
    import shutil

    from stiffmill.adapters.resource_files import ROBOTS_DIR, load_compliance

    robot = tmp_path / "robot"
    shutil.copytree(ROBOTS_DIR / "kuka_kr270_r2700_ultra", robot)
    doc = json.loads((robot / "resource.json").read_text())
    assert load_compliance(robot).units == "N.mm/deg"
    assert load_compliance(robot, "N.m/deg").units == "N.m/deg"
    del doc["compliance"]["deflection_unit"]
    (robot / "resource.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"compliance.deflection_unit = None: is missing"):
        load_compliance(robot)
    doc["compliance"]["deflection_unit"] = "grad"
    (robot / "resource.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"resource.json: compliance.deflection_unit = 'grad'"):
        load_compliance(robot)


def test_counterbalance_in_the_resource_file(tmp_path):
    import shutil

    from stiffmill.adapters.resource_files import ROBOTS_DIR

    robot = tmp_path / "robot"
    shutil.copytree(ROBOTS_DIR / "kuka_kr270_r2700_ultra", robot)
    assert load_resource(robot).counterbalance is None  # the seed's model has none
    doc = json.loads((robot / "resource.json").read_text())
    doc["counterbalance"] = {"angle_deg": [-140, -90, -5], "torque_nm": [-1500, -2600, -4000], "source": "test"}
    (robot / "resource.json").write_text(json.dumps(doc))
    cb = load_resource(robot).counterbalance
    np.testing.assert_allclose(np.degrees(cb.angles_rad), [-140, -90, -5])
    assert cb.torque_nm(np.radians(-115.0)) == pytest.approx(-2050.0)
    doc["counterbalance"]["angle_deg"] = [-5, -90, -140]
    (robot / "resource.json").write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"resource.json.counterbalance.*increase strictly"):
        load_resource(robot)


# ---- errors in the file's terms: line, key, value as written; plausible ranges; upward tools --------------

def _line_of(path, needle, nth=1):
    lines = path.read_text().splitlines()
    hits = [i + 1 for i, ln in enumerate(lines) if needle in ln]
    return hits[nth - 1]


@pytest.mark.parametrize("mutate, key, needle, message", [
    (lambda d: d["process"].__setitem__("depth_of_cut_mm", 2000), "process.depth_of_cut_mm", '"depth_of_cut_mm"',
     "= 2000: outside the plausible range 0.001..100 mm of the depth of cut a_p"),
    (lambda d: d["process"].__setitem__("spindle_speed_rpm", 1e300), "process.spindle_speed_rpm", '"spindle_speed_rpm"',
     "= 1e+300: outside the plausible range 1..100,000 rpm"),
    (lambda d: d["process"].__setitem__("teeth", 1e12), "process.teeth", '"teeth"',
     "= 1000000000000.0: outside the plausible range 1..100 of the number of teeth"),
    (lambda d: d["process"].__setitem__("tool_diameter_mm", 1e300), "process.tool_diameter_mm", '"tool_diameter_mm"',
     "= 1e+300: outside the plausible range 0.1..200 mm of the tool diameter"),
    (lambda d: d["process"].__setitem__("feed_rate_mm_s", 2500), "process.feed_rate_mm_s", '"feed_rate_mm_s"',
     "= 2500: outside the plausible range 0.01..2000 mm/s of the feed rate"),
    (lambda d: d["process"].__setitem__("width_of_cut_mm", 9), "process.width_of_cut_mm", '"width_of_cut_mm"',
     "= 9: a_e = 9 mm is wider than the tool diameter d = 8 mm"),
    (lambda d: d["product"]["edges"][1].__setitem__("tool_dir", [0, 0, 1]),
     "product.edges[1].tool_dir (edge 2 of 4 'B-C')", '"tool_dir"',
     "= [0, 0, 1]: the tool points upward (world z component 1 > 0.1"),
    (lambda d: d["product"]["edges"][2].__setitem__("end_mm", [1343, 43.005, 99]),
     "product.edges[2] (edge 3 of 4 'C-D') length", '"name": "C-D"',
     "= 0.005 mm: from (1343, 43, 99) to (1343, 43.005, 99) mm, outside the plausible range 0.01 mm..20 m"),
    (lambda d: d["product"].__setitem__("l", 1e12), "product.l", '"l"', "outside the plausible range 0.1..10,000"),
    (lambda d: d["process"]["frame_constraints"]["A"].__setitem__("min_deg", 200),
     "process.frame_constraints.A.min_deg", '"min_deg"', "= 200: is greater than max_deg = 180"),
    (lambda d: d["process"]["frame_constraints"].__setitem__("A", {"type": "Range", "min_rad": -3, "max_rad": 3}),
     "process.frame_constraints.A", '"A"',
     '= {"type": "Range", "min_rad": -3, "max_rad": 3}: a Range needs min_deg and max_deg (deg); min_rad, max_rad '
     'are no key of it'),
    (lambda d: d["process"]["frame_constraints"].__setitem__("B", {"type": "Range", "min_deg": -10, "max_deg": 10}),
     "process.frame_constraints.B", '"B"',
     '= {"type": "Range", "min_deg": -10, "max_deg": 10}: only the rotation about the tool axis (A) can be a free'),
    (lambda d: d["product"]["edges"][1].__setitem__("start_mm", [1300, -43, 99]),
     "product.edges[1].start_mm (edge 2 of 4 'B-C')", '"start_mm"',
     "= [1300, -43, 99]: is 43.000 mm from the end of edge 1 of 4 'A-B': a milling path must be continuous"),
])
def test_errors_name_the_line_the_key_and_the_value_as_written(tmp_path, doc, mutate, key, needle, message):
    mutate(doc)
    p = tmp_path / "task.json"
    p.write_text(json.dumps(doc, indent=2))
    with pytest.raises(InputError) as exc:
        load_task(p)
    nth = 2 if "edges[1].tool_dir" in key or "edges[1].start_mm" in key else 1
    line = _line_of(p, needle, nth) - (1 if key.endswith("length") else 0)  # an edge as a whole: its "{" line
    assert str(exc.value).startswith(f"{p}:{line}: {key} "), str(exc.value)
    assert message in str(exc.value)
    assert "array(" not in str(exc.value) and "_m =" not in str(exc.value)


def test_a_range_without_an_end_names_what_it_lacks_not_its_valid_keys(tmp_path, doc):
    doc["process"]["frame_constraints"]["A"] = {"type": "Range", "value_deg": 0, "min_deg": -90, "comment": "ñ"}
    with pytest.raises(InputError) as exc:
        load_task(_write(tmp_path, doc))
    assert str(exc.value).endswith('A = {"type": "Range", "value_deg": 0, "min_deg": -90, "comment": "ñ"}: a Range '
                                   'needs min_deg and max_deg (deg)'), str(exc.value)


def test_an_upward_tool_is_accepted_when_the_file_allows_it(tmp_path, doc):
    doc["product"]["edges"][1]["tool_dir"] = [0, 0, 1]
    doc["product"]["edges"][1]["allow_upward_tool"] = True
    assert load_task(_write(tmp_path, doc)).task.product.edges[1].allow_upward_tool
    del doc["product"]["edges"][1]["allow_upward_tool"]
    doc["product"]["allow_upward_tool"] = True
    assert load_task(_write(tmp_path, doc)).task.product.allow_upward_tool
    doc["product"]["allow_upward_tool"] = "yes"
    with pytest.raises(InputError, match=r"product.allow_upward_tool = 'yes': must be true or false"):
        load_task(_write(tmp_path, doc))


def test_a_dict_without_positions_still_names_the_field(doc):
    from stiffmill.adapters.task_files import task_from_dict

    doc["process"]["depth_of_cut_mm"] = 2000
    with pytest.raises(InputError, match=r"^<request>: process.depth_of_cut_mm = 2000: outside the plausible range"):
        task_from_dict(doc, "<request>")


def test_a_robot_folder_with_a_latin_1_urdf(tmp_path, doc):
    """The URDF's declared encoding is honoured (core.robot.kinematics_from_urdf decodes bytes by it) once the
    robot folder's URDF is read as bytes; until then a clear error names the robot, never a traceback."""
    import shutil

    from stiffmill.adapters.resource_files import ROBOTS_DIR

    robot = tmp_path / "robot"
    shutil.copytree(ROBOTS_DIR / "kuka_kr270_r2700_ultra", robot)
    urdf = robot / "kr270_r2700_ultra.urdf"
    data = urdf.read_bytes()
    body = data.split(b"?>", 1)[1]
    urdf.write_bytes(b'<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- f\xfcr Fr\xe4sen -->' + body)
    doc["resource"]["robot"] = "robot"
    p = _write(tmp_path, doc)
    try:
        tf = load_task(p)
    except InputError as exc:
        assert str(exc).startswith(f"{p}:1: resource.robot = 'robot': a file of this robot folder is not UTF-8")
    else:
        assert tf.task.resource.robot.kinematics.joint_names[0] == "joint_a1"


def test_a_misspelt_key_gets_did_you_mean_at_its_line(tmp_path, doc):
    text = json.dumps(doc, indent=2).replace('"spindle_speed_rpm"', '"spindle_sped_rpm"')
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "spindle_sped_rpm" in ln)
    p = _write(tmp_path, text)
    with pytest.raises(InputError) as exc:
        load_task(p)
    assert str(exc.value) == (f"{p}:{line}: process.spindle_speed_rpm: is missing; the task has 'spindle_sped_rpm' "
                              "here: did you mean 'spindle_speed_rpm'?")


def test_unknown_keys_are_warnings_with_their_lines(tmp_path, doc):
    doc["note"] = "made by hand"  # "comment" and "description" are the keys for notes, anywhere
    doc["product"]["description"] = "the paper's square"
    doc["process"].pop("milling_mode", None)
    doc["process"]["milling_mod"] = "up"  # an optional key misspelt: the default would silently apply
    doc["product"]["edges"][2]["colour"] = "red"
    text = json.dumps(doc, indent=2)
    lines = {k: next(i for i, ln in enumerate(text.splitlines(), 1) if f'"{k}"' in ln)
             for k in ("note", "milling_mod", "colour")}
    p = _write(tmp_path, text)
    tf = load_task(p)
    assert tf.task.process.cutting.milling_mode == "down"
    assert sorted(tf.warnings) == sorted([
        f"{p}:{lines['note']}: note: unknown key, ignored",
        f"{p}:{lines['milling_mod']}: process.milling_mod: unknown key, ignored; did you mean 'milling_mode'?",
        f"{p}:{lines['colour']}: product.edges[2].colour: unknown key, ignored"])
    clean = json.loads(json.dumps(doc))
    for d in (clean, clean["process"], clean["product"]["edges"][2]):
        d.pop(next(k for k in ("note", "milling_mod", "colour") if k in d))
    assert load_task(_write(tmp_path, clean)).warnings == []  # the example itself has no unknown key
