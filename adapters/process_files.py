"""The process JSON (``stiffmill.process/1``): what a CAM toolpath does not state, for a toolpath task.

A toolpath (APT CL data, G-code, a point list) gives the path and its feeds, often the cutter and the
spindle speed, never the depth and width of cut, the teeth, the material or where the part sits in the
cell. A process file gives them, in mm, deg and rpm::

    {"schema": "stiffmill.process/1", "material": "ST-37", "depth_of_cut_mm": 1, "teeth": 4,
     "part_frame": {"xyz_mm": [1300, 0, 99], "abc_deg": [0, 0, 0]}}

:func:`load_process` checks it -- types, whole numbers, names, the plausible ranges of
:class:`~stiffmill.core.force.CuttingParameters` -- without building anything, and returns the keyword
arguments of :class:`~stiffmill.adapters.toolpath_task.ToolpathOptions` for the keys the file gives, with
the warnings. Errors name the file, the line and the key as the JSON task reader's do
(``part.process.json:4: depth_of_cut_mm = 2000: outside the plausible range 0.001..100 mm of the depth of
cut a_p``); an unknown key is a warning (``part.process.json:7: depht_of_cut_mm: unknown key, ignored;
did you mean 'depth_of_cut_mm'?``). The JSON Schema is ``adapters/schemas/process.schema.json``.
"""
from __future__ import annotations

import dataclasses
import difflib
import math
from pathlib import Path

from stiffmill.core.compliance import parse_compliance_units
from stiffmill.core.errors import InputError, RangeError
from stiffmill.core.force import (DEPTH_OF_CUT_MM, SPINDLE_SPEED_RPM, TEETH, TOOL_DIAMETER_MM, WIDTH_OF_CUT_MIN_MM,
                                  CuttingParameters, material)

from .resource_files import ROBOTS_DIR, bundled_robots, read_resource_json
from .task_files import _Doc, json_file_text, parse_task_text
from .toolpath_task import ToolpathOptions

__all__ = ["SCHEMA", "load_process", "process_from_dict", "process_from_text"]

SCHEMA = "stiffmill.process/1"

# the process file's key -> the ToolpathOptions field it sets (where the names differ)
_OPTION = {"spindle_speed_rpm": "spindle_rpm", "part_frame": "part_frame_mm_deg"}
_UNITS = {"mm": "mm", "inch": "inch", "in": "inch", "inches": "inch"}  # the toolpath readers' spellings


def _fmt(x: float) -> str:
    return f"{x:g}"


def _number(doc: _Doc, key: str, *, null: bool = False) -> float | None:
    """The finite number at ``key`` (None when absent, or null where ``null``)."""
    doc.asked.add(key)
    if key not in doc.data or (null and doc.data[key] is None):
        return None
    v = doc.number(key)
    if not math.isfinite(v):
        raise InputError(doc.field(key), doc.data[key], "must be finite (no NaN or inf)")
    return v


def _ranged(doc: _Doc, key: str, limits: tuple, what: str, unit: str, *, null: bool = False) -> float | None:
    v = _number(doc, key, null=null)
    lo, hi = limits
    if v is not None and not lo <= v <= hi:
        raise RangeError(doc.field(key), doc.data[key], what, f"{_fmt(lo)}..{_fmt(hi)} {unit}".strip())
    return v


def _teeth(doc: _Doc) -> int | None:
    doc.asked.add("teeth")
    if "teeth" not in doc.data:
        return None
    v = doc.data["teeth"]
    if (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not float(v).is_integer()
            or v < 1):
        raise InputError(doc.field("teeth"), v, "must be a whole number >= 1")
    lo, hi = TEETH
    if not lo <= v <= hi:
        raise RangeError(doc.field("teeth"), v, "number of teeth", f"{lo}..{hi}")
    return int(v)


def _spelling(doc: _Doc, key: str) -> str | None:
    """The canonical milling mode or spindle direction at ``key``: the core's own rule (aliases, letter case),
    asked of a :class:`CuttingParameters` of nominal values so that it is not copied here."""
    v = doc.get(key, None)
    if v is None:
        return None
    try:
        c = CuttingParameters(1000.0, 0.005, 0.001, 4, 0.008, **{key: v})
    except InputError as exc:
        raise InputError(doc.field(key), v, exc.problem) from None
    return getattr(c, key)


