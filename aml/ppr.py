"""A milling task from the PPR structure of an AML project.

stiffmill reads (and :mod:`stiffmill.aml.export` writes) this shape, CAEX 2.15 or 3.0:

* **Product**: an InternalElement with the role ``AutomationMLBaseRoleClassLib/AutomationMLBaseRole/Product``
  -- the workpiece -- with ``Material`` and ``EdgeNormalisation`` (the paper's l, default 100), its geometry
  as an ``ExternalDataReference`` (``MIMEType`` ``model/stl``; ``application/sla`` or a ``.stl`` refURI
  also do) and, below it, the milling edges: InternalElements with the role ``StiffmillRoleClassLib/MillingEdge``
  (derived from Product) carrying ``StartPoint``, ``EndPoint`` (x, y, z; length unit), ``ToolDirection``,
  optionally ``FeedDirection`` (x, y, z) and ``Sequence`` (the user's order; document order otherwise).
* **Process**: an InternalElement with the role ``.../Process`` carrying ``SpindleSpeed``, ``FeedRate``,
  ``DepthOfCut``, ``NrToolTeeth``, ``ToolDiameter``, optionally ``WidthOfCut``, ``MillingMode`` (up/down),
  ``SpindleDirection`` (cw = M03, ccw = M04), ``ForceModel`` (mechanistic, the default, or paper),
  ``CuttingCoefficients`` (``kc1_1`` in a stress unit, ``mc``, ``RadialRatio``, optionally ``AxialRatio``: the
  work material's, replacing the table's for ``Material``), ``ForceDirection`` and ``TeethEngaged`` (paper
  model only) and ``ProcessFrameConstraints`` (``X_FrameConstraint`` .. ``C_FrameConstraint``, each with
  ``Type`` Fixed/Range, ``Value`` and a Constraint with RequiredMin/MaxValue) -- or an ``ExternalDataReference``
  to the seed's Listing-1 XML (``MIMEType`` ``application/xml``), whose values the attributes complete.
* **Resource**: an InternalElement with the role ``.../Resource`` (or DMI ``Robot``) with the robot's URDF as an
  ``ExternalDataReference`` (a ``.urdf`` refURI), ``BaseFrame``, ``Configuration`` (KUKA Status), ``FlangeLink``,
  ``OPW``, ``MassTable`` (per URDF joint: ``Mass``, ``CenterOfMass``, ``Frame``) and ``JointCompliance``
  (``TorqueUnit`` N.m or N.mm and ``DeflectionUnit`` rad or deg -- the reading of the tables; per axis
  ``A1`` .. ``A6``: ``S_a`` .. ``S_h``, ``S_min``, ``S_max``), optionally ``Counterbalance`` (points with ``A2``, an
  angle, and ``Torque``, the A2 counterbalance torque there; ``Source``); its tool a child InternalElement
  with the role ``Tool`` (or any child with ``FlangeToTCP``): ``FlangeToTCP``, ``Mass``, ``CenterOfMass``.
* **Collision geometry** (optional; :mod:`stiffmill.core.collision` checks it): see "Cell and collision
  geometry" below.
* **Links**: PPRConnector ExternalInterfaces joined by InternalLinks relate product - process - resource.

Instead of milling edges the Product may reference a CAM toolpath (APT CL, G-code, CSV; with ``Frame``
placing it), and instead of its robot data the Resource may name a robot shipped with stiffmill
(``BundledRobot``, ``Tool``): see :mod:`stiffmill.aml.toolpath_project`.

Cell and collision geometry, in the roles of the ``StiffmillRoleClassLib`` (which
:mod:`stiffmill.aml.export` writes; matched by their last name, like ``MillingEdge``):

* **Table** and **Fixture** (roles ``StiffmillRoleClassLib/Table``, ``StiffmillRoleClassLib/Fixture``, derived
  from ``AutomationMLBaseRole/Resource``; any role class named Table or Fixture is read alike): InternalElements
  below the Resource, each a box of the cell -- ``Size`` (x, y, z; length unit) centred at its ``Frame`` (world; optional,
  the world's origin by default) -- or, instead of ``Size``, an STL as an ``ExternalDataReference`` (as the
  Product's, with ``GeometryUnit``, default mm) placed by ``Frame``: *an approximation*, the mesh's
  axis-aligned bounding box in its Frame becomes the box (with a warning). They become
  :attr:`Resource.obstacles <stiffmill.core.resource.Resource.obstacles>` (kind ``table``/``fixture``), in
  document order. A table or fixture elsewhere is not part of the cell (a warning says so).
* **WorkpieceBox** on the Product: ``Size`` and ``Frame`` (as above) and an optional ``Name`` (default the
  Product's): the workpiece as a box of the cell (kind ``workpiece``, the JSON task's ``product.workpiece``),
  checked instead of the STL's bounding box; without an STL it is also the product's geometry.
* **CollisionCapsule** (role ``StiffmillRoleClassLib/CollisionCapsule``): an InternalElement with
  ``PointA``, ``PointB`` (x, y, z; length unit) and ``Radius`` (length), a segment swept by a sphere.
  Below the tool element: the tool's parts in its TCP frame, with the tool's attributes ``CutterLength``
  (the cutter out of the holder, ending at the TCP) and ``CuttingLength`` (its last part, that cuts; default
  the whole cutter; the cutter's diameter is the process's). Below a URDF robot element (not in its tool):
  the links' capsules, each with ``Link`` naming the URDF link (the child link of one of the six joints)
  whose frame it is in; the robot attribute ``AllowedContacts`` lists link pairs not checked against each
  other (children of any name with ``LinkA``, ``LinkB``, optional ``Reason``: bodies the capsules cannot show
  apart, as an SRDF's disabled collisions). A robot without link capsules is not checked for collisions
  (``Robot.collision`` None), as before; a bundled robot takes its capsules from its ``resource.json``.

Frames (``BaseFrame``, ``FlangeToTCP``, the mass table's frames) are x, y, z and rx, ry, rz with
R = Rz(rz) Ry(ry) Rx(rx) (URDF roll-pitch-yaw). Every refURI is resolved relative to the AML file and may not
leave its folder. Problems are collected and raised together, naming file, line and element path; an error
about a value is put where the value was written (the Listing-1 file for its parameters) and shows it as
written, in its unit (``DeepCut = 2000 mm: outside the plausible range 0.001..100 mm ...``); edges are named
1-based in their sequence (``milling edge 2 of 4``). The plausible ranges are the core's
(:class:`~stiffmill.core.force.CuttingParameters`, :class:`~stiffmill.core.product.ProductModel`). A tool
pointing upward (world z > 0.1) needs ``AllowUpwardTool`` = true on the edge or the product.

What does not stop the import is returned as warnings (:attr:`~stiffmill.adapters.task_files.LoadedTask.warnings`, strings
``file:line: element path: message``): the reader's (duplicate element or interface IDs, class paths that
name no class, a SchemaVersion that does not match the content, link sides that name no interface),
attributes of the product, its edges, the process, the robot and its tool that stiffmill does not read
(with "did you mean 'X'?" for a misspelt known one), unknown Listing-1 parameters and a second milling
process.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from urllib.parse import unquote, urlparse

import numpy as np

from stiffmill.core.collision import Box, Capsule
from stiffmill.core.compliance import COEFFICIENT_NAMES, JointCompliance
from stiffmill.core._checks import Shown
from stiffmill.core.errors import RangeError
from stiffmill.core.errors import InputError
from stiffmill.core.force import CuttingParameters, material, material_with
from stiffmill.core.frames import rpy_matrix, transform
from stiffmill.core.process import AXES, FrameConstraint, ProcessFrameConstraints, ProcessModel
from stiffmill.core.product import Edge, ProductModel, Workpiece
from stiffmill.core.resource import Counterbalance, Resource
from stiffmill.core.robot import LinkMasses, OpwParameters, Robot, Tool, kinematics_from_urdf
from stiffmill.core.task import MillingTask

from .caex import MAX_BYTES, Attr, CaexDocument, Element, Interface, parse_caex, read_xml
from .errors import AmlError, Problem, Source, did_you_mean
from .process_xml import PARAMETERS as LISTING_PARAMETERS, frame_constraint_problem, read_process_xml
from stiffmill.adapters.task_files import LoadedTask
from stiffmill.adapters.units import pa_to_n_mm2, quantity_of, to_si

__all__ = ["import_aml", "milling_tasks", "resolve_ref", "ppr_links", "cell_obstacles", "workpiece_box"]

MILLING_EDGE_ROLE = "MillingEdge"
PROCESS_ATTRS = {  # AML attribute -> (field, quantity)
    "SpindleSpeed": ("spindle_speed_rpm", "rotational speed"),
    "FeedRate": ("feed_rate_m_s", "speed"),
    "DepthOfCut": ("depth_of_cut_m", "length"),
    "NrToolTeeth": ("teeth", "none"),
    "ToolDiameter": ("tool_diameter_m", "length"),
    "WidthOfCut": ("width_of_cut_m", "length"),
}


# attributes read from each kind of element: name -> the names of its child attributes read (None: not checked)
_VEC = frozenset({"x", "y", "z"})
_FRAME = _VEC | {"rx", "ry", "rz"}
EDGE_ATTRS = {"StartPoint": _VEC, "EndPoint": _VEC, "ToolDirection": _VEC, "FeedDirection": _VEC, "Sequence": None,
              "AllowUpwardTool": None}
WORKPIECE_BOX = frozenset({"Name", "Size", "Frame"})
PRODUCT_ATTRS = {"Material": None, "EdgeNormalisation": None, "GeometryUnit": None, "AllowUpwardTool": None,
                 "WorkpieceBox": WORKPIECE_BOX}
PROCESS_KNOWN = {**{k: None for k in PROCESS_ATTRS}, "MillingMode": None, "SpindleDirection": None,
                 "ForceModel": None, "TeethEngaged": None, "Material": None, "ForceDirection": _VEC,
                 "CuttingCoefficients": frozenset({"kc1_1", "mc", "RadialRatio", "AxialRatio", "Source"}),
                 "ProcessFrameConstraints": frozenset(f"{a}_FrameConstraint" for a in "XYZABC")}
ROBOT_ATTRS = {"BaseFrame": _FRAME, "Configuration": None, "FlangeLink": None,
               "OPW": frozenset({"a1", "a2", "b", "c1", "c2", "c3", "c4", "Offsets", "Signs"}), "MassTable": None,
               "JointCompliance": frozenset({"TorqueUnit", "DeflectionUnit"} | {f"A{j}" for j in range(1, 7)}),
               "Counterbalance": None, "AllowedContacts": None, "CheckCollisions": None}
TOOL_ATTRS = {"FlangeToTCP": _FRAME, "Mass": None, "CenterOfMass": _VEC, "CutterLength": None, "CuttingLength": None}
# the cell and collision geometry (see the module docstring)
CELL_ROLES = (("Table", "table"), ("Fixture", "fixture"))  # role (last name) -> Box kind
CAPSULE_ROLE = "CollisionCapsule"
CELL_BOX_ATTRS = {"Size": _VEC, "Frame": _FRAME, "GeometryUnit": None}
CAPSULE_ATTRS = {"PointA": _VEC, "PointB": _VEC, "Radius": None}
LINK_CAPSULE_ATTRS = {**CAPSULE_ATTRS, "Link": None}
ALLOWED_CONTACT_ATTRS = {"LinkA": None, "LinkB": None, "Reason": None}
_TRUE, _FALSE = ("true", "1", "yes"), ("false", "0", "no")


def resolve_ref(doc: CaexDocument, uri: str | None, where: str, line: int | None) -> Path:
    """The file a refURI names, relative to the AML file's folder and inside it (else :class:`AmlError`)."""
    base = Path(doc.file).resolve().parent
    raw = (uri or "").strip().strip('"').strip("'")
    if not raw:
        raise AmlError(Problem(doc.file, line, where, "refURI is empty"))
    parsed = urlparse(raw)
    if parsed.scheme and len(parsed.scheme) > 1 and parsed.scheme != "file":
        raise AmlError(Problem(doc.file, line, where, f"refURI {raw!r} is not a local file; remote data is not fetched"))
    path_text = unquote(parsed.path if parsed.scheme == "file" else raw.split("#", 1)[0]).replace("\\", "/")
    target = Path(path_text)
    target = (target if target.is_absolute() else base / target).resolve()
    if not target.is_relative_to(base):
        raise AmlError(Problem(doc.file, line, where, f"refURI {raw!r} points outside the project folder {base}"))
    return target


