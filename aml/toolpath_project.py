"""Toolpath products and bundled robots in an AML project (read by :func:`stiffmill.aml.ppr.import_aml`).

* **Toolpath product**: instead of milling edges, the Product carries an ``ExternalDataReference`` to a CAM
  toolpath -- ``MIMEType`` one of :data:`~stiffmill.adapters.toolpaths.TOOLPATH_MIME` (``text/x-apt``,
  ``text/x-gcode``, ``text/csv``) or a refURI with a toolpath suffix (``.cl``, ``.apt``, ``.cls``, ``.nc``,
  ``.ngc``, ``.gcode``, ``.tap``, ``.csv``) -- read by :func:`~stiffmill.adapters.toolpaths.read_toolpath`.
  On the reference, ``LengthUnit`` (``mm`` or ``inch``) is the toolpath's length unit where the file states
  none (where it states one, the two must agree). On the Product:

  - ``Frame`` (required): where the toolpath's origin (its CL/G-code coordinate system) is in the world,
    as the AML Frame attribute type: ``x``, ``y``, ``z`` with a length unit (``mm``; on each component or on
    ``Frame``) and ``rx``, ``ry``, ``rz`` with an angle unit (``deg``), R = Rz(rz) Ry(ry) Rx(rx) -- the
    reading of every frame of a stiffmill project (``BaseFrame``, ``FlangeToTCP``). That is KUKA's
    X, Y, Z, A, B, C (Z-Y'-X'', :attr:`~stiffmill.adapters.toolpath_task.ToolpathOptions.part_frame_mm_deg`)
    with A = rz, B = ry, C = rx;
  - ``Material`` (optional, as for edges) and ``AllowUpwardTool`` (a tool pointing up in the world,
    z > 0.1, is refused without it: usually a Frame turned the wrong way).

  The Process is read as for edges (:func:`stiffmill.aml.ppr._process`), except that the feed is the
  toolpath's -- each operation's programmed feed over most of its cut length (a CSV point list without a feed
  column moves at the Process's ``FeedRate``), with its own cutter and spindle where the Process does not give them (:func:`~stiffmill.adapters.toolpath_task.operation_processes`,
  as for a toolpath on the command line) -- and that ``SpindleSpeed``,
  ``ToolDiameter`` and ``SpindleDirection`` may be left to the toolpath (SPINDL, TLDATA/CUTTER, S/T/M03
  words); given, the Process's win, with a warning where they differ. A product has milling edges or a
  toolpath, not both. The toolpath file is registered in ``LoadedTask.files`` as ``"toolpath"``; its
  ``Toolpath.source`` is its path relative to the AML file (so a zipped project gives the same task).
  The toolpath reader's errors are reported at the toolpath's file and line, as it words them.
* **Bundled robot**: a Resource (or an element inside it) with ``BundledRobot`` naming a robot shipped with
  stiffmill (:func:`~stiffmill.adapters.resource_files.bundled_robots`) takes the robot's kinematics,
  masses, compliance and counterbalance from there -- no URDF, ``OPW``, ``MassTable``, ``JointCompliance``.
  Its tool: ``Tool`` naming one of the robot's tools (default ``spindle_across_a6``), or a child tool
  element (role ``Tool`` with ``FlangeToTCP``, ``Mass``, ``CenterOfMass``, as for a URDF robot).
  ``BaseFrame`` and ``Configuration`` as for a URDF robot. This works for edge and toolpath products alike.
  Its collision shapes: the link capsules and the named tool's parts of its ``resource.json``; a tool element
  brings its own (``CollisionCapsule`` children, ``CutterLength``, ``CuttingLength``; :mod:`stiffmill.aml.ppr`).
  The cell (Table and Fixture elements below the Resource, the Product's ``WorkpieceBox``) is read as for any
  project, for edge and toolpath products alike.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from stiffmill.adapters.toolpaths import TOOLPATH_MIME, TOOLPATH_SUFFIXES
from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import LENGTH_UNITS, Toolpath

from .caex import CaexDocument, Element, Interface
from .errors import AmlError, Problem, Source, did_you_mean
from .ppr import (_FRAME, MILLING_EDGE_ROLE, WORKPIECE_BOX, _capsules_below, _is_data_ref, _is_robot, _placement,
                  _Reader, _tool, tool_element)

__all__ = ["toolpath_refs", "toolpath_product", "bundled_resource", "DEFAULT_TOOL"]

_SUFFIXES, _MIMES = tuple(TOOLPATH_SUFFIXES), tuple(TOOLPATH_MIME)
TOOLPATH_PRODUCT_ATTRS = {"Frame": _FRAME, "Material": None, "AllowUpwardTool": None, "WorkpieceBox": WORKPIECE_BOX}
TOOLPATH_REF_ATTRS = {"refURI": None, "MIMEType": None, "LengthUnit": None}
BUNDLED_ROBOT_ATTRS = {"BundledRobot": None, "Tool": None, "BaseFrame": _FRAME, "Configuration": None}
DEFAULT_TOOL = "spindle_across_a6"
_LENGTH_UNITS = {"mm": "mm", "millimeter": "mm", "millimetre": "mm", "inch": "inch", "in": "inch", "inches": "inch"}


def toolpath_refs(doc: CaexDocument, e: Element) -> list[Interface]:
    """The ExternalDataReferences of ``e`` to a CAM toolpath (by MIMEType or refURI suffix)."""
    return [i for i in e.interfaces if _is_data_ref(doc, i, _SUFFIXES, _MIMES)]


def _where(x) -> str:
    return f"{x.name!r} at line {x.line}"


def toolpath_product(r: _Reader, e: Element, files: dict, process_el: Element | None = None):
    """(PathProduct or None, the product's Material or None, the values the toolpath states for the
    process: core field -> (SI value, :class:`Source`)) of a product that references a toolpath.

    A point list (CSV) without a feed column moves at the FeedRate of ``process_el``, the process."""
    from stiffmill.adapters.toolpaths import read_toolpath
    from stiffmill.adapters.toolpaths.points_csv import FEED_COLUMNS, NoFeedColumn
    from stiffmill.core.path_product import PathProduct

    doc = r.doc
    refs = toolpath_refs(doc, e)
    mat = r.text(e, "Material", required=False)
    edges = [x for x in e.walk() if x is not e and doc.has_role(x, MILLING_EDGE_ROLE)]
    if edges:
        r.fail(e, f"has both milling edges ({len(edges)}, the first {_where(edges[0])}) and a toolpath "
                  f"(ExternalInterface {_where(refs[0])}): a product's path is given one way, remove one of them")
        return None, mat, {}
    for extra in refs[1:]:
        r.fail(extra, f"is a second toolpath of the product (the first is {_where(refs[0])}); a product has one")
    ref = refs[0]
    r.check_attrs(e, TOOLPATH_PRODUCT_ATTRS, "toolpath product")
    r.check_attrs(ref, TOOLPATH_REF_ATTRS, "toolpath reference")
    frame = None
    if e.attr("Frame") is None:
        r.fail(e, "attribute 'Frame' is missing: where the toolpath's origin is in the world (x, y, z with a "
                  "length unit, rx, ry, rz with an angle unit; R = Rz(rz) Ry(ry) Rx(rx))")
    else:
        frame = r.frame(e, "Frame")
    unit = _length_unit(r, ref)
    allow_up = r.flag(e, "AllowUpwardTool")
    if any(_is_data_ref(doc, i, (".stl",), ("stl", "sla")) for i in e.interfaces):
        r.warn(e, "the geometry (STL) of a toolpath product is not read")
    path = r.data_ref(e, _SUFFIXES, _MIMES, "toolpath")
    if path is None or frame is None or unit is False or r.problems:
        return None, mat, {}
    files["toolpath"] = path
    name = path.relative_to(Path(doc.file).resolve().parent).as_posix()
    mime = ((ref.attr("MIMEType").text if ref.attr("MIMEType") is not None else "") or "").strip().lower()
    aml, a = Path(doc.file).name, ref.attr("LengthUnit")
    units_from = (f"the attribute LengthUnit at {aml}:{a.line}" if a is not None else
                  f"the attribute LengthUnit on the ExternalDataReference at {aml}:{ref.line}")
    kind, feed_m_s = (mime if mime in TOOLPATH_MIME else None), None
    try:
        try:
            tp = read_toolpath(path, kind, source=name, units=unit, units_from=units_from)
        except NoFeedColumn as exc:
            given = _process_feed(r, process_el, name)
            if given is False:  # the FeedRate itself is wrong: reported at it
                return None, mat, {}
            if given is None:
                where = f" the process {process_el.name!r}" if process_el is not None else " the process"
                raise InputError(exc.field, exc.value, f"no feed column ({', '.join(FEED_COLUMNS)}): add one, or give"
                                                       f"{where} a FeedRate (one feed for all moves; the attribute or "
                                                       "the parameter of its process description)") from None
            feed_m_s, feed_src = given
            tp = read_toolpath(path, kind, source=name, units=unit, units_from=units_from,
                               feed_mm_min=feed_m_s * 6e4)
        product = PathProduct(tp, frame)
    except InputError as exc:
        r.problems.append(_toolpath_problem(exc, name, path))
        return None, mat, {}
    r.warnings += [_toolpath_note(w, name, path) for w in tp.warnings]
    up = product.tool_dirs[:, 2] > 0.1
    if up.any() and not allow_up:
        i = int(np.argmax(up))
        r.fail(e.attr("Frame"), f"the tool points upward in the world (z component {product.tool_dirs[i, 2]:.3g} > "
                                f"0.1 at {name}:{product.lines[i]}): check the Frame's rx, ry; if that is meant, add "
                                f"the attribute AllowUpwardTool = true to the product {e.name!r}")
        return None, mat, {}
    stated, notes = _stated(tp, str(path))
    if feed_m_s is not None:  # the process's FeedRate is the feed: not the toolpath's, and no note on it
        del stated["feed_rate_m_s"]
        notes = [n for n in notes if not n.startswith("the feed is the toolpath's")]
        r.warnings.append(feed_src.problem(f"the feed of every move of {name}, which has no feed column"))
    r.warnings += [Problem(str(path), None, "", n) for n in notes]
    return product, mat, stated


def _process_feed(r: _Reader, process_el: Element | None, name: str):
    """The process's feed for a point list without a feed column: ``(m/s, Source)`` from its FeedRate attribute,
    else from the FeedRate of its process description (Listing 1); None if neither gives one, False if the value
    is wrong (then reported at it here: the process is not read after a product with problems)."""
    from .process_xml import read_process_xml

    if process_el is None:
        return None
    scratch = _Reader(r.doc)  # the process reader reads these again: only one of them may report them
    a = scratch.attr(process_el, "FeedRate", required=False)
    if a is not None:
        v, src = scratch.value_of(a, "speed", None), scratch.source(a)
    else:
        xml = scratch.data_ref(process_el, (".xml",), ("xml",), "process description", required=False)
        if xml is None or scratch.problems:
            return None  # a broken reference is the process reader's to report
        try:
            desc = read_process_xml(xml)
        except AmlError:
            return None  # the same: reported where the process is read
        if "feed_rate_m_s" not in desc.parameters:
            return None
        v, src = desc.parameters["feed_rate_m_s"], desc.sources["feed_rate_m_s"]
    if v is not None and not v > 0:
        scratch.problems.append(src.problem(f"must be greater than zero: it is the feed of every move of {name}"))
    if scratch.problems:
        r.problems += scratch.problems
        return False
    return v, src


def _length_unit(r: _Reader, ref: Interface):
    """The LengthUnit of the reference ("mm", "inch"), None if not given, False if wrong."""
    a = r.attr(ref, "LengthUnit", required=False)
    if a is None:
        return None
    u = _LENGTH_UNITS.get((a.text or "").strip().lower())
    if u is None:
        r.fail(a, f"value {a.text!r} is not a length unit of a toolpath (mm or inch)")
        return False
    return u


def _toolpath_problem(exc: InputError, name: str, path: Path) -> Problem:
    """The toolpath reader's error as a problem at the toolpath's file and line (its words kept; they name
    the LengthUnit attribute where the unit is concerned)."""
    field, text = str(exc.field), str(exc)
    line = None
    if field.startswith(name):
        tail = field[len(name):]
        m = re.match(r":(\d+)", tail)
        if m:
            line, tail = int(m.group(1)), tail[m.end():]
        message = (tail.strip(" :") + text[len(field):]).strip()
        message = message[2:] if message.startswith(("= ", ": ")) else message
    else:  # an error that does not name the file
        message = text
    return Problem(str(path), line, "", message)


def _toolpath_note(note: str, name: str, path: Path) -> Problem:
    """A reader's warning (``name:line: ...`` or plain text) as a warning at the toolpath's file."""
    m = re.match(re.escape(name) + r"(?::(\d+))?:\s*(.*)\Z", note, re.S)
    if m:
        return Problem(str(path), int(m.group(1)) if m.group(1) else None, "", m.group(2))
    return Problem(str(path), None, "", note)


def _stated(tp: Toolpath, file: str) -> tuple[dict, list[str]]:
    """What the toolpath states for the process (field -> (SI value, Source)) and notes on it."""
    from stiffmill.adapters.toolpath_task import cut_feed

    per = LENGTH_UNITS[tp.length_unit]
    u = {"mm": "mm", "inch": "in"}[tp.length_unit]
    feed = cut_feed(tp)
    seg, i = next((s, int(np.flatnonzero(np.isclose(s.feed_m_s[1:], feed, rtol=1e-12, atol=0))[0]) + 1)
                  for s in tp.segments if np.isclose(s.feed_m_s[1:], feed, rtol=1e-12, atol=0).any())
    out = {"feed_rate_m_s": (feed, Source(file, int(seg.lines[i]), "", "feed", f"{feed / per * 60:g}", f"{u}/min"))}
    # the values of the project's process where it gives none; each operation then takes its own
    # (adapters.toolpath_task.operation_processes, which reports them)
    notes = [f"the feed is the toolpath's: {feed * 6e4:g} mm/min over most of the cut length (first cutting move "
             f"at it: line {seg.lines[i]}); each operation cuts at its own"]
    by_d: dict = {}
    for s in tp.segments:
        if s.tool is not None and s.tool.diameter_m is not None:
            by_d.setdefault(s.tool.diameter_m, [0.0, s])[0] += s.length_m
    if by_d:
        d = max(by_d, key=lambda k: by_d[k][0])
        s = by_d[d][1]
        out["tool_diameter_m"] = (d, Source(file, int(s.lines[0]), "", "tool diameter", f"{d / per:g}",
                                            tp.length_unit))
        if len(by_d) > 1:
            notes.append(f"{len(by_d)} cutters ({', '.join(f'{k * 1e3:g}' for k in sorted(by_d))} mm); each operation "
                         "cuts with its own")
    rpms = [(s.spindle_rpm, s) for s in tp.segments if s.spindle_rpm is not None]
    if rpms:
        rpm, s = max(rpms, key=lambda t: t[0])
        out["spindle_speed_rpm"] = (rpm, Source(file, int(s.lines[0]), "", "SPINDL", f"{rpm:g}", "rpm"))
    dirs = {s.spindle_direction for s in tp.segments if s.spindle_direction is not None}
    if len(dirs) == 1:
        s = next(s for s in tp.segments if s.spindle_direction is not None)
        out["spindle_direction"] = (dirs.pop(), Source(file, int(s.lines[0]), "", "SPINDL", s.spindle_direction))
    return out, notes


def bundled_resource(r: _Reader, el: Element, resource_el: Element):
    """(Resource, configuration) of ``el``, which names a bundled robot; (None, None) on problems."""
    from stiffmill.adapters.resource_files import (bundled_robots, load_compliance, load_counterbalance,
                                                   load_robot, load_tool, read_resource_json)
    from stiffmill.core.resource import Resource

    doc = r.doc
    r.check_attrs(el, BUNDLED_ROBOT_ATTRS, "bundled robot")
    name = r.text(el, "BundledRobot")
    urdf = next((x for x in resource_el.walk() if _is_robot(doc, x)), None)
    if urdf is not None:
        r.fail(el.attr("BundledRobot"), f"names a bundled robot, and {urdf.path} at line {urdf.line} describes one "
                                        "by its URDF: give one robot")
    known = bundled_robots()
    if name is not None and name not in known:
        near = did_you_mean(name, known)
        r.fail(el.attr("BundledRobot"), f"value {name!r} is not a bundled robot"
               + (f"; did you mean {near!r}?" if near else f" (stiffmill has {', '.join(known)})"))
        name = None
    tool_name = r.text(el, "Tool", required=False)
    tool_el = tool_element(doc, el)
    own = _capsules_below(doc, el, tool_el)
    if own:
        r.fail(own[0], f"is a link capsule below the bundled robot ({len(own)} in all): a bundled robot's link "
                       "capsules are its resource.json's; remove them, or describe the robot by its URDF")
    tool = None
    if tool_el is not None and tool_name is not None:
        r.fail(el.attr("Tool"), f"names a tool of the bundled robot, and the tool element {tool_el.path} at line "
                                f"{tool_el.line} describes one: give one tool")
    elif tool_el is not None:
        tool = _tool(r, el)
    elif name is not None:
        tools = sorted(read_resource_json(name)[1].get("tools", {}))
        tool_name = tool_name or DEFAULT_TOOL
        if tool_name not in tools:
            near = did_you_mean(tool_name, tools)
            r.fail(el.attr("Tool") or el, f"the bundled robot {name} has no tool {tool_name!r}"
                   + (f"; did you mean {near!r}?" if near else f" (its tools: {', '.join(tools)})"))
    base, cfg = _placement(r, el)
    if r.problems or name is None or base is None or (tool_el is not None and tool is None):
        return None, None
    try:
        tool = tool or load_tool(name, tool_name)
        return Resource(load_robot(name), tool, load_compliance(name), base,
                        counterbalance=load_counterbalance(name)), cfg
    except InputError as exc:  # the bundled files themselves (or the tool with the robot's masses)
        r.fail(el, f"bundled robot {name}: {exc}")
        return None, None