def _text(doc: _Doc, key: str) -> str | None:
    v = doc.get(key, None)
    if v is None:
        return None
    if not isinstance(v, str) or not v.strip():
        raise InputError(doc.field(key), v, "must be a non-empty string")
    return v.strip()


def _robot(doc: _Doc, base_dir: Path | None) -> str | None:
    """A bundled robot's name, or a robot folder (relative to the process file, or as given)."""
    robot = _text(doc, "robot")
    if robot is None:
        return None
    if base_dir is not None and (base_dir / robot / "resource.json").is_file():
        return str(base_dir / robot)
    if (ROBOTS_DIR / robot / "resource.json").is_file() or (Path(robot) / "resource.json").is_file():
        return robot
    known = bundled_robots()
    close = difflib.get_close_matches(robot, known, n=1, cutoff=0.6)
    raise InputError(doc.field("robot"), robot, f"is no bundled robot ({', '.join(known)}) nor a robot folder"
                     + (f"; did you mean {close[0]!r}?" if close else ""))


def _tool(doc: _Doc, robot: str) -> str | None:
    """A spindle mount of ``robot``'s resource.json (only its names are read)."""
    tool = _text(doc, "tool")
    if tool is None:
        return None
    try:
        _, res = read_resource_json(robot)
    except InputError:  # the robot folder's own fault: said when the task is built
        return tool
    tools = res.get("tools") if isinstance(res, dict) else None
    if isinstance(tools, dict) and tool not in tools:
        close = difflib.get_close_matches(tool, list(tools), n=1, cutoff=0.6)
        raise InputError(doc.field("tool"), tool, f"is no tool of {Path(robot).name}; defined: "
                         f"{', '.join(sorted(tools))}" + (f"; did you mean {close[0]!r}?" if close else ""))
    return tool


def _part_frame(root: _Doc) -> tuple | None:
    raw = root.get("part_frame", None)
    if raw is None:
        return None
    if not isinstance(raw, dict):  # said here, at its line (a _Doc of a non-object knows no line)
        raise InputError(root.field("part_frame"), raw, 'must be a JSON object {"xyz_mm": [X, Y, Z], "abc_deg": [A, B, C]}')
    pf = root.sub("part_frame")
    xyz, abc = pf.vector("xyz_mm", [0.0, 0.0, 0.0]), pf.vector("abc_deg", [0.0, 0.0, 0.0])
    for key, v in (("xyz_mm", xyz), ("abc_deg", abc)):
        if not all(math.isfinite(x) for x in v):
            raise InputError(pf.field(key), pf.data[key], "must be finite (no NaN or inf)")
    return tuple(xyz + abc)


