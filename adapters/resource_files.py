"""Read a robot resource (URDF + resource.json: OPW parameters, mass table, compliance, tools).

Bundled robots live in ``adapters/robots/<name>/``; any folder with the same two files works.
Every error names the file and the field.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from stiffmill.core.collision import Capsule
from stiffmill.core.compliance import COEFFICIENT_NAMES, JointCompliance
from stiffmill.core.errors import InputError
from stiffmill.core.resource import Counterbalance, Resource
from stiffmill.core.robot import LinkMasses, OpwParameters, Robot, Tool, kinematics_from_urdf

from .json_text import json_file_text, parse_task_text
from .units import deg_to_rad, mm_to_m, pose_from_xyz_mm_rpy_deg

__all__ = ["ROBOTS_DIR", "bundled_robots", "load_robot", "load_tool", "load_compliance", "load_counterbalance", "load_resource",
           "read_resource_json"]

ROBOTS_DIR = Path(__file__).parent / "robots"


def bundled_robots() -> list[str]:
    """Names of the robots shipped with stiffmill."""
    return sorted(p.parent.name for p in ROBOTS_DIR.glob("*/resource.json"))


def _robot_dir(robot: str | Path) -> Path:
    p = Path(robot)
    if p.is_dir():
        return p
    if (ROBOTS_DIR / str(robot)).is_dir():
        return ROBOTS_DIR / str(robot)
    raise InputError("resource.robot", str(robot),
                     f"is neither a folder nor a bundled robot ({', '.join(bundled_robots())})")


def read_resource_json(robot: str | Path) -> tuple[Path, dict]:
    """(path, parsed resource.json) of a robot folder or bundled robot name."""
    path = _robot_dir(robot) / "resource.json"
    if not path.is_file():
        raise InputError("resource.robot", str(robot), f"has no {path.name}")
    return path, parse_task_text(json_file_text(path), str(path))


def _field(doc: dict, key: str, where: str):
    try:
        return doc[key]
    except (KeyError, TypeError):
        raise InputError(f"{where}.{key}", None, "is missing") from None


def load_robot(robot: str | Path = "kuka_kr270_r2700_ultra") -> Robot:
    """The robot (kinematics from its URDF, OPW parameters, Table A1 masses) of a robot folder."""
    path, doc = read_resource_json(robot)
    where = str(path)
    urdf_path = path.parent / _field(doc, "urdf", where)
    if urdf_path.resolve().parent != path.parent.resolve():
        raise InputError(f"{where}.urdf", str(urdf_path), "must name a file in the robot's own folder")
    try:
        urdf = urdf_path.read_bytes()  # decoded by its own XML declaration
    except OSError as exc:
        raise InputError(f"{where}.urdf", str(urdf_path), f"cannot be read: {exc.strerror}") from None
    kin = kinematics_from_urdf(urdf, doc.get("flange_link", "tool0"), source=str(urdf_path))
    o = _field(doc, "opw", where)
    try:
        opw = OpwParameters(*(float(mm_to_m(_field(o, f"{n}_mm", f"{where}.opw")))
                              for n in ("a1", "a2", "b", "c1", "c2", "c3", "c4")),
                            offsets=tuple(deg_to_rad(_field(o, "offsets_deg", f"{where}.opw"))),
                            signs=tuple(_field(o, "signs", f"{where}.opw")))
    except (TypeError, ValueError) as exc:
        raise InputError(f"{where}.opw", o, str(exc)) from None
    links = _field(_field(doc, "mass_table", where), "links", f"{where}.mass_table")
    if len(links) != 6:
        raise InputError(f"{where}.mass_table.links", len(links), "needs one entry per joint (6)")
    by_joint = {e.get("joint"): e for e in links}
    masses, com, frames = [], [], []
    for name in kin.joint_names:
        e = by_joint.get(name)
        w = f"{where}.mass_table.links[{name}]"
        if e is None:
            raise InputError(f"{where}.mass_table.links", name, "no entry for this URDF joint")
        masses.append(_field(e, "mass_kg", w))
        com.append(mm_to_m(_field(e, "com_mm", w)))
        frames.append(pose_from_xyz_mm_rpy_deg(e.get("frame_xyz_mm", [0, 0, 0]), e.get("frame_rpy_deg", [0, 0, 0])))
    link_masses = LinkMasses.from_table(np.array(masses, dtype=float), np.array(com), np.array(frames))
    collision, allowed = None, []
    if "collision" in doc:
        w = f"{where}.collision.links"
        links = _field(_field(doc, "collision", where), "links", f"{where}.collision")
        names = [f"link_{i}" for i in range(1, 7)]
        unknown = sorted(set(links) - set(names))
        if unknown:
            raise InputError(w, unknown[0], f"is no link of the chain ({', '.join(names)})")
        collision = tuple(tuple(capsules(links.get(n, []), f"{w}.{n}")) for n in names)
        contacts = doc["collision"].get("allowed_contacts", [])
        if not isinstance(contacts, list):
            raise InputError(f"{where}.collision.allowed_contacts", contacts, "must be a list of {\"links\": [two link names], \"reason\": ...}")
        for i, pair in enumerate(contacts):
            wa = f"{where}.collision.allowed_contacts[{i}]"
            links_of = pair.get("links") if isinstance(pair, dict) else None
            if not (isinstance(links_of, list) and len(links_of) == 2 and all(n in names for n in links_of)
                    and links_of[0] != links_of[1]):
                raise InputError(wa, pair, f"must be {{\"links\": [two different links of {', '.join(names)}], \"reason\": ...}}")
            allowed.append(tuple(names.index(n) for n in links_of))
    return Robot(str(doc.get("name", path.parent.name)), kin, opw, link_masses, collision, tuple(allowed))


def capsules(entries, where: str) -> list[Capsule]:
    """Capsules of a resource file's collision list: ``{"name", "a_mm", "b_mm", "radius_mm"}`` each."""
    if not isinstance(entries, list):
        raise InputError(where, entries, "must be a list of capsules {name, a_mm, b_mm, radius_mm}")
    out = []
    for i, e in enumerate(entries):
        w = f"{where}[{i}]"
        if not isinstance(e, dict):
            raise InputError(w, e, "must be a capsule {name, a_mm: [x, y, z], b_mm: [x, y, z], radius_mm}")
        try:
            a, b = (np.asarray(_field(e, key, w), dtype=float) for key in ("a_mm", "b_mm"))
            r = float(_field(e, "radius_mm", w))
        except (TypeError, ValueError):
            raise InputError(w, e, "must be a capsule {name, a_mm: [x, y, z], b_mm: [x, y, z], radius_mm} of numbers") from None
        try:
            out.append(Capsule(str(e.get("name", i)), mm_to_m(a), mm_to_m(b), float(mm_to_m(r))))
        except InputError as exc:  # the capsule's own checks, named as the file writes them
            key = {"a": "a_mm", "b": "b_mm", "radius": "radius_mm"}[exc.field.rsplit(".", 1)[-1]]
            raise InputError(f"{w}.{key}", e[key], exc.problem) from None
    return out


