"""One loader for every project the command line and the planner service read.

:func:`load_project` takes a path or the bytes of a request and returns the task (its configuration inside):

- an AML file (``.aml``, ``model/vnd.automationml+xml``);
- a zipped project (``.amlx``/``.zip``, ``application/zip``): exactly one ``.aml`` file with the STL, URDF and
  process files it references;
- a stiffmill task (``.json``, ``application/json``); sent as bytes it must name a bundled robot;
- a CAM toolpath (APT CL ``.cl``/``.apt``/``.cls``, ``text/x-apt``; G-code ``.nc``/``.ngc``/``.gcode``/``.tap``,
  ``text/x-gcode``; a point list ``.csv``, ``text/csv``) with the
  :class:`~stiffmill.adapters.toolpath_task.ToolpathOptions` of what it does not state. Sent as bytes it is
  UTF-8 text named ``payload.cl``, ``payload.nc`` or ``payload.csv`` in messages, and its options are a
  request's ``options.process`` (:func:`request_toolpath_options`; :func:`process_document` writes them).

Every failure is an :class:`~stiffmill.core.errors.InputError` (the AML importer's
:class:`~stiffmill.aml.errors.AmlError` is one) with a one-line message: the command line prints it and
exits 2, the service answers it as BAD_REQUEST. Zips are checked while they are read: the file's size
with ``stat`` before anything is read, the number of members, every member's path (none may leave the
project folder) and every member's *real* decompressed size (a header that understates it does not
help: unpacking stops at the limit). Paths of the folder a payload is unpacked into never appear in a
message.
"""
from __future__ import annotations

import copy
import io
import os
import stat as stat_mod
import struct
import tempfile
import zipfile
import zlib
from dataclasses import dataclass, replace
from pathlib import Path, PurePosixPath

from stiffmill.core.errors import InputError

__all__ = ["ProjectError", "ProjectLimits", "DEFAULT_LIMITS", "load_project", "pack_project", "zip_project",
           "extract_zip", "project_kind", "with_compliance_units", "scrub_paths", "request_toolpath_options",
           "process_document", "ENCODING_AML", "ENCODING_ZIP", "ENCODING_JSON", "ENCODING_APT", "ENCODING_GCODE",
           "ENCODING_CSV", "TOOLPATH_ENCODINGS"]

ENCODING_AML = "model/vnd.automationml+xml"
ENCODING_ZIP = "application/zip"
ENCODING_JSON = "application/json"
ENCODING_APT = "text/x-apt"
ENCODING_GCODE = "text/x-gcode"
ENCODING_CSV = "text/csv"
# a toolpath payload's MIME type -> its reader (the same as adapters.toolpaths.TOOLPATH_MIME) and the suffix of
# the name its messages use
TOOLPATH_ENCODINGS = {ENCODING_APT: "apt", ENCODING_GCODE: "gcode", ENCODING_CSV: "csv"}
_PAYLOAD_SUFFIX = {"apt": ".cl", "gcode": ".nc", "csv": ".csv"}
_KINDS = {ENCODING_AML: "aml", ENCODING_ZIP: "zip", ENCODING_JSON: "json",
          **{enc: "toolpath" for enc in TOOLPATH_ENCODINGS}}
PROCESS_OPTION = "options.process"  # where a request carries a toolpath's process
_CHUNK = 1 << 20


class ProjectError(InputError):
    """A project cannot be read: ``where`` (a file, a zip member or "payload") and what is wrong, one line."""

    def __init__(self, where: str, problem: str):
        super().__init__(where, None, problem)
        self.args = (f"{where}: {problem}",)

    def __str__(self) -> str:
        return self.args[0]


@dataclass(frozen=True)
class ProjectLimits:
    """What a project may be: its file or payload size, zip members (files, entries) and unpacked bytes."""

    max_bytes: int = 64 * 1024 * 1024
    max_members: int = 64
    max_entries: int = 256  # files and folders
    max_unzipped_bytes: int = 256 * 1024 * 1024


DEFAULT_LIMITS = ProjectLimits()