def ppr_links(doc: CaexDocument) -> dict[int, set[int]]:
    """Which elements PPRConnector links join (by ``id()`` of the Element): an adjacency map."""
    adj: dict[int, set[int]] = {}
    for _, a, b in doc.links():
        if a is None or b is None:
            continue
        if not (doc.interface_is(a, "PPRConnector") or doc.interface_is(b, "PPRConnector")):
            continue
        adj.setdefault(id(a.owner), set()).add(id(b.owner))
        adj.setdefault(id(b.owner), set()).add(id(a.owner))
    return adj


def _has_milling_process(doc: CaexDocument, e: Element) -> bool:
    return doc.has_role(e, "Process") and (e.attr("SpindleSpeed") is not None or e.attr("DepthOfCut") is not None or
                                          any(_is_data_ref(doc, i, (".xml",), ("xml",)) for i in e.interfaces))


def _is_data_ref(doc: CaexDocument, i: Interface, suffixes, mimes) -> bool:
    if not (doc.interface_is(i, "ExternalDataConnector") or i.attr("refURI") is not None):
        return False
    uri = (i.attr("refURI").text if i.attr("refURI") is not None else "") or ""
    mime = ((i.attr("MIMEType").text if i.attr("MIMEType") is not None else "") or "").lower()
    path = uri.strip().strip('"').split("#", 1)[0].lower()
    return any(path.endswith(s) for s in suffixes) or any(m in mime for m in mimes)


