"""The JSON task format (``stiffmill.task/1``): a milling task in mm and deg, read into a core task.

Lengths are in mm and angles in deg in the file (the keys say so); they become SI here. Every error
names the file, the line (when the task was read from text, :func:`load_task`, :func:`task_from_text`)
and the field as the file spells it, with the value as written: ``task.json:97: process.depth_of_cut_mm
= 2000: outside the plausible range 0.001..100 mm of the depth of cut a_p``. Edges are named 1-based
beside their JSON index (``product.edges[1].tool_dir (edge 2 of 4 'B-C')``). The plausible ranges are
the core's (:class:`~stiffmill.core.force.CuttingParameters`, :class:`~stiffmill.core.product.Edge`,
:class:`~stiffmill.core.product.ProductModel`); a tool pointing upward needs ``"allow_upward_tool": true``
on the edge or on the product. See ``examples/square/task.json``.
"""
from __future__ import annotations

import difflib
import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from stiffmill.core._checks import Shown
from stiffmill.core.collision import Box
from stiffmill.core.errors import InputError
from stiffmill.core.force import MATERIAL_COEFFICIENTS, CuttingParameters, Material, material, material_with
from stiffmill.core.process import AXES, FrameConstraint, ProcessFrameConstraints, ProcessModel
from stiffmill.core.product import Edge, ProductModel, Workpiece, edge_label
from stiffmill.core.task import MillingTask

from .json_text import json_file_text, line_of, parse_task_json, parse_task_text, task_text  # noqa: F401 (API)
from .resource_files import load_resource
from .stl import box_mesh
from .units import deg_to_rad, mm_to_m, pose_from_xyz_mm_rpy_deg

__all__ = ["LoadedTask", "load_task", "task_from_dict", "task_from_text", "parse_task_json", "SCHEMA"]

SCHEMA = "stiffmill.task/1"

# core field (last part) -> the task file's key, for the cutting parameters and the edges
_CUTTING_KEYS = {"spindle_speed_rpm": "spindle_speed_rpm", "feed_rate_m_s": "feed_rate_mm_s",
                 "depth_of_cut_m": "depth_of_cut_mm", "teeth": "teeth", "tool_diameter_m": "tool_diameter_mm",
                 "width_of_cut_m": "width_of_cut_mm", "milling_mode": "milling_mode",
                 "spindle_direction": "spindle_direction"}
_EDGE_KEYS = {"start": "start_mm", "end": "end_mm", "tool_dir": "tool_dir", "feed_dir": "feed_dir",
              "allow_upward_tool": "allow_upward_tool", "start/end": "start_mm"}


@dataclass(frozen=True)
class LoadedTask:
    """A task read from a file -- a JSON task or an AML project -- with where it came from.

    ``warnings``: what did not stop the import, one line each (``file:line: element path: message``);
    ``files``: the files an AML project referenced, by role. The IK configuration is the task's own
    (:attr:`MillingTask.configuration`); :attr:`configuration` reads it.
    """

    task: MillingTask
    source: str
    warnings: list = field(default_factory=list)
    files: dict = field(default_factory=dict)

    @property
    def configuration(self) -> int:
        return self.task.configuration


_NOTE_KEYS = ("comment", "description")  # free text for people, allowed in any object of a task


