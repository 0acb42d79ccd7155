"""CAEX 2.15 / 3.0 documents read into typed records, with a hardened parser.

The parser resolves no entities, loads no DTD, reaches no network, refuses a document type declaration
(the carrier of entity bombs and external entities) and files over :data:`MAX_BYTES`. Records keep their
source line and their path of names, for error messages. Class paths are resolved with aliases
(``Alias@Lib/Path``) and relative names (``RefBaseClassPath="Structure"``); link sides in both syntaxes
(3.0: interface ID; 2.15: ``ElementID:InterfaceName``).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from .errors import AmlError, Problem

__all__ = ["MAX_BYTES", "CAEX3_NS", "Attr", "Interface", "Element", "Link", "CaexDocument", "parse_caex", "read_xml"]

MAX_BYTES = 64 * 1024 * 1024
CAEX3_NS = "http://www.dke.de/CAEX"


@dataclass
class Attr:
    """A CAEX Attribute (nested attributes in ``children``)."""

    name: str
    unit: str | None
    datatype: str | None
    value: str | None
    default: str | None
    children: list["Attr"]
    minimum: str | None
    maximum: str | None
    line: int | None
    path: str

    def get(self, name: str) -> "Attr | None":
        return next((a for a in self.children if a.name == name), None)

    @property
    def text(self) -> str | None:
        """The Value, else the DefaultValue."""
        return self.value if self.value is not None else self.default


@dataclass
class Interface:
    """An ExternalInterface."""

    name: str
    id: str | None
    class_path: str | None
    attrs: list[Attr]
    line: int | None
    path: str
    owner: "Element"

    def attr(self, name: str) -> Attr | None:
        return next((a for a in self.attrs if a.name == name), None)


@dataclass
class Link:
    """An InternalLink between two interfaces."""

    name: str
    side_a: str
    side_b: str
    line: int | None
    path: str


@dataclass
class Element:
    """An InternalElement (or a SystemUnitClass) with what it contains."""

    name: str
    id: str | None
    kind: str
    role_paths: list[str]
    suc_path: str | None
    attrs: list[Attr]
    interfaces: list[Interface]
    children: list["Element"]
    links: list[Link]
    line: int | None
    path: str
    parent: "Element | None" = None
    description: str | None = None

    def attr(self, name: str) -> Attr | None:
        return next((a for a in self.attrs if a.name == name), None)

    def walk(self):
        yield self
        for c in self.children:
            yield from c.walk()


@dataclass
class ClassDef:
    """A role, interface or system unit class: its full path and the raw path of its base class."""

    path: str
    base: str | None
    lib: str
    line: int | None


@dataclass
class CaexDocument:
    """A parsed CAEX file."""

    file: str
    version: str
    hierarchies: list[tuple[str, list[Element]]]
    classes: dict[str, ClassDef]
    system_units: dict[str, Element]
    aliases: dict[str, str]
    external_references: list[tuple[str, str]]
    warnings: list[Problem] = field(default_factory=list)
    by_id: dict[str, Element] = field(default_factory=dict)
    interfaces_by_id: dict[str, Interface] = field(default_factory=dict)

    def elements(self):
        """Every InternalElement of every InstanceHierarchy, depth first."""
        for _, roots in self.hierarchies:
            for r in roots:
                yield from r.walk()

    # ---- classes -------------------------------------------------------------------------------
    def resolve_class(self, ref: str | None, context: str | None = None) -> str | None:
        """Full path of the class ``ref`` names (alias stripped, relative names searched), or None."""
        if not ref:
            return None
        ref = ref.strip()
        if "@" in ref:
            ref = ref.split("@", 1)[1]
        if ref in self.classes:
            return ref
        # relative: a class with this name (or path tail) in the context's library, nearest first
        lib = context.split("/", 1)[0] if context else None
        tails = [p for p in self.classes if p.endswith("/" + ref)]
        if lib:
            in_lib = [p for p in tails if p.startswith(lib + "/")]
            tails = in_lib or tails
        return min(tails, key=len) if tails else None

    def class_chain(self, ref: str | None) -> list[str]:
        """The class ``ref`` and its base classes, as paths (unresolvable ones by their raw text)."""
        chain: list[str] = []
        path = self.resolve_class(ref)
        raw = ref.split("@", 1)[1] if ref and "@" in ref else ref
        if path is None:
            return [raw] if raw else []
        while path and path not in chain and len(chain) < 64:
            chain.append(path)
            c = self.classes[path]
            nxt = self.resolve_class(c.base, path)
            if nxt is None and c.base:
                chain.append(c.base.split("@", 1)[-1])
                break
            path = nxt
        return chain

    def is_a(self, ref: str | None, name: str) -> bool:
        """True if the class ``ref`` is, or derives from, a class whose last name is ``name``."""
        return any(p.rstrip("/").split("/")[-1] == name for p in self.class_chain(ref))

    def roles_of(self, e: Element) -> list[str]:
        """Role class paths of an element, including those its system unit class supports."""
        roles = list(e.role_paths)
        suc = self.system_units.get(self.resolve_class(e.suc_path) or "")
        if suc is not None:
            roles += suc.role_paths
        return roles

    def has_role(self, e: Element, name: str) -> bool:
        return any(self.is_a(r, name) for r in self.roles_of(e))

    def interface_is(self, i: Interface, name: str) -> bool:
        return self.is_a(i.class_path, name)

    # ---- links ---------------------------------------------------------------------------------
    def link_side(self, side: str) -> Interface | None:
        """The interface a link side names: an interface ID (3.0) or ``ElementID:InterfaceName`` (2.15)."""
        side = (side or "").strip()
        if side in self.interfaces_by_id:
            return self.interfaces_by_id[side]
        if ":" in side:
            eid, name = side.rsplit(":", 1)
            e = self.by_id.get(eid)
            if e is not None:
                return next((i for i in e.interfaces if i.name == name), None)
        return None

    def links(self):
        """(link, interface A or None, interface B or None) for every InternalLink in the hierarchies."""
        for e in self.elements():
            for ln in e.links:
                yield ln, self.link_side(ln.side_a), self.link_side(ln.side_b)


def read_xml(path: Path, what: str):
    """Parse an XML file with the hardened parser; problems raise :class:`AmlError` naming the file."""

    file = str(path)
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise AmlError(Problem(file, None, "", f"cannot be read: {exc.strerror}")) from None
    if size > MAX_BYTES:
        raise AmlError(Problem(file, None, "", f"is {size} bytes, over the {MAX_BYTES} byte limit for {what}"))
    data = path.read_bytes()
    return parse_bytes(data, file, what)


def parse_bytes(data: bytes, file: str, what: str):
    from lxml import etree

    if len(data) > MAX_BYTES:
        raise AmlError(Problem(file, None, "", f"is {len(data)} bytes, over the {MAX_BYTES} byte limit for {what}"))
    # refuse a document type declaration before parsing: it carries entity bombs and external entities
    root_start = re.search(rb"<[A-Za-z_]", data)
    prolog = data[:root_start.start()] if root_start else data
    if re.search(rb"<!DOCTYPE", prolog, re.IGNORECASE):
        raise AmlError(Problem(file, 1, "", f"has a document type declaration (DTD); entities and DTDs are not "
                                            f"accepted in {what}"))
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False, load_dtd=False,
                             dtd_validation=False, remove_pis=True)
    try:
        root = etree.fromstring(data, parser)
    except etree.XMLSyntaxError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else None
        hint = ""
        if "encoding" in (exc.msg or "").lower():
            m = re.match(rb"""\s*<\?xml[^>]*?encoding\s*=\s*["']([^"']+)["']""", data)
            declared = m.group(1).decode("ascii", "replace") if m else None
            hint = (f" (the file is not in the encoding its XML declaration names, {declared}; " if declared else
                    " (the file has no encoding declaration, so it must be UTF-8; ") + \
                "declare its real encoding, e.g. <?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>, or save it as UTF-8)"
        raise AmlError(Problem(file, line, "", f"is not well-formed XML: {exc.msg}{hint}")) from None
    if root is None:
        raise AmlError(Problem(file, None, "", "is empty"))
    doctype = root.getroottree().docinfo
    if doctype.doctype or doctype.internalDTD is not None or doctype.externalDTD is not None:
        raise AmlError(Problem(file, 1, "", "has a document type declaration (DTD); entities and DTDs are not "
                                            f"accepted in {what}"))
    return root


def _local(tag) -> str:
    return tag.split("}", 1)[1] if isinstance(tag, str) and "}" in tag else (tag if isinstance(tag, str) else "")


def parse_caex(path: str | Path, data: bytes | None = None) -> CaexDocument:
    """Read a CAEX 2.15 or 3.0 file (from ``path``, or from ``data`` named ``path``)."""
    p = Path(path)
    root = parse_bytes(data, str(p), "AML files") if data is not None else read_xml(p, "AML files")
    file = str(p)
    tag = root.tag if isinstance(root.tag, str) else ""
    if tag == f"{{{CAEX3_NS}}}CAEXFile":
        ns, version = CAEX3_NS, "3.0"
    elif tag == "CAEXFile":
        ns, version = "", "2.15"
    else:
        raise AmlError(Problem(file, root.sourceline, "", f"is not a CAEX file (root element {_local(tag)!r}, "
                                                          "expected CAEXFile)"))
    declared = root.get("SchemaVersion")
    warnings: list[Problem] = []
    if declared and declared not in ("2.15", "3.0"):
        warnings.append(Problem(file, root.sourceline, "CAEXFile", f"SchemaVersion {declared!r} is not 2.15 or 3.0"))
    if declared and version == "2.15" and declared != "2.15":
        warnings.append(Problem(file, root.sourceline, "CAEXFile",
                                f"declares SchemaVersion {declared} without the CAEX 3.0 namespace; read as 2.15"))
    if declared and version == "3.0" and declared != "3.0":
        warnings.append(Problem(file, root.sourceline, "CAEXFile",
                                f"declares SchemaVersion {declared} but uses the CAEX 3.0 namespace; read as 3.0"))

    def q(name: str) -> str:
        return f"{{{ns}}}{name}" if ns else name

    def kids(x, name):
        return [c for c in x if c.tag == q(name)]

    def text(x, name):
        c = x.find(q(name))
        return c.text if c is not None else None

    if version == "2.15":
        for bad in ("AttributeTypeLib", "SourceDocumentInformation", "SuperiorStandardVersion"):
            if root.find(q(bad)) is not None:
                warnings.append(Problem(file, root.find(q(bad)).sourceline, "CAEXFile",
                                        f"declares CAEX 2.15 but uses the CAEX 3.0 element {bad}"))

    def attr(x, path: str) -> Attr:
        name = x.get("Name", "")
        lo = hi = None
        for c in kids(x, "Constraint"):
            o = c.find(q("OrdinalScaledType"))
            if o is not None:
                hi = text(o, "RequiredMaxValue") if text(o, "RequiredMaxValue") is not None else hi
                lo = text(o, "RequiredMinValue") if text(o, "RequiredMinValue") is not None else lo
        here = f"{path}/Attribute {name!r}"
        return Attr(name, x.get("Unit"), x.get("AttributeDataType"), text(x, "Value"), text(x, "DefaultValue"),
                    [attr(c, here) for c in kids(x, "Attribute")], lo, hi, x.sourceline, here)

    def element(x, path: str, kind: str) -> Element:
        name = x.get("Name", "")
        here = f"{path}/{name}" if path else name
        roles = [r.get("RefBaseRoleClassPath") for r in kids(x, "RoleRequirements") if r.get("RefBaseRoleClassPath")]
        roles += [r.get("RefRoleClassPath") for r in kids(x, "SupportedRoleClass") if r.get("RefRoleClassPath")]
        e = Element(name, x.get("ID"), kind, roles, x.get("RefBaseSystemUnitPath"),
                    [attr(a, here) for a in kids(x, "Attribute")], [], [], [], x.sourceline, here,
                    description=(text(x, "Description") or "").strip() or None)
        for i in kids(x, "ExternalInterface"):
            iname = i.get("Name", "")
            ipath = f"{here}/ExternalInterface {iname!r}"
            e.interfaces.append(Interface(iname, i.get("ID"), i.get("RefBaseClassPath"),
                                          [attr(a, ipath) for a in kids(i, "Attribute")], i.sourceline, ipath, e))
        for c in kids(x, "InternalElement"):
            child = element(c, here, "InternalElement")
            child.parent = e
            e.children.append(child)
        for ln in kids(x, "InternalLink"):
            e.links.append(Link(ln.get("Name", ""), ln.get("RefPartnerSideA", ""), ln.get("RefPartnerSideB", ""),
                                ln.sourceline, f"{here}/InternalLink {ln.get('Name', '')!r}"))
        return e

    classes: dict[str, ClassDef] = {}
    system_units: dict[str, Element] = {}

    def class_tree(x, lib: str, prefix: str, cls_tag: str):
        for c in kids(x, cls_tag):
            path = f"{prefix}/{c.get('Name', '')}"
            if path in classes:
                warnings.append(Problem(file, c.sourceline, path, "class defined twice; the first is used"))
            else:
                classes[path] = ClassDef(path, c.get("RefBaseClassPath"), lib, c.sourceline)
            if cls_tag == "SystemUnitClass":
                system_units[path] = element(c, prefix, "SystemUnitClass")
            class_tree(c, lib, path, cls_tag)

    for lib_tag, cls_tag in (("RoleClassLib", "RoleClass"), ("InterfaceClassLib", "InterfaceClass"),
                             ("SystemUnitClassLib", "SystemUnitClass")):
        for lib in kids(root, lib_tag):
            class_tree(lib, lib.get("Name", ""), lib.get("Name", ""), cls_tag)

    aliases = {r.get("Alias", ""): r.get("Path", "") for r in kids(root, "ExternalReference")}
    hierarchies = []
    for ih in kids(root, "InstanceHierarchy"):
        name = ih.get("Name", "")
        hierarchies.append((name, [element(x, name, "InternalElement") for x in kids(ih, "InternalElement")]))

    doc = CaexDocument(file, version, hierarchies, classes, system_units, aliases,
                       list(aliases.items()), warnings)
    for e in doc.elements():
        if e.id:
            if e.id in doc.by_id:
                first = doc.by_id[e.id]
                warnings.append(Problem(file, e.line, e.path, f"ID {e.id} is used twice (first by {first.path} at line "
                                                              f"{first.line}); links resolve to the first"))
            else:
                doc.by_id[e.id] = e
        for i in e.interfaces:
            if not i.id:
                continue
            if i.id in doc.interfaces_by_id:
                first = doc.interfaces_by_id[i.id]
                warnings.append(Problem(file, i.line, i.path, f"interface ID {i.id} is used twice (first by "
                                                              f"{first.path} at line {first.line}); links resolve to "
                                                              "the first"))
            else:
                doc.interfaces_by_id[i.id] = i
    warnings += _class_path_warnings(doc)
    warnings += _link_warnings(doc)
    return doc


# AutomationML's standard libraries: a file may name their classes without carrying the libraries; roles
# and interface classes are then matched by their last name (``CaexDocument.is_a``)
STANDARD_LIBRARIES = frozenset({
    "AutomationMLBaseRoleClassLib", "AutomationMLInterfaceClassLib", "AutomationMLDMIRoleClassLib",
    "AutomationMLCSRoleClassLib", "AutomationMLExtendedRoleClassLib", "AutomationMLBPRRoleClassLib",
    "AutomationMLBaseAttributeTypeLib", "AutomationMLLogicHandleRoleClassLib", "AutomationMLSystemUnitClassLib",
    "AutomationMLBaseRoleClassLib2.2.0", "AutomationMLInterfaceClassLib2.2.0",
})


def _class_path_warnings(doc: CaexDocument) -> list[Problem]:
    """Class paths (roles, system unit classes, interface classes, base classes) that name no class.

    A path through an ExternalReference alias (``Alias@Lib/Class``) or into an AutomationML standard library
    the file does not carry is not reported: it lives in another file. A path into a library of this file,
    or into a library that is neither here nor standard, is -- with the nearest class path if one is close.
    """
    import difflib

    libs = {c.lib for c in doc.classes.values()}
    uses: list[tuple[str, str, str | None, int | None, str]] = []  # (ref, attribute, context, line, path)
    for e in list(doc.elements()) + list(doc.system_units.values()):
        for r in e.role_paths:
            uses.append((r, "role class path", None, e.line, e.path))
        if e.suc_path:
            uses.append((e.suc_path, "RefBaseSystemUnitPath", None, e.line, e.path))
        for i in e.interfaces:
            if i.class_path:
                uses.append((i.class_path, "RefBaseClassPath", None, i.line, i.path))
    for c in doc.classes.values():
        if c.base:
            uses.append((c.base, "RefBaseClassPath", c.path, c.line, c.path))
    seen: dict[str, list] = {}
    for ref, attr, context, line, path in uses:
        ref = ref.strip()
        if ref in seen:
            seen[ref][0] += 1
            continue
        if doc.resolve_class(ref, context) is not None:
            continue
        why = None
        if "@" in ref:
            alias = ref.split("@", 1)[0]
            if alias not in doc.aliases:
                why = f"uses the alias {alias!r}, which no ExternalReference declares"
        else:
            lib = ref.split("/", 1)[0]
            if lib in libs:
                why = f"names no class of the library {lib!r} in this file"
            elif "/" in ref and lib not in STANDARD_LIBRARIES:
                why = f"names the library {lib!r}, which is neither in this file nor an AutomationML standard library"
            elif "/" not in ref:
                why = "names no class in this file"
        if why is None:
            continue
        close = difflib.get_close_matches(ref.split("@", 1)[-1], list(doc.classes), n=1, cutoff=0.8)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        seen[ref] = [1, Problem(doc.file, line, path, f"{attr} {ref!r} {why}; matched by its last name only{hint}")]
    out = []
    for count, problem in seen.values():
        if count > 1:
            problem = Problem(problem.file, problem.line, problem.path, problem.message + f" (used {count} times)")
        out.append(problem)
    return out


def _link_warnings(doc: CaexDocument) -> list[Problem]:
    """InternalLink sides that name no interface, and link syntax of the other CAEX version."""
    out = []
    other_syntax = None
    for ln, a, b in doc.links():
        for side, i in ((ln.side_a, a), (ln.side_b, b)):
            if i is None:
                out.append(Problem(doc.file, ln.line, ln.path, f"partner side {side!r} names no interface; the link is "
                                                               "ignored"))
            elif other_syntax is None:
                s = side.strip()
                if doc.version == "2.15" and s in doc.interfaces_by_id and ":" not in s:
                    other_syntax = Problem(doc.file, ln.line, ln.path, "declares CAEX 2.15 but links by interface ID "
                                                                       "(CAEX 3.0 syntax)")
                elif doc.version == "3.0" and s not in doc.interfaces_by_id:
                    other_syntax = Problem(doc.file, ln.line, ln.path, "links by ElementID:InterfaceName (CAEX 2.15 "
                                                                       "syntax) in a CAEX 3.0 file")
    return out + ([other_syntax] if other_syntax else [])