def project_kind(path: str | Path, encoding: str | None = None) -> str:
    """"aml", "zip", "toolpath" or "json": from the encoding if given, else from the file name (a CAM
    toolpath by its suffix, anything else is JSON)."""
    if encoding is not None:
        enc = encoding.split(";", 1)[0].strip()
        if enc.lower() not in _KINDS:
            raise ProjectError("payload", f"unknown encoding {enc!r}; use {', '.join(list(_KINDS)[:-1])} or "
                                          f"{list(_KINDS)[-1]}")
        return _KINDS[enc.lower()]
    name = str(path).lower()
    if name.endswith(".aml"):
        return "aml"
    if name.endswith((".amlx", ".zip")):
        return "zip"
    from stiffmill.adapters.toolpaths import TOOLPATH_SUFFIXES

    if Path(name).suffix in TOOLPATH_SUFFIXES:
        return "toolpath"
    return "json"


def scrub_paths(text: str, folder: str | Path, label: str) -> str:
    """``text`` with ``folder`` (where a project was unpacked) replaced: ``folder/x`` by ``label + x``."""
    for f in {str(Path(folder).resolve()), str(folder)}:
        text = text.replace(f + os.sep, label).replace(f, label.rstrip("/") or "the project")
    return text


def _scrubbed(exc: InputError, folder: Path, label: str) -> InputError:
    from stiffmill.aml.errors import AmlError, Problem

    if isinstance(exc, AmlError):
        return AmlError([Problem(scrub_paths(p.file, folder, label), p.line, p.path,
                                 scrub_paths(p.message, folder, label)) for p in exc.problems])
    out = ProjectError(scrub_paths(str(exc.field), folder, label), "")
    out.args = (scrub_paths(str(exc), folder, label),)
    return out


def _member_parts(name: str, label: str) -> tuple:
    raw = name.replace("\\", "/")
    p = PurePosixPath(raw)
    parts = tuple(x for x in p.parts if x not in ("", "."))
    if p.is_absolute() or not parts or ".." in parts or ":" in parts[0] or "\x00" in raw:
        raise ProjectError(label, f"zip member {name!r} points outside the project")
    return parts


def extract_zip(source, folder: str | Path, limits: ProjectLimits = DEFAULT_LIMITS, label: str = "payload") -> list[Path]:
    """Unpack a zip (a path, a binary file or bytes) into ``folder``: the files written.

    Limits are checked as it goes; a member is never read past what the limits allow, whatever its header
    says. Errors are :class:`ProjectError` naming ``label``.
    """
    folder = Path(folder)
    root = folder.resolve()
    if isinstance(source, (bytes, bytearray, memoryview)):
        source = io.BytesIO(source)
    try:
        zf = zipfile.ZipFile(source)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, OSError, struct.error,
            OverflowError, UnicodeDecodeError) as exc:
        raise ProjectError(label, f"is not a zip archive ({exc})") from None
    out = []
    try:
        with zf:
            infos = zf.infolist()
            if len(infos) > limits.max_entries:
                raise ProjectError(label, f"the zip holds {len(infos)} entries, more than {limits.max_entries}")
            files = [i for i in infos if not i.is_dir()]
            if len(files) > limits.max_members:
                raise ProjectError(label, f"the zip holds {len(files)} files, more than {limits.max_members}")
            if sum(i.file_size for i in files) > limits.max_unzipped_bytes:
                raise ProjectError(label, f"the zip unpacks to more than {limits.max_unzipped_bytes} bytes")
            seen = set()
            for i in files:  # all names first: nothing is written for a zip with a bad one
                parts = _member_parts(i.filename, label)
                if parts in seen:
                    raise ProjectError(label, f"zip member {i.filename!r} is there twice")
                seen.add(parts)
            budget = limits.max_unzipped_bytes
            for i in files:
                parts = _member_parts(i.filename, label)
                if i.flag_bits & 0x1:
                    raise ProjectError(label, f"zip member {i.filename!r} is encrypted")
                if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                    raise ProjectError(label, f"zip member {i.filename!r} uses compression method {i.compress_type}; "
                                              "only stored and deflated members are read")
                target = folder.joinpath(*parts)
                if not target.resolve().is_relative_to(root):
                    raise ProjectError(label, f"zip member {i.filename!r} points outside the project")
                target.parent.mkdir(parents=True, exist_ok=True)
                n = _copy_member(zf, i, target, budget, limits, label)
                budget -= n
                out.append(target)
    except ProjectError:
        raise
    except zipfile.BadZipFile as exc:
        raise ProjectError(label, f"is a corrupt zip archive ({exc})") from None
    except (zlib.error, EOFError, NotImplementedError, ValueError, struct.error, OverflowError) as exc:
        # a lying header: negative seeks, offsets past the end, fields that do not unpack
        raise ProjectError(label, f"is a corrupt zip archive ({type(exc).__name__}: {exc})") from None
    except OSError as exc:
        raise ProjectError(label, f"cannot be unpacked ({scrub_paths(str(exc.strerror or exc), folder, '')})") from None
    return out


