"""The client a CAM plugin embeds to ask the planner service for plans (``stiffmill request``).

It discovers workers through their liveliness tokens and sends each request to the worker it has given
the least work (Zenoh does not balance queryables on one key); a request whose worker vanishes (no reply at
all) is sent again to another worker. Progress arrives through a callback; ``cancel(request_id)`` stops a
request; every request has a timeout.
"""
from __future__ import annotations

import json
import math
import numbers
import threading
import time
import uuid
from pathlib import Path

from .projects import pack_project, process_document, project_kind, request_toolpath_options
from .protocol import PREFIX, ServiceError, keys

__all__ = ["PlannerClient", "pack_request"]


class PlannerClient:
    """A Zenoh session that talks to the planner service. Use as a context manager."""

    def __init__(self, config, prefix: str = PREFIX, discovery_s: float = 5.0):
        import zenoh

        self.keys = keys(prefix)
        # config comes from plugin/zconfig.zenoh_config: loopback only, multicast and gossip scouting off
        # (or the user's own file)
        self.session = zenoh.open(config)
        self._workers: dict[str, int] = {}
        self._lock = threading.Lock()
        self._seen = threading.Event()
        self._last_token = time.monotonic()
        self._sub = self.session.liveliness().declare_subscriber(f"{self.keys['worker']}/*", self._on_token, history=True)
        deadline = time.monotonic() + discovery_s
        if self._seen.wait(discovery_s):
            # the tokens of the other workers arrive one by one: until none came for a moment
            while time.monotonic() < deadline and time.monotonic() - self._last_token < self.SETTLE_S:
                time.sleep(self.SETTLE_S / 4)

    #: after the first worker's token, the time without another that ends the discovery
    SETTLE_S = 0.15

    def _on_token(self, sample):
        wid = str(sample.key_expr).rsplit("/", 1)[-1]
        self._last_token = time.monotonic()
        with self._lock:
            if str(sample.kind).endswith("PUT"):
                self._workers.setdefault(wid, 0)
                self._seen.set()
            else:
                self._workers.pop(wid, None)

    def workers(self) -> list[str]:
        """Ids of the workers alive now."""
        with self._lock:
            return sorted(self._workers)

    def close(self):
        try:
            self._sub.undeclare()
        finally:
            self.session.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def cancel(self, request_id: str) -> None:
        """Ask the service to stop a request (it then answers CANCELLED)."""
        self.session.put(f"{self.keys['cancel']}/{request_id}", b"")

    def _pick(self, exclude: set) -> str | None:
        with self._lock:
            live = [(n, w) for w, n in self._workers.items() if w not in exclude]
        return min(live)[1] if live else None

    def request(self, payload: bytes, encoding: str, options: dict | None = None, timeout_s: float = 120.0,
                progress=None, request_id: str | None = None, retries: int = 2, decode: bool = True) -> tuple[dict, dict]:
        """Plan one project: (plan document, reply attachment). Raises :class:`ServiceError` on an error reply.

        With ``decode=False`` the document is returned as the JSON bytes received.
        """
        import zenoh

        if not _seconds(timeout_s):
            raise ValueError(f"timeout_s = {timeout_s!r}: must be a finite number of seconds > 0")
        rid = request_id or uuid.uuid4().hex
        o = dict(options or {})
        service_limit_s = o.get("timeout_s", 3600.0)  # the caller's own limit for the service, if any
        if not _seconds(service_limit_s):
            raise ValueError(f"options.timeout_s = {service_limit_s!r}: must be a finite number of seconds > 0")
        service_limit_s = float(service_limit_s)
        sub = None
        if progress is not None:
            sub = self.session.declare_subscriber(f"{self.keys['progress']}/{rid}",
                                                  lambda s: progress(json.loads(s.payload.to_bytes())))
        tried: set = set()
        deadline = time.monotonic() + timeout_s
        vanished, busy = 0, None

        def timed_out():
            said = f"; {busy.message}" if busy is not None else ""
            return ServiceError("TIMEOUT", f"no reply within {timeout_s:g} s{said}", {"request_id": rid})

        try:
            while True:
                wid = self._pick(tried)
                if wid is None and tried:  # every worker tried
                    raise busy or ServiceError("INTERNAL", f"no worker answered after {len(tried)} tries",
                                               {"request_id": rid})
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise timed_out()
                # the service stops at this client's deadline (a client that gave up leaves no work behind):
                # each try sends the time that is left, not the whole timeout again
                att = json.dumps({"request_id": rid,
                                  "options": {**o, "timeout_s": max(round(min(remaining, service_limit_s, 3600.0), 3), 0.001)}}).encode()
                key = f"{self.keys['worker']}/{wid}/plan" if wid else self.keys["plan"]
                if wid:
                    with self._lock:
                        self._workers[wid] = self._workers.get(wid, 0) + 1
                    tried.add(wid)
                try:
                    replies = list(self.session.get(key, payload=payload, encoding=zenoh.Encoding(encoding),
                                                    attachment=att, timeout=remaining))
                finally:
                    if wid:
                        with self._lock:
                            if wid in self._workers:
                                self._workers[wid] -= 1
                error = None
                for r in replies:
                    if r.ok is not None:
                        meta = json.loads(r.ok.attachment.to_bytes()) if r.ok.attachment is not None else {}
                        body = r.ok.payload.to_bytes()
                        return (json.loads(body) if decode else body), meta
                    error = _error_reply(r.err.payload.to_bytes(), rid)
                    break
                if error is not None and error.code == "INTERNAL" and error.message.strip() == "Timeout":
                    raise timed_out()  # Zenoh's own reply when the query's timeout ran out
                if error is not None and error.code == "BUSY" and wid is not None:
                    busy = error  # this worker's queue is full: another may have room
                    continue
                if error is not None:
                    raise error
                if time.monotonic() >= deadline:
                    raise timed_out()  # no reply at all before the deadline
                # no reply at all: the worker vanished mid-request; try another one
                vanished += 1
                if vanished > retries or wid is None:
                    raise ServiceError("INTERNAL", f"no worker answered after {vanished} tries", {"request_id": rid})
        except (ServiceError, KeyboardInterrupt) as exc:
            if isinstance(exc, KeyboardInterrupt) or exc.code == "TIMEOUT":
                try:  # the service stops the work it may still be doing
                    self.cancel(rid)
                except Exception:
                    pass
            raise
        finally:
            if sub is not None:
                sub.undeclare()

    def request_files(self, payload: bytes, encoding: str, options: dict | None = None, program_name: str = "stiffmill",
                      **kw) -> tuple[dict[str, bytes], dict]:
        """Plan one project and receive every output file ``stiffmill plan`` writes (drawn by the worker
        from its plan): ({file name: bytes}, reply attachment). Raises :class:`ServiceError` on an error
        reply or a reply that is no sound zip of plain file names."""
        from stiffmill.adapters.outputs import unpack_files

        o = dict(options or {}, reply="files", program_name=program_name)
        body, meta = self.request(payload, encoding, o, decode=False, **kw)
        try:
            files = unpack_files(body)
        except ValueError as exc:
            raise ServiceError("INTERNAL", f"the service's reply: {exc}", {"request_id": meta.get("request_id")}) from None
        if "plan.json" not in files:
            raise ServiceError("INTERNAL", "the service's reply holds no plan.json", {"request_id": meta.get("request_id")})
        return files, meta

    def plan_file(self, path: str | Path, options: dict | None = None, toolpath_options=None, **kw) -> tuple[dict, dict]:
        """Plan a project file: an AML project (sent zipped with the files it references), a zipped project
        (.amlx/.zip), a JSON task, or a CAM toolpath (.cl/.apt/.cls, .nc/.ngc/.gcode/.tap, .csv; sent as its
        text) with ``toolpath_options`` (:class:`~stiffmill.adapters.toolpath_task.ToolpathOptions`, sent as
        ``options.process``; ignored for other projects, as ``stiffmill plan`` ignores them).

        The project is read here first with the loader ``stiffmill plan`` uses: a broken project (say, a
        referenced file missing, a bad toolpath line, no depth of cut) raises its
        :class:`~stiffmill.core.errors.InputError` with the same message, and nothing is sent.
        """
        payload, encoding, options = pack_request(path, options, toolpath_options)
        return self.request(payload, encoding, options, **kw)