def milling_tasks(doc: CaexDocument) -> list[tuple[Element, Element | None, Element | None]]:
    """(process, product, resource) triples: milling processes with the product and resource linked to them."""
    adj = ppr_links(doc)
    by_key = {id(e): e for e in doc.elements()}
    out = []
    for e in doc.elements():
        if not _has_milling_process(doc, e):
            continue
        linked = [by_key[k] for k in adj.get(id(e), ())]
        product = next((x for x in linked if doc.has_role(x, "Product") and not doc.has_role(x, MILLING_EDGE_ROLE)), None)
        resource = next((x for x in linked if doc.has_role(x, "Robot") or doc.has_role(x, "Resource")), None)
        out.append((e, product, resource))
    return out


class _Reader:
    """Reads typed values from CAEX records, collecting every problem instead of stopping at the first."""

    def __init__(self, doc: CaexDocument):
        self.doc = doc
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []

    def fail(self, obj, message: str):
        self.problems.append(Problem(self.doc.file, getattr(obj, "line", None), getattr(obj, "path", ""), message))

    def warn(self, obj, message: str):
        self.warnings.append(Problem(self.doc.file, getattr(obj, "line", None), getattr(obj, "path", ""), message))

    @staticmethod
    def _attrs(owner) -> list[Attr]:
        return owner.attrs if isinstance(owner, (Element, Interface)) else owner.children

    def attr(self, owner, name: str, required: bool = True) -> Attr | None:
        attrs = self._attrs(owner)
        a = next((x for x in attrs if x.name == name), None)
        if a is None and required:
            near = did_you_mean(name, [x.name for x in attrs])
            hint = next((f" (is {x.name!r} at line {x.line} a misspelling of it?)" for x in attrs if x.name == near), "")
            self.fail(owner, f"attribute {name!r} is missing{hint}")
        return a

    def check_attrs(self, owner, known: dict, what: str):
        """Warn about attributes of ``owner`` that stiffmill does not read (and their nearest known name)."""
        for a in self._attrs(owner):
            if a.name not in known:
                near = did_you_mean(a.name, known)
                self.warn(a, f"unknown attribute of the {what}, not read" +
                          (f"; did you mean {near!r}?" if near else f" (stiffmill reads {', '.join(known)})"))
            elif known[a.name]:
                self.check_attrs(a, {k: None for k in sorted(known[a.name])}, f"{what}'s {a.name}")

    def flag(self, owner, name: str) -> bool:
        """A boolean attribute (true/false, 1/0, yes/no); absent is false."""
        a = self.attr(owner, name, required=False)
        if a is None:
            return False
        text = (a.text or "").strip().lower()
        if text in _TRUE or text in _FALSE:
            return text in _TRUE
        self.fail(a, f"value {a.text!r} is not a boolean (true or false)")
        return False

    def source(self, a: Attr | None, unit: str | None = None) -> Source | None:
        """Where and how the value of ``a`` was written (a vector: its components)."""
        if a is None:
            return None
        if a.children and a.text is None:
            parts = [(c.text or "").strip() for c in a.children if c.name in ("x", "y", "z")]
            units = {c.unit for c in a.children if c.unit}
            unit = a.unit or (units.pop() if len(units) == 1 else unit)
            return Source(self.doc.file, a.line, a.path, a.name, "(" + ", ".join(parts) + ")", unit or None)
        return Source(self.doc.file, a.line, a.path, a.name, (a.text or "").strip(), a.unit or unit)

    def text(self, owner, name: str, required: bool = True, default: str | None = None) -> str | None:
        a = self.attr(owner, name, required)
        if a is None:
            return default
        if a.text is None or not a.text.strip():
            if required:
                self.fail(a, "has no value")
            return default
        return a.text.strip()

    def number(self, owner, name: str, quantity: str, required: bool = True, default=None, unit: str | None = None):
        a = self.attr(owner, name, required)
        if a is None:
            return default
        return self.value_of(a, quantity, unit)

    def value_of(self, a: Attr, quantity: str, unit: str | None = None):
        raw = a.text
        try:
            x = float(raw)
        except (TypeError, ValueError):
            self.fail(a, "value is empty: a number is needed" if raw is None or not str(raw).strip()
                      else f"value {raw!r} is not a number")
            return None
        if not np.isfinite(x):
            self.fail(a, f"value {raw!r} is not finite")
            return None
        try:
            return to_si(x, a.unit if a.unit is not None else unit, quantity)
        except ValueError as exc:
            self.fail(a, str(exc))
            return None

    def vector(self, owner, name: str, quantity: str, keys=("x", "y", "z"), required: bool = True):
        a = self.attr(owner, name, required)
        if a is None:
            return None
        out = []
        for k in keys:
            c = a.get(k)
            if c is None:
                self.fail(a, f"component {k!r} is missing")
                return None
            out.append(self.value_of(c, quantity, a.unit))
        return None if any(v is None for v in out) else out

    def frame(self, owner, name: str, required: bool = True):
        a = self.attr(owner, name, required)
        if a is None:
            return None
        xyz = self.vector(owner, name, "length")
        rpy = self.vector(owner, name, "angle", ("rx", "ry", "rz"))
        if xyz is None or rpy is None:
            return None
        return transform(rpy_matrix(*rpy), xyz)

    def data_ref(self, e: Element, suffixes, mimes, what: str, required: bool = True) -> Path | None:
        refs = [i for i in e.interfaces if _is_data_ref(self.doc, i, suffixes, mimes)]
        if not refs:
            if required:
                self.fail(e, f"has no ExternalDataReference to its {what}")
            return None
        i = refs[0]
        try:
            path = resolve_ref(self.doc, i.attr("refURI").text if i.attr("refURI") else None, i.path, i.line)
        except AmlError as exc:
            self.problems += exc.problems
            return None
        if not path.is_file():
            self.fail(i, f"refURI names {path}, which does not exist")
            return None
        if path.stat().st_size > MAX_BYTES:
            self.fail(i, f"{path} is over the {MAX_BYTES} byte limit")
            return None
        return path

    def core(self, obj, build, sources: dict | None = None, context: str = ""):
        """Run a core constructor; its InputError becomes a problem where the value was written.

        ``sources`` maps the last part of a core field name (``depth_of_cut_m``) to the :class:`Source` of the
        value: the problem is put there, showing the value as written (``DeepCut = 2000 mm: ...``). Otherwise it
        is put at ``obj`` with the core's message. ``context`` is appended (e.g. which edge).
        """
        try:
            return build()
        except InputError as exc:
            self.problems.append(self.translate(exc, obj, sources or {}, context))
            return None

    def translate(self, exc: InputError, obj, sources: dict, context: str = "") -> Problem:
        key = exc.field.rsplit(".", 1)[-1]
        src = sources.get(key)
        if src is None:
            return Problem(self.doc.file, getattr(obj, "line", None), getattr(obj, "path", ""), str(exc) + context)
        detail = getattr(exc, "detail", None) or exc.problem
        if isinstance(exc, RangeError) and exc.in_unit and src.unit:
            theirs, ours = quantity_of(src.unit), quantity_of(exc.in_unit.rsplit(" ", 1)[-1])
            if theirs is None or ours is None or theirs != ours:  # written in another unit than the range's
                detail = f"that is {exc.in_unit}, {detail}"
        return src.problem(detail + context)