def _copy_member(zf: zipfile.ZipFile, info: zipfile.ZipInfo, target: Path, budget: int, limits: ProjectLimits,
                 label: str) -> int:
    """Copy one member to ``target``, reading at most ``budget + 1`` real bytes; the bytes written."""
    # zipfile trusts the header's size (it cuts a longer member short, then fails its CRC): read under a
    # header that allows one byte over the budget and no CRC check, and check size and CRC here instead
    probe = copy.copy(info)
    probe.file_size = budget + 1
    del probe.CRC
    n, crc = 0, 0
    with zf.open(probe) as src, open(target, "xb") as dst:
        while True:
            chunk = src.read(min(_CHUNK, budget + 1 - n))
            if not chunk:
                break
            n += len(chunk)
            if n > budget:
                raise ProjectError(label, f"zip member {info.filename!r} unpacks to more than the "
                                          f"{limits.max_unzipped_bytes} bytes a project may hold (its header says "
                                          f"{info.file_size}); unpacking stopped there")
            crc = zlib.crc32(chunk, crc)
            dst.write(chunk)
    if n != info.file_size:
        raise ProjectError(label, f"zip member {info.filename!r} unpacks to {n} bytes, not the {info.file_size} "
                                  "its header says")
    if crc != info.CRC:
        raise ProjectError(label, f"zip member {info.filename!r} is corrupt (CRC mismatch)")
    return n


def _import_zip_folder(files: list[Path], folder: Path, label: str):
    from stiffmill.aml.ppr import import_aml

    amls = [f for f in files if f.suffix.lower() == ".aml"]
    if len(amls) != 1:
        raise ProjectError(label, f"the zip must hold exactly one .aml file, it holds {len(amls)}")
    return import_aml(amls[0])


def _json_task(payload: bytes, label: str, warnings: list | None):
    """A JSON task sent as bytes: read as a file would be (errors with the line), its robot a bundled one."""
    from stiffmill.adapters.resource_files import bundled_robots
    from stiffmill.adapters.task_files import parse_task_text, task_from_dict, task_text

    doc = parse_task_text(task_text(payload, label), label)
    resource = doc.get("resource") if isinstance(doc, dict) else None
    robot = resource.get("robot") if isinstance(resource, dict) else None
    if not isinstance(robot, str) or robot not in bundled_robots():
        raise ProjectError(label, f"resource.robot = {robot!r}: a JSON task sent as bytes must name a bundled robot "
                                  f"({', '.join(bundled_robots())})")
    tf = task_from_dict(doc, label, None)
    if warnings is not None:
        warnings.extend(tf.warnings)
    return tf.task


def _check_file(path: Path, limits: ProjectLimits) -> None:
    try:
        st = path.stat()
    except OSError as exc:
        raise ProjectError(str(path), f"cannot be read: {exc.strerror}") from None
    if not stat_mod.S_ISREG(st.st_mode):
        raise ProjectError(str(path), "is not a regular file")
    if st.st_size > limits.max_bytes:
        raise ProjectError(str(path), f"is {st.st_size} bytes, over the {limits.max_bytes} byte limit for a project")


