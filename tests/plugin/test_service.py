"""The planner service with real processes and real Zenoh sessions on 127.0.0.1 only."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from stiffmill.plugin.client import PlannerClient
from stiffmill.plugin.protocol import ENCODING_AML, ENCODING_JSON, ServiceError
from stiffmill.plugin.zconfig import zenoh_config

REPO = Path(__file__).resolve().parents[2]
PROJECT = REPO / "examples" / "square" / "square.aml"
LONG = {"planner": "trrt", "trrt_restarts": 200, "time_limit_s": 60.0}  # many T-RRT runs: tens of seconds


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    def __init__(self, workers: int, queue: int = 4):
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.proc = subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "serve", "--listen", self.endpoint,
                                      "--workers", str(workers), "--queue", str(queue)],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.client = None
        deadline = time.monotonic() + 60
        cfg = lambda: zenoh_config("client", [], [self.endpoint])  # noqa: E731
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"service exited: {self.proc.stdout.read()}")
            try:
                self.client = PlannerClient(cfg(), discovery_s=2.0)
            except Exception:
                time.sleep(0.3)
                continue
            if len(self.client.workers()) == workers:
                return
            self.client.close()
            self.client = None
            time.sleep(0.3)
        raise RuntimeError("service did not come up within 60 s")

    def stop(self):
        if self.client is not None:
            self.client.close()
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            return self.proc.wait(5)


@pytest.fixture(scope="module")
def service():
    svc = Service(workers=2)
    yield svc
    assert svc.stop() == 0


def test_plan_over_zenoh_equals_the_local_plan(service):
    from stiffmill.adapters.plan_json import plan_to_dict
    from stiffmill.aml.ppr import import_aml
    from stiffmill.core.planning import PlanOptions, plan_task

    doc, meta = service.client.plan_file(PROJECT, {"planner": "dp", "seed": 1}, timeout_s=60)
    imp = import_aml(PROJECT)
    local = json.loads(json.dumps(plan_to_dict(plan_task(imp.task, imp.configuration, PlanOptions(seed=1)))))
    for key in ("rmp_path", "joint_path_deg", "tcp_frames", "tcp_deviation_mm", "configuration", "baseline_path"):
        assert doc[key] == local[key], key
    for key in ("max_deviation_mm", "mean_deviation_mm", "mechanical_work", "planner", "seed", "improvement_pct"):
        assert doc["summary"][key] == local["summary"][key], key
    assert meta["worker"] in service.client.workers()
    assert meta["service_time_s"] >= meta["planning_time_s"] > 0


def test_options_carry_the_compliance_reading_and_the_objective(service):
    from dataclasses import replace

    from stiffmill.aml.ppr import import_aml
    from stiffmill.core.planning import PlanOptions, plan_task

    doc, _ = service.client.plan_file(PROJECT, {"compliance_units": "N.m/deg", "objective": "contour"}, timeout_s=60)
    sm = doc["summary"]
    assert (sm["compliance_units"], sm["objective"], sm["force_model"]) == ("N.m/deg", "contour", "mechanistic")
    imp = import_aml(PROJECT)
    res = imp.task.resource
    task = replace(imp.task, resource=replace(res, compliance=res.compliance.with_units("N.m/deg")))
    local = plan_task(task, imp.configuration, PlanOptions(objective="contour"))
    assert sm["mean_deviation_mm"] == pytest.approx(local.path.mean_deviation_mm, rel=1e-12)
    assert sm["baselines"]["constant_heading"]["heading_deg"] == pytest.approx(local.constant_heading_deg)
    with pytest.raises(ServiceError, match="compliance_units"):
        service.client.plan_file(PROJECT, {"compliance_units": "N.mm/grad"}, timeout_s=30)


def test_progress_messages_arrive(service):
    seen = []
    service.client.plan_file(PROJECT, {"objective": "mean"}, timeout_s=60, progress=seen.append)
    stages = [m["stage"] for m in seen]
    for stage in ("cost_map", "planning", "evaluation"):
        assert stage in stages
    assert all(m["worker"] in service.client.workers() for m in seen)


def test_bad_requests_get_their_codes_while_a_good_one_succeeds(service, tmp_path):
    client = service.client
    no_task = b'<CAEXFile SchemaVersion="2.15" FileName="x"><InstanceHierarchy Name="I"/></CAEXFile>'

    def good():
        return client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=60)[0]["summary"]["valid_motion"]

    def bad(payload, encoding, options):
        try:
            client.request(payload, encoding, options, timeout_s=30)
        except ServiceError as exc:
            return exc.code, exc.message
        return "OK", ""

    with ThreadPoolExecutor(4) as pool:
        f_good = pool.submit(good)
        f_malformed = pool.submit(bad, b"\x00\x01 this is not XML", ENCODING_AML, {})
        f_schema = pool.submit(bad, PROJECT.read_bytes(), ENCODING_AML, {"planner": "rrt-connect"})
        f_import = pool.submit(bad, no_task, ENCODING_AML, {})
        f_json = pool.submit(bad, b"{not json", ENCODING_JSON, {})
        assert f_good.result(90) is True
        code, msg = f_malformed.result(60)
        assert code == "BAD_REQUEST" and "not well-formed" in msg
        code, msg = f_schema.result(60)
        assert code == "BAD_REQUEST" and "options/planner" in msg
        code, msg = f_import.result(60)
        assert code == "BAD_REQUEST" and "holds no milling task" in msg
        code, msg = f_json.result(60)
        assert code == "BAD_REQUEST" and "not JSON" in msg
    assert len(client.workers()) == 2  # the service is unharmed


def test_an_unreachable_task_reports_its_k_ranges(service):
    task = json.loads((REPO / "examples" / "square" / "task.json").read_text())
    for e in task["product"]["edges"]:
        e["start_mm"][0] += 3000
        e["end_mm"][0] += 3000
    with pytest.raises(ServiceError) as exc:
        service.client.request(json.dumps(task).encode(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=60)
    assert exc.value.code == "UNREACHABLE"
    assert exc.value.details["k_ranges"][0]["reason"] == "UNREACHABLE"


def _start_long(client, rid, seen):
    result = {}

    def run():
        try:
            result["doc"] = client.plan_file(PROJECT, LONG, timeout_s=120, progress=seen.append, request_id=rid)
        except ServiceError as exc:
            result["error"] = exc

    t = threading.Thread(target=run)
    t.start()
    return t, result


def _wait_for(seen, stage, seconds=60):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        hit = [m for m in seen if m["stage"] == stage]
        if hit:
            return hit[0]
        time.sleep(0.05)
    raise AssertionError(f"no {stage!r} progress within {seconds} s: {seen}")


def test_cancel_ends_a_long_request(service):
    seen = []
    t, result = _start_long(service.client, "cancel-me-1", seen)
    _wait_for(seen, "cost_map")
    t0 = time.monotonic()
    service.client.cancel("cancel-me-1")
    t.join(30)
    assert not t.is_alive()
    assert result["error"].code == "CANCELLED"
    assert time.monotonic() - t0 < 5.0
    # and the worker is back for the next request
    assert service.client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=60)[0]["summary"]["valid_motion"]


def test_a_worker_killed_mid_plan_answers_internal_and_is_replaced(service):
    seen = []
    t, result = _start_long(service.client, "kill-me-1", seen)
    msg = _wait_for(seen, "cost_map")
    os.kill(msg["pid"], signal.SIGKILL)
    t.join(30)
    assert not t.is_alive()
    assert result["error"].code == "INTERNAL" and "replaced" in result["error"].message
    docs = [service.client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=60)[1]["worker"] for _ in range(3)]
    assert len(docs) == 3


def test_two_workers_share_a_batch(service):
    with ThreadPoolExecutor(4) as pool:
        metas = list(pool.map(lambda i: service.client.plan_file(PROJECT, {"objective": "mean"}, timeout_s=90)[1],
                              range(4)))
    assert len({m["worker"] for m in metas}) == 2


def test_beyond_capacity_requests_get_busy():
    svc = Service(workers=1, queue=1)
    try:
        seen = []
        t1, r1 = _start_long(svc.client, "busy-1", seen)
        _wait_for(seen, "queued")
        t2, r2 = _start_long(svc.client, "busy-2", [])
        time.sleep(0.5)
        with pytest.raises(ServiceError) as exc:
            svc.client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=30)
        assert exc.value.code == "BUSY"
        for rid in ("busy-1", "busy-2"):
            svc.client.cancel(rid)
        t1.join(30)
        t2.join(30)
        assert r1["error"].code == r2["error"].code == "CANCELLED"
    finally:
        assert svc.stop() == 0


def test_a_request_over_its_timeout_answers_timeout(service):
    t0 = time.monotonic()
    with pytest.raises(ServiceError) as exc:
        service.client.plan_file(PROJECT, dict(LONG, timeout_s=1.0), timeout_s=60)
    assert exc.value.code == "TIMEOUT"
    assert time.monotonic() - t0 < 10


class Router:
    def __init__(self):
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.proc = subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "router", "--listen", self.endpoint],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        line = self.proc.stdout.readline()
        assert "router" in line, line

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        return self.proc.wait(20)


def _serve_via(router: Router, workers: int = 1):
    return subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "serve", "--listen", f"tcp/127.0.0.1:{_free_port()}",
                             "--connect", router.endpoint, "--workers", str(workers)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _client_via(router: Router, workers: int, seconds: float = 60):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        client = PlannerClient(zenoh_config("client", [], [router.endpoint]), discovery_s=2.0)
        if len(client.workers()) >= workers:
            return client
        client.close()
        time.sleep(0.3)
    raise AssertionError("workers did not appear behind the router")


def test_workers_behind_a_router_and_a_retry_when_one_vanishes():
    router = Router()
    services = [_serve_via(router), _serve_via(router)]
    client = None
    try:
        client = _client_via(router, 2)
        doc, meta = client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=60)
        assert doc["summary"]["valid_motion"] and meta["worker"] in client.workers()
        # kill the whole service that runs a request: the client gets no reply and asks the other one
        seen = []
        result = {}

        def run():
            result["value"] = client.plan_file(PROJECT, {"planner": "trrt", "trrt_restarts": 6}, timeout_s=120,
                                               progress=seen.append, request_id="retry-1")

        t = threading.Thread(target=run)
        t.start()
        first = _wait_for(seen, "cost_map")
        victim = next(p for p in services if str(p.pid) in _children_of(first["pid"]))
        victim.kill()
        t.join(120)
        assert not t.is_alive()
        doc, meta = result["value"]
        assert meta["worker"] != first["worker"] and doc["summary"]["valid_motion"]
    finally:
        if client is not None:
            client.close()
        for p in services:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                p.wait(20)
        assert router.stop() == 0


def _children_of(pid: int) -> str:
    """The parent pid of a process (the service that owns a planning process), as text."""
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[1]