def load_compliance(robot: str | Path = "kuka_kr270_r2700_ultra", units: str | None = None) -> JointCompliance:
    """Joint compliance tables (Eq. 6) of a robot folder, optionally in another reading ``units``
    (``"N.mm/deg"``, ...) than the file's ``torque_unit`` and ``deflection_unit``."""
    path, doc = read_resource_json(robot)
    c = _field(doc, "compliance", str(path))
    where = f"{path}.compliance"
    coeffs = _field(c, "coefficients", where)
    table = np.array([_field(coeffs, n, f"{where}.coefficients") for n in COEFFICIENT_NAMES], dtype=float).T
    try:
        comp = JointCompliance(table, np.array(_field(c, "s_min", where), dtype=float),
                               np.array(_field(c, "s_max", where), dtype=float),
                               _field(c, "torque_unit", where), _field(c, "deflection_unit", where))
    except InputError as exc:
        if exc.field.startswith(str(path)):
            raise
        raise InputError(f"{path}: {exc.field}", exc.value, exc.problem) from None
    return comp if units is None else comp.with_units(units)


def load_counterbalance(robot: str | Path = "kuka_kr270_r2700_ultra") -> Counterbalance | None:
    """The A2 counterbalance of a robot folder's resource.json (``counterbalance``: ``angle_deg`` and
    ``torque_nm`` lists, ``source``), or None when it has none (as the seed's model)."""
    path, doc = read_resource_json(robot)
    cb = doc.get("counterbalance")
    if cb is None:
        return None
    where = f"{path}.counterbalance"
    try:
        return Counterbalance(deg_to_rad(_field(cb, "angle_deg", where)), np.asarray(_field(cb, "torque_nm", where), dtype=float),
                              str(cb.get("source", "")))
    except (InputError, TypeError, ValueError) as exc:
        raise InputError(where, cb, str(exc)) from None


def load_tool(robot: str | Path = "kuka_kr270_r2700_ultra", tool: str = "spindle_across_a6") -> Tool:
    """A tool defined in a robot folder's resource.json."""
    path, doc = read_resource_json(robot)
    tools = _field(doc, "tools", str(path))
    if tool not in tools:
        raise InputError(f"{path}.tools", tool, f"unknown tool; defined: {', '.join(sorted(tools))}")
    t = tools[tool]
    w = f"{path}.tools.{tool}"
    f = _field(t, "flange_to_tcp", w)
    parts, length, cutting = (), None, None
    if "collision" in t:
        c = t["collision"]
        parts = tuple(capsules(_field(c, "parts", f"{w}.collision"), f"{w}.collision.parts"))
        if "cutter" in c:
            cw = f"{w}.collision.cutter"
            length = float(mm_to_m(_field(c["cutter"], "length_mm", cw)))
            if not length > 0:
                raise InputError(f"{cw}.length_mm", length * 1e3, "must be positive (mm out of the holder)")
            cutting = float(mm_to_m(c["cutter"].get("cutting_length_mm", length * 1e3)))
            if not 0 < cutting <= length:
                raise InputError(f"{cw}.cutting_length_mm", cutting * 1e3, f"must be within the cutter's length, 0 .. {length * 1e3:g} mm")
    return Tool(tool, pose_from_xyz_mm_rpy_deg(_field(f, "xyz_mm", f"{w}.flange_to_tcp"),
                                               _field(f, "rpy_deg", f"{w}.flange_to_tcp")),
                float(_field(t, "mass_kg", w)), mm_to_m(_field(t, "com_mm", w)), parts, length, cutting)


def load_resource(robot: str | Path = "kuka_kr270_r2700_ultra", tool: str = "spindle_across_a6",
                  base_in_world: np.ndarray | None = None, compliance_units: str | None = None) -> Resource:
    """Robot, tool and compliance of a robot folder as a :class:`~stiffmill.core.resource.Resource`."""
    return Resource(load_robot(robot), load_tool(robot, tool), load_compliance(robot, compliance_units),
                    np.eye(4) if base_in_world is None else base_in_world, counterbalance=load_counterbalance(robot))
