"""The planner service over Eclipse Zenoh (``stiffmill serve``).

One Zenoh session; N workers, each a planning process (:mod:`.worker`) behind a ``complete`` queryable
``stiffmill/worker/<id>/plan`` and a liveliness token ``stiffmill/worker/<id>``; a shared queryable
``stiffmill/plan`` that hands each request to the worker with the shortest queue. Each worker queues at most
``queue_size`` requests; beyond that a request on its own key gets BUSY at once (no unbounded waiting).

The shared key reaches a service with room: while every queue of this service is full, its shared
queryable is declared *not* complete (Zenoh then routes ``stiffmill/plan`` to the complete queryables of
services with room, and only when there is none to the full ones, which answer BUSY); it is declared
complete again as soon as a queue has room. A request that arrives on the shared key in the moment between
(a burst routed here before the change reached the router) is handed on to a worker of another service
(found by its liveliness token) and its answer relayed; BUSY only when none has room.

A request is answered with the plan document, or a ``reply_err`` with ``{code, message, details}``. Progress
is published on ``stiffmill/progress/<request id>`` (``queued`` when accepted, ``started`` when its planning
process takes it, then the planner's stages); a put on ``stiffmill/cancel/<request id>`` ends the request
with CANCELLED (a running plan's process is killed and replaced). ``timeout_s`` counts from the request's
arrival, time in the queue included: a queued request past it is dropped with TIMEOUT. A request id that is
already queued or running is refused (BAD_REQUEST). A crash of a planning process answers INTERNAL with its
exit code or signal and the worker is replaced; an internal error answers INTERNAL with the request id and
a generic message, the details (traceback) go to the service's log under that id. Replies never carry
paths of the server. Each request's project is unpacked into its own folder under the service's temporary
folder, removed by the service when the request ends, whatever happened to the planning process; folders
of services that died are removed at start. On stop (SIGINT, SIGTERM) the queryables and tokens are
withdrawn and waiting and running requests are answered CANCELLED.
"""
from __future__ import annotations

import collections
import json
import logging
import os
import queue
import re
import shutil
import signal
import tempfile
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from .protocol import ENCODING_JSON, ENCODING_ZIP, PREFIX, ServiceError, error_body, keys, parse_meta
from .worker import DEFAULT_MAX_STATES

__all__ = ["PlannerService", "clean_stale_dirs", "TMP_PREFIX"]

log = logging.getLogger(__name__)

TMP_PREFIX = "stiffmill-svc-"
_PACKAGE_ROOT = Path(__file__).resolve().parents[1]


@dataclass
class _Job:
    query: object
    request_id: str
    payload: bytes
    encoding: str
    options: dict
    arrived: float  # time.monotonic() when the query arrived
    timeout_s: float
    cancelled: threading.Event = field(default_factory=threading.Event)
    queued: threading.Event = field(default_factory=threading.Event)  # its "queued" progress is out
    answered: bool = False

    @property
    def deadline(self) -> float:
        return self.arrived + self.timeout_s


class _JobQueue:
    """A bounded FIFO of jobs from which expired jobs can be taken out (queue.Queue cannot)."""

    def __init__(self, maxsize: int):
        self.maxsize = maxsize
        self._items: collections.deque = collections.deque()
        self._cv = threading.Condition()

    def put_nowait(self, job: _Job) -> bool:
        with self._cv:
            if len(self._items) >= self.maxsize:
                return False
            self._items.append(job)
            self._cv.notify()
            return True

    def put_stop(self) -> None:
        with self._cv:
            self._items.append(None)
            self._cv.notify()

    def get(self) -> _Job | None:
        with self._cv:
            while not self._items:
                self._cv.wait()
            return self._items.popleft()

    def qsize(self) -> int:
        with self._cv:
            return len(self._items)

    def full(self) -> bool:
        with self._cv:
            return len(self._items) >= self.maxsize

    def take(self, pred) -> list:
        """Remove and return the jobs for which ``pred(job)`` is true."""
        with self._cv:
            out = [j for j in self._items if j is not None and pred(j)]
            if out:
                self._items = collections.deque(j for j in self._items if j is None or not pred(j))
            return out


def _describe_exit(code: int | None) -> str:
    if code is None:
        return "exit code unknown"
    if code < 0:
        try:
            return f"killed by signal {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit code {code}"