class _Doc:
    """A JSON object with the path of names that leads to it, for error messages."""

    def __init__(self, data, path: str, source: str, registry: list | None = None):
        self.source, self.path = source, path
        if not isinstance(data, dict):
            raise InputError(self.field(), data, "must be a JSON object")
        self.data = data
        self.asked: set = set()  # the keys the reader looked for: what is left over is unknown
        self.registry = [] if registry is None else registry  # every object of one document
        self.registry.append(self)

    def child(self, data, path: str) -> "_Doc":
        """Another object of the same document (an item of a list)."""
        return _Doc(data, path, self.source, self.registry)

    def _misspelt(self, key: str) -> str | None:
        """The key written here that ``key`` was probably meant by (close, and not asked for itself)."""
        left = [k for k in self.data if isinstance(k, str) and k not in self.asked]
        close = difflib.get_close_matches(key, left, n=1, cutoff=0.75)
        return close[0] if close else None

    def field(self, key: str | None = None, label: str = "", obj=None) -> str:
        """``file:line: path.key`` of a member (or of this object), as messages name it."""
        line = line_of(self.data if obj is None and hasattr(self, "data") else obj, key)
        name = ".".join(p for p in (self.path, key) if p) or "(task)"
        return f"{self.source}" + (f":{line}" if line else "") + f": {name}" + (f" ({label})" if label else "")

    @property
    def where(self) -> str:
        return self.field()

    def get(self, key, default=...):
        self.asked.add(key)
        if key not in self.data:
            if default is ...:
                typo = self._misspelt(key)
                if typo is not None:  # at the line of the misspelt key
                    line = line_of(self.data, typo)
                    name = ".".join(p for p in (self.path, key) if p)
                    raise InputError(f"{self.source}" + (f":{line}" if line else "") + f": {name}", InputError.NO_VALUE,
                                     f"is missing; the task has {typo!r} here: did you mean {key!r}?")
                raise InputError(self.field(key), InputError.NO_VALUE, "is missing")
            return default
        return self.data[key]

    def sub(self, key) -> "_Doc":
        return _Doc(self.get(key), f"{self.path}.{key}" if self.path else key, self.source, self.registry)

    def unknown_keys(self) -> list[str]:
        """Warnings for the keys of every object of this document that the reader never looked for."""
        out = []
        for doc in self.registry:
            for key in doc.data:
                if key in doc.asked or key in _NOTE_KEYS:
                    continue
                close = difflib.get_close_matches(str(key), [k for k in doc.asked if k not in doc.data], n=1,
                                                  cutoff=0.75)
                out.append(f"{doc.field(str(key))}: unknown key, ignored"
                           + (f"; did you mean {close[0]!r}?" if close else ""))
        return out

    def number(self, key, default=...):
        v = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(self.field(key), v, "must be a number")
        return float(v)

    def vector(self, key, default=...):
        v = self.get(key, default)
        if not isinstance(v, list) or len(v) != 3 or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise InputError(self.field(key), v, "must be a list of 3 numbers")
        return [float(x) for x in v]

    def flag(self, key) -> bool:
        v = self.get(key, False)
        if not isinstance(v, bool):
            raise InputError(self.field(key), v, "must be true or false")
        return v

    def error(self, key: str, exc: InputError, label: str = "") -> InputError:
        """The core's error about this object's member ``key``, in the file's terms: its line, its key and
        the value as written (the core's SI value is not shown)."""
        value = self.data.get(key) if key in self.data else None
        detail = getattr(exc, "detail", None) or exc.problem
        return InputError(self.field(key, label), value, detail)


def _constraint(axis: str, doc: _Doc) -> FrameConstraint:
    unit, conv = ("deg", deg_to_rad) if axis in ("A", "B", "C") else ("mm", mm_to_m)
    kind = doc.get("type", "Fixed")
    value = float(conv(doc.number(f"value_{unit}", 0.0)))
    lo = None if doc.get(f"min_{unit}", None) is None else doc.number(f"min_{unit}")
    hi = None if doc.get(f"max_{unit}", None) is None else doc.number(f"max_{unit}")
    if kind == "Range" and (lo is None or hi is None):
        known = ("type", f"value_{unit}", f"min_{unit}", f"max_{unit}", "comment", "description")
        given = [k for k in doc.data if k not in known]
        raise InputError(doc.field(), Shown(json.dumps(doc.data, ensure_ascii=False)), f"a Range needs min_{unit} and max_{unit} ({unit})"
                         + (f"; {', '.join(given)} {'is' if len(given) == 1 else 'are'} no key of it" if given else ""))
    if kind == "Range" and lo is not None and hi is not None:  # said in the file's unit, not the core's
        if lo > hi:
            raise InputError(doc.field(f"min_{unit}"), doc.get(f"min_{unit}"),
                             f"is greater than max_{unit} = {doc.get(f'max_{unit}')!r}")
        if axis in ("A", "B", "C") and hi - lo > 360.0 + 1e-9:
            raise InputError(doc.field(f"max_{unit}"), doc.get(f"max_{unit}"),
                             f"the range {lo:g}..{hi:g} deg spans more than a full turn")
    try:
        return FrameConstraint(axis, kind, value, None if lo is None else float(conv(lo)),
                               None if hi is None else float(conv(hi)))
    except InputError as exc:
        if exc.field.startswith(doc.source):
            raise
        key = {"type": "type", "value": f"value_{unit}", "min": f"min_{unit}", "max": f"max_{unit}"}.get(
            exc.field.rsplit(".", 1)[-1])
        if key is None:  # about the constraint as a whole: shown as written, not in the core's SI
            raise InputError(doc.field(), Shown(json.dumps(doc.data, ensure_ascii=False)), exc.problem) from None
        raise doc.error(key, exc) from None