def load_project(source: str | Path | bytes, encoding: str | None = None, *, workdir: str | Path | None = None,
                 limits: ProjectLimits = DEFAULT_LIMITS, warnings: list | None = None, toolpath_options=None,
                 source_name: str | None = None):
    """The task of a project, a :class:`~stiffmill.core.task.MillingTask` (its IK configuration inside).

    ``warnings``, if given, receives the importer's warnings (strings naming file, line and element).

    ``source`` is a path (its kind from ``encoding``, else from its suffix: .aml, .amlx/.zip, a CAM toolpath
    -- .cl/.apt/.cls, .nc/.ngc/.gcode/.tap, .csv -- with ``toolpath_options``
    (:class:`~stiffmill.adapters.toolpath_task.ToolpathOptions`), anything else a JSON task) or the bytes of a
    request (``encoding`` required; a toolpath's ``text/x-apt``, ``text/x-gcode`` or ``text/csv``, UTF-8, named
    ``source_name`` in messages and its task after its stem, else payload.cl/.nc/.csv and "payload"). A zip is unpacked into ``workdir`` (an empty folder the caller removes) or into a
    temporary folder removed on return. Raises :class:`~stiffmill.core.errors.InputError` (one line; for AML,
    an ``AmlError``).
    """
    from stiffmill.aml.ppr import import_aml

    if isinstance(source, (bytes, bytearray, memoryview)):
        payload = bytes(source)
        if encoding is None:
            raise ProjectError("payload", "has no encoding")
        kind, label, prefix = project_kind("", encoding), "payload", ""
        if len(payload) > limits.max_bytes:
            raise ProjectError(label, f"is {len(payload)} bytes, over the {limits.max_bytes} byte limit for a project")
        if kind == "json":
            return _json_task(payload, label, warnings)
        if kind == "toolpath":
            return _toolpath_payload(payload, encoding, toolpath_options, warnings, source_name)
    else:
        path = Path(source)
        payload, kind, label = None, project_kind(path, encoding), str(source)
        prefix = label + "/"
        _check_file(path, limits)
        if kind == "toolpath":
            from stiffmill.adapters.toolpath_task import ToolpathOptions, load_toolpath_task

            tf = load_toolpath_task(path, toolpath_options or ToolpathOptions())
            if warnings is not None:
                warnings.extend(tf.warnings)
            return tf.task
        if kind == "json":
            from stiffmill.adapters.task_files import load_task

            try:
                tf = load_task(path)
            except InputError as exc:
                if "is not valid JSON" not in exc.problem or path.suffix.lower() == ".json":
                    raise
                from stiffmill.adapters.toolpaths import TOOLPATH_SUFFIXES

                suffix = f"its suffix {path.suffix}" if path.suffix else "it has no suffix, and"
                raise InputError(exc.field, exc.value, f"{exc.problem} (read as a JSON task: {suffix} is none of .aml, "
                                 f".amlx, .zip, {', '.join(TOOLPATH_SUFFIXES)})") from None
            if warnings is not None:
                warnings.extend(tf.warnings)
            return tf.task
        if kind == "aml":
            imp = import_aml(path)
            if warnings is not None:
                warnings.extend(imp.warnings)
            return imp.task
    if workdir is not None:
        return _load_in(Path(workdir), payload, path if payload is None else None, kind, label, prefix, limits,
                        warnings)
    with tempfile.TemporaryDirectory(prefix="stiffmill-project-") as tmp:
        return _load_in(Path(tmp), payload, path if payload is None else None, kind, label, prefix, limits, warnings)


def _load_in(folder: Path, payload: bytes | None, path: Path | None, kind: str, label: str, prefix: str,
             limits: ProjectLimits, warnings: list | None = None):
    from stiffmill.aml.ppr import import_aml

    folder.mkdir(parents=True, exist_ok=True)
    try:
        if kind == "aml":  # bytes of an AML file: its references (if any) resolve inside the empty folder
            imp = import_aml(folder / "project.aml", data=payload)
        elif path is not None:
            with open(path, "rb") as f:  # streamed: the zip's directory and members are read as needed
                imp = _import_zip_folder(extract_zip(f, folder, limits, label), folder, label)
        else:
            imp = _import_zip_folder(extract_zip(payload, folder, limits, label), folder, label)
    except InputError as exc:
        raise _scrubbed(exc, folder, prefix) from None
    except OSError as exc:
        raise ProjectError(label, f"cannot be read: {scrub_paths(str(exc.strerror or exc), folder, prefix)}") from None
    if warnings is not None:
        warnings.extend(scrub_paths(w, folder, prefix) for w in imp.warnings)
    return imp.task


