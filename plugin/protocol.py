"""The planner service's wire protocol: keys, encodings, request metadata and errors.

See ``adapters/schemas/request.schema.json``. The project payload is read by :mod:`.projects` (the one
loader the command line uses too): AML, a zipped project, a JSON task, or a CAM toolpath (``text/x-apt``,
``text/x-gcode``, ``text/csv``) whose process comes in ``options.process``. Everything here is plain data: no
Zenoh calls.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

from stiffmill.adapters.json_text import repeated_key
from stiffmill.core.errors import PlanningError, StiffmillError

# the project payload is read by the one loader of plugin/projects.py (the command line uses it too)
from .projects import (DEFAULT_LIMITS, ENCODING_AML, ENCODING_APT, ENCODING_CSV, ENCODING_GCODE,  # noqa: F401
                       ENCODING_JSON, ENCODING_ZIP, TOOLPATH_ENCODINGS, zip_project)

__all__ = ["PREFIX", "ENCODING_AML", "ENCODING_ZIP", "ENCODING_JSON", "ENCODING_APT", "ENCODING_GCODE", "ENCODING_CSV",
           "TOOLPATH_ENCODINGS", "CODES", "ServiceError", "RequestMeta", "parse_meta", "error_body", "keys",
           "zip_project", "MAX_PAYLOAD_BYTES", "MAX_SEED"]

PREFIX = "stiffmill"
CODES = ("BAD_REQUEST", "UNREACHABLE", "TIMEOUT", "CANCELLED", "BUSY", "INTERNAL")
MAX_PAYLOAD_BYTES = DEFAULT_LIMITS.max_bytes
MAX_SEED = 2 ** 64 - 1  # OMPL seeds its generator with an unsigned 64-bit integer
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


def _no_constant(name: str):
    raise ValueError(f"{name} is not a JSON number")


class _KeyTwice(ValueError):
    pass


def _once_each(pairs: list) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        raise _KeyTwice(repeated_key(pairs))
    return obj


def parse_meta(attachment: bytes | None, fallback_id: str) -> RequestMeta:
    """Validate the attachment against the request schema; a violation is a BAD_REQUEST naming the field."""
    if not attachment:
        return RequestMeta(fallback_id)
    try:
        doc = json.loads(attachment, parse_constant=_no_constant, object_pairs_hook=_once_each)
    except _KeyTwice as exc:  # json.loads would keep the last silently: which one was meant?
        raise ServiceError("BAD_REQUEST", f"attachment: the key {exc.args[0]!r} is given twice in one object") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError, too many digits
        raise ServiceError("BAD_REQUEST", f"the attachment is not JSON: {exc}") from None
    errors = sorted(_validator().iter_errors(doc), key=lambda e: list(e.path))
    if errors:
        e = errors[0]
        where = "/".join(str(p) for p in e.path) or "(attachment)"
        raise ServiceError("BAD_REQUEST", f"attachment {where}: {e.message}",
                           {"field": where, "schema": "stiffmill.request/1", "problems": len(errors)})
    options = doc.get("options", {})
    seed = options.get("seed")
    if isinstance(seed, int) and seed > MAX_SEED:
        raise ServiceError("BAD_REQUEST", f"attachment options/seed: {seed} is over {MAX_SEED} (seeds are unsigned "
                                          "64-bit integers)", {"field": "options/seed"})
    return RequestMeta(doc.get("request_id") or fallback_id, options)


def planning_error_details(exc: PlanningError) -> dict:
    return {"k_ranges": [{"k_from": a, "k_to": b, "reason": r} for a, b, r in exc.k_ranges]}
