"""The JSON Schemas of the task and process files, held against their readers.

The readers are the truth of what a file may say; the schemas must accept what the readers accept
silently and reject what they reject or warn about, except for the checks that tie several fields
together, which are listed (``SCHEMA_CANNOT_SAY``) with the reason.
"""
from __future__ import annotations

import copy
import dataclasses
import json
import re
from pathlib import Path

import jsonschema
import pytest

from stiffmill.adapters import task_files
from stiffmill.adapters.process_files import load_process, process_from_text
from stiffmill.adapters.task_files import parse_task_json, task_from_dict
from stiffmill.adapters.toolpath_task import ToolpathOptions
from stiffmill.core import force
from stiffmill.core.errors import InputError

REPO = Path(__file__).resolve().parents[2]
SCHEMAS = REPO / "adapters" / "schemas"
SQUARE = REPO / "examples" / "square" / "task.json"


def _schema(name: str) -> dict:
    return json.loads((SCHEMAS / f"{name}.schema.json").read_text(encoding="utf-8"))


@pytest.fixture(scope="module")
def task_schema():
    return _schema("task")


@pytest.fixture(scope="module")
def process_schema():
    return _schema("process")


@pytest.fixture(scope="module")
def task_validator(task_schema):
    return jsonschema.Draft202012Validator(task_schema)


@pytest.fixture(scope="module")
def process_validator(process_schema):
    return jsonschema.Draft202012Validator(process_schema)


@pytest.fixture()
def example():
    return json.loads(SQUARE.read_text(encoding="utf-8"))


def _reader(doc) -> str:
    """What the task reader makes of ``doc``: "ok", "warning" (read, with warnings) or "error"."""
    try:
        loaded = task_from_dict(parse_task_json(json.dumps(doc, indent=2)), "task.json", SQUARE.parent)
    except InputError:
        return "error"
    return "warning" if loaded.warnings else "ok"


# ---- (1), (2) the schemas themselves --------------------------------------------------------------

