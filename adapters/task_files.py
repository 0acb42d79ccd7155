"""The JSON task format (``stiffmill.task/1``): a milling task in mm and deg, read into a core task.

Lengths are in mm and angles in deg in the file (the keys say so); they become SI here. Every error
names the file and the field. See ``examples/square/task.json``.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from stiffmill.core.errors import InputError
from stiffmill.core.force import CuttingParameters, Material, material
from stiffmill.core.process import AXES, FrameConstraint, ProcessFrameConstraints, ProcessModel
from stiffmill.core.product import Edge, ProductModel
from stiffmill.core.task import MillingTask

from .resource_files import load_resource
from .units import deg_to_rad, mm_to_m, pose_from_xyz_mm_rpy_deg

__all__ = ["TaskFile", "load_task", "task_from_dict", "SCHEMA"]

SCHEMA = "stiffmill.task/1"


@dataclass(frozen=True)
class TaskFile:
    """A task read from a file, with the options the file carries beyond the core task."""

    task: MillingTask
    configuration: int
    source: str


class _Doc:
    """A JSON object with the path of names that leads to it, for error messages."""

    def __init__(self, data, where: str):
        if not isinstance(data, dict):
            raise InputError(where, data, "must be a JSON object")
        self.data, self.where = data, where

    def get(self, key, default=...):
        if key not in self.data:
            if default is ...:
                raise InputError(f"{self.where}.{key}", None, "is missing")
            return default
        return self.data[key]

    def sub(self, key) -> "_Doc":
        return _Doc(self.get(key), f"{self.where}.{key}")

    def number(self, key, default=...):
        v = self.get(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"{self.where}.{key}", v, "must be a number")
        return float(v)

    def vector(self, key, default=...):
        v = self.get(key, default)
        if not isinstance(v, list) or len(v) != 3 or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in v):
            raise InputError(f"{self.where}.{key}", v, "must be a list of 3 numbers")
        return [float(x) for x in v]


def _constraint(axis: str, doc: _Doc) -> FrameConstraint:
    unit, conv = ("deg", deg_to_rad) if axis in ("A", "B", "C") else ("mm", mm_to_m)
    kind = doc.get("type", "Fixed")
    value = float(conv(doc.number(f"value_{unit}", 0.0)))
    lo = doc.get(f"min_{unit}", None)
    hi = doc.get(f"max_{unit}", None)
    return FrameConstraint(axis, kind, value,
                           None if lo is None else float(conv(doc.number(f"min_{unit}"))),
                           None if hi is None else float(conv(doc.number(f"max_{unit}"))))


def _material(proc: _Doc, source: str) -> Material:
    """``material``: a name from the table (``"ST-37"``) or an object with the coefficients, e.g.
    ``{"name": "my steel", "kc1_1_n_mm2": 1800, "mc": 0.2, "radial_ratio": 0.35}`` (a ``name`` alone looks
    the table up; coefficients given beside it replace the table's)."""
    raw = proc.get("material")
    if isinstance(raw, str):
        return material(raw)
    m = _Doc(raw, f"{proc.where}.material")
    known = {"name", "kc1_1_n_mm2", "mc", "radial_ratio", "axial_ratio", "source"}
    unknown = sorted(set(m.data) - known)
    if unknown:
        raise InputError(f"{m.where}.{unknown[0]}", m.data[unknown[0]], f"unknown field; use {', '.join(sorted(known))}")
    coefficients = {"kc1_1_n_mm2", "mc", "radial_ratio"}
    given = sorted(set(m.data) & (coefficients | {"axial_ratio"}))
    base, lookup_error = None, None
    if "name" in m.data and not coefficients <= set(m.data):
        try:
            base = material(m.get("name"))
        except InputError as exc:
            if not given:
                raise  # a name alone: say it is not in the table
            lookup_error = exc

    def coefficient(key: str, fallback):
        if key in m.data:
            return m.number(key)
        if fallback is None:
            why = f"; {lookup_error.value!r} is not in the material table" if lookup_error else ""
            raise InputError(f"{m.where}.{key}", None, f"is missing (give it, or the name of a known material){why}")
        return fallback

    if base is not None and given:
        origin = f"{base.source}; {', '.join(given)} given in {source}"
    else:
        origin = base.source if base is not None else f"given in {source}"
    return Material(str(m.get("name", "custom")),
                    coefficient("kc1_1_n_mm2", base and base.kc1_1_n_mm2),
                    coefficient("mc", base and base.mc),
                    coefficient("radial_ratio", base and base.radial_ratio),
                    str(m.get("source", origin)),
                    coefficient("axial_ratio", base.axial_ratio if base else 0.0))


def task_from_dict(data: dict, source: str = "<task>", base_dir: Path | None = None) -> TaskFile:
    """Build a task from a parsed ``stiffmill.task/1`` document; errors name ``source`` and the field."""
    try:
        root = _Doc(data, source)
        if root.get("schema") != SCHEMA:
            raise InputError(f"{source}.schema", root.get("schema"), f"must be {SCHEMA!r}")
        prod = root.sub("product")
        edges_raw = prod.get("edges")
        if not isinstance(edges_raw, list) or not edges_raw:
            raise InputError(f"{prod.where}.edges", edges_raw, "must be a non-empty list of edges")
        edges = []
        for i, e in enumerate(edges_raw):
            d = _Doc(e, f"{prod.where}.edges[{i}]")
            feed = d.get("feed_dir", None)
            edges.append(Edge(mm_to_m(d.vector("start_mm")), mm_to_m(d.vector("end_mm")), d.vector("tool_dir"),
                              None if feed is None else d.vector("feed_dir"), name=str(d.get("name", f"{i + 1}"))))
        product = ProductModel(tuple(edges), prod.number("l", 100.0))

        proc = root.sub("process")
        ae = proc.get("width_of_cut_mm", None)
        teeth = proc.get("teeth")
        if isinstance(teeth, bool) or not isinstance(teeth, (int, float)):
            raise InputError(f"{proc.where}.teeth", teeth, "must be a whole number >= 1")
        cutting = CuttingParameters(
            spindle_speed_rpm=proc.number("spindle_speed_rpm"),
            feed_rate_m_s=float(mm_to_m(proc.number("feed_rate_mm_s"))),
            depth_of_cut_m=float(mm_to_m(proc.number("depth_of_cut_mm"))),
            teeth=teeth,
            tool_diameter_m=float(mm_to_m(proc.number("tool_diameter_mm"))),
            width_of_cut_m=None if ae is None else float(mm_to_m(proc.number("width_of_cut_mm"))),
            milling_mode=proc.get("milling_mode", "down"),
            spindle_direction=proc.get("spindle_direction", "cw"),
        )
        fc = proc.get("frame_constraints", {})
        fc_doc = _Doc(fc, f"{proc.where}.frame_constraints")
        unknown = set(fc) - set(AXES)
        if unknown:
            raise InputError(f"{fc_doc.where}", sorted(unknown)[0], f"unknown axis; use {', '.join(AXES)}")
        # axes the file leaves out keep Listing 1's defaults (A a full-turn Range, the others Fixed at 0)
        constraints = ProcessFrameConstraints(**{a: _constraint(a, fc_doc.sub(a)) for a in AXES if a in fc})
        process = ProcessModel(cutting, _material(proc, source), constraints,
                               tuple(proc.vector("force_direction", [-1.0, 0.0, 0.0])),
                               proc.get("teeth_engaged", "paper"), proc.get("force_model", "mechanistic"))

        resd = root.sub("resource")
        base = resd.get("base_in_world", None)
        base_t = None
        if base is not None:
            b = resd.sub("base_in_world")
            base_t = pose_from_xyz_mm_rpy_deg(b.vector("xyz_mm", [0, 0, 0]), b.vector("rpy_deg", [0, 0, 0]))
        robot = resd.get("robot")
        if base_dir is not None and (base_dir / str(robot)).is_dir():
            robot = base_dir / str(robot)
        if "torque_unit" in resd.data:
            raise InputError(f"{resd.where}.torque_unit", resd.get("torque_unit"),
                             "is replaced by compliance_units (e.g. \"N.mm/deg\"): the reading of both table units")
        units = resd.get("compliance_units", None)
        if units is not None:
            from stiffmill.core.compliance import parse_compliance_units

            parse_compliance_units(units, f"{resd.where}.compliance_units")
        resource = load_resource(robot, str(resd.get("tool")), base_t, units)
        cfg = resd.get("configuration", 2)
        if isinstance(cfg, bool) or not isinstance(cfg, int) or not 0 <= cfg <= 7:
            raise InputError(f"{resd.where}.configuration", cfg, "must be a KUKA Status 0..7")
        return TaskFile(MillingTask(product, process, resource, str(root.get("name", ""))), cfg, source)
    except InputError as exc:
        if exc.field.startswith(source):
            raise
        raise InputError(f"{source}: {exc.field}", exc.value, exc.problem) from None


def load_task(path: str | Path) -> TaskFile:
    """Read a ``stiffmill.task/1`` JSON file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(str(p), None, f"cannot be read: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(str(p), f"line {exc.lineno} column {exc.colno}", f"is not valid JSON: {exc.msg}") from None
    return task_from_dict(data, str(p), p.parent)