# the command line's names of what a toolpath task needs -> the keys of a process document
_PROCESS_KEY = {"--depth-mm": "depth_of_cut_mm", "--teeth": "teeth", "--tool-diameter-mm": "tool_diameter_mm",
                "--spindle-rpm": "spindle_speed_rpm", "--width-mm": "width_of_cut_mm", "--material": "material",
                "--robot": "robot", "--part-frame": "part_frame", "--units": "units", "--rapid-mm-s": "rapid_mm_s",
                "--feed-mm-min": "feed_mm_min"}


def _in_request_terms(exc: InputError) -> InputError:
    """An error of a toolpath task built from a request, naming ``options.process.<key>`` where the task
    builder names the command line's option."""
    names = [n.strip() for n in str(exc.field).split(",")]
    if not all(n in _PROCESS_KEY for n in names):
        return exc
    problem = exc.problem.replace(" as options or in a process file (--process)", f" in {PROCESS_OPTION}")
    return InputError(", ".join(f"{PROCESS_OPTION}.{_PROCESS_KEY[n]}" for n in names), exc.value, problem)


def _toolpath_payload(payload: bytes, encoding: str, options, warnings: list | None, source_name: str | None = None):
    """The task of a toolpath sent as bytes: UTF-8 text of the MIME type's format, named ``source_name`` (the
    sender's file name: a label only, never a path here) or payload.<suffix>."""
    from stiffmill.adapters.toolpath_task import ToolpathOptions, task_from_toolpath
    from stiffmill.adapters.toolpaths import read_toolpath

    fmt = TOOLPATH_ENCODINGS[encoding.split(";", 1)[0].strip().lower()]
    label = source_name or "payload" + _PAYLOAD_SUFFIX[fmt]
    try:
        text = payload.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ProjectError(label, f"is not UTF-8 text (byte {exc.start}); a toolpath payload ({encoding}) is sent "
                                  "as UTF-8") from None
    o = ToolpathOptions() if options is None else options
    tp = read_toolpath(text=text, kind=fmt, source=label, units=o.units, units_from=f"{PROCESS_OPTION}.units",
                       feed_mm_min=o.feed_mm_min)
    try:
        tf = task_from_toolpath(tp, o, PurePosixPath(source_name).stem if source_name else "payload")
    except InputError as exc:
        raise _in_request_terms(exc) from None
    if warnings is not None:
        warnings.extend(tf.warnings)
    return tf.task


def _dotted(text: str) -> str:
    """``options.process: key`` (how the process reader names a key of ``source``) as ``options.process.key``."""
    return text.replace(f"{PROCESS_OPTION}: ", f"{PROCESS_OPTION}.")


def request_toolpath_options(process: dict | None, warnings: list | None = None):
    """The :class:`~stiffmill.adapters.toolpath_task.ToolpathOptions` of a request's ``options.process``: a
    ``stiffmill.process/1`` document (its ``schema`` key may be left out), checked by
    :func:`~stiffmill.adapters.process_files.process_from_dict`; its robot must be one bundled with the
    service (no folders of the server). None: the defaults. Errors name ``options.process.<key>``; the
    reader's warnings (unknown keys) go to ``warnings``."""
    from stiffmill.adapters.process_files import SCHEMA, process_from_dict
    from stiffmill.adapters.resource_files import bundled_robots
    from stiffmill.adapters.toolpath_task import ToolpathOptions

    if process is None:
        return ToolpathOptions()
    if not isinstance(process, dict):
        raise InputError(PROCESS_OPTION, process, f"must be a JSON object (a {SCHEMA} document)")
    robot = process.get("robot")
    if isinstance(robot, str) and robot.strip() not in bundled_robots():
        raise InputError(f"{PROCESS_OPTION}.robot", robot, "is no robot of this service: a request names a robot "
                                                           f"bundled with it ({', '.join(bundled_robots())})")
    try:
        kwargs, notes = process_from_dict({"schema": SCHEMA, **process}, PROCESS_OPTION)
    except InputError as exc:
        raise InputError(_dotted(str(exc.field)), exc.value, exc.problem) from None
    if warnings is not None:
        warnings.extend(_dotted(w) for w in notes)
    return ToolpathOptions(**kwargs)