def _product(r: _Reader, e: Element, files: dict):
    doc = r.doc
    r.check_attrs(e, PRODUCT_ATTRS, "product")
    edges_el = [x for x in e.walk() if x is not e and doc.has_role(x, MILLING_EDGE_ROLE)]
    if not edges_el:
        r.fail(e, f"has no milling edges (InternalElements with the role StiffmillRoleClassLib/{MILLING_EDGE_ROLE})")
        return None, None
    seq = [r.number(x, "Sequence", "none", required=False) for x in edges_el]
    if all(s is not None for s in seq):
        if len(set(seq)) != len(seq):
            r.fail(e, f"milling edges share a Sequence number: {', '.join(f'{s:g}' for s in sorted(seq))}")
        edges_el = [x for _, x in sorted(zip(seq, edges_el), key=lambda t: t[0])]
    edges, count = [], len(edges_el)
    for n, x in enumerate(edges_el, start=1):
        r.check_attrs(x, EDGE_ATTRS, "milling edge")
        start = r.vector(x, "StartPoint", "length")
        end = r.vector(x, "EndPoint", "length")
        tool = r.vector(x, "ToolDirection", "none")
        feed = r.vector(x, "FeedDirection", "none", required=False)
        allow = r.flag(x, "AllowUpwardTool")
        if None in (start, end, tool):
            continue
        sources = {"start": r.source(x.attr("StartPoint")), "end": r.source(x.attr("EndPoint")),
                   "tool_dir": r.source(x.attr("ToolDirection")),
                   "feed_dir": r.source(x.attr("FeedDirection")) or r.source(x.attr("EndPoint"))}
        sources = {k: v for k, v in sources.items() if v is not None}
        try:
            edges.append(Edge(np.array(start), np.array(end), np.array(tool), None if feed is None else np.array(feed),
                              name=x.name, allow_upward_tool=allow))
        except InputError as exc:
            if exc.field.endswith(".length"):  # the edge as a whole
                why = (f"outside the plausible range {exc.limits} of the {exc.what}" if isinstance(exc, RangeError)
                       else exc.problem)
                r.fail(x, f"milling edge {n} of {count} is {exc.value!r} long (StartPoint "
                          f"{sources['start'].shown} to EndPoint {sources['end'].shown}), {why}")
            else:
                r.problems.append(r.translate(exc, x, sources, f" (milling edge {n} of {count})"))
    l_norm = r.number(e, "EdgeNormalisation", "none", required=False, default=100.0)
    allow_all = r.flag(e, "AllowUpwardTool")
    workpiece = None
    stl = r.data_ref(e, (".stl",), ("stl", "sla"), "geometry (STL)", required=False)
    if stl is not None:
        from stiffmill.adapters.stl import read_stl

        files["geometry"] = stl
        try:
            v, t = read_stl(stl.read_bytes(), str(stl))
            unit = r.text(e, "GeometryUnit", required=False, default="mm")
            workpiece = Workpiece(e.name, np.asarray(v) * to_si(1.0, unit, "length"), t)
        except (InputError, ValueError) as exc:
            r.fail(e, f"geometry {stl.name}: {exc}")
    mat = r.text(e, "Material", required=False)
    if len(edges) != len(edges_el) or l_norm is None:
        return None, mat
    try:
        return ProductModel(tuple(edges), l_norm, workpiece, allow_upward_tool=allow_all), mat
    except InputError as exc:
        number = getattr(exc, "edge_number", None)
        if number is not None and exc.field.endswith(".tool_dir"):
            x, edge = edges_el[number - 1], edges[number - 1]
            src = r.source(x.attr("ToolDirection"))
            r.problems.append(src.problem(
                f"the tool points upward (world z component {edge.tool_dir[2]:.3g} > 0.1, against gravity: a spindle "
                f"below the part pointing up) on milling edge {number} of {count}; if that is meant, add the attribute "
                f"AllowUpwardTool = true to this edge or to the product {e.name!r}"))
        elif number is not None:  # at the edge's element
            r.problems.append(r.translate(exc, edges_el[number - 1], {}))
        else:
            r.problems.append(r.translate(exc, e, {"l": r.source(e.attr("EdgeNormalisation"))}
                                          if e.attr("EdgeNormalisation") is not None else {}))
        return None, mat


def _constraints_from_attrs(r: _Reader, owner, base: dict) -> dict:
    pfc = r.attr(owner, "ProcessFrameConstraints", required=False)
    if pfc is None:
        return base
    out = dict(base)
    for letter, axis in (("X", "x"), ("Y", "y"), ("Z", "z"), ("A", "A"), ("B", "B"), ("C", "C")):
        c = pfc.get(f"{letter}_FrameConstraint")
        if c is None:
            continue
        quantity = "angle" if letter in "ABC" else "length"
        kind = r.text(c, "Type", required=False, default="Fixed")
        value = r.number(c, "Value", quantity, required=False, default=0.0, unit=c.unit)
        ends = {}
        for end, raw in (("min", c.minimum), ("max", c.maximum)):  # the ends given (a missing one is said below)
            if raw is not None:
                ends[end] = r.value_of(Attr(end, c.unit, None, raw, None, [], None, None, c.line, c.path), quantity)
        if None in ends.values():
            continue  # not a number: reported
        lo, hi = ends.get("min"), ends.get("max")
        said = frame_constraint_problem(kind, lo, hi, c.minimum, c.maximum, c.unit, letter in "ABC")
        if said is not None:
            r.fail(c, said)
            continue
        out[axis] = (kind, value, lo, hi, c.line)
    return out


# CuttingCoefficients attribute -> (core coefficient, quantity of its unit)
_COEFFICIENT_ATTRS = (("kc1_1", "kc1_1_n_mm2", "stress"), ("mc", "mc", "none"), ("RadialRatio", "radial_ratio", "none"),
                      ("AxialRatio", "axial_ratio", "none"))


def _material_with(r: _Reader, cc, e: Element, mat_name: str | None, given: dict):
    """The material of CuttingCoefficients (the core's :func:`material_with`), its problems put at ``cc``."""
    source = r.text(cc, "Source", required=False) or None
    try:
        return material_with(mat_name, given, f"CuttingCoefficients of {e.path} in {Path(r.doc.file).name}", source)
    except InputError as exc:
        key = exc.field.rsplit(".", 1)[-1]
        attr = next((a for a, k, _ in _COEFFICIENT_ATTRS if k == key), None)
        if attr is not None and exc.value is None:  # left out, and no table entry to take it from
            r.fail(cc, f"attribute {attr!r} is missing (and {mat_name!r} is not in the material table to take it from)")
        else:
            r.fail(cc, str(exc))
        return None