def _material(proc: _Doc, source: str) -> Material:
    """``material``: a name from the table (``"ST-37"``) or an object with the coefficients, e.g.
    ``{"name": "my steel", "kc1_1_n_mm2": 1800, "mc": 0.2, "radial_ratio": 0.35}`` (a ``name`` alone looks
    the table up; coefficients given beside it replace the table's)."""
    raw = proc.get("material")
    if isinstance(raw, str):
        try:
            return material(raw)
        except InputError as exc:
            raise InputError(proc.field("material"), exc.value, exc.problem) from None
    m = proc.sub("material")
    known = {"name", "kc1_1_n_mm2", "mc", "radial_ratio", "axial_ratio", "source"}
    m.asked |= known
    unknown = sorted(set(m.data) - known)
    if unknown:
        raise InputError(m.field(unknown[0]), m.data[unknown[0]], f"unknown field; use {', '.join(sorted(known))}")
    given = {k: m.number(k) for k in MATERIAL_COEFFICIENTS if k in m.data}
    name, own_source = m.get("name", None), m.get("source", None)
    try:
        return material_with(None if name is None else str(name), given, source,
                             None if own_source is None else str(own_source))
    except InputError as exc:  # the core's message at the member of the file
        key = "name" if exc.field == "process.material" else exc.field.rsplit(".", 1)[-1]
        raise InputError(m.field(key), m.data.get(key, exc.value), exc.problem) from None


def _edges(prod: _Doc) -> list[Edge]:
    edges_raw = prod.get("edges")
    if not isinstance(edges_raw, list) or not edges_raw:
        raise InputError(prod.field("edges"), edges_raw, "must be a non-empty list of edges")
    edges, n = [], len(edges_raw)
    for i, e in enumerate(edges_raw):
        d = prod.child(e, f"{prod.path}.edges[{i}]")
        name = str(d.get("name", f"{i + 1}"))
        label = edge_label(i, n, name)
        feed = d.get("feed_dir", None)
        start, end, tool = d.vector("start_mm"), d.vector("end_mm"), d.vector("tool_dir")
        feed = None if feed is None else d.vector("feed_dir")
        allow = d.flag("allow_upward_tool")
        try:
            edges.append(Edge(mm_to_m(start), mm_to_m(end), tool, feed, name=name, allow_upward_tool=allow))
        except InputError as exc:
            part = exc.field.rsplit(".", 1)[-1]
            if part == "feed_dir" and feed is None:
                part = "end"  # the feed direction defaults to end - start
            key = _EDGE_KEYS.get(part)
            if key is None:  # the edge as a whole (its length): at the edge object
                raise InputError(f"{d.field(label=label)} {part}", exc.value,
                                 getattr(exc, "detail", None) or exc.problem) from None
            raise d.error(key, exc, label) from None
    return edges


def box_of(d: _Doc, kind: str, default_name: str = "") -> Box:
    """A box of the cell: ``{"name", "size_mm": [x, y, z], "xyz_mm": centre, "rpy_deg": axes}`` (world)."""
    size = d.vector("size_mm")
    xyz, rpy = d.vector("xyz_mm", [0, 0, 0]), d.vector("rpy_deg", [0, 0, 0])
    for key, v in (("size_mm", size), ("xyz_mm", xyz), ("rpy_deg", rpy)):
        if not all(np.isfinite(v)):
            raise InputError(d.field(key), d.get(key), "must be finite numbers")
    if min(size) <= 0:
        raise InputError(d.field("size_mm"), d.get("size_mm"), "must be positive in x, y and z (mm)")
    name = d.get("name", None)
    return Box(str(name) if name is not None else (default_name or kind), mm_to_m(np.asarray(size)) / 2,
               pose_from_xyz_mm_rpy_deg(xyz, rpy), kind)


def _workpiece(prod: _Doc) -> tuple[Workpiece | None, Box | None]:
    """The product's ``workpiece``: a box (``size_mm``, ``xyz_mm``, ``rpy_deg``) and its triangle mesh."""
    if prod.get("workpiece", None) is None:
        return None, None
    box = box_of(prod.sub("workpiece"), "workpiece")
    v, t = box_mesh(-box.half_m, box.half_m)
    return Workpiece(box.name, v @ box.pose[:3, :3].T + box.pose[:3, 3], t), box