def _read(root: _Doc, base_dir: Path | None) -> dict:
    """Every key of the process file, checked, by its name in the file (None where it is not given)."""
    v: dict = {}
    raw = root.get("material", None)
    if raw is not None:
        if not isinstance(raw, str):
            raise InputError(root.field("material"), raw, "must be the name of a material (for a material given by "
                                                          "its coefficients, write a JSON task)")
        try:
            v["material"] = material(raw).name
        except InputError as exc:
            raise InputError(root.field("material"), raw, exc.problem) from None
    v["depth_of_cut_mm"] = _ranged(root, "depth_of_cut_mm", DEPTH_OF_CUT_MM, "depth of cut a_p", "mm")
    v["tool_diameter_mm"] = _ranged(root, "tool_diameter_mm", TOOL_DIAMETER_MM, "tool diameter", "mm")
    v["width_of_cut_mm"] = _ranged(root, "width_of_cut_mm", (WIDTH_OF_CUT_MIN_MM, TOOL_DIAMETER_MM[1]),
                                   "width of cut a_e", "mm", null=True)
    d, ae = v["tool_diameter_mm"], v["width_of_cut_mm"]
    if d is not None and ae is not None and ae > d * (1 + 1e-12):
        raise InputError(root.field("width_of_cut_mm"), root.data["width_of_cut_mm"],
                         f"a_e = {_fmt(ae)} mm is wider than the tool diameter tool_diameter_mm = {_fmt(d)} mm "
                         "(a_e <= d; a_e = d is a full slot)")
    v["teeth"] = _teeth(root)
    v["spindle_speed_rpm"] = _ranged(root, "spindle_speed_rpm", SPINDLE_SPEED_RPM, "spindle speed", "rpm")
    v["milling_mode"] = _spelling(root, "milling_mode")
    v["spindle_direction"] = _spelling(root, "spindle_direction")
    v["part_frame"] = _part_frame(root)
    v["robot"] = _robot(root, base_dir)
    v["tool"] = _tool(root, v["robot"] or ToolpathOptions.robot)
    units = root.get("compliance_units", None)
    if units is not None:
        torque, deflection = parse_compliance_units(units, root.field("compliance_units"))
        v["compliance_units"] = f"{torque}/{deflection}"
    cfg = root.get("configuration", None)
    if "configuration" in root.data and (isinstance(cfg, bool) or not isinstance(cfg, int) or not 0 <= cfg <= 7):
        raise InputError(root.field("configuration"), cfg, "must be a KUKA Status 0..7")
    v["configuration"] = cfg
    rapid = _number(root, "rapid_mm_s")
    if rapid is not None and not rapid > 0:
        raise InputError(root.field("rapid_mm_s"), root.data["rapid_mm_s"], "must be greater than zero")
    v["rapid_mm_s"] = rapid
    feed = _number(root, "feed_mm_min")
    if feed is not None and not feed > 0:
        raise InputError(root.field("feed_mm_min"), root.data["feed_mm_min"], "must be greater than zero")
    v["feed_mm_min"] = feed
    length = root.get("units", None)
    if length is not None:
        u = _UNITS.get(length.strip().lower()) if isinstance(length, str) else None
        if u is None:
            raise InputError(root.field("units"), length, "must be 'mm' or 'inch' (the toolpath's length unit)")
        length = u
    v["units"] = length
    return v


def process_from_dict(data, source: str = "<process>", base_dir: Path | None = None) -> tuple[dict, list[str]]:
    """``(options, warnings)`` of a parsed ``stiffmill.process/1`` document: ``options`` are the keyword
    arguments of :class:`ToolpathOptions` for the keys it gives; ``warnings`` one line per unknown key and
    per key a toolpath task does not take. A robot folder is looked for under ``base_dir`` first."""
    if not isinstance(data, dict):
        raise InputError(source, type(data).__name__, f"must be a JSON object (a {SCHEMA} document)")
    root = _Doc(data, "", source)
    schema = root.get("schema")
    if schema != SCHEMA:
        hint = "; this is a JSON task (stiffmill plan takes it as the task)" if schema == "stiffmill.task/1" else ""
        raise InputError(root.field("schema"), schema, f"must be {SCHEMA!r}{hint}")
    values = _read(root, base_dir)
    fields = {f.name for f in dataclasses.fields(ToolpathOptions)}
    options, warnings = {}, []
    for key, value in values.items():
        if value is None:
            continue
        name = _OPTION.get(key, key)
        if name in fields:
            options[name] = value
        else:  # read and checked, but nothing takes it yet
            warnings.append(f"{root.field(key)} = {root.data[key]!r}: a toolpath task has no {name} option; ignored")
    return options, root.unknown_keys() + warnings


def process_from_text(text: str, source: str = "<process>", base_dir: Path | None = None) -> tuple[dict, list[str]]:
    """:func:`process_from_dict` of JSON text; a syntax error names ``source`` and the line."""
    return process_from_dict(parse_task_text(text, source), source, base_dir)


def load_process(path: str | Path) -> tuple[dict, list[str]]:
    """Read a ``stiffmill.process/1`` file: ``(ToolpathOptions keyword arguments, warnings)``."""
    p = Path(path)
    return process_from_text(json_file_text(p), str(p), p.parent)