def _process(r: _Reader, e: Element, mat_from_product: str | None, files: dict, stated: dict | None = None):
    """The process of ``e``; ``stated``: what a toolpath states (field -> (SI value, Source)): its feed is
    the feed, the rest is taken where the process does not give it (:mod:`.toolpath_project`)."""
    r.check_attrs(e, PROCESS_KNOWN, "milling process")
    values, constraints, sources = {}, {}, {}
    xml = r.data_ref(e, (".xml",), ("xml",), "process description", required=False)
    unreadable = False  # a broken process description: its problems are reported, not the values it lacks
    unknown_params: dict = {}  # the description's parameters not read: name -> line
    if xml is not None:
        files["process"] = xml
        try:
            desc = read_process_xml(xml)
            unknown_params = desc.unknown
            values.update(desc.parameters)
            constraints.update(desc.constraints)
            sources.update(desc.sources)
            r.warnings += desc.warnings
        except AmlError as exc:
            r.problems += exc.problems
            unreadable = True
    for name, (fld, quantity) in PROCESS_ATTRS.items():
        v = r.number(e, name, quantity, required=False)
        if v is None:
            continue
        if fld in values and not np.isclose(values[fld], v, rtol=1e-9, atol=0):
            theirs = sources.get(fld)
            said = (f"{theirs.name} = {theirs.shown} at {Path(theirs.file).name}:{theirs.line}" if theirs
                    else f"{values[fld]:g} (SI)")
            r.problems.append(r.source(e.attr(name)).problem(
                f"contradicts {said} in the process description {xml}; give the value once, or the same in both"))
        values[fld] = v
        sources[fld] = r.source(e.attr(name))
    # what the project itself gives (not the toolpath): an operation's own cutter and spindle do not replace it
    r.process_given = frozenset(f for f in ("tool_diameter_m", "spindle_speed_rpm") if f in values) | (
        frozenset({"spindle_direction"}) if e.attr("SpindleDirection") is not None else frozenset())
    toolpath = stated is not None
    stated = dict(stated or {})
    direction = stated.pop("spindle_direction", None)
    for fld, (v, src) in stated.items():
        said = f"{src.name} = {src.shown} at {Path(src.file).name}:{src.line}"
        if fld in values and fld != "feed_rate_m_s":  # the process's value wins
            if sources.get(fld) is not None and not np.isclose(values[fld], v, rtol=1e-9, atol=0):
                r.warnings.append(sources[fld].problem(f"used instead of the toolpath's {said}"))
            continue
        if fld in values and sources.get(fld) is not None:  # the feed is the toolpath's
            r.warnings.append(sources[fld].problem(f"not read: the feed is the toolpath's ({said}, the programmed "
                                                   "feed over most of the cut length)"))
        values[fld], sources[fld] = v, src
    for name, fld in (("MillingMode", "milling_mode"), ("SpindleDirection", "spindle_direction")):
        if e.attr(name) is not None:
            sources[fld] = r.source(e.attr(name))
    if direction is not None and e.attr("SpindleDirection") is None:
        sources["spindle_direction"] = direction[1]
    for fld in ("spindle_speed_rpm", "feed_rate_m_s", "depth_of_cut_m", "teeth", "tool_diameter_m"):
        if fld not in values and not unreadable:
            name = next(k for k, (f, _) in PROCESS_ATTRS.items() if f == fld)
            near = did_you_mean(name, [a.name for a in e.attrs if a.name not in PROCESS_KNOWN])
            hint = next((f"; is {a.name!r} at line {a.line} a misspelling of it?" for a in e.attrs if a.name == near), "")
            listing = next((k for k, (f, _) in LISTING_PARAMETERS.items() if f == fld), None)
            near = did_you_mean(listing, unknown_params) if listing and not hint else None
            if near is not None:
                hint = (f"; is the parameter {near!r} at {Path(xml).name}:{unknown_params[near]} a misspelling of "
                        f"{listing!r}?")
            givers = "neither a process description nor the toolpath gives it" if stated else \
                "no process description gives it"
            r.fail(e, f"attribute {name!r} is missing (and {givers}){hint}")
    constraints = _constraints_from_attrs(r, e, constraints)
    mat_name = r.text(e, "Material", required=False) or mat_from_product
    if mat_name is None:
        r.fail(e, "no Material is given (on the product or the process)")
    force_dir = r.vector(e, "ForceDirection", "none", required=False) or [-1.0, 0.0, 0.0]
    teeth_engaged = r.text(e, "TeethEngaged", required=False, default="paper")
    force_model = r.text(e, "ForceModel", required=False, default="mechanistic")
    values["milling_mode"] = r.text(e, "MillingMode", required=False, default="down")
    values["spindle_direction"] = r.text(e, "SpindleDirection", required=False,
                                         default=direction[0] if direction else "cw")
    if direction is not None and values["spindle_direction"] != direction[0]:
        r.warnings.append(sources["spindle_direction"].problem(
            f"used instead of the toolpath's {direction[1].name} {direction[0]} at "
            f"{Path(direction[1].file).name}:{direction[1].line}"))
    given: dict = {}
    cc = r.attr(e, "CuttingCoefficients", required=False)
    if cc is not None:  # the work material's coefficients; any left out come from the table entry of Material
        for attr, key, quantity in _COEFFICIENT_ATTRS:
            if cc.get(attr) is not None:
                v = r.number(cc, attr, quantity)
                if v is not None:
                    given[key] = float(pa_to_n_mm2(v)) if quantity == "stress" else v
    if r.problems:
        return None
    fcs = {}
    for axis in AXES:
        if axis in constraints:
            kind, value, lo, hi, line = constraints[axis]
            fc = r.core(e, lambda: FrameConstraint(axis, kind, value, lo, hi))
            if fc is None:
                return None
            fcs[axis] = fc
    frame = r.core(e, lambda: ProcessFrameConstraints(**fcs))
    r.process_width = values.get("width_of_cut_m")
    if toolpath and "tool_diameter_m" not in r.process_given:
        # a toolpath's operations each have their own cutter: the width is clamped to each of them
        # (adapters.toolpath_task.operation_processes), not checked against the one taken here
        values = {f: v for f, v in values.items() if f != "width_of_cut_m"}
    cutting = r.core(e, lambda: CuttingParameters(**values), sources)
    if cc is None:
        mat = r.core(e.attr("Material") or e, lambda: material(mat_name))
    else:
        mat = _material_with(r, cc, e, mat_name, given)
    if None in (frame, cutting, mat):
        return None
    # the core's message, put at the attribute that gave the value
    where = {"force_model": e.attr("ForceModel"), "teeth_engaged": e.attr("TeethEngaged"),
             "force_direction": e.attr("ForceDirection")}
    try:
        return ProcessModel(cutting, mat, frame, tuple(force_dir), teeth_engaged, force_model)
    except InputError as exc:
        r.fail(where.get(exc.field.rsplit(".", 1)[-1]) or e, str(exc))
        return None


