"""The planner service's wire protocol: keys, encodings, request metadata, errors, and the project payload.

See ``adapters/schemas/request.schema.json``. Everything here is plain data and files: no Zenoh calls.
"""
from __future__ import annotations

import io
import json
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath

from stiffmill.core.errors import InputError, PlanningError, StiffmillError

__all__ = ["PREFIX", "ENCODING_AML", "ENCODING_ZIP", "ENCODING_JSON", "CODES", "ServiceError", "RequestMeta",
           "parse_meta", "load_project", "error_body", "keys", "zip_project", "MAX_PAYLOAD_BYTES"]

PREFIX = "stiffmill"
ENCODING_AML = "model/vnd.automationml+xml"
ENCODING_ZIP = "application/zip"
ENCODING_JSON = "application/json"
CODES = ("BAD_REQUEST", "UNREACHABLE", "TIMEOUT", "CANCELLED", "BUSY", "INTERNAL")
MAX_PAYLOAD_BYTES = 64 * 1024 * 1024
MAX_ZIP_FILES = 64
MAX_UNZIPPED_BYTES = 256 * 1024 * 1024
SCHEMA_PATH = Path(__file__).resolve().parents[1] / "adapters" / "schemas" / "request.schema.json"


def keys(prefix: str = PREFIX) -> dict:
    """The key expressions of a service with this prefix."""
    return {"plan": f"{prefix}/plan", "worker": f"{prefix}/worker", "progress": f"{prefix}/progress",
            "cancel": f"{prefix}/cancel"}


class ServiceError(StiffmillError):
    """An error reply of the planner service: ``code`` (one of :data:`CODES`), message and details."""

    def __init__(self, code: str, message: str, details: dict | None = None):
        self.code, self.message, self.details = code, message, dict(details or {})
        super().__init__(f"{code}: {message}")


def error_body(code: str, message: str, details: dict | None = None) -> bytes:
    return json.dumps({"code": code, "message": message, "details": details or {}}).encode()


@dataclass(frozen=True)
class RequestMeta:
    """What the query's attachment says: the request id and the planner options."""

    request_id: str
    options: dict = field(default_factory=dict)


_schema = None


def _validator():
    global _schema
    if _schema is None:
        import jsonschema
        from importlib import resources

        try:
            text = resources.files("stiffmill.adapters").joinpath("schemas/request.schema.json").read_text()
        except (FileNotFoundError, ModuleNotFoundError):
            text = SCHEMA_PATH.read_text()
        _schema = jsonschema.Draft202012Validator(json.loads(text))
    return _schema


def parse_meta(attachment: bytes | None, fallback_id: str) -> RequestMeta:
    """Validate the attachment against the request schema; a violation is a BAD_REQUEST naming the field."""
    if not attachment:
        return RequestMeta(fallback_id)
    try:
        doc = json.loads(attachment)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ServiceError("BAD_REQUEST", f"the attachment is not JSON: {exc}") from None
    errors = sorted(_validator().iter_errors(doc), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.path) or "(attachment)"
        raise ServiceError("BAD_REQUEST", f"attachment {where}: {e.message}",
                           {"field": where, "schema": "stiffmill.request/1", "problems": len(errors)})
    return RequestMeta(doc.get("request_id") or fallback_id, doc.get("options", {}))


def _safe_extract(data: bytes, folder: Path) -> list[Path]:
    try:
        zf = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile as exc:
        raise ServiceError("BAD_REQUEST", f"the payload is not a zip archive: {exc}") from None
    infos = [i for i in zf.infolist() if not i.is_dir()]
    if len(infos) > MAX_ZIP_FILES:
        raise ServiceError("BAD_REQUEST", f"the zip holds {len(infos)} files, more than {MAX_ZIP_FILES}")
    if sum(i.file_size for i in infos) > MAX_UNZIPPED_BYTES:
        raise ServiceError("BAD_REQUEST", f"the zip unpacks to more than {MAX_UNZIPPED_BYTES} bytes")
    out = []
    for i in infos:
        name = PurePosixPath(i.filename.replace("\\", "/"))
        if name.is_absolute() or ".." in name.parts:
            raise ServiceError("BAD_REQUEST", f"the zip member {i.filename!r} points outside the project")
        target = folder.joinpath(*name.parts)
        target.parent.mkdir(parents=True, exist_ok=True)
        with zf.open(i) as src:
            blob = src.read(MAX_UNZIPPED_BYTES + 1)
        if len(blob) != i.file_size:
            raise ServiceError("BAD_REQUEST", f"the zip member {i.filename!r} does not unpack to its stated size")
        target.write_bytes(blob)
        out.append(target)
    return out


def load_project(payload: bytes, encoding: str):
    """The task of a request payload: (MillingTask, configuration). Import errors become BAD_REQUEST."""
    from stiffmill.adapters.task_files import task_from_dict
    from stiffmill.aml.errors import AmlError
    from stiffmill.aml.ppr import import_aml

    if len(payload) > MAX_PAYLOAD_BYTES:
        raise ServiceError("BAD_REQUEST", f"the payload is over {MAX_PAYLOAD_BYTES} bytes")
    enc = (encoding or "").split(";", 1)[0].strip()
    try:
        if enc == ENCODING_JSON:
            try:
                doc = json.loads(payload)
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise ServiceError("BAD_REQUEST", f"the JSON task is not JSON: {exc}") from None
            robot = (doc.get("resource") or {}).get("robot") if isinstance(doc, dict) else None
            from stiffmill.adapters.resource_files import bundled_robots

            if robot not in bundled_robots():
                raise ServiceError("BAD_REQUEST", f"resource.robot = {robot!r}: a JSON task sent to the service must "
                                                  f"name a bundled robot ({', '.join(bundled_robots())})")
            tf = task_from_dict(doc, "<request>", None)
            return tf.task, tf.configuration
        with tempfile.TemporaryDirectory(prefix="stiffmill-request-") as tmp:
            folder = Path(tmp)
            if enc == ENCODING_ZIP:
                files = _safe_extract(payload, folder)
                amls = [f for f in files if f.suffix.lower() == ".aml"]
                if len(amls) != 1:
                    raise ServiceError("BAD_REQUEST", f"the zip must hold exactly one .aml file, it holds {len(amls)}")
                imp = import_aml(amls[0])
            elif enc == ENCODING_AML:
                path = folder / "project.aml"
                path.write_bytes(payload)
                imp = import_aml(path)
            else:
                raise ServiceError("BAD_REQUEST", f"unknown payload encoding {enc!r}; use {ENCODING_AML}, "
                                                  f"{ENCODING_ZIP} or {ENCODING_JSON}")
            return imp.task, imp.configuration
    except AmlError as exc:
        raise ServiceError("BAD_REQUEST", str(exc), {"problems": [str(p) for p in exc.problems]}) from None
    except InputError as exc:
        raise ServiceError("BAD_REQUEST", str(exc), {"field": exc.field}) from None


def zip_project(aml_path: str | Path) -> bytes:
    """An AML project with the files it references, zipped with their paths relative to the AML file."""
    from stiffmill.aml.ppr import import_aml

    aml = Path(aml_path).resolve()
    imp = import_aml(aml)
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_DEFLATED) as zf:
        zf.write(aml, aml.name)
        for f in imp.files.values():
            zf.write(f, Path(f).resolve().relative_to(aml.parent).as_posix())
    return buf.getvalue()


def planning_error_details(exc: PlanningError) -> dict:
    return {"k_ranges": [{"k_from": a, "k_to": b, "reason": r} for a, b, r in exc.k_ranges]}
