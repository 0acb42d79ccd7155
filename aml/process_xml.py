"""The seed's process description (Listing 1): ``<Process>`` with ``<Parameter>`` and ``<GeoParameter>``.

Read into plain values (SI) with the source line of each, and written back in the same shape (with honest
units: the listing prints "mm/min" on DeepCut and NrToolTeeth).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from .caex import read_xml
from .errors import AmlError, Problem, Source, did_you_mean
from stiffmill.adapters.units import to_si

__all__ = ["ProcessDescription", "read_process_xml", "write_process_xml", "PARAMETERS"]

# Listing-1 parameter -> (our field, quantity)
PARAMETERS = {
    "SpindleSpeed": ("spindle_speed_rpm", "rotational speed"),
    "FeedRate": ("feed_rate_m_s", "speed"),
    "DeepCut": ("depth_of_cut_m", "length"),
    "NrToolTeeth": ("teeth", "count"),
    "ToolDiameter": ("tool_diameter_m", "length"),
    "WidthOfCut": ("width_of_cut_m", "length"),
}
AXES = {"X": "x", "Y": "y", "Z": "z", "A": "A", "B": "B", "C": "C"}


@dataclass(frozen=True)
class ProcessDescription:
    """Values of a Listing-1 file: parameters (SI) and frame constraints (axis -> kind, value, min, max in SI).

    ``sources`` maps each parameter's field to where and how it was written (:class:`~.errors.Source`: this
    file, its line, the value and unit as given), so that an error about the value names them;
    ``warnings`` lists parameters stiffmill does not read (with the nearest known name); ``unknown`` maps
    their names to their lines (a value found missing can then point at its misspelling).
    """

    name: str
    kind: str
    parameters: dict
    constraints: dict
    file: str
    sources: dict = field(default_factory=dict)
    warnings: tuple = ()
    unknown: dict = field(default_factory=dict)


def read_process_xml(path: Path) -> ProcessDescription:
    """Read a Listing-1 process file; every problem names the file, line and parameter."""
    root = read_xml(path, "process descriptions")
    file = str(path)
    problems: list[Problem] = []
    if root.tag != "Process":
        raise AmlError(Problem(file, root.sourceline, "", f"root element is {root.tag!r}, expected Process (seed Listing 1)"))
    params, sources, warnings, unknown = {}, {}, [], {}
    for p in root.iter("Parameter"):
        name = p.get("name", "")
        where = f"Process/Parameter {name!r}"
        if name not in PARAMETERS:
            close = did_you_mean(name, PARAMETERS)
            unknown.setdefault(name, p.sourceline)
            warnings.append(Problem(file, p.sourceline, where, "unknown parameter, not read"
                                    + (f"; did you mean {close!r}?" if close else
                                       f" (stiffmill reads {', '.join(PARAMETERS)})")))
            continue
        fld, quantity = PARAMETERS[name]
        raw = p.get("default", p.get("value"))
        try:
            value = float(raw)
        except (TypeError, ValueError):
            problems.append(Problem(file, p.sourceline, where, f"default = {raw!r} is not a number"))
            continue
        if not math.isfinite(value):
            problems.append(Problem(file, p.sourceline, where, f"default = {raw!r} is not finite"))
            continue
        unit = (p.get("unit") or "").strip() or None
        sources[fld] = Source(file, p.sourceline, where, name, raw.strip(), None if quantity == "count" else unit)
        bounds = []
        for key in ("min", "max"):
            try:
                bounds.append(None if p.get(key) is None else float(p.get(key)))
            except ValueError:
                problems.append(Problem(file, p.sourceline, where, f"{key} = {p.get(key)!r} is not a number"))
                bounds.append(None)
        lo, hi = bounds
        if lo is not None and value < lo:
            problems.append(sources[fld].problem(f"is below the file's own min = {p.get('min')}"))
        if hi is not None and value > hi:
            problems.append(sources[fld].problem(f"is above the file's own max = {p.get('max')}"))
        if quantity == "count":
            params[fld] = value  # a count: its unit (the listing prints one) means nothing
            continue
        try:
            params[fld] = to_si(value, p.get("unit"), quantity)
        except ValueError as exc:
            problems.append(Problem(file, p.sourceline, where, str(exc)))
    constraints = {}
    for g in root.iter("GeoParameter"):
        name = g.get("name", "")
        axis = AXES.get(name.split("_", 1)[0])
        where = f"Process/ProcessFrameConstraints/GeoParameter {name!r}"
        if axis is None:
            problems.append(Problem(file, g.sourceline, where, "name must start with X_, Y_, Z_, A_, B_ or C_"))
            continue
        quantity = "angle" if axis in "ABC" else "length"
        conv, bad = {}, False
        for k in ("value", "min", "max"):
            raw = g.get(k)
            if raw is None:
                conv[k] = None
                continue
            try:
                x = float(raw)
            except ValueError:
                problems.append(Problem(file, g.sourceline, where, f"{k} = {raw!r} is not a number"))
                bad = True
                continue
            if not math.isfinite(x):
                problems.append(Problem(file, g.sourceline, where, f"{k} = {raw!r} is not finite"))
                bad = True
                continue
            try:
                conv[k] = to_si(x, g.get("unit"), quantity)
            except ValueError as exc:
                problems.append(Problem(file, g.sourceline, where, str(exc)))
                bad = True
                break  # the unit: one message for the element
        if bad:
            continue
        said = frame_constraint_problem(g.get("type", "Fixed"), conv["min"], conv["max"], g.get("min"), g.get("max"),
                                        g.get("unit"), axis in "ABC")
        if said is not None:
            problems.append(Problem(file, g.sourceline, where, said))
            continue
        constraints[axis] = (g.get("type", "Fixed"), conv["value"] or 0.0, conv["min"], conv["max"], g.sourceline)
    if problems:
        raise AmlError(problems)
    return ProcessDescription(root.get("name", ""), root.get("type", ""), params, constraints, file, sources,
                              tuple(warnings), unknown)


def frame_constraint_problem(kind: str, lo: float | None, hi: float | None, min_text, max_text, unit: str | None,
                             angular: bool) -> str | None:
    """What is wrong with a process-frame constraint as its file writes it (``min_text``/``max_text`` in its
    ``unit``; ``lo``/``hi`` the same in SI), or None: the core checks the same in SI, which a user did not write."""
    if kind not in ("Fixed", "Range"):
        return f"type {kind!r} must be 'Fixed' or 'Range'"
    if kind != "Range":
        return None
    if lo is None or hi is None:
        given = [k for k, v in (("min", lo), ("max", hi)) if v is not None]
        return "a Range needs min and max" + (f" (only {given[0]} is given)" if given else "")
    u = f" {unit}" if unit else ""
    if lo > hi:
        return f"min = {min_text}{u} is greater than max = {max_text}{u}"
    if angular and hi - lo > 2 * math.pi + 1e-9:
        return f"the range [{min_text}, {max_text}]{u} spans more than a full turn"
    return None


def write_process_xml(name: str, parameters: dict, constraints: dict) -> bytes:
    """A Listing-1 file. ``parameters``: Listing-1 name -> (value, unit); ``constraints``: axis letter ->
    (type, value, min, max, unit), values in the unit given."""
    from lxml import etree

    root = etree.Element("Process", name=name, type="Edge")
    for pname, (value, unit) in parameters.items():
        attrs = {"name": pname}
        if unit:
            attrs["unit"] = unit
        attrs["default"] = repr(float(value)) if not float(value).is_integer() else str(int(value))
        etree.SubElement(root, "Parameter", attrs)
    pfc = etree.SubElement(root, "ProcessFrameConstraints")
    for axis, (kind, value, lo, hi, unit) in constraints.items():
        attrs = {"name": f"{axis}_FrameConstraint", "unit": unit, "type": kind}
        if lo is not None:
            attrs["min"] = repr(float(lo))
        if hi is not None:
            attrs["max"] = repr(float(hi))
        attrs["value"] = repr(float(value))
        etree.SubElement(pfc, "GeoParameter", attrs)
    return etree.tostring(root, xml_declaration=True, encoding="UTF-8", pretty_print=True)
