"""Resource model, part 1: the robot's kinematics, masses and tool (seed Section 4.3.1, Appendix A).

The kinematic chain is read from a URDF with Pinocchio (:func:`kinematics_from_urdf`); forward
kinematics over many states at once is done here in numpy (:func:`joint_frames`, :func:`flange_pose`,
:func:`tcp_pose`), because a Python loop over Pinocchio calls is two orders of magnitude too slow for
cost maps. :func:`to_pinocchio` builds the equivalent Pinocchio model (with the mass table and the
tool) that the tests use as the independent oracle.

Frames: "base" is the robot base ($ROBROOT); joint frame i is the URDF child link frame of joint i
(for the KR 270 URDF: parallel to the base at all-zero joints, origin on axis i); "flange" is
KUKA's $FLANGE (URDF ``tool0``, z out of the flange); "tcp" is the tool centre point, whose z is the
direction the tool points (the tool axis, out of the spindle).
"""
from __future__ import annotations

import codecs
import logging
import os
import re
import sys
import tempfile
import threading
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from . import _kernel
from ._checks import Shown, finite_array, finite_scalar, fmt_number, plain
from .errors import InputError, ShapeError, RangeError
from .frames import invert

__all__ = [
    "Kinematics", "OpwParameters", "LinkMasses", "Tool", "Robot",
    "kinematics_from_urdf", "joint_frames", "flange_pose", "tcp_pose", "to_pinocchio",
]

N_JOINTS = 6
TOOL_REACH_M = 5.0
TOOL_MASS_KG = 2000.0
_log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Kinematics:
    """A 6-joint serial chain of revolute joints.

    Attributes
    ----------
    joint_names : tuple of 6 str
    placements : (6, 4, 4) float
        Joint frame i in its parent joint frame (base for i = 0) at q_i = 0.
    axes : (6, 3) float
        Unit rotation axis of each joint in its own frame (positive joint direction).
    flange : (4, 4) float
        Flange frame in joint frame 6.
    lower, upper : (6,) float
        Joint limits (rad).
    velocity : (6,) float
        Joint speed limits (rad/s).
    """

    joint_names: tuple[str, ...]
    placements: np.ndarray
    axes: np.ndarray
    flange: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    _chain_constants: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name, shape in (("placements", (6, 4, 4)), ("axes", (6, 3)), ("flange", (4, 4)),
                            ("lower", (6,)), ("upper", (6,)), ("velocity", (6,))):
            arr = finite_array(f"robot.kinematics.{name}", getattr(self, name))
            if arr.shape != shape:
                raise ShapeError(f"robot.kinematics.{name}", str(shape), arr.shape)
            object.__setattr__(self, name, arr)
        if np.any(self.lower >= self.upper):
            i = int(np.argmax(self.lower >= self.upper))
            raise InputError(f"robot.joint_limits[{self.joint_names[i]}]", plain((self.lower[i], self.upper[i])),
                             "lower limit must be below the upper limit")
        norms = np.linalg.norm(self.axes, axis=1)
        object.__setattr__(self, "axes", self.axes / norms[:, None])
        k = np.zeros((6, 3, 3))
        u = self.axes
        k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -u[:, 2], u[:, 1], -u[:, 0]
        k[:, 1, 0], k[:, 2, 0], k[:, 2, 1] = u[:, 2], -u[:, 1], u[:, 0]
        pr = self.placements[:, :3, :3]
        object.__setattr__(self, "_chain_constants", (pr.copy(), pr @ k, pr @ k @ k, self.placements[:, :3, 3].copy()))


@dataclass(frozen=True)
class OpwParameters:
    """Ortho-parallel-basis/spherical-wrist parameters (Brandstötter et al. 2014), lengths in m.

    Joint values relate to OPW's angles by ``theta = sign * q - offset`` (``q = sign * (theta + offset)``).
    """

    a1: float
    a2: float
    b: float
    c1: float
    c2: float
    c3: float
    c4: float
    offsets: tuple[float, ...] = (0.0, -np.pi / 2, 0.0, 0.0, 0.0, 0.0)
    signs: tuple[int, ...] = (-1, 1, 1, -1, 1, -1)

    def __post_init__(self):
        for name in ("a1", "a2", "b", "c1", "c2", "c3", "c4"):
            finite_scalar(f"robot.opw.{name}", getattr(self, name))
        for name in ("c2", "c3"):
            finite_scalar(f"robot.opw.{name}", getattr(self, name), positive=True)
        if len(self.offsets) != 6 or len(self.signs) != 6 or any(s not in (-1, 1) for s in self.signs):
            raise InputError("robot.opw.signs/offsets", (self.signs, self.offsets), "need 6 offsets and 6 signs of +-1")
        object.__setattr__(self, "offsets", tuple(float(o) for o in self.offsets))
        object.__setattr__(self, "signs", tuple(int(s) for s in self.signs))