def _resource(r: _Reader, e: Element, files: dict):
    doc = r.doc
    bundled = next((x for x in e.walk() if x.attr("BundledRobot") is not None), None)
    if bundled is not None:  # a robot shipped with stiffmill, by name
        from .toolpath_project import bundled_resource

        return bundled_resource(r, bundled, e)
    robot_el = next((x for x in e.walk() if _is_robot(doc, x)), None)
    if robot_el is None:
        r.fail(e, "has no robot: an element with a URDF ExternalDataReference (.urdf), or the attribute "
                  "BundledRobot naming a robot shipped with stiffmill")
        return None, None
    r.check_attrs(robot_el, ROBOT_ATTRS, "robot")
    urdf_path = r.data_ref(robot_el, (".urdf",), ("urdf",), "kinematics (URDF)")
    kin = links = None
    if urdf_path is not None:
        files["urdf"] = urdf_path
        flange = r.text(robot_el, "FlangeLink", required=False, default="tool0")
        try:
            kin, links = _kinematics(urdf_path, flange)
        except AmlError as exc:
            r.problems += exc.problems
        except InputError as exc:
            at = robot_el.attr("FlangeLink") if "for the flange" in exc.problem else None
            if at is not None:
                r.fail(at, f"{exc.problem.replace('has no link', f'{urdf_path.name} has no link')}")
            else:
                said = exc.problem if isinstance(exc.value, Shown) else f"{exc.value!r} {exc.problem}"
                r.problems.append(Problem(str(urdf_path), None, "", said if exc.field == str(urdf_path) else str(exc)))
    opw_a = r.attr(robot_el, "OPW")
    opw = None
    if opw_a is not None:
        lengths = [r.number(opw_a, n, "length") for n in ("a1", "a2", "b", "c1", "c2", "c3", "c4")]
        offsets = r.vector(opw_a, "Offsets", "angle", keys=tuple(f"A{i}" for i in range(1, 7)))
        signs = r.vector(opw_a, "Signs", "none", keys=tuple(f"A{i}" for i in range(1, 7)))
        if None not in lengths and offsets is not None and signs is not None:
            opw = r.core(opw_a, lambda: OpwParameters(*lengths, tuple(offsets), tuple(int(s) for s in signs)))
    masses = None
    table = r.attr(robot_el, "MassTable")
    if table is not None and kin is not None:
        m, com, frames = [], [], []
        for jn in kin.joint_names:
            link = table.get(jn)
            if link is None:
                r.fail(table, f"has no entry for the URDF joint {jn!r}")
                continue
            m.append(r.number(link, "Mass", "mass"))
            com.append(r.vector(link, "CenterOfMass", "length"))
            frames.append(r.frame(link, "Frame", required=False) if link.get("Frame") is not None else np.eye(4))
        if len(m) == 6 and None not in m and all(c is not None for c in com) and all(f is not None for f in frames):
            masses = r.core(table, lambda: LinkMasses.from_table(np.array(m), np.array(com), np.array(frames)))
    comp = None
    ca = r.attr(robot_el, "JointCompliance")
    if ca is not None:
        unit = r.text(ca, "TorqueUnit")
        dunit = r.text(ca, "DeflectionUnit")
        rows, lo, hi = [], [], []
        for j in range(1, 7):
            axis = ca.get(f"A{j}")
            if axis is None:
                r.fail(ca, f"has no entry for A{j}")
                continue
            rows.append([r.number(axis, n, "none") for n in COEFFICIENT_NAMES])
            lo.append(r.number(axis, "S_min", "none"))
            hi.append(r.number(axis, "S_max", "none"))
        if len(rows) == 6 and all(None not in row for row in rows) and None not in lo + hi and unit and dunit:
            comp = r.core(ca, lambda: JointCompliance(np.array(rows), np.array(lo), np.array(hi), unit, dunit))
    tool = _tool(r, robot_el)
    collision, allowed = _link_capsules(r, robot_el, links, urdf_path)
    _warn_stray_capsules(r, e, robot_el)
    base, cfg = _placement(r, robot_el)
    counterbalance = None
    cb = r.attr(robot_el, "Counterbalance", required=False)
    if cb is not None:  # points (any names, e.g. P1, P2, ...), each with the A2 angle and the torque there
        points = [pt for pt in cb.children if pt.name != "Source"]
        pts = [(r.number(pt, "A2", "angle"), r.number(pt, "Torque", "torque")) for pt in points]
        source = r.text(cb, "Source", required=False, default="") or ""
        if not pts:
            r.fail(cb, "has no points (child attributes with A2 and Torque)")
        elif all(a is not None and t is not None for a, t in pts):
            counterbalance = r.core(cb, lambda: Counterbalance(np.array([a for a, _ in pts]),
                                                               np.array([t for _, t in pts]), source))
    if any(x is None for x in (kin, opw, masses, comp, tool, base)) or r.problems:
        return None, None
    robot = r.core(robot_el, lambda: Robot(robot_el.name, kin, opw, masses, collision, allowed))
    if robot is None:
        return None, None
    return r.core(robot_el, lambda: Resource(robot, tool, comp, base, counterbalance=counterbalance)), cfg


def _tool(r: _Reader, robot_el: Element) -> Tool | None:
    """The robot's tool: its child element with the role Tool (or a FlangeToTCP frame)."""
    tool_el = tool_element(r.doc, robot_el)
    if tool_el is None:
        r.fail(robot_el, "has no tool: a child element with the role Tool and a FlangeToTCP frame")
        return None
    r.check_attrs(tool_el, TOOL_ATTRS, "tool")
    t = r.frame(tool_el, "FlangeToTCP")
    mass = r.number(tool_el, "Mass", "mass")
    com = r.vector(tool_el, "CenterOfMass", "length")
    shapes = _tool_collision(r, tool_el)
    if t is None or mass is None or com is None or shapes is None:
        return None
    where = {"flange_to_tcp": r.source(tool_el.attr("FlangeToTCP")), "mass_kg": r.source(tool_el.attr("Mass")),
             "com_m": r.source(tool_el.attr("CenterOfMass"))}
    return r.core(tool_el, lambda: Tool(tool_el.name, t, mass, np.array(com), *shapes), where)


def tool_element(doc: CaexDocument, robot_el: Element) -> Element | None:
    """The tool element of a robot element: the first one below it with the role Tool or a FlangeToTCP."""
    return next((x for x in robot_el.walk() if x is not robot_el and (doc.has_role(x, "Tool") or x.attr("FlangeToTCP"))),
                None)


def _placement(r: _Reader, robot_el: Element):
    """(BaseFrame (4, 4) or None, Configuration (KUKA Status) or None) of a robot: identity and 2 by default."""
    base = r.frame(robot_el, "BaseFrame", required=False) if robot_el.attr("BaseFrame") else np.eye(4)
    cfg = r.number(robot_el, "Configuration", "none", required=False, default=2.0)
    if cfg is not None and (cfg != int(cfg) or not 0 <= cfg <= 7):
        r.fail(robot_el.attr("Configuration"), f"= {cfg:g} is not a KUKA Status 0..7")
        cfg = None
    return base, None if cfg is None else int(cfg)


# ---- cell and collision geometry ----------------------------------------------------------------------

def _capsules_below(doc: CaexDocument, root: Element, skip: Element | None = None) -> list[Element]:
    """The CollisionCapsule elements below ``root`` (not ``root`` itself), leaving out the subtree ``skip``."""
    out: list[Element] = []
    stack = list(reversed(root.children))
    while stack:
        e = stack.pop()
        if e is skip:
            continue
        if doc.has_role(e, CAPSULE_ROLE):
            out.append(e)
        stack += reversed(e.children)
    return out