def _cell(resd: _Doc) -> tuple:
    """The resource's ``cell``: ``{"table": box, "fixtures": [box, ...]}`` (see :func:`box_of`)."""
    if resd.get("cell", None) is None:
        return ()
    cell = resd.sub("cell")
    out = []
    if cell.get("table", None) is not None:
        out.append(box_of(cell.sub("table"), "table"))
    fixtures = cell.get("fixtures", [])
    if not isinstance(fixtures, list):
        raise InputError(cell.field("fixtures"), fixtures, "must be a list of boxes {name, size_mm, xyz_mm, rpy_deg}")
    for i, f in enumerate(fixtures):
        if not isinstance(f, dict):
            raise InputError(cell.field("fixtures"), f, f"item {i} must be a box {{name, size_mm, xyz_mm, rpy_deg}}")
        out.append(box_of(cell.child(f, f"{cell.path}.fixtures[{i}]"), "fixture", f"fixtures[{i}]"))
    return tuple(out)


def _product(prod: _Doc) -> tuple[ProductModel, Box | None]:
    """The product, and its workpiece as a box of the cell (None without one)."""
    edges = _edges(prod)
    mesh, box = _workpiece(prod)
    try:
        return ProductModel(tuple(edges), prod.number("l", 100.0), mesh,
                            allow_upward_tool=prod.flag("allow_upward_tool")), box
    except InputError as exc:
        number = getattr(exc, "edge_number", None)
        if number is None:
            if exc.field.startswith(prod.source):
                raise
            raise prod.error(exc.field.rsplit(".", 1)[-1], exc) from None
        d = prod.child(prod.get("edges")[number - 1], f"{prod.path}.edges[{number - 1}]")
        e = edges[number - 1]
        if exc.field.endswith(".start"):  # the edge does not start where the one before ended
            raise InputError(d.field("start_mm", edge_label(number - 1, len(edges), e.name)), d.get("start_mm"),
                             exc.problem) from None
        raise InputError(d.field("tool_dir", edge_label(number - 1, len(edges), e.name)), d.get("tool_dir"),
                         f"the tool points upward (world z component {e.tool_dir[2]:.3g} > 0.1, against gravity: a "
                         "spindle below the part pointing up); if that is meant, set \"allow_upward_tool\": true on "
                         "this edge or on the product") from None


def _cutting(proc: _Doc) -> CuttingParameters:
    ae = proc.get("width_of_cut_mm", None)
    teeth = proc.get("teeth")
    if isinstance(teeth, bool) or not isinstance(teeth, (int, float)):
        raise InputError(proc.field("teeth"), teeth, "must be a whole number >= 1")
    try:
        return CuttingParameters(
            spindle_speed_rpm=proc.number("spindle_speed_rpm"),
            feed_rate_m_s=float(mm_to_m(proc.number("feed_rate_mm_s"))),
            depth_of_cut_m=float(mm_to_m(proc.number("depth_of_cut_mm"))),
            teeth=teeth,
            tool_diameter_m=float(mm_to_m(proc.number("tool_diameter_mm"))),
            width_of_cut_m=None if ae is None else float(mm_to_m(proc.number("width_of_cut_mm"))),
            milling_mode=proc.get("milling_mode", "down"),
            spindle_direction=proc.get("spindle_direction", "cw"),
        )
    except InputError as exc:
        if exc.field.startswith(proc.source):
            raise
        key = _CUTTING_KEYS.get(exc.field.rsplit(".", 1)[-1])
        if key is None or key not in proc.data:
            raise
        raise proc.error(key, exc) from None