def _seconds(x) -> bool:
    """A time limit that is some time: a real number (numpy's too, not a bool), finite, > 0."""
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def _error_reply(body: bytes, rid: str) -> ServiceError:
    """The :class:`ServiceError` of an error reply: the service's JSON, or Zenoh's own text."""
    try:
        e = json.loads(body)
        return ServiceError(e.get("code", "INTERNAL"), e.get("message", ""), e.get("details"))
    except (json.JSONDecodeError, AttributeError):
        return ServiceError("INTERNAL", body.decode(errors="replace"), {"request_id": rid})


def pack_request(path: str | Path, options: dict | None = None, toolpath_options=None) -> tuple[bytes, str, dict]:
    """``(payload, encoding, options)`` of a request for a project file, checked here first (see
    :meth:`PlannerClient.plan_file`). A toolpath's ``toolpath_options`` become ``options.process``; without
    them an ``options.process`` already in ``options`` is read (as the service reads it) and checked with the
    toolpath, and without either the toolpath is checked with the defaults (which lack the depth of cut and
    the teeth). A toolpath's file name goes as ``options.source_name``: the service's messages name it."""
    options = dict(options or {})
    if project_kind(path) != "toolpath":
        return (*pack_project(path), options)
    if toolpath_options is None:
        toolpath_options = request_toolpath_options(options.get("process"))
    payload, encoding = pack_project(path, toolpath_options=toolpath_options)
    options["process"] = process_document(toolpath_options)
    name = Path(path).name
    if 0 < len(name) <= 128 and name.isprintable() and "\\" not in name:  # its messages then name the file, as plan's
        options.setdefault("source_name", name)
    return payload, encoding, options