# ToolpathOptions field -> key of a process document, for those that are written as they are
_PROCESS_FIELDS = (("robot", "robot", str), ("tool", "tool", str), ("material", "material", str),
                   ("depth_of_cut_mm", "depth_of_cut_mm", float), ("width_of_cut_mm", "width_of_cut_mm", float),
                   ("teeth", "teeth", int), ("spindle_rpm", "spindle_speed_rpm", float),
                   ("tool_diameter_mm", "tool_diameter_mm", float), ("units", "units", str),
                   ("compliance_units", "compliance_units", str), ("configuration", "configuration", int),
                   ("rapid_mm_s", "rapid_mm_s", float), ("feed_mm_min", "feed_mm_min", float))


def process_document(options) -> dict:
    """The ``stiffmill.process/1`` document of :class:`~stiffmill.adapters.toolpath_task.ToolpathOptions`:
    what a request sends as ``options.process`` (:func:`request_toolpath_options` reads it back to the same
    options). A robot folder cannot be sent (the service plans with its bundled robots): an InputError."""
    from stiffmill.adapters.process_files import SCHEMA
    from stiffmill.adapters.resource_files import bundled_robots

    if options.robot not in bundled_robots():
        raise InputError("robot (--robot or the process file's)", options.robot, "is not a bundled robot: the planner "
                         f"service plans with its bundled robots only ({', '.join(bundled_robots())})")
    doc: dict = {"schema": SCHEMA}
    for name, key, cast in _PROCESS_FIELDS:
        value = getattr(options, name)
        if value is not None:
            doc[key] = cast(value)
    frame = [float(x) for x in options.part_frame_mm_deg]
    doc["part_frame"] = {"xyz_mm": frame[:3], "abc_deg": frame[3:]}
    return doc


def with_compliance_units(task, units: str | None, field: str):
    """``task`` with its compliance tables read in ``units`` (None: unchanged)."""
    if not units:
        return task
    res = task.resource
    return replace(task, resource=replace(res, compliance=res.compliance.with_units(units, field)))


def zip_project(aml_path: str | Path) -> bytes:
    """An AML project with the files it references, zipped with their paths relative to the AML file.

    Raises the importer's error if the project cannot be imported (e.g. a referenced file is missing).
    """
    from stiffmill.aml.ppr import import_aml

    _check_file(Path(aml_path), DEFAULT_LIMITS)
    aml = Path(aml_path).resolve()
    imp = import_aml(aml_path)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(aml, aml.name)
        for f in imp.files.values():
            zf.write(f, Path(f).resolve().relative_to(aml.parent).as_posix())
    return buf.getvalue()


def pack_project(path: str | Path, limits: ProjectLimits = DEFAULT_LIMITS, toolpath_options=None) -> tuple[bytes, str]:
    """What a client sends for a project file: ``(payload, encoding)``.

    The project is loaded here first, with :func:`load_project`, so that a broken project fails locally
    with the same message as ``stiffmill plan``; an AML file is sent zipped with the files it references. A
    CAM toolpath is sent as its text (UTF-8; a file that is not UTF-8 is read as latin-1, as ``stiffmill
    plan`` reads it) with its MIME type (``text/x-apt``, ``text/x-gcode``, ``text/csv``): it is read here,
    and with ``toolpath_options`` (what the request's ``options.process`` will say) its task is built too.
    """
    p = Path(path)
    kind = project_kind(p)
    if kind == "aml":
        return zip_project(p), ENCODING_ZIP
    if kind == "toolpath":
        return _pack_toolpath(p, limits, toolpath_options)
    load_project(p, limits=limits)
    return p.read_bytes(), (ENCODING_ZIP if kind == "zip" else ENCODING_JSON)


def _pack_toolpath(p: Path, limits: ProjectLimits, toolpath_options) -> tuple[bytes, str]:
    from stiffmill.adapters.toolpaths import TOOLPATH_SUFFIXES, read_toolpath

    _check_file(p, limits)
    if toolpath_options is None:
        read_toolpath(p)  # the file alone: its options go separately
    else:
        load_project(p, limits=limits, toolpath_options=toolpath_options)
    data = p.read_bytes()
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    fmt = TOOLPATH_SUFFIXES[p.suffix.lower()]
    return text.encode("utf-8"), next(enc for enc, k in TOOLPATH_ENCODINGS.items() if k == fmt)