class _Worker:
    """One worker slot: its queue, its planning process and the thread that feeds it."""

    def __init__(self, service: "PlannerService", wid: str, queue_size: int):
        self.service = service
        self.id = wid
        self.jobs = _JobQueue(queue_size)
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

    def kill(self) -> int | None:
        """End the planning process and its children (its process group); its exit code."""
        code = None
        if self.proc is not None:
            if self.proc.is_alive():
                try:
                    os.killpg(self.proc.pid, signal.SIGKILL)
                except OSError:
                    self.proc.kill()
            self.proc.join(5)
            code = self.proc.exitcode
        if self.conn is not None:
            self.conn.close()
        self.proc = self.conn = None
        return code

    def load(self) -> int:
        return self.jobs.qsize() + (1 if self.current is not None else 0)

    def _run(self):
        svc = self.service
        while True:
            job = self.jobs.get()
            svc.update_shared()  # a queue slot is free again
            if job is None:
                return
            if job.cancelled.is_set() or svc.stopping.is_set():
                svc.answer_error(job, "CANCELLED", "cancelled before it started")
                continue
            self.current = job
            try:
                self._plan(job)
            except Exception:  # never let one request stop the worker's thread
                log.exception("request %s: worker %s failed", job.request_id, self.id)
                svc.answer_internal(job, self)
            finally:
                self.current = None

    def _send(self, msg):
        try:
            self.conn.send(msg)
        except (OSError, ValueError, AttributeError):
            self.kill()
            self.spawn()
            self.conn.send(msg)

    def _plan(self, job: _Job):
        svc = self.service
        if time.monotonic() >= job.deadline:
            svc.answer_error(job, "TIMEOUT", f"no plan within timeout_s = {job.timeout_s:g} s (the request waited "
                             "in the queue all that time)", {"worker": self.id, "queued": True})
            return
        workdir = svc.new_workdir(job)
        try:
            self._send(("plan", job.request_id, job.payload, job.encoding, job.options, str(workdir), svc.max_states))
            job.queued.wait(1.0)  # "queued" goes out before "started"
            svc.publish_progress(job, "started", 1.0, self)
            self._wait(job, workdir)
        finally:
            shutil.rmtree(workdir, ignore_errors=True)

    def _wait(self, job: _Job, workdir: Path | None = None):
        """Relay the planning process's messages until it answers, or end it. When the request fails, its
        folder is removed (the process done with it or killed) before the answer goes out."""
        svc = self.service

        def done_with_folder():
            if workdir is not None:
                shutil.rmtree(workdir, ignore_errors=True)

        while True:
            if job.cancelled.is_set() or svc.stopping.is_set():
                self.kill()
                done_with_folder()
                svc.answer_error(job, "CANCELLED", "cancelled while planning", {"worker": self.id})
                if not svc.stopping.is_set():
                    self.spawn()
                return
            if time.monotonic() > job.deadline:
                self.kill()
                done_with_folder()
                svc.answer_error(job, "TIMEOUT", f"no plan within timeout_s = {job.timeout_s:g} s", {"worker": self.id})
                self.spawn()
                return
            try:
                msg = self.conn.recv() if self.conn.poll(0.02) else None
            except (EOFError, OSError):
                pid = self.pid
                if self.proc is not None:
                    self.proc.join(2)  # let it finish dying, so that its own exit code is reported
                code = self.kill()
                done_with_folder()
                what = _describe_exit(code)
                log.error("request %s: the planning process %s of worker %s ended (%s); replacing it",
                          job.request_id, pid, self.id, what)
                details = {"worker": self.id, "exit_code": code}
                if code is not None and code < 0:
                    details["signal"] = what.rsplit(" ", 1)[-1]
                svc.answer_error(job, "INTERNAL", f"the planning process ended unexpectedly ({what}); it has been "
                                 "replaced", details)
                self.spawn()
                return
            if msg is None:
                continue
            kind = msg[0]
            if kind == "progress":
                svc.publish_progress(job, msg[2], msg[3], self)
                continue
            if kind not in ("done", "error"):
                continue
            if kind == "done":  # the process is done with the folder; _plan removes it after the answer
                svc.answer_ok(job, msg[2], self, msg[3], msg[4])
                return
            done_with_folder()
            code, message, details = msg[2], msg[3], dict(msg[4])
            if code == "INTERNAL":
                log.error("request %s: internal error in worker %s (pid %s): %s\n%s", job.request_id, self.id,
                          details.get("pid"), message, details.get("traceback", ""))
                svc.answer_internal(job, self)
            else:
                svc.answer_error(job, code, message, dict(details, worker=self.id))
            return


