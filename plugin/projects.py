"""One loader for every project the command line and the planner service read.

:func:`load_project` takes a path or the bytes of a request and returns the task (its configuration inside):

- an AML file (``.aml``, ``model/vnd.automationml+xml``);
- a zipped project (``.amlx``/``.zip``, ``application/zip``): exactly one ``.aml`` file with the STL, URDF and
  process files it references;
- a stiffmill task (``.json``, ``application/json``); sent as bytes it must name a bundled robot.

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
           "extract_zip", "project_kind", "with_compliance_units", "scrub_paths"]

ENCODING_AML = "model/vnd.automationml+xml"
ENCODING_ZIP = "application/zip"
ENCODING_JSON = "application/json"
_KINDS = {ENCODING_AML: "aml", ENCODING_ZIP: "zip", ENCODING_JSON: "json"}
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
        if enc not in _KINDS:
            raise ProjectError("payload", f"unknown encoding {enc!r}; use {ENCODING_AML}, {ENCODING_ZIP} or "
                                          f"{ENCODING_JSON}")
        return _KINDS[enc]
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
                 limits: ProjectLimits = DEFAULT_LIMITS, warnings: list | None = None, toolpath_options=None):
    """The task of a project, a :class:`~stiffmill.core.task.MillingTask` (its IK configuration inside).

    ``warnings``, if given, receives the importer's warnings (strings naming file, line and element).

    ``source`` is a path (its kind from ``encoding``, else from its suffix: .aml, .amlx/.zip, a CAM toolpath
    -- .cl/.apt/.cls, .nc/.ngc/.gcode/.tap, .csv -- with ``toolpath_options``
    (:class:`~stiffmill.adapters.toolpath_task.ToolpathOptions`), anything else a JSON task) or the bytes of a request (``encoding`` required). A zip is unpacked into ``workdir`` (an
    empty folder the caller removes) or into a temporary folder removed on return. Raises
    :class:`~stiffmill.core.errors.InputError` (one line; for AML, an ``AmlError``).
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

            tf = load_task(path)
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


def pack_project(path: str | Path, limits: ProjectLimits = DEFAULT_LIMITS) -> tuple[bytes, str]:
    """What a client sends for a project file: ``(payload, encoding)``.

    The project is loaded here first, with :func:`load_project`, so that a broken project fails locally
    with the same message as ``stiffmill plan``; an AML file is sent zipped with the files it references.
    """
    p = Path(path)
    kind = project_kind(p)
    if kind == "aml":
        return zip_project(p), ENCODING_ZIP
    load_project(p, limits=limits)
    return p.read_bytes(), (ENCODING_ZIP if kind == "zip" else ENCODING_JSON)
