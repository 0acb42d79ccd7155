"""The planner service over Eclipse Zenoh (``stiffmill serve``).

One Zenoh session; N workers, each a planning process (:mod:`.worker`) behind a ``complete`` queryable
``stiffmill/worker/<id>/plan`` and a liveliness token ``stiffmill/worker/<id>``; a shared queryable
``stiffmill/plan`` that hands each request to the worker with the shortest queue. Each worker queues at most
``queue_size`` requests; beyond that a request gets BUSY at once (no unbounded waiting).

A request is answered with the plan document, or a ``reply_err`` with ``{code, message, details}``. Progress
is published on ``stiffmill/progress/<request id>``; a put on ``stiffmill/cancel/<request id>`` ends the
request with CANCELLED (a running plan's process is killed and replaced). A crash of a planning process
answers INTERNAL and the worker is replaced; ``timeout_s`` in the options answers TIMEOUT. On stop (SIGINT,
SIGTERM) the queryables and tokens are withdrawn and waiting and running requests are answered CANCELLED.
"""
from __future__ import annotations

import json
import logging
import queue
import threading
import time
import uuid
from dataclasses import dataclass, field

from .protocol import ENCODING_JSON, PREFIX, ServiceError, error_body, keys, parse_meta

__all__ = ["PlannerService"]

log = logging.getLogger(__name__)


@dataclass
class _Job:
    query: object
    request_id: str
    payload: bytes
    encoding: str
    options: dict
    received: float = field(default_factory=time.perf_counter)
    cancelled: threading.Event = field(default_factory=threading.Event)
    answered: bool = False


class _Worker:
    """One worker slot: its queue, its planning process and the thread that feeds it."""

    def __init__(self, service: "PlannerService", wid: str, queue_size: int):
        self.service = service
        self.id = wid
        self.jobs: "queue.Queue[_Job | None]" = queue.Queue(maxsize=queue_size)
        self.current: _Job | None = None
        self.proc = None
        self.conn = None
        self.pid = None
        self.thread = threading.Thread(target=self._run, name=f"stiffmill-worker-{wid}", daemon=True)

    def spawn(self):
        import multiprocessing as mp

        from .worker import worker_main

        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        # not daemonic: a worker starts its own T-RRT child processes (stop() ends every worker)
        proc = ctx.Process(target=worker_main, args=(child,), name=f"stiffmill-planner-{self.id}", daemon=False)
        proc.start()
        child.close()
        self.proc, self.conn, self.pid = proc, parent, proc.pid

    def kill(self):
        """End the planning process and its children (its process group)."""
        import os
        import signal

        if self.proc is not None and self.proc.is_alive():
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except OSError:
                self.proc.kill()
            self.proc.join(5)
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None

    def load(self) -> int:
        return self.jobs.qsize() + (1 if self.current is not None else 0)

    def _run(self):
        svc = self.service
        while True:
            job = self.jobs.get()
            if job is None:
                return
            if job.cancelled.is_set() or svc.stopping.is_set():
                svc.answer_error(job, "CANCELLED", "cancelled before it started")
                continue
            self.current = job
            try:
                self._plan(job)
            finally:
                self.current = None

    def _plan(self, job: _Job):
        svc = self.service
        timeout = float(job.options.get("timeout_s", svc.default_timeout_s))
        deadline = time.perf_counter() + timeout
        try:
            self.conn.send(("plan", job.request_id, job.payload, job.encoding, job.options))
        except (OSError, ValueError, AttributeError):
            self.kill()
            self.spawn()
            self.conn.send(("plan", job.request_id, job.payload, job.encoding, job.options))
        svc.publish_progress(job, "queued", 1.0, self)
        while True:
            if job.cancelled.is_set() or svc.stopping.is_set():
                self.kill()
                svc.answer_error(job, "CANCELLED", "cancelled while planning", {"worker": self.id})
                if not svc.stopping.is_set():
                    self.spawn()
                return
            if time.perf_counter() > deadline:
                self.kill()
                svc.answer_error(job, "TIMEOUT", f"no plan within timeout_s = {timeout:g} s", {"worker": self.id})
                self.spawn()
                return
            try:
                ready = self.conn.poll(0.02)
                msg = self.conn.recv() if ready else None
            except (EOFError, OSError):
                code = self.proc.exitcode if self.proc is not None else None
                self.kill()
                svc.answer_error(job, "INTERNAL", f"the planning process ended unexpectedly (exit code {code}); "
                                 "it has been replaced", {"worker": self.id, "exit_code": code})
                self.spawn()
                return
            if msg is None:
                if self.proc is not None and not self.proc.is_alive():
                    continue  # the next poll reports EOF
                continue
            kind = msg[0]
            if kind == "progress":
                svc.publish_progress(job, msg[2], msg[3], self)
            elif kind == "done":
                svc.answer_ok(job, msg[2], self, msg[3], msg[4])
                return
            elif kind == "error":
                svc.answer_error(job, msg[2], msg[3], dict(msg[4], worker=self.id))
                return