def _capsule(r: _Reader, x: Element) -> Capsule | None:
    """The capsule of a CollisionCapsule element (PointA, PointB, Radius); None on problems."""
    a = r.vector(x, "PointA", "length")
    b = r.vector(x, "PointB", "length")
    radius = r.number(x, "Radius", "length")
    if a is None or b is None or radius is None:
        return None
    where = {"a": r.source(x.attr("PointA")), "b": r.source(x.attr("PointB")), "radius": r.source(x.attr("Radius"))}
    return r.core(x, lambda: Capsule(x.name, np.array(a), np.array(b), radius), where)


def _tool_collision(r: _Reader, tool_el: Element) -> tuple | None:
    """(parts, cutter length, cutting length) of a tool element -- the Tool's ``collision``,
    ``cutter_length_m``, ``cutting_length_m`` -- or None on problems. The lengths are checked as a robot
    folder's ``resource.json`` cutter is (:func:`~stiffmill.adapters.resource_files.load_tool`)."""
    parts = []
    for x in _capsules_below(r.doc, tool_el):
        r.check_attrs(x, CAPSULE_ATTRS, "tool's collision capsule")
        parts.append(_capsule(r, x))
    length = r.number(tool_el, "CutterLength", "length", required=False)
    cutting = r.number(tool_el, "CuttingLength", "length", required=False)
    ok = None not in parts
    la, ca = tool_el.attr("CutterLength"), tool_el.attr("CuttingLength")
    if length is not None and not length > 0:
        r.problems.append(r.source(la).problem("must be positive (the cutter's length out of the holder)"))
        ok = False
    if ca is not None and la is None:
        r.fail(ca, "needs the tool's CutterLength (the cutter's length out of the holder; CuttingLength is its "
                   "last part, that cuts)")
        ok = False
    elif cutting is not None and length is not None and length > 0 and not 0 < cutting <= length:
        r.problems.append(r.source(ca).problem(f"must be within the cutter's length, 0 .. {r.source(la).shown} "
                                               f"(CutterLength at line {la.line})"))
        ok = False
    if not ok or (la is not None and length is None) or (ca is not None and cutting is None):
        return None
    return tuple(parts), length, (length if cutting is None else cutting)


def _warn_stray_capsules(r: _Reader, resource: Element, robot_el: Element) -> None:
    """A warning for each CollisionCapsule below the Resource that is neither the robot's (a link capsule)
    nor its tool's: it is not read (a cell's obstacles are Table and Fixture boxes)."""
    mine = {id(x) for x in _capsules_below(r.doc, robot_el)}
    for x in _capsules_below(r.doc, resource):
        if id(x) not in mine:
            r.warn(x, "not read: a CollisionCapsule belongs below the robot (with Link) or its tool; the cell's "
                      "obstacles are Table and Fixture boxes")


def _link_capsules(r: _Reader, robot_el: Element, links: tuple | None, urdf: Path | None):
    """(Robot.collision, Robot.collision_allowed) of a URDF robot element: the capsules below it (not in
    its tool) by the URDF link of their ``Link``; (None, ()) when it has none."""
    doc = r.doc
    caps = _capsules_below(doc, robot_el, tool_element(doc, robot_el))
    contacts = r.attr(robot_el, "AllowedContacts", required=False)
    if not caps:
        if r.flag(robot_el, "CheckCollisions"):
            return tuple(() for _ in range(6)), ()  # checked, its tool's parts only (no link shapes)
        if contacts is not None:
            r.warn(contacts, "not read: the robot has no link capsules (CollisionCapsule elements with Link), so it "
                             "is not checked for collisions")
        return None, ()
    per_link: list[list] = [[] for _ in range(6)]
    for x in caps:
        r.check_attrs(x, LINK_CAPSULE_ATTRS, "link capsule")
        link_a = r.attr(x, "Link")
        c = _capsule(r, x)
        i = _link_index(r, link_a, links, urdf) if link_a is not None else None
        if c is not None and i is not None:
            per_link[i].append(c)
    allowed = _allowed_contacts(r, contacts, links, urdf) if contacts is not None else ()
    return tuple(tuple(c) for c in per_link), allowed


def _link_index(r: _Reader, a: Attr, links: tuple | None, urdf: Path | None) -> int | None:
    """The joint frame (0..5) of the URDF link the attribute ``a`` names; None (and a problem) if none."""
    if links is None:  # the URDF did not load: reported there
        return None
    name = (a.text or "").strip()
    if name in links:
        return links.index(name)
    near = did_you_mean(name, [x for x in links if x])
    r.fail(a, f"value {a.text!r} is not one of the six links of the URDF chain of {urdf.name if urdf else 'the robot'} "
              f"({', '.join(str(x) for x in links)})" + (f"; did you mean {near!r}?" if near else ""))
    return None


def _allowed_contacts(r: _Reader, contacts: Attr, links: tuple | None, urdf: Path | None) -> tuple:
    """Robot.collision_allowed from ``AllowedContacts``: per child (any name) ``LinkA``, ``LinkB``, ``Reason``."""
    pairs = []
    if not contacts.children:
        r.fail(contacts, "has no link pairs (child attributes with LinkA and LinkB)")
    for pair in contacts.children:
        r.check_attrs(pair, ALLOWED_CONTACT_ATTRS, "allowed contact")
        ends = [r.attr(pair, k) for k in ("LinkA", "LinkB")]
        idx = [_link_index(r, a, links, urdf) if a is not None else None for a in ends]
        if None in idx:
            continue
        if idx[0] == idx[1]:
            r.fail(pair, f"LinkA and LinkB both name {ends[0].text!r}: a pair is two different links")
            continue
        pairs.append((idx[0], idx[1]))
    return tuple(pairs)


def _box_frame(r: _Reader, owner) -> np.ndarray | None:
    """The ``Frame`` of a box (its centre and axes in the world); the world's origin if not given."""
    return r.frame(owner, "Frame") if r.attr(owner, "Frame", required=False) is not None else np.eye(4)


def _size_box(r: _Reader, owner, name: str, kind: str) -> Box | None:
    """A box of ``Size`` (x, y, z) centred at ``Frame``; None on problems."""
    size = r.vector(owner, "Size", "length")
    pose = _box_frame(r, owner)
    if size is None or pose is None:
        return None
    return r.core(owner, lambda: Box(name, np.array(size) / 2, pose, kind), {"size": r.source(r.attr(owner, "Size"))})