@dataclass(frozen=True)
class LinkMasses:
    """Masses (kg) and centres of mass (m, in each joint frame) of the 6 moving links.

    ``table_com_m`` and ``table_frames`` keep the source table as given (e.g. seed Table A1 in its own
    frames), when it came from one, so that it can be written back as it was.
    """

    masses_kg: np.ndarray
    com_m: np.ndarray
    table_com_m: np.ndarray | None = field(default=None, compare=False)
    table_frames: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self):
        m = finite_array("robot.masses_kg", self.masses_kg)
        c = finite_array("robot.com_m", self.com_m)
        if m.shape != (6,):
            raise ShapeError("robot.masses_kg", "(6,)", m.shape)
        if c.shape != (6, 3):
            raise ShapeError("robot.com_m", "(6, 3)", c.shape)
        if np.any(m < 0):
            i = int(np.argmax(m < 0))
            raise InputError(f"robot.masses_kg[{i}]", float(m[i]), "a mass cannot be negative")
        object.__setattr__(self, "masses_kg", m)
        object.__setattr__(self, "com_m", c)

    @classmethod
    def from_table(cls, masses_kg, com_in_table_frames_m, table_frames_in_joint_frames) -> "LinkMasses":
        """From a mass table whose centres of mass are given in frames of its own (e.g. seed Table A1).

        ``table_frames_in_joint_frames`` (6, 4, 4): the table's frame of link i in joint frame i.
        """
        t = finite_array("robot.mass_table.frames", table_frames_in_joint_frames)
        c = finite_array("robot.mass_table.com", com_in_table_frames_m)
        if t.shape != (6, 4, 4):
            raise ShapeError("robot.mass_table.frames", "(6, 4, 4)", t.shape)
        if c.shape != (6, 3):
            raise ShapeError("robot.mass_table.com", "(6, 3)", c.shape)
        com = t[:, :3, 3] + np.einsum("nij,nj->ni", t[:, :3, :3], c)
        return cls(np.asarray(masses_kg, dtype=float), com, c, t)