@pytest.mark.parametrize("name, schema_id", [("task", "stiffmill.task/1"), ("process", "stiffmill.process/1")])
def test_schemas_are_draft_2020_12(name, schema_id):
    schema = _schema(name)
    jsonschema.Draft202012Validator.check_schema(schema)
    assert schema["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert schema["$id"] == schema_id
    assert schema["properties"]["schema"]["const"] == schema_id


def test_shared_definitions_are_the_same(task_schema, process_schema):
    for name in ("note", "material_name", "milling_mode", "spindle_direction", "compliance_units"):
        assert process_schema["$defs"][name] == task_schema["$defs"][name], name


def test_example_validates(task_validator, example):
    assert list(task_validator.iter_errors(example)) == []
    assert _reader(example) == "ok"


def test_the_fixture_example_validates_and_a_box_needs_its_sizes(task_validator):
    """The collision example (workpiece and cell boxes) against the schema; a box without sizes fails both."""
    doc = json.loads((REPO / "examples" / "fixture" / "task.json").read_text(encoding="utf-8"))
    assert list(task_validator.iter_errors(doc)) == []
    assert _reader(doc) == "ok"
    doc["resource"]["cell"]["fixtures"][0].pop("size_mm")
    assert list(task_validator.iter_errors(doc)) and _reader(doc) != "ok"


def test_enums_come_from_the_core(task_schema):
    from stiffmill.core.compliance import COMPLIANCE_UNITS
    from stiffmill.core.process import AXES

    d = task_schema["$defs"]
    assert d["material_name"]["anyOf"][0]["enum"] == sorted(force.MATERIALS)
    assert d["milling_mode"]["anyOf"][0]["enum"] == list(force.MILLING_MODES)
    assert d["spindle_direction"]["anyOf"][0]["enum"] == list(force.SPINDLE_DIRECTIONS)
    assert d["compliance_units"]["anyOf"][0]["enum"] == list(COMPLIANCE_UNITS)
    assert list(task_schema["properties"]["process"]["properties"]["frame_constraints"]["properties"]) == list(AXES)
    p = task_schema["properties"]["process"]["properties"]
    for key, (lo, hi) in (("spindle_speed_rpm", force.SPINDLE_SPEED_RPM), ("feed_rate_mm_s", force.FEED_RATE_MM_S),
                          ("depth_of_cut_mm", force.DEPTH_OF_CUT_MM), ("tool_diameter_mm", force.TOOL_DIAMETER_MM),
                          ("teeth", force.TEETH)):
        assert (p[key]["minimum"], p[key]["maximum"]) == (lo, hi), key
    assert p["width_of_cut_mm"]["minimum"] == force.WIDTH_OF_CUT_MIN_MM


def _spellings(word: str) -> list[str]:
    return [word, word.lower(), word.upper(), word.title(), f" {word} "]


def test_material_names_agree_with_the_table(task_validator):
    """Every name and alias of the table, in any letter case, and nothing else."""
    v = jsonschema.Draft202012Validator({"$ref": "#/$defs/material_name", "$defs": task_validator.schema["$defs"]})
    names = [*force.MATERIALS, *getattr(force, "_ALIASES", {}), "Kryptonite", "ST-38", "st37x", "", "steel"]
    for name in names:
        for s in _spellings(name):
            try:
                force.material(s)
                known = True
            except InputError:
                known = False
            assert v.is_valid(s) == known, repr(s)


@pytest.mark.parametrize("key, words", [
    ("milling_mode", ["up", "down", "conventional", "climb", "sideways", "upp", ""]),
    ("spindle_direction", ["cw", "ccw", "M03", "M3", "M04", "m4", "M05", "clockwise", ""]),
])
def test_spellings_agree_with_the_core(task_validator, key, words):
    v = jsonschema.Draft202012Validator({"$ref": f"#/$defs/{key}", "$defs": task_validator.schema["$defs"]})
    for word in words:
        for s in _spellings(word):
            try:
                force.CuttingParameters(1000.0, 0.005, 0.001, 4, 0.008, **{key: s})
                ok = True
            except InputError:
                ok = False
            assert v.is_valid(s) == ok, repr(s)


# ---- (3) reader and schema agree on mutations of the example ----------------------------------------

def _set(*path_value):
    *path, value = path_value

    def mutate(d):
        for p in path[:-1]:
            d = d[p]
        d[path[-1]] = copy.deepcopy(value)
    return mutate


def _del(*path):
    def mutate(d):
        for p in path[:-1]:
            d = d[p]
        del d[path[-1]]
    return mutate


def _rename(*path_new):
    *path, new = path_new

    def mutate(d):
        for p in path[:-1]:
            d = d[p]
        d[new] = d.pop(path[-1])
    return mutate


_MY_STEEL = {"name": "my steel", "kc1_1_n_mm2": 1800, "mc": 0.2, "radial_ratio": 0.35}

# case -> mutation -> what the reader does ("ok", "warning", "error"); the schema accepts exactly the "ok" ones
MUTATIONS = [
    ("teeth missing", _del("process", "teeth"), "error"),
    ("teeth a string", _set("process", "teeth", "four"), "error"),
    ("teeth 4.5", _set("process", "teeth", 4.5), "error"),
    ("teeth 4.0", _set("process", "teeth", 4.0), "ok"),
    ("teeth true", _set("process", "teeth", True), "error"),
    ("teeth 101", _set("process", "teeth", 101), "error"),
    ("depth of cut a string", _set("process", "depth_of_cut_mm", "deep"), "error"),
    ("depth of cut 2000 mm", _set("process", "depth_of_cut_mm", 2000), "error"),
    ("spindle speed -5 rpm", _set("process", "spindle_speed_rpm", -5), "error"),
    ("feed rate 5000 mm/s", _set("process", "feed_rate_mm_s", 5000), "error"),
    ("tool diameter 0.05 mm", _set("process", "tool_diameter_mm", 0.05), "error"),
    ("width of cut 4 mm", _set("process", "width_of_cut_mm", 4), "ok"),
    ("width of cut null", _set("process", "width_of_cut_mm", None), "ok"),
    ("width of cut 0", _set("process", "width_of_cut_mm", 0), "error"),
    ("material unknown", _set("process", "material", "Kryptonite"), "error"),
    ("material alias st37", _set("process", "material", "st37"), "ok"),
    ("material alias 1.4301", _set("process", "material", "1.4301"), "ok"),
    ("material a number", _set("process", "material", 1045), "error"),
    ("material object", _set("process", "material", _MY_STEEL), "ok"),
    ("material object, table name", _set("process", "material", {"name": "C45", "mc": 0.2}), "ok"),
    ("material object, unknown name, mc missing", _set("process", "material", {"name": "x", "kc1_1_n_mm2": 1800}),
     "error"),
    ("material object, mc 1.5", _set("process", "material", {**_MY_STEEL, "mc": 1.5}), "error"),
    ("material object, extra key", _set("process", "material", {**_MY_STEEL, "colour": "grey"}), "error"),
    ("material object, comment", _set("process", "material", {**_MY_STEEL, "comment": "mine"}), "error"),
    ("milling mode unknown", _set("process", "milling_mode", "sideways"), "error"),
    ("milling mode alias Climb", _set("process", "milling_mode", "Climb"), "ok"),
    ("spindle direction M04", _set("process", "spindle_direction", "M04"), "ok"),
    ("spindle direction unknown", _set("process", "spindle_direction", "left"), "error"),
    ("force model unknown", _set("process", "force_model", "empirical"), "error"),
    ("force model paper", _set("process", "force_model", "paper"), "ok"),
    ("teeth engaged unknown", _set("process", "teeth_engaged", "all"), "error"),
    ("force direction zero", _set("process", "force_direction", [0, 0, 0.0]), "error"),
    ("force direction 2 numbers", _set("process", "force_direction", [1, 0]), "error"),
    ("constraint type unknown", _set("process", "frame_constraints", "A", "type", "Free"), "error"),
    ("constraint Range without min", _del("process", "frame_constraints", "A", "min_deg"), "error"),
    ("constraint min null, Fixed", _set("process", "frame_constraints", "B", "min_deg", None), "ok"),
    ("constraint value a string", _set("process", "frame_constraints", "x", "value_mm", "0"), "error"),
    ("constraint in the wrong unit", _rename("process", "frame_constraints", "x", "value_mm", "value_deg"), "warning"),
    ("constraint axis unknown", _set("process", "frame_constraints", "W", {}), "error"),
    ("frame constraints comment", _set("process", "frame_constraints", "comment", "all fixed"), "error"),
    ("constraint comment", _set("process", "frame_constraints", "A", "comment", "the milling DoF"), "ok"),
    ("frame constraints left out", _del("process", "frame_constraints"), "ok"),
    ("edges empty", _set("product", "edges", []), "error"),
    ("edges an object", _set("product", "edges", {}), "error"),
    ("edge start 2 numbers", _set("product", "edges", 0, "start_mm", [1, 2]), "error"),
    ("edge start 2000 m away", _set("product", "edges", 0, "start_mm", [2e6, -43, 99]), "error"),
    ("edge tool_dir missing", _del("product", "edges", 0, "tool_dir"), "error"),
    ("edge tool_dir zero", _set("product", "edges", 0, "tool_dir", [0, 0, 0]), "error"),
    ("edge feed_dir null", _set("product", "edges", 0, "feed_dir", None), "ok"),
    ("edge feed_dir given", _set("product", "edges", 0, "feed_dir", [1, 0, 0]), "ok"),
    ("edge allow_upward_tool a string", _set("product", "edges", 0, "allow_upward_tool", "yes"), "error"),
    ("edge name a number", _set("product", "edges", 0, "name", 7), "ok"),
    ("edge extra key", _set("product", "edges", 0, "speed", 3), "warning"),
    ("l 0", _set("product", "l", 0), "error"),
    ("l a string", _set("product", "l", "100"), "error"),
    ("schema version 2", _set("schema", "stiffmill.task/2"), "error"),
    ("schema missing", _del("schema"), "error"),
    ("process missing", _del("process"), "error"),
    ("key misspelt (did you mean)", _rename("process", "spindle_speed_rpm", "spindel_speed_rpm"), "error"),
    ("unknown key beside the right one", _set("process", "coolant", True), "warning"),
    ("unknown root key", _set("author", "me"), "warning"),
    ("comment on the product", _set("product", "comment", "the square"), "ok"),
    ("description as lines", _set("description", ["one", "two"]), "ok"),
    ("base_in_world extra key", _set("resource", "base_in_world", "scale", 2), "warning"),
    ("base_in_world null", _set("resource", "base_in_world", None), "ok"),
    ("base_in_world xyz a number", _set("resource", "base_in_world", "xyz_mm", 0), "error"),
    ("configuration 9", _set("resource", "configuration", 9), "error"),
    ("configuration a string", _set("resource", "configuration", "2"), "error"),
    ("compliance units N.m/rad", _set("resource", "compliance_units", "N.m/rad"), "ok"),
    ("compliance units kN.m/rad", _set("resource", "compliance_units", "kN.m/rad"), "error"),
    ("compliance units null", _set("resource", "compliance_units", None), "ok"),
    ("torque_unit (replaced)", _set("resource", "torque_unit", "N.mm"), "error"),
    ("robot missing", _del("resource", "robot"), "error"),
]


@pytest.mark.parametrize("case, mutate, reader", MUTATIONS, ids=[m[0] for m in MUTATIONS])
def test_schema_rejects_what_the_reader_rejects_or_warns_about(task_validator, example, case, mutate, reader):
    mutate(example)
    assert _reader(example) == reader
    errors = [e.message for e in task_validator.iter_errors(example)]
    assert (not errors) == (reader == "ok"), errors


# checks that tie fields together, or look at the robot folder: the reader's alone
SCHEMA_CANNOT_SAY = [
    ("width of cut wider than the tool", _set("process", "width_of_cut_mm", 10), "a_e <= d"),
    ("feed per tooth too large", _set("process", "feed_rate_mm_s", 2000), "f_z = V_f / (n z) of three fields"),
    ("edge of zero length", _set("product", "edges", 1, "end_mm", [1343, -43, 99]), "end - start"),
    ("tool parallel to the feed", _set("product", "edges", 2, "tool_dir", [1, 0, 0]), "tool_dir against end - start"),
    ("tool pointing upward", _set("product", "edges", 0, "tool_dir", [0, 0, 1]), "the allow_upward_tool flags"),
    ("Range min above max", _set("process", "frame_constraints", "A", "min_deg", 200), "min_deg against max_deg"),
    ("Range wider than a turn", _set("process", "frame_constraints", "A", "max_deg", 270), "max - min <= 360"),
    ("B a free Range", _set("process", "frame_constraints", "B", {"type": "Range", "min_deg": -5, "max_deg": 5}),
     "min < max on an axis other than A"),
    ("unknown robot", _set("resource", "robot", "kr5"), "the robot folders"),
    ("unknown tool", _set("resource", "tool", "laser"), "the robot's resource.json"),
    ("configuration 2.0", _set("resource", "configuration", 2.0),
     "JSON Schema counts 2.0 as an integer; the reader wants one written without a point"),
]


@pytest.mark.parametrize("case, mutate, why", SCHEMA_CANNOT_SAY, ids=[m[0] for m in SCHEMA_CANNOT_SAY])
def test_checks_only_the_reader_makes(task_validator, example, case, mutate, why):
    mutate(example)
    assert _reader(example) == "error"
    assert task_validator.is_valid(example), why


def test_robot_not_a_string(task_validator, example):
    example["resource"]["robot"] = 5
    assert not task_validator.is_valid(example)
    assert _reader(example) == "error"


# ---- (4) every key the reader looks for is in the schema, and no other --------------------------------

def _resolve(schema: dict, node: dict) -> list[dict]:
    """``node`` and every subschema it stands for ($ref, anyOf, oneOf, allOf, then, else)."""
    out = [node]
    if "$ref" in node:
        ref = node["$ref"]
        assert ref.startswith("#/$defs/"), ref
        out += _resolve(schema, schema["$defs"][ref.rsplit("/", 1)[-1]])
    for k in ("anyOf", "oneOf", "allOf"):
        for sub in node.get(k, []):
            out += _resolve(schema, sub)
    for k in ("then", "else"):
        if k in node:
            out += _resolve(schema, node[k])
    return out


def _properties(schema: dict, path: str) -> set:
    """The property names the schema gives the object at ``path`` (``process.frame_constraints.A``,
    ``product.edges[0]``, "" for the root), over every branch."""
    nodes = [schema]
    for seg in re.findall(r"[^.\[\]]+|\[\d+\]", path):
        nodes = [b["items"] if seg.startswith("[") else b["properties"][seg]
                 for n in nodes for b in _resolve(schema, n)
                 if ("items" in b if seg.startswith("[") else seg in b.get("properties", {}))]
        assert nodes, f"{path}: the schema has no {seg}"
    return {k for n in nodes for b in _resolve(schema, n) for k in b.get("properties", {})}


def _asked(monkeypatch, docs) -> dict:
    """(object path -> the keys the reader looked for) over reading every document of ``docs``."""
    made = []
    init = task_files._Doc.__init__

    def recording(self, *args, **kwargs):
        init(self, *args, **kwargs)
        made.append(self)

    monkeypatch.setattr(task_files._Doc, "__init__", recording)
    for doc in docs:
        task_from_dict(parse_task_json(json.dumps(doc, indent=2)), "task.json")
    asked: dict = {}
    for d in made:
        asked.setdefault(re.sub(r"\[\d+\]", "[0]", d.path), set()).update(d.asked)
    return asked


def test_every_key_the_reader_asks_for_is_in_the_schema(monkeypatch, task_schema, example):
    with_material = copy.deepcopy(example)
    with_material["process"]["material"] = dict(_MY_STEEL, axial_ratio=0.1, source="a cutting test")
    asked = _asked(monkeypatch, [example, with_material])
    # the walk reached every object of the format
    assert set(asked) == {"", "product", "product.edges[0]", "process", "process.frame_constraints",
                          *(f"process.frame_constraints.{a}" for a in "xyzABC"), "process.material", "resource",
                          "resource.base_in_world"}
    assert sum(len(k) for k in asked.values()) > 50
    for path, keys in asked.items():
        missing = keys - _properties(task_schema, path)
        assert not missing, f"{path or '(root)'}: the reader asks for {sorted(missing)}, the schema lacks them"
        extra = _properties(task_schema, path) - keys - {"comment", "description"}
        assert not extra, f"{path or '(root)'}: the schema has {sorted(extra)}, the reader never asks for them"


# ---- (5) the process file -------------------------------------------------------------------------

GOOD_PROCESS = {
    "schema": "stiffmill.process/1",
    "comment": "the pocket of part 4711",
    "material": "ST-37",
    "depth_of_cut_mm": 1,
    "width_of_cut_mm": 4,
    "teeth": 4,
    "spindle_speed_rpm": 12000,
    "tool_diameter_mm": 8,
    "part_frame": {"xyz_mm": [1300, 0, 99], "abc_deg": [90, 0, 0]},
    "robot": "kuka_kr270_r2700_ultra",
    "tool": "spindle_on_a6",
    "compliance_units": "N.mm/deg",
    "configuration": 6,
    "rapid_mm_s": 500,
    "units": "mm",
}


def _write(tmp_path, doc, name="part.process.json") -> Path:
    p = tmp_path / name
    p.write_text(doc if isinstance(doc, str) else json.dumps(doc, indent=2), encoding="utf-8")
    return p


def _line(path: Path, key: str) -> int:
    """The line of ``"key":`` in the file (the first)."""
    lines = path.read_text(encoding="utf-8").splitlines()
    return next(i for i, s in enumerate(lines, 1) if f'"{key}":' in s)


def test_good_process_file(tmp_path, process_validator):
    options, warnings = load_process(_write(tmp_path, GOOD_PROCESS))
    assert warnings == []
    assert options == {
        "material": "S235JR", "depth_of_cut_mm": 1.0, "width_of_cut_mm": 4.0, "teeth": 4, "spindle_rpm": 12000.0,
        "tool_diameter_mm": 8.0, "part_frame_mm_deg": (1300.0, 0.0, 99.0, 90.0, 0.0, 0.0),
        "robot": "kuka_kr270_r2700_ultra", "tool": "spindle_on_a6", "compliance_units": "N.mm/deg",
        "configuration": 6, "rapid_mm_s": 500.0, "units": "mm"}
    assert isinstance(options["teeth"], int)
    o = ToolpathOptions(**options)
    assert o.spindle_rpm == 12000.0 and o.part_frame_mm_deg[3] == 90.0
    assert list(process_validator.iter_errors(GOOD_PROCESS)) == []


def test_minimal_process_file(tmp_path, process_validator):
    doc = {"schema": "stiffmill.process/1"}
    assert load_process(_write(tmp_path, doc)) == ({}, [])
    assert process_validator.is_valid(doc)


def test_process_spellings_are_normalised(tmp_path):
    doc = {"schema": "stiffmill.process/1", "material": " 1.4301 ", "compliance_units": " N.m/rad", "units": "Inches",
           "teeth": 2.0}
    options, _ = load_process(_write(tmp_path, doc))
    assert options == {"material": "X5CrNi18-10", "compliance_units": "N.m/rad", "units": "inch", "teeth": 2}


@pytest.mark.parametrize("key", ["milling_mode", "spindle_direction"])
def test_process_keys_a_toolpath_task_may_not_take(tmp_path, process_validator, key):
    """Checked always; passed on where ToolpathOptions has the field, else a warning says it is not used."""
    doc = {"schema": "stiffmill.process/1", key: "climb" if key == "milling_mode" else "M04"}
    p = _write(tmp_path, doc)
    options, warnings = load_process(p)
    assert process_validator.is_valid(doc)
    canonical = "down" if key == "milling_mode" else "ccw"
    if key in {f.name for f in dataclasses.fields(ToolpathOptions)}:
        assert options == {key: canonical} and warnings == []
    else:
        assert options == {}
        assert warnings == [f"{p}:{_line(p, key)}: {key} = {doc[key]!r}: a toolpath task has no {key} option; ignored"]
    bad = _write(tmp_path, {**doc, key: "sideways"}, "bad.json")
    with pytest.raises(InputError, match=rf"bad\.json:{_line(bad, key)}: {key} = 'sideways': must be"):
        load_process(bad)
    assert not process_validator.is_valid({**doc, key: "sideways"})


def test_process_unknown_and_misspelt_keys_warn(tmp_path, process_validator):
    doc = {"schema": "stiffmill.process/1", "depht_of_cut_mm": 1, "coolant": True,
           "part_frame": {"xyz_mm": [0, 0, 0], "abc_dg": [0, 0, 0], "comment": "at the origin"}}
    p = _write(tmp_path, doc)
    options, warnings = load_process(p)
    assert options == {"part_frame_mm_deg": (0.0,) * 6}
    assert warnings == [
        f"{p}:{_line(p, 'depht_of_cut_mm')}: depht_of_cut_mm: unknown key, ignored; did you mean 'depth_of_cut_mm'?",
        f"{p}:{_line(p, 'coolant')}: coolant: unknown key, ignored",
        f"{p}:{_line(p, 'abc_dg')}: part_frame.abc_dg: unknown key, ignored; did you mean 'abc_deg'?",
    ]
    assert not process_validator.is_valid(doc)  # the schema is stricter: an unknown key is an error


# key -> bad value -> the error's message after "file:line: " (a regex) -> does the schema reject it too
BAD_PROCESS = [
    ("depth_of_cut_mm", 2000, r"depth_of_cut_mm = 2000: outside the plausible range 0\.001\.\.100 mm of the depth "
                              r"of cut a_p", True),
    ("depth_of_cut_mm", "1 mm", r"depth_of_cut_mm = '1 mm': must be a number", True),
    ("depth_of_cut_mm", None, r"depth_of_cut_mm = None: must be a number", True),
    ("width_of_cut_mm", 10, r"width_of_cut_mm = 10: a_e = 10 mm is wider than the tool diameter tool_diameter_mm = "
                            r"8 mm", False),
    ("teeth", 4.5, r"teeth = 4\.5: must be a whole number >= 1", True),
    ("teeth", 0, r"teeth = 0: must be a whole number >= 1", True),
    ("teeth", 500, r"teeth = 500: outside the plausible range 1\.\.100 of the number of teeth", True),
    ("teeth", True, r"teeth = True: must be a whole number", True),
    ("spindle_speed_rpm", 0, r"spindle_speed_rpm = 0: outside the plausible range 1\.\.100000 rpm", True),
    ("tool_diameter_mm", 500, r"tool_diameter_mm = 500: outside the plausible range 0\.1\.\.200 mm", True),
    ("material", "Kryptonite", r"material = 'Kryptonite': unknown material; known: .*S235JR", True),
    ("material", {"name": "my steel"}, r"material = \{'name': 'my steel'\}: must be the name of a material", True),
    ("robot", "kr5", r"robot = 'kr5': is no bundled robot \(kuka_kr270_r2700_ultra\) nor a robot folder", False),
    ("robot", "kuka_kr270_r2700_ultr", r"robot = 'kuka_kr270_r2700_ultr': is no bundled robot .*; did you mean 'kuka_kr270_r2700_ultra'\?", False),
    ("tool", "spindel_on_a6", r"tool = 'spindel_on_a6': is no tool of kuka_kr270_r2700_ultra; defined: "
                              r"spindle_across_a6, spindle_on_a6; did you mean 'spindle_on_a6'\?", False),
    ("tool", 6, r"tool = 6: must be a non-empty string", True),
    ("compliance_units", "kN.m/rad", r"compliance_units = 'kN\.m/rad': must be one of N\.m/rad", True),
    ("configuration", 9, r"configuration = 9: must be a KUKA Status 0\.\.7", True),
    ("configuration", 2.5, r"configuration = 2\.5: must be a KUKA Status 0\.\.7", True),
    ("rapid_mm_s", 0, r"rapid_mm_s = 0: must be greater than zero", True),
    ("units", "furlong", r"units = 'furlong': must be 'mm' or 'inch'", True),
    ("part_frame", {"xyz_mm": [1, 2]}, r"part_frame\.xyz_mm = \[1, 2\]: must be a list of 3 numbers", True),
    ("part_frame", [0, 0, 0, 0, 0, 0], r"part_frame = \[0, 0, 0, 0, 0, 0\]: must be a JSON object", True),
    ("schema", "stiffmill.task/1", r"schema = 'stiffmill\.task/1': must be 'stiffmill\.process/1'; this is a JSON "
                                   r"task", True),
]


@pytest.mark.parametrize("key, value, message, schema_rejects", BAD_PROCESS,
                         ids=[f"{b[0]}={b[1]!r}" for b in BAD_PROCESS])
def test_bad_process_file(tmp_path, process_validator, key, value, message, schema_rejects):
    doc = {"schema": "stiffmill.process/1", "material": "S235JR", "tool_diameter_mm": 8, key: value}
    p = _write(tmp_path, doc)
    with pytest.raises(InputError) as err:
        load_process(p)
    line = _line(p, "xyz_mm") if key == "part_frame" and isinstance(value, dict) else _line(p, key)
    assert re.fullmatch(rf"{re.escape(str(p))}:{line}: {message}.*", str(err.value), re.S), str(err.value)
    assert process_validator.is_valid(doc) != schema_rejects


def test_process_file_broken(tmp_path):
    with pytest.raises(InputError, match=r"part\.process\.json:3: is not valid JSON"):
        load_process(_write(tmp_path, '{\n  "schema": "stiffmill.process/1",\n  "teeth": 4,,\n}'))
    with pytest.raises(InputError, match=r"part\.process\.json = 'list': must be a JSON object"):
        load_process(_write(tmp_path, "[]"))
    with pytest.raises(InputError, match=r"part\.process\.json:1: schema: is missing"):
        load_process(_write(tmp_path, '{"teeth": 4}'))
    with pytest.raises(InputError, match="cannot be read"):
        load_process(tmp_path / "nowhere.json")


def test_process_robot_folder_beside_the_file(tmp_path):
    from stiffmill.adapters.resource_files import ROBOTS_DIR

    folder = tmp_path / "my_robot"
    folder.mkdir()
    (folder / "resource.json").write_text((ROBOTS_DIR / "kuka_kr270_r2700_ultra" / "resource.json").read_text())
    options, _ = load_process(_write(tmp_path, {"schema": "stiffmill.process/1", "robot": "my_robot",
                                                "tool": "spindle_across_a6"}))
    assert options == {"robot": str(folder), "tool": "spindle_across_a6"}


def test_process_from_text_names_its_source():
    with pytest.raises(InputError, match=r"^cam:2: teeth = 4\.5"):
        process_from_text('{"schema": "stiffmill.process/1",\n "teeth": 4.5}', "cam")