def _stl_box(r: _Reader, e: Element, kind: str, files: dict) -> Box | None:
    """The box of a table or fixture given by an STL: the mesh's axis-aligned bounding box in the element's
    Frame (an approximation: the collision check knows boxes only), with a warning saying so."""
    from stiffmill.adapters.stl import read_stl

    stl = r.data_ref(e, (".stl",), ("stl", "sla"), "geometry (STL)")
    pose = _box_frame(r, e)
    unit = r.text(e, "GeometryUnit", required=False, default="mm")
    if stl is None or pose is None:
        return None
    files[f"cell:{e.path}"] = stl
    try:
        per_unit = to_si(1.0, unit, "length")
    except ValueError as exc:
        r.fail(e.attr("GeometryUnit"), str(exc))
        return None
    try:
        v = np.asarray(read_stl(stl.read_bytes(), str(stl))[0], dtype=float) * per_unit
    except (InputError, ValueError) as exc:
        r.fail(e, f"geometry {stl.name}: {exc}")
        return None
    if not len(v):
        r.fail(e, f"geometry {stl.name} has no triangles")
        return None
    lo, hi = v.min(axis=0), v.max(axis=0)
    centre = np.eye(4)
    centre[:3, 3] = (lo + hi) / 2
    box = r.core(e, lambda: Box(e.name, (hi - lo) / 2, pose @ centre, kind))
    if box is not None:
        size = " x ".join(f"{x:g}" for x in (hi - lo) * 1e3)
        r.warn(e, f"geometry {stl.name}: checked as its axis-aligned bounding box in the element's Frame, {size} mm "
                  "(an approximation: the collision check knows boxes; give Size for the box itself)")
    return box


def _cell_box(r: _Reader, e: Element, kind: str, files: dict) -> Box | None:
    """The box of a Table or Fixture element: ``Size`` and ``Frame``, or an STL placed by ``Frame``."""
    r.check_attrs(e, CELL_BOX_ATTRS, kind)
    has_stl = any(_is_data_ref(r.doc, i, (".stl",), ("stl", "sla")) for i in e.interfaces)
    if e.attr("Size") is not None and has_stl:
        r.fail(e.attr("Size"), f"the {kind} has a Size and an STL geometry: give one of them")
        return None
    if has_stl:
        return _stl_box(r, e, kind, files)
    if e.attr("Size") is None:
        r.fail(e, f"the {kind} has no geometry: give the attribute Size (x, y, z with a length unit; its Frame "
                  "places the centre) or an STL ExternalDataReference")
        return None
    return _size_box(r, e, e.name, kind)


def _cell_kind(doc: CaexDocument, e: Element) -> str | None:
    return next((kind for role, kind in CELL_ROLES if doc.has_role(e, role)), None)


def cell_obstacles(r: _Reader, resource_el: Element, files: dict) -> tuple:
    """The cell's boxes (:class:`~stiffmill.core.collision.Box`, world): the Table and Fixture elements below
    the Resource, in document order; tables and fixtures elsewhere are reported as not read."""
    doc = r.doc
    below = {id(x) for x in resource_el.walk()}
    boxes = []
    for e in doc.elements():
        kind = _cell_kind(doc, e)
        if kind is None:
            continue
        if id(e) not in below:
            r.warn(e, f"a {kind} outside the resource {resource_el.path!r}: not part of the cell, not checked for "
                      "collisions (put it below the resource)")
            continue
        boxes.append(_cell_box(r, e, kind, files))
    return tuple(b for b in boxes if b is not None)


def workpiece_box(r: _Reader, product_el: Element) -> Box | None:
    """The Product's ``WorkpieceBox`` (``Size``, ``Frame``, optional ``Name``) as a box of kind workpiece."""
    a = r.attr(product_el, "WorkpieceBox", required=False)
    if a is None:
        return None
    name = r.text(a, "Name", required=False, default=product_el.name)
    return _size_box(r, a, name, "workpiece")


def box_workpiece(box: Box) -> Workpiece:
    """The closed mesh of a box (world), as a JSON task's ``product.workpiece`` gives its product."""
    from stiffmill.adapters.stl import box_mesh

    v, t = box_mesh(-box.half_m, box.half_m)
    return Workpiece(box.name, v @ box.pose[:3, :3].T + box.pose[:3, 3], t)


def _kinematics(path: Path, flange: str):
    """(chain, the URDF link of each of its six joint frames) of a URDF file: parsed with the hardened
    parser (no DTD, no entities; any encoding its XML declaration names), then given to Pinocchio as text."""
    from lxml import etree

    root = read_xml(path, "URDF files")
    text = etree.tostring(root.getroottree(), encoding="unicode")
    kin = kinematics_from_urdf(text, flange, source=str(path))
    child = {j.get("name"): j.find("child") for j in root.findall("joint")}  # not a transmission's joints
    links = tuple(child[n].get("link") if child.get(n) is not None else None for n in kin.joint_names)
    return kin, links


def _is_robot(doc: CaexDocument, e: Element) -> bool:
    return any(_is_data_ref(doc, i, (".urdf",), ("urdf",)) for i in e.interfaces)


def import_aml(path: str | Path, data: bytes | None = None) -> LoadedTask:
    """Import the milling task of an AML project: all of it, or an :class:`AmlError` listing what is wrong."""
    doc = parse_caex(path, data)
    found = milling_tasks(doc)
    if not found:
        n = {k: sum(doc.has_role(e, k) for e in doc.elements()) for k in ("Product", "Process", "Resource")}
        raise AmlError(Problem(doc.file, None, "", "holds no milling task: no Process element with milling parameters "
                               f"(SpindleSpeed, or a process description); found {n['Product']} products, "
                               f"{n['Process']} processes, {n['Resource']} resources"))
    process_el, product_el, resource_el = found[0]
    r = _Reader(doc)
    if len(found) > 1:
        r.warn(process_el, f"{len(found)} milling processes; importing the first")
    if product_el is None:
        r.fail(process_el, "is not linked (PPRConnector) to a product")
    if resource_el is None:
        r.fail(process_el, "is not linked (PPRConnector) to a resource")
    if r.problems:
        raise AmlError(r.problems)
    files: dict = {}
    stated = None
    from .toolpath_project import toolpath_product, toolpath_refs

    if toolpath_refs(doc, product_el):  # a CAM toolpath instead of milling edges
        product, mat, stated = toolpath_product(r, product_el, files, process_el)
    else:
        product, mat = _product(r, product_el, files)
    process = _process(r, process_el, mat, files, stated) if not r.problems else None
    resource, cfg = _resource(r, resource_el, files)
    obstacles = cell_obstacles(r, resource_el, files)
    wp_box = workpiece_box(r, product_el)
    if r.problems or None in (product, process, resource):
        raise AmlError(r.problems or [Problem(doc.file, None, "", "the task could not be built")])
    if wp_box is not None:  # the box itself, oriented, not its mesh's bounding box (as a JSON task's)
        obstacles += (wp_box,)
        if isinstance(product, ProductModel) and product.workpiece is None:
            product = replace(product, workpiece=box_workpiece(wp_box))
    if obstacles:
        resource = replace(resource, obstacles=obstacles)
    parent = process_el.parent
    name = parent.description if parent is not None and parent.description else f"{product_el.name}: {process_el.name}"
    notes: list[str] = []
    segment_processes: tuple = ()
    if stated is not None:  # a toolpath: each operation with its own cutter, feed and spindle
        from stiffmill.adapters.toolpath_task import operation_processes

        segment_processes, process, notes = operation_processes(
            product.toolpath, process, getattr(r, "process_given", frozenset()), getattr(r, "process_width", None))
    task = MillingTask(product, process, resource, name, cfg, segment_processes)
    return LoadedTask(task, doc.file, [str(w) for w in doc.warnings + r.warnings] + notes, files)