def task_from_dict(data: dict, source: str = "<task>", base_dir: Path | None = None) -> LoadedTask:
    """Build a task from a parsed ``stiffmill.task/1`` document; errors name ``source``, the field and, for a
    document read by :func:`parse_task_json`, the line."""
    try:
        root = _Doc(data, "", source)
        if root.get("schema") != SCHEMA:
            raise InputError(root.field("schema"), root.get("schema"), f"must be {SCHEMA!r}")
        product, workpiece_box = _product(root.sub("product"))

        proc = root.sub("process")
        cutting = _cutting(proc)
        fc = proc.get("frame_constraints", {})
        fc_doc = proc.child(fc, f"{proc.path}.frame_constraints")
        fc_doc.asked |= set(AXES)
        unknown = set(fc) - set(AXES)
        if unknown:
            raise InputError(fc_doc.field(), sorted(unknown)[0], f"unknown axis; use {', '.join(AXES)}")
        # axes the file leaves out keep Listing 1's defaults (A a full-turn Range, the others Fixed at 0)
        try:
            constraints = ProcessFrameConstraints(**{a: _constraint(a, fc_doc.sub(a)) for a in AXES if a in fc})
        except InputError as exc:
            axis = exc.field.rsplit(".", 1)[-1]
            if exc.field.startswith(source) or axis not in fc:
                raise
            raise InputError(fc_doc.field(axis), Shown(json.dumps(fc[axis], ensure_ascii=False)), exc.problem) from None  # as written
        mat = _material(proc, source)
        try:
            process = ProcessModel(cutting, mat, constraints, tuple(proc.vector("force_direction", [-1.0, 0.0, 0.0])),
                                   proc.get("teeth_engaged", "paper"), proc.get("force_model", "mechanistic"))
        except InputError as exc:
            key = exc.field.rsplit(".", 1)[-1]
            if exc.field.startswith(source) or key not in proc.data:
                raise
            raise InputError(proc.field(key), proc.data[key], exc.problem) from None

        resd = root.sub("resource")
        base = resd.get("base_in_world", None)
        base_t = None
        if base is not None:
            b = resd.sub("base_in_world")
            base_t = pose_from_xyz_mm_rpy_deg(b.vector("xyz_mm", [0, 0, 0]), b.vector("rpy_deg", [0, 0, 0]))
        robot = resd.get("robot")
        if not isinstance(robot, str) or not robot.strip():
            raise InputError(resd.field("robot"), robot, "must be the name of a bundled robot or a robot folder")
        if base_dir is not None and (base_dir / str(robot)).is_dir():
            robot = base_dir / str(robot)
        if "torque_unit" in resd.data:
            raise InputError(resd.field("torque_unit"), resd.get("torque_unit"),
                             "is replaced by compliance_units (e.g. \"N.mm/deg\"): the reading of both table units")
        units = resd.get("compliance_units", None)
        if units is not None:
            from stiffmill.core.compliance import parse_compliance_units

            parse_compliance_units(units, resd.field("compliance_units"))
        try:
            resource = load_resource(robot, str(resd.get("tool")), base_t, units)
        except InputError as exc:  # named by the robot folder's files; say which key of the task led there
            if exc.field.startswith(source):
                raise
            if exc.field == "resource.robot":
                raise InputError(resd.field("robot"), exc.value, exc.problem) from None
            key = "tool" if ".tools" in exc.field or exc.field.startswith("tool") else "robot"
            raise InputError(f"{resd.field(key)}: {exc.field}", exc.value, exc.problem) from None
        except UnicodeDecodeError as exc:  # resource_files reads the robot folder's files as UTF-8 text
            raise InputError(resd.field("robot"), resd.get("robot"),
                             f"a file of this robot folder is not UTF-8 text (byte 0x{exc.object[exc.start]:02x} at "
                             f"offset {exc.start}); save its resource.json and URDF as UTF-8") from None
        cfg = resd.get("configuration", 2)
        if isinstance(cfg, bool) or not isinstance(cfg, int) or not 0 <= cfg <= 7:
            raise InputError(resd.field("configuration"), cfg, "must be a KUKA Status 0..7")
        cell = _cell(resd)
        if workpiece_box is not None:  # the box itself, oriented, not its mesh's bounding box
            cell += (workpiece_box,)
        if cell:
            resource = replace(resource, obstacles=cell)
        task = MillingTask(product, process, resource, str(root.get("name", "")), cfg)
        return LoadedTask(task, source, root.unknown_keys())
    except InputError as exc:
        if exc.field.startswith(source):
            raise
        raise InputError(f"{source}: {exc.field}", exc.value, exc.problem) from None


def task_from_text(text: str, source: str = "<task>", base_dir: Path | None = None) -> LoadedTask:
    """A task from ``stiffmill.task/1`` JSON text; errors name ``source``, the line and the field."""
    return task_from_dict(parse_task_text(text, source), source, base_dir)


def load_task(path: str | Path) -> LoadedTask:
    """Read a ``stiffmill.task/1`` JSON file."""
    p = Path(path)
    return task_from_text(json_file_text(p), str(p), p.parent)