def clean_stale_dirs(base: str | Path | None = None, min_age_s: float = 60.0) -> list[Path]:
    """Remove the temporary folders of planner services that are no longer running: the removed folders.

    A live service holds a lock on ``<folder>/.lock``; a folder whose lock can be taken is stale (its
    service died, e.g. killed while a worker unpacked a project). A folder without a lock file is removed
    only when older than ``min_age_s`` (a service may be about to lock it). ``stiffmill-request-*`` folders
    (unpacked by the workers of earlier versions) are removed when older than an hour. Only folders of
    this user are touched.
    """
    import fcntl

    base = Path(base or tempfile.gettempdir())
    removed = []
    for d in sorted(base.glob("stiffmill-request-*")):  # unpacked by workers of earlier versions, never locked
        try:
            st = d.lstat()
        except OSError:
            continue
        if d.is_dir() and not d.is_symlink() and st.st_uid == os.getuid() and time.time() - st.st_mtime > 3600:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
    for d in sorted(base.glob(TMP_PREFIX + "*")):
        try:
            st = d.lstat()
        except OSError:
            continue
        if not d.is_dir() or d.is_symlink() or st.st_uid != os.getuid():
            continue
        lock = d / ".lock"
        try:
            fd = os.open(lock, os.O_RDWR)
        except FileNotFoundError:
            if time.time() - st.st_mtime > min_age_s:
                shutil.rmtree(d, ignore_errors=True)
                removed.append(d)
            continue
        except OSError:
            continue
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:  # held: its service is alive
            os.close(fd)
            continue
        try:
            shutil.rmtree(d, ignore_errors=True)
            removed.append(d)
        finally:
            os.close(fd)
    return removed