class PlannerService:
    """The planner service: ``start()``, then ``stop()`` (or use as a context manager)."""

    def __init__(self, config, workers: int = 1, queue_size: int = 4, prefix: str = PREFIX,
                 default_timeout_s: float = 300.0):
        if workers < 1:
            raise ValueError("workers must be >= 1")
        self.config = config
        self.prefix = prefix
        self.keys = keys(prefix)
        self.instance = uuid.uuid4().hex[:8]
        self.workers = [_Worker(self, f"{self.instance}-{i}", queue_size) for i in range(workers)]
        self.default_timeout_s = default_timeout_s
        self.stopping = threading.Event()
        self.inbox: "queue.Queue" = queue.Queue()
        self.jobs: dict[str, _Job] = {}
        self.lock = threading.Lock()
        self.session = None
        self._declared = []
        self._dispatcher = threading.Thread(target=self._dispatch, name="stiffmill-dispatch", daemon=True)

    # ---- life cycle --------------------------------------------------------------------------
    def start(self) -> "PlannerService":
        import zenoh

        for w in self.workers:
            w.spawn()
        # self.config comes from plugin/zconfig.zenoh_config: loopback only, multicast and gossip scouting off
        # (or the user's own file)
        self.session = zenoh.open(self.config)
        s = self.session
        self._declared.append(s.declare_queryable(self.keys["plan"], lambda q: self.inbox.put((None, q)), complete=True))
        for w in self.workers:
            self._declared.append(s.declare_queryable(f"{self.keys['worker']}/{w.id}/plan",
                                                      lambda q, w=w: self.inbox.put((w, q)), complete=True))
        self._declared.append(s.declare_subscriber(f"{self.keys['cancel']}/*", self._on_cancel))
        self._tokens = [s.liveliness().declare_token(f"{self.keys['worker']}/{w.id}") for w in self.workers]
        self._dispatcher.start()
        for w in self.workers:
            w.thread.start()
        log.info("serving on %s with %d workers", self.keys["plan"], len(self.workers))
        return self

    def stop(self) -> None:
        """Withdraw tokens and queryables, answer waiting and running requests CANCELLED, close."""
        if self.stopping.is_set():
            return
        self.stopping.set()
        for t in getattr(self, "_tokens", []):
            t.undeclare()
        for d in self._declared:
            try:
                d.undeclare()
            except Exception:  # already gone with the session
                pass
        self.inbox.put(None)
        for w in self.workers:
            while True:
                try:
                    job = w.jobs.get_nowait()
                except queue.Empty:
                    break
                if job is not None:
                    self.answer_error(job, "CANCELLED", "the service is shutting down")
            w.jobs.put(None)
        for w in self.workers:
            w.thread.join(10)
            w.kill()
        if self.session is not None:
            self.session.close()
            self.session = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ---- requests ----------------------------------------------------------------------------
    def _dispatch(self):
        while True:
            item = self.inbox.get()
            if item is None:
                return
            target, query = item
            try:
                self._accept(target, query)
            except Exception as exc:  # never let one request stop the dispatcher
                log.exception("dispatch failed")
                self._reply_err(query, "INTERNAL", f"{type(exc).__name__}: {exc}", {}, None)

    def _accept(self, target: "_Worker | None", query):
        rid = uuid.uuid4().hex
        try:
            meta = parse_meta(query.attachment.to_bytes() if query.attachment is not None else None, rid)
        except ServiceError as exc:
            self._reply_err(query, exc.code, exc.message, exc.details, None)
            return
        payload = query.payload.to_bytes() if query.payload is not None else b""
        encoding = str(query.encoding) if query.payload is not None else ""
        if not payload:
            self._reply_err(query, "BAD_REQUEST", "the request has no payload (send the AML project)", {}, meta.request_id)
            return
        job = _Job(query, meta.request_id, payload, encoding, meta.options)
        if self.stopping.is_set():
            self.answer_error(job, "CANCELLED", "the service is shutting down")
            return
        candidates = [target] if target is not None else sorted(self.workers, key=lambda w: w.load())
        for w in candidates:
            try:
                with self.lock:
                    self.jobs[job.request_id] = job
                w.jobs.put_nowait(job)
                return
            except queue.Full:
                with self.lock:
                    self.jobs.pop(job.request_id, None)
        self.answer_error(job, "BUSY", f"all {len(candidates)} worker queue(s) are full; try again later",
                          {"queue_size": candidates[0].jobs.maxsize})

    def _on_cancel(self, sample):
        rid = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.lock:
            job = self.jobs.get(rid)
        if job is not None:
            job.cancelled.set()

    # ---- answers -----------------------------------------------------------------------------
    def _reply_err(self, query, code, message, details, rid):
        try:
            query.reply_err(error_body(code, message, details), encoding=ENCODING_JSON)
        except Exception:  # the querier may be gone
            log.debug("reply_err failed", exc_info=True)
        finally:
            query.drop()

    def answer_error(self, job: _Job, code: str, message: str, details: dict | None = None):
        with self.lock:
            if job.answered:
                return
            job.answered = True
            self.jobs.pop(job.request_id, None)
        self._reply_err(job.query, code, message, dict(details or {}, request_id=job.request_id), job.request_id)

    def answer_ok(self, job: _Job, doc: bytes, worker: _Worker, planning_s: float, compute_s: float):
        with self.lock:
            if job.answered:
                return
            job.answered = True
            self.jobs.pop(job.request_id, None)
        att = json.dumps({"request_id": job.request_id, "worker": worker.id, "planning_time_s": planning_s,
                          "compute_time_s": compute_s, "service_time_s": time.perf_counter() - job.received}).encode()
        try:
            job.query.reply(job.query.key_expr, doc, encoding=ENCODING_JSON, attachment=att)
        except Exception:
            log.debug("reply failed", exc_info=True)
        finally:
            job.query.drop()

    def publish_progress(self, job: _Job, stage: str, fraction: float, worker: _Worker):
        if self.session is None:
            return
        msg = json.dumps({"request_id": job.request_id, "stage": stage, "fraction": fraction, "worker": worker.id,
                          "pid": worker.pid})
        try:
            self.session.put(f"{self.keys['progress']}/{job.request_id}", msg, encoding=ENCODING_JSON)
        except Exception:
            log.debug("progress put failed", exc_info=True)