@dataclass(frozen=True)
class Tool:
    """The end-effector: spindle and cutter on the flange.

    ``flange_to_tcp`` (4, 4) places the TCP in the flange frame (its z is the tool axis); the mount is
    data: a spindle across the A6 axis has the TCP z perpendicular to the flange z. ``com_m`` (3,) is the
    end-effector's centre of mass in the flange frame (as KUKA load data are given).

    Plausible ranges: the TCP and the centre of mass within 5 m of the flange, a mass of 0 .. 2000 kg.
    """

    name: str
    flange_to_tcp: np.ndarray
    mass_kg: float
    com_m: np.ndarray
    #: collision shapes (:class:`~stiffmill.core.collision.Capsule`) in the TCP frame, and the cutter's
    #: length out of the holder and its cutting length (m) ending at the TCP; none: not checked
    collision: tuple = ()
    cutter_length_m: float | None = None
    cutting_length_m: float | None = None

    def __post_init__(self):
        t = finite_array("tool.flange_to_tcp", self.flange_to_tcp)
        if t.shape != (4, 4):
            raise ShapeError("tool.flange_to_tcp", "(4, 4)", t.shape)
        r = t[:3, :3]
        if not np.allclose(r @ r.T, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0 or not np.allclose(t[3], [0, 0, 0, 1]):
            raise InputError("tool.flange_to_tcp", t.tolist(), "is not a rigid transform (rotation must be orthonormal, right-handed)")
        reach = float(np.linalg.norm(t[:3, 3]))
        if reach > TOOL_REACH_M:
            raise RangeError("tool.flange_to_tcp", Shown(f"{fmt_number(reach * 1e3)} mm from the flange"),
                             "TCP offset from the flange", f"0..{fmt_number(TOOL_REACH_M * 1e3)} mm")
        mass = finite_scalar("tool.mass_kg", self.mass_kg, nonnegative=True)
        if mass > TOOL_MASS_KG:
            raise RangeError("tool.mass_kg", plain(self.mass_kg), "tool mass", f"0..{fmt_number(TOOL_MASS_KG)} kg")
        c = finite_array("tool.com_m", self.com_m)
        if c.shape != (3,):
            raise ShapeError("tool.com_m", "(3,)", c.shape)
        if float(np.linalg.norm(c)) > TOOL_REACH_M:
            raise RangeError("tool.com_m", Shown(f"{fmt_number(float(np.linalg.norm(c)) * 1e3)} mm from the flange"),
                             "tool's centre of mass offset from the flange", f"0..{fmt_number(TOOL_REACH_M * 1e3)} mm")
        object.__setattr__(self, "flange_to_tcp", t)
        object.__setattr__(self, "mass_kg", float(self.mass_kg))
        object.__setattr__(self, "com_m", c)

    @property
    def tcp_to_flange(self) -> np.ndarray:
        """(4, 4) inverse of :attr:`flange_to_tcp`."""
        return invert(self.flange_to_tcp)


@dataclass(frozen=True)
class Robot:
    """A 6R robot: kinematic chain, its OPW description (for analytic IK) and its link masses.

    The OPW parameters are checked against the chain at construction: both must describe the same robot.
    """

    name: str
    kinematics: Kinematics
    opw: OpwParameters
    masses: LinkMasses
    #: collision shapes per link: six tuples of :class:`~stiffmill.core.collision.Capsule` in the joint
    #: frames; None: the robot's body is not checked for collisions
    collision: tuple | None = None
    #: link pairs (0-based joint frames i, j) whose capsules are not checked against each other
    collision_allowed: tuple = ()
    _check: None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        from .ik import opw_forward  # local: ik depends on this module

        rng = np.random.default_rng(0)
        q = rng.uniform(self.kinematics.lower, self.kinematics.upper, size=(16, 6))
        chain = flange_pose(self, q)
        opw = opw_forward(self.opw, q)
        err = float(np.max(np.abs(chain - opw)))
        if err > 1e-9:
            raise InputError(f"robot[{self.name}].opw", self.opw,
                             f"the OPW parameters and the URDF chain describe different robots (pose mismatch {err:.3g})")


_XML_DECL = re.compile(rb"""^\s*<\?xml[^>]*?encoding\s*=\s*["']([A-Za-z0-9._:-]+)["'][^>]*\?>""")
_BOMS = ((b"\xef\xbb\xbf", "utf-8"), (b"\xff\xfe", "utf-16"), (b"\xfe\xff", "utf-16"))
_PIN_LOCK = threading.Lock()


def _urdf_text(urdf: str | bytes, where: str) -> str:
    """URDF text as str: bytes are decoded by their BOM or XML declaration (default UTF-8)."""
    if isinstance(urdf, str):
        text = urdf
    elif isinstance(urdf, (bytes, bytearray, memoryview)):
        data = bytes(urdf)
        bom = next(((b, enc) for b, enc in _BOMS if data.startswith(b)), None)
        m = _XML_DECL.match(data) if bom is None else None
        encoding = bom[1] if bom else (m.group(1).decode("ascii") if m else "utf-8")
        try:
            codecs.lookup(encoding)
        except LookupError:
            raise InputError(where, Shown(f"encoding={encoding!r}"),
                             "the XML declaration names an encoding Python does not know; save the file as "
                             "UTF-8") from None
        try:
            text = data.decode(encoding)
        except UnicodeDecodeError as exc:
            line = data[:exc.start].count(b"\n") + 1
            declared = "declared" if m or bom else "assumed (no encoding declaration)"
            raise InputError(where, Shown(f"<{len(data)} bytes>"),
                             f"byte 0x{data[exc.start]:02x} at line {line} is not valid {encoding} (the {declared} "
                             "encoding); declare the file's real encoding in its XML declaration or save it as "
                             "UTF-8") from None
        text = text.lstrip("\ufeff")
    else:
        raise InputError(where, Shown(type(urdf).__name__), "must be URDF text (str) or the bytes of a URDF file")
    # the text is decoded now: an encoding declaration no longer applies (and urdfdom would only guess from it)
    text = re.sub(r"^\s*<\?xml[^>]*\?>", "", text, count=1)
    head = re.split(r"<[A-Za-z_]", text, maxsplit=1)[0]
    if re.search(r"<!DOCTYPE", head, re.IGNORECASE):
        raise InputError(where, Shown("<!DOCTYPE ...>"), "has a document type declaration (DTD); entities and DTDs "
                                                         "are not accepted in URDF files")
    return text


@contextmanager
def _captured_stderr():
    """Capture what C/C++ code writes to file descriptor 2 (urdfdom's console_bridge messages).

    Yields a list that holds the captured text once the block ends. Process-wide (fd 2 is), so it is
    serialised with a lock; Python's own ``sys.stderr`` is flushed before and after.
    """
    out: list[str] = []
    with _PIN_LOCK:
        try:
            sys.stderr.flush()
        except (AttributeError, ValueError, OSError):
            pass
        try:
            saved = os.dup(2)
        except OSError:  # no fd 2 (a daemon without stderr): nothing reaches a terminal anyway
            yield out
            return
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield out
            finally:
                os.dup2(saved, 2)
                os.close(saved)
                tmp.seek(0)
                out.append(tmp.read().decode("utf-8", errors="replace"))


def _urdfdom_messages(text: str) -> str:
    """urdfdom's console_bridge lines ("Error:   ...", "at line N in .../model.cpp") as one short line."""
    msgs = [ln.strip() for ln in text.splitlines() if ln.strip() and not ln.strip().startswith("at line ")]
    msgs = [re.sub(r"^(Error|Warning|Info|Debug):\s*", "", m) for m in msgs]
    return "; ".join(dict.fromkeys(m for m in msgs if m))


def kinematics_from_urdf(urdf_xml: str | bytes, flange_frame: str = "tool0", source: str | None = None) -> Kinematics:
    """Read a 6-revolute-joint chain from a URDF with Pinocchio.

    Parameters
    ----------
    urdf_xml : str or bytes
        The URDF document: text, or the bytes of a file (decoded by its BOM or XML declaration, e.g.
        ``encoding="ISO-8859-1"``; UTF-8 without one). A DTD is refused.
    flange_frame : str
        Name of the link that is the robot flange.
    source : str, optional
        Where the URDF comes from (a file name), for messages; default ``"robot.urdf"``.

    What Pinocchio's URDF parser (urdfdom) prints on stderr is captured: it never reaches the terminal,
    and it is the reason given when the URDF cannot be read.
    """
    import pinocchio as pin

    where = source or "robot.urdf"
    text = _urdf_text(urdf_xml, where)
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromXML(text)
            failure = None
        except Exception as exc:  # Pinocchio raises bare RuntimeError/ValueError on bad URDF
            failure = str(exc)
    said = _urdfdom_messages(captured[0] if captured else "")
    if failure is not None:
        raise InputError(where, Shown("<urdf>"), f"Pinocchio could not read it: {failure}"
                         + (f" (urdfdom: {said})" if said else ""))
    if said:
        _log.info("urdfdom on %s: %s", where, said)
    if model.nq != N_JOINTS or model.nv != N_JOINTS or model.njoints != N_JOINTS + 1:
        raise InputError(where, model.name, f"needs 6 revolute joints in one chain, has nq={model.nq}")
    if not model.existFrame(flange_frame):
        raise InputError(where, model.name, f"has no link named {flange_frame!r} for the flange")
    data = model.createData()
    pin.forwardKinematics(model, data, np.zeros(model.nq))
    placements, axes = [], []
    for i in range(1, model.njoints):
        if model.parents[i] != i - 1:
            raise InputError(where, model.names[i], "joints must form a single serial chain")
        s = np.array(data.joints[i].S).reshape(6)
        if np.linalg.norm(s[:3]) > 1e-12 or abs(np.linalg.norm(s[3:]) - 1) > 1e-9:
            raise InputError(where, model.names[i], "is not a revolute joint")
        placements.append(model.jointPlacements[i].homogeneous)
        axes.append(s[3:])
    fid = model.getFrameId(flange_frame)
    frame = model.frames[fid]
    if frame.parentJoint != N_JOINTS:
        raise InputError(where, flange_frame, "the flange must be fixed to the last joint")
    return Kinematics(
        joint_names=tuple(model.names[1:]),
        placements=np.array(placements),
        axes=np.array(axes),
        flange=frame.placement.homogeneous,
        lower=np.array(model.lowerPositionLimit),
        upper=np.array(model.upperPositionLimit),
        velocity=np.array(model.velocityLimit),
    )


def _check_q(q) -> np.ndarray:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (6,):
        raise ShapeError("q", "(..., 6)", q.shape, "joint values A1..A6 in rad")
    return q


def joint_frames(robot: Robot, q) -> tuple[np.ndarray, np.ndarray]:
    """Joint frames in the base frame.

    Parameters
    ----------
    q : (..., 6) float
        Joint values (rad).

    Returns
    -------
    rotations : (..., 6, 3, 3) float
    origins : (..., 6, 3) float
    """
    q = _check_q(q)
    batch = q.shape[:-1]
    flat = np.ascontiguousarray(q.reshape(-1, 6).T)
    n = flat.shape[1]
    rots, orgs = _kernel.chain(robot.kinematics._chain_constants, flat)
    rot = _kernel.stack_matrices(rots, n).reshape(batch + (6, 3, 3))
    org = _kernel.stack_vectors(orgs, n).reshape(batch + (6, 3))
    return rot, org


def _compose(rot: np.ndarray, org: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(..., 3, 3), (..., 3) frame composed with a fixed (4, 4) -> (..., 4, 4)."""
    batch = rot.shape[:-2]
    out = np.zeros(batch + (4, 4))
    out[..., :3, :3] = rot @ t[:3, :3]
    out[..., :3, 3] = org + rot @ t[:3, 3]
    out[..., 3, 3] = 1.0
    return out


def flange_pose(robot: Robot, q) -> np.ndarray:
    """Flange ($FLANGE) in the base frame: (..., 6) -> (..., 4, 4)."""
    rot, org = joint_frames(robot, q)
    return _compose(rot[..., 5, :, :], org[..., 5, :], robot.kinematics.flange)


def tcp_pose(robot: Robot, tool: Tool, q) -> np.ndarray:
    """TCP in the base frame: (..., 6) -> (..., 4, 4)."""
    rot, org = joint_frames(robot, q)
    return _compose(rot[..., 5, :, :], org[..., 5, :], robot.kinematics.flange @ tool.flange_to_tcp)


def to_pinocchio(robot: Robot, tool: Tool | None = None, gravity_base=(0.0, 0.0, -9.80665)):
    """An equivalent Pinocchio model with the mass table (and the tool's mass and a ``tcp`` frame).

    Built from the kinematics, not the URDF text, so it is exactly the chain stiffmill computes with.
    ``gravity_base`` (3,) m/s^2 in the base frame. Returns ``(model, tcp_frame_id)`` (the flange frame
    id without a tool).
    """
    import pinocchio as pin

    kin = robot.kinematics
    model = pin.Model()
    model.name = robot.name
    model.gravity.linear = np.asarray(gravity_base, dtype=float)
    parent = 0
    for i in range(6):
        placement = pin.SE3(kin.placements[i])
        joint = pin.JointModelRevoluteUnaligned(*kin.axes[i])
        parent = model.addJoint(parent, joint, placement, kin.joint_names[i],
                                np.zeros(1), np.array([kin.velocity[i]]), np.array([kin.lower[i]]),
                                np.array([kin.upper[i]]))
        inertia = pin.Inertia(float(robot.masses.masses_kg[i]), robot.masses.com_m[i], np.eye(3) * 1e-6)
        model.appendBodyToJoint(parent, inertia, pin.SE3.Identity())
    flange = pin.SE3(kin.flange)
    fid = model.addFrame(pin.Frame("flange", 6, 0, flange, pin.FrameType.OP_FRAME))
    if tool is not None:
        ee = pin.Inertia(tool.mass_kg, tool.com_m, np.eye(3) * 1e-6)
        model.appendBodyToJoint(6, ee, flange)
        fid = model.addFrame(pin.Frame("tcp", 6, 0, flange * pin.SE3(tool.flange_to_tcp), pin.FrameType.OP_FRAME))
    return model, fid