class PlannerService:
    """The planner service: ``start()``, then ``stop()`` (or use as a context manager).

    ``max_states`` bounds the (k, delta-alpha) grid of one request (BAD_REQUEST beyond, before the grid is
    made); ``tmp_dir`` is where the service's temporary folder goes (default: the system's).
    """

    def __init__(self, config, workers: int = 1, queue_size: int = 4, prefix: str = PREFIX,
                 default_timeout_s: float = 300.0, max_states: int = DEFAULT_MAX_STATES,
                 tmp_dir: str | Path | None = None):
        if workers < 1:
            raise ValueError("workers must be >= 1")
        if queue_size < 1:
            raise ValueError("queue_size must be >= 1")
        if max_states < 1:
            raise ValueError("max_states must be >= 1")
        self.config = config
        self.prefix = prefix
        self.keys = keys(prefix)
        self.instance = uuid.uuid4().hex[:8]
        self.workers = [_Worker(self, f"{self.instance}-{i}", queue_size) for i in range(workers)]
        self.default_timeout_s = default_timeout_s
        self.max_states = int(max_states)
        self.tmp_base = Path(tmp_dir) if tmp_dir is not None else None
        self.tmp_root: Path | None = None
        self._lock_fd = None
        self.stopping = threading.Event()
        self.inbox: "queue.Queue" = queue.Queue()  # (worker or None, query, arrival time, via)
        self.jobs: dict[str, _Job] = {}
        self.forwarded: dict[str, _Job] = {}
        self.remote_workers: dict[str, int] = {}  # workers of other services: id -> requests handed on now
        self.max_forwarded = max(8, 2 * (queue_size + 1) * workers)
        self.lock = threading.Lock()
        self.session = None
        self._declared = []
        self._shared = None
        self._shared_room = True
        self._shared_lock = threading.Lock()
        self._pool = None
        self._peers_session = None
        self._dispatcher = threading.Thread(target=self._dispatch, name="stiffmill-dispatch", daemon=True)

    # ---- life cycle --------------------------------------------------------------------------
    def _make_tmp_root(self):
        import fcntl

        clean_stale_dirs(self.tmp_base)
        root = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{self.instance}-", dir=self.tmp_base))
        fd = os.open(root / ".lock", os.O_RDWR | os.O_CREAT, 0o600)
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.tmp_root, self._lock_fd = root, fd

    def new_workdir(self, job: _Job) -> Path:
        """An empty folder for one request's project (removed by the worker thread when it ends)."""
        d = self.tmp_root / uuid.uuid4().hex[:12]
        d.mkdir()
        return d

    def start(self) -> "PlannerService":
        try:
            return self._start()
        except BaseException:
            self.stop()  # no planning process, session or folder left behind by a start that failed
            raise

    def _start(self) -> "PlannerService":
        import zenoh
        from concurrent.futures import ThreadPoolExecutor

        self._make_tmp_root()
        for w in self.workers:
            w.spawn()
        # self.config comes from plugin/zconfig.zenoh_config: loopback only, multicast and gossip scouting off
        # (or the user's own file)
        self.session = zenoh.open(self.config)
        s = self.session
        # the services behind a router are seen and reached through a client session (peers that meet only
        # at a router do not see each other without gossip scouting); without connect endpoints, through s
        self._peers_session = None
        try:
            from .zconfig import client_config_like, connect_endpoints

            if connect_endpoints(self.config):
                self._peers_session = zenoh.open(client_config_like(self.config))
        except Exception:
            log.warning("no session to reach other services; requests are not handed on", exc_info=True)
        peers = self._peers_session or s
        self._pool = ThreadPoolExecutor(max_workers=min(self.max_forwarded, 16), thread_name_prefix="stiffmill-forward")
        self._shared = self._declare_shared(True)
        for w in self.workers:
            self._declared.append(s.declare_queryable(
                f"{self.keys['worker']}/{w.id}/plan",
                lambda q, w=w: self.inbox.put((w, q, time.monotonic(), "worker")), complete=True))
        self._declared.append(s.declare_subscriber(f"{self.keys['cancel']}/*", self._on_cancel))
        self._declared.append(peers.liveliness().declare_subscriber(f"{self.keys['worker']}/*", self._on_token,
                                                                    history=True))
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
        with self._shared_lock:
            for d in self._declared + ([self._shared] if self._shared is not None else []):
                try:
                    d.undeclare()
                except Exception:  # already gone with the session
                    pass
            self._shared = None
        self.inbox.put(None)
        if self._dispatcher.is_alive():
            self._dispatcher.join(5)
        with self.lock:
            handed_on = list(self.forwarded.values())
        for job in handed_on:  # the other service ends it; its answer is no longer relayed
            try:
                self._peers().put(f"{self.keys['cancel']}/{job.request_id}", b"")
            except Exception:
                pass
            self.answer_error(job, "CANCELLED", "the service is shutting down")
        for w in self.workers:
            for job in w.jobs.take(lambda j: True):
                self.answer_error(job, "CANCELLED", "the service is shutting down")
            w.jobs.put_stop()
        for w in self.workers:
            if w.thread.is_alive():
                w.thread.join(10)
            w.kill()
        if self._pool is not None:
            self._pool.shutdown(wait=False, cancel_futures=True)
        for sess in (getattr(self, "_peers_session", None), self.session):
            if sess is not None:
                try:
                    sess.close()
                except Exception:
                    log.debug("closing a session failed", exc_info=True)
        self._peers_session = self.session = None
        if self.tmp_root is not None:
            shutil.rmtree(self.tmp_root, ignore_errors=True)
            os.close(self._lock_fd)
            self.tmp_root = self._lock_fd = None

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()

    # ---- the shared queryable ----------------------------------------------------------------
    def _declare_shared(self, room: bool):
        via = "shared" if room else "full"
        return self.session.declare_queryable(self.keys["plan"], lambda q: self.inbox.put((None, q, time.monotonic(), via)),
                                              complete=room)

    def has_room(self) -> bool:
        return any(not w.jobs.full() for w in self.workers)

    def update_shared(self) -> None:
        """Declare the shared queryable complete while a queue has room, not complete while all are full."""
        with self._shared_lock:
            if self.stopping.is_set() or self._shared is None:
                return
            room = self.has_room()
            if room == self._shared_room:
                return
            try:
                self._shared.undeclare()
                self._shared = self._declare_shared(room)
                self._shared_room = room
            except Exception:
                log.exception("could not redeclare %s", self.keys["plan"])
                return
        log.debug("%s: %s", self.keys["plan"], "room again" if room else "all queues full")

    def _on_token(self, sample):
        wid = str(sample.key_expr).rsplit("/", 1)[-1]
        if any(w.id == wid for w in self.workers):
            return
        with self.lock:
            if str(sample.kind).endswith("PUT"):
                self.remote_workers.setdefault(wid, 0)
            else:
                self.remote_workers.pop(wid, None)

    # ---- requests ----------------------------------------------------------------------------
    def _dispatch(self):
        while True:
            try:
                item = self.inbox.get(timeout=0.1)
            except queue.Empty:
                item = ()
            if item is None:
                return
            if item:
                target, query, arrived, via = item
                try:
                    self._accept(target, query, arrived, via)
                except Exception:  # never let one request stop the dispatcher
                    rid = uuid.uuid4().hex
                    log.exception("request (reference %s): dispatch failed", rid)
                    self._reply_err(query, "INTERNAL", _internal_message(rid), {"request_id": rid})
            try:
                self._sweep()
            except Exception:
                log.exception("sweeping the queues failed")

    def _sweep(self):
        """Answer TIMEOUT to queued requests past their timeout (counted from their arrival)."""
        now = time.monotonic()
        expired = []
        for w in self.workers:
            expired += [(w, j) for j in w.jobs.take(lambda j: now >= j.deadline)]
        for w, job in expired:
            self.answer_error(job, "TIMEOUT", f"no plan within timeout_s = {job.timeout_s:g} s (the request waited "
                              "in the queue all that time)", {"worker": w.id, "queued": True})
        if expired:
            self.update_shared()

    def _accept(self, target: "_Worker | None", query, arrived: float, via: str):
        rid = uuid.uuid4().hex
        try:
            meta = parse_meta(query.attachment.to_bytes() if query.attachment is not None else None, rid)
        except ServiceError as exc:
            self._reply_err(query, exc.code, exc.message, exc.details)
            return
        rid = meta.request_id
        if self.stopping.is_set():
            self._reply_err(query, "CANCELLED", "the service is shutting down", {"request_id": rid})
            return
        if via == "full":
            # only while every service's shared queryable says it is full does Zenoh route a query here
            self._reply_err(query, "BUSY", f"all {len(self.workers)} worker queue(s) are full; try again later",
                            {"request_id": rid, "queue_size": self.workers[0].jobs.maxsize})
            return
        payload = query.payload.to_bytes() if query.payload is not None else b""
        encoding = str(query.encoding) if query.payload is not None else ""
        if not payload:
            self._reply_err(query, "BAD_REQUEST", "the request has no payload (send the AML project)",
                            {"request_id": rid})
            return
        timeout = float(meta.options.get("timeout_s", self.default_timeout_s))
        job = _Job(query, rid, payload, encoding, meta.options, arrived, timeout)
        candidates = [target] if target is not None else sorted(self.workers, key=lambda w: w.load())
        with self.lock:
            if rid in self.jobs or rid in self.forwarded:
                dup = True
            else:
                dup = False
                self.jobs[rid] = job
        if dup:
            self._reply_err(query, "BAD_REQUEST", f"request id {rid!r} is already queued or running; use a new id",
                            {"request_id": rid, "field": "request_id"})
            return
        for w in candidates:
            if w.jobs.put_nowait(job):
                self.publish_progress(job, "queued", 1.0, w)
                job.queued.set()
                self.update_shared()
                return
        with self.lock:
            self.jobs.pop(rid, None)
            remote = sorted(self.remote_workers, key=lambda k: (self.remote_workers[k], k))
            hand_on = target is None and remote and len(self.forwarded) < self.max_forwarded
            if hand_on:
                self.forwarded[rid] = job
        if hand_on:
            self._pool.submit(self._forward, job, remote)
            return
        what = ("the queue of the worker it was sent to is full; try another worker or again later" if target is not None
                else f"all {len(candidates)} worker queue(s) are full; try again later")
        self.answer_error(job, "BUSY", what, {"queue_size": candidates[0].jobs.maxsize})

    def _forward(self, job: _Job, remote: list[str]):
        """Hand a request that came on the shared key while all queues here were full to another service."""
        import zenoh

        try:
            for wid in remote:
                if job.answered or self.stopping.is_set():
                    return
                remaining = job.deadline - time.monotonic()
                if remaining <= 0:
                    self.answer_error(job, "TIMEOUT", f"no plan within timeout_s = {job.timeout_s:g} s")
                    return
                att = json.dumps({"request_id": job.request_id,
                                  "options": dict(job.options, timeout_s=min(remaining, 3600.0))}).encode()
                with self.lock:
                    if wid in self.remote_workers:
                        self.remote_workers[wid] += 1
                try:
                    replies = list(self._peers().get(f"{self.keys['worker']}/{wid}/plan", payload=job.payload,
                                                    encoding=zenoh.Encoding(job.encoding), attachment=att,
                                                    timeout=remaining + 10.0))
                except Exception:
                    log.debug("request %s: handing on to %s failed", job.request_id, wid, exc_info=True)
                    continue
                finally:
                    with self.lock:
                        if wid in self.remote_workers:
                            self.remote_workers[wid] -= 1
                for r in replies:
                    if r.ok is not None:
                        self._relay(job, r.ok, None)
                        return
                    body = r.err.payload.to_bytes()
                    try:
                        code = json.loads(body).get("code")
                    except (ValueError, AttributeError):
                        code = None
                    if code == "BUSY":
                        break
                    self._relay(job, None, body)
                    return
            self.answer_error(job, "BUSY", "all worker queues of this service and of the others it knows are full; "
                              "try again later", {"queue_size": self.workers[0].jobs.maxsize})
        except Exception:
            log.exception("request %s: handing on failed", job.request_id)
            self.answer_internal(job, None)

    def _peers(self):
        return self._peers_session or self.session

    def _relay(self, job: _Job, sample, err_body: bytes | None):
        if not self._claim(job):
            return
        try:
            if sample is not None:
                job.query.reply(job.query.key_expr, sample.payload.to_bytes(), encoding=sample.encoding,
                                attachment=sample.attachment.to_bytes() if sample.attachment is not None else None)
            else:
                job.query.reply_err(err_body, encoding=ENCODING_JSON)
        except Exception:
            log.debug("relaying failed", exc_info=True)
        finally:
            job.query.drop()

    def _on_cancel(self, sample):
        rid = str(sample.key_expr).rsplit("/", 1)[-1]
        with self.lock:
            job = self.jobs.get(rid)
        if job is not None:
            job.cancelled.set()

    # ---- answers -----------------------------------------------------------------------------
    def _scrub(self, value):
        """``value`` (a message or details) without this server's folders in it."""
        if isinstance(value, str):
            for d in (self.tmp_root, _PACKAGE_ROOT):
                if d is not None:  # the folder itself, not a longer name that starts the same
                    value = re.sub(re.escape(f"{d}{os.sep}"), "", value)
                    value = re.sub(re.escape(str(d)) + r"(?![\w.-])", "<server>", value)
            return value
        if isinstance(value, dict):
            return {k: self._scrub(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [self._scrub(v) for v in value]
        return value

    def _reply_err(self, query, code, message, details):
        try:
            query.reply_err(error_body(code, self._scrub(message), self._scrub(details)), encoding=ENCODING_JSON)
        except Exception:  # the querier may be gone
            log.debug("reply_err failed", exc_info=True)
        finally:
            query.drop()

    def _claim(self, job: _Job) -> bool:
        """Mark a job answered (once): False if it already was."""
        with self.lock:
            if job.answered:
                return False
            job.answered = True
            if self.jobs.get(job.request_id) is job:
                del self.jobs[job.request_id]
            if self.forwarded.get(job.request_id) is job:
                del self.forwarded[job.request_id]
        return True

    def answer_error(self, job: _Job, code: str, message: str, details: dict | None = None):
        if self._claim(job):
            self._reply_err(job.query, code, message, dict(details or {}, request_id=job.request_id))

    def answer_internal(self, job: _Job, worker: "_Worker | None"):
        """INTERNAL with the request id and a generic message (the details are in the log under that id)."""
        self.answer_error(job, "INTERNAL", _internal_message(job.request_id),
                          {"worker": worker.id} if worker is not None else {})

    def answer_ok(self, job: _Job, doc: bytes, worker: _Worker, planning_s: float, compute_s: float):
        if not self._claim(job):
            return
        att = json.dumps({"request_id": job.request_id, "worker": worker.id, "planning_time_s": planning_s,
                          "compute_time_s": compute_s, "service_time_s": time.monotonic() - job.arrived}).encode()
        try:
            encoding = ENCODING_ZIP if job.options.get("reply") == "files" else ENCODING_JSON
            job.query.reply(job.query.key_expr, doc, encoding=encoding, attachment=att)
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


def _internal_message(rid: str) -> str:
    return f"internal error in the planner service (request {rid}); the service's log has the details under this id"
