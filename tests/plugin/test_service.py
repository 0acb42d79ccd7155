"""The planner service with real processes and real Zenoh sessions on 127.0.0.1 only."""
from __future__ import annotations

import fcntl
import json
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from stiffmill.plugin.client import PlannerClient
from stiffmill.plugin.protocol import ENCODING_AML, ENCODING_JSON, ServiceError
from stiffmill.plugin.zconfig import zenoh_config

REPO = Path(__file__).resolve().parents[2]
PROJECT = REPO / "examples" / "square" / "square.aml"
LONG = {"planner": "trrt", "trrt_restarts": 200, "time_limit_s": 60.0}  # many T-RRT runs: tens of seconds
LONG5 = dict(LONG, dalpha_step_deg=5)  # the same on the coarse grid (29,273 states)
TASK = REPO / "examples" / "square" / "task.json"  # names the bundled robot: it can be sent as JSON
# a small G-code program (mm, the tool pointing down, ten moves in two passes) and what it does not state
GCODE = (Path(__file__).resolve().parents[1] / "data" / "rect.nc").read_text()
PROCESS = {"schema": "stiffmill.process/1", "depth_of_cut_mm": 1.0, "teeth": 4, "tool_diameter_mm": 8.0,
           "part_frame": {"xyz_mm": [1250, -20, 100], "abc_deg": [0, 0, 0]}}
TOOLPATH_ARGS = ["--part-frame", "1250,-20,100,0,0,0", "--depth-mm", "1", "--teeth", "4", "--tool-diameter-mm", "8"]


def _loopback_config(mode: str, listen=(), connect=()):
    """Every Zenoh session of these tests: stiffmill's loopback-only config (127.0.0.1 endpoints, multicast and
    gossip scouting off, as ../shared/reference/zenoh.md asks), checked before it is used."""
    cfg = zenoh_config(mode, listen, connect)
    assert cfg.get_json("scouting/multicast/enabled") == "false" and cfg.get_json("scouting/gossip/enabled") == "false"
    assert all(e.startswith("tcp/127.0.0.1:") for e in [*listen, *connect]), (listen, connect)
    return cfg


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Service:
    def __init__(self, workers: int, queue: int = 4, extra=(), env=None):
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.proc = subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "serve", "--listen", self.endpoint,
                                      "--workers", str(workers), "--queue", str(queue), *extra],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                                     env=None if env is None else dict(os.environ, **env))
        self.client = None
        deadline = time.monotonic() + 60
        cfg = lambda: _loopback_config("client", [], [self.endpoint])  # noqa: E731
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


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """One worker, a queue of one, at most 29,273 grid states a request (the 5 deg grid of the example), its
    temporary folder in a folder of its own where a dead service's and a live service's folders already are."""
    base = tmp_path_factory.mktemp("tmp")
    dead = base / "stiffmill-svc-dead0000-x"
    (dead / "0123456789ab").mkdir(parents=True)
    (dead / "0123456789ab" / "square.aml").write_text("<left behind by a killed worker/>")
    (dead / ".lock").touch()  # nobody holds its lock: its service is gone
    live = base / "stiffmill-svc-live0000-x"
    live.mkdir()
    held = os.open(live / ".lock", os.O_RDWR | os.O_CREAT)
    fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)  # a service still running holds it
    svc = Service(workers=1, queue=1, extra=["--max-states", "29273"], env={"TMPDIR": str(base)})
    svc.base, svc.dead, svc.live = base, dead, live
    yield svc
    try:
        assert svc.stop() == 0
    finally:
        os.close(held)


def _service_root(worker_id: str, base=None) -> Path:
    """The temporary folder of the service that runs ``worker_id`` (``stiffmill-svc-<instance>-*``)."""
    instance = worker_id.rsplit("-", 1)[0]
    roots = list(Path(base or tempfile.gettempdir()).glob(f"stiffmill-svc-{instance}-*"))
    assert len(roots) == 1, roots
    return roots[0]


def test_plan_over_zenoh_equals_the_local_plan(service):
    from stiffmill.adapters.plan_json import plan_to_dict
    from stiffmill.aml.ppr import import_aml
    from stiffmill.core.planning import PlanOptions, plan_task

    doc, meta = service.client.plan_file(PROJECT, {"planner": "dp", "seed": 1}, timeout_s=60)
    imp = import_aml(PROJECT)
    local = json.loads(json.dumps(plan_to_dict(plan_task(imp.task, imp.configuration, PlanOptions(seed=1)))))
    for key in ("rmp_path", "joint_path_deg", "tcp_frames", "tcp_deviation_mm", "configuration", "baseline_path"):
        assert doc[key] == local[key], key
    for key in ("max_deviation_mm", "mean_deviation_mm", "mechanical_work", "improvement_pct"):
        assert doc["summary"][key] == local["summary"][key], key
    assert meta["worker"] in service.client.workers()
    assert meta["service_time_s"] >= meta["planning_time_s"] > 0


def test_options_carry_the_compliance_reading_and_the_objective(service):
    from dataclasses import replace

    from stiffmill.aml.ppr import import_aml
    from stiffmill.core.planning import PlanOptions, plan_task

    doc, _ = service.client.plan_file(PROJECT, {"compliance_units": "N.m/deg", "objective": "contour"}, timeout_s=60)
    sm = doc["summary"]
    imp = import_aml(PROJECT)
    res = imp.task.resource
    task = replace(imp.task, resource=replace(res, compliance=res.compliance.with_units("N.m/deg")))
    local = plan_task(task, imp.configuration, PlanOptions(objective="contour"))
    assert sm["mean_deviation_mm"] == pytest.approx(local.path.mean_deviation_mm, rel=1e-12)
    assert sm["baselines"]["constant_heading"]["heading_deg"] == pytest.approx(local.constant_heading_deg)
    # the match above says something only because the options change the plan: without them it differs
    default = plan_task(imp.task, imp.configuration, PlanOptions())
    assert sm["mean_deviation_mm"] != pytest.approx(default.path.mean_deviation_mm, rel=1e-6)
    with pytest.raises(ServiceError, match="compliance_units"):
        service.client.plan_file(PROJECT, {"compliance_units": "N.mm/grad"}, timeout_s=30)


def test_progress_messages_arrive(service):
    seen = []
    service.client.plan_file(PROJECT, {"objective": "mean"}, timeout_s=60, progress=seen.append)
    stages = [m["stage"] for m in seen]
    for stage in ("queued", "started", "cost_map", "planning", "evaluation"):
        assert stage in stages
    assert stages.index("queued") < stages.index("started") < stages.index("cost_map")
    assert all(m["worker"] in service.client.workers() for m in seen)


def test_bad_requests_get_their_codes_while_a_good_one_succeeds(service, tmp_path):
    from stiffmill.plugin.protocol import ENCODING_ZIP, zip_project

    client = service.client
    no_task = b'<CAEXFile SchemaVersion="2.15" FileName="x"><InstanceHierarchy Name="I"/></CAEXFile>'
    good_zip = zip_project(PROJECT)
    i = good_zip.index(b"square_workpiece.stl") + 60
    corrupt_zip = good_zip[:i] + bytes([good_zip[i] ^ 0xFF]) + good_zip[i + 1:]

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
        f_zip = pool.submit(bad, corrupt_zip, ENCODING_ZIP, {})
        f_notzip = pool.submit(bad, b"PK\x03\x04 not really a zip", ENCODING_ZIP, {})
        assert f_good.result(90) is True
        code, msg = f_malformed.result(60)
        assert code == "BAD_REQUEST" and "not well-formed" in msg
        code, msg = f_schema.result(60)
        assert code == "BAD_REQUEST" and "options/planner" in msg
        code, msg = f_import.result(60)
        assert code == "BAD_REQUEST" and "holds no milling task" in msg
        code, msg = f_json.result(60)
        assert code == "BAD_REQUEST" and msg.startswith("payload:1: is not valid JSON at column 2")
        code, msg = f_zip.result(60)
        assert code == "BAD_REQUEST" and re.search("corrupt zip archive|CRC mismatch|unpacks to", msg), msg
        code, msg = f_notzip.result(60)
        assert code == "BAD_REQUEST" and "not a zip archive" in msg
        for f in (f_malformed, f_import, f_zip):  # no path of the server in what the client sees
            assert tempfile.gettempdir() not in f.result()[1] and str(REPO) not in f.result()[1]
    assert len(client.workers()) == 2  # the service is unharmed


def test_bad_grids_and_seeds_are_bad_requests_not_internal(service):
    def ask(options):
        t0 = time.monotonic()
        try:
            service.client.request(TASK.read_bytes(), ENCODING_JSON, options, timeout_s=30)
        except ServiceError as exc:
            return exc, time.monotonic() - t0
        raise AssertionError(f"{options} was planned")

    with ThreadPoolExecutor(4) as pool:
        # 400 km of grid: the old service tried to allocate it; the limit answers before any grid is made
        huge = pool.submit(ask, {"k_step": 1e-6, "dalpha_step_deg": 1e-5})
        over = pool.submit(ask, {"k_step": 0.25, "dalpha_step_deg": 0.25})  # 1601 x 1441 states
        k_odd = pool.submit(ask, {"k_step": 0.7})
        a_odd = pool.submit(ask, {"dalpha_step_deg": 7})
        seed = pool.submit(ask, {"seed": 2 ** 64})
        exc, seconds = huge.result(60)
        assert exc.code == "BAD_REQUEST" and "over this service's limit of 2,000,000" in exc.message and seconds < 20
        exc, _ = over.result(60)
        assert exc.code == "BAD_REQUEST" and exc.details["states"] == 2_307_041
        assert exc.details["max_states"] == 2_000_000
        exc, _ = k_odd.result(60)
        assert exc.code == "BAD_REQUEST" and "k_step" in exc.message and "whole steps" in exc.message
        exc, _ = a_odd.result(60)
        assert exc.code == "BAD_REQUEST" and "dalpha_step_deg" in exc.message and "whole steps" in exc.message
        exc, _ = seed.result(60)
        assert exc.code == "BAD_REQUEST" and "options/seed" in exc.message
    assert len(service.client.workers()) == 2


def test_the_grid_bound_is_the_services_own(single):
    doc, _ = single.client.request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=60)
    assert doc["summary"]["max_deviation_mm"] > 0  # 401 x 73 = 29,273 states: at the limit, planned
    with pytest.raises(ServiceError) as exc:  # the default 1 deg grid: 401 x 361 states
        single.client.request(TASK.read_bytes(), ENCODING_JSON, {}, timeout_s=60)
    assert exc.value.code == "BAD_REQUEST"
    assert (exc.value.details["states"], exc.value.details["max_states"]) == (144_761, 29_273)


def test_a_service_removes_the_folders_of_dead_services_at_start(single):
    assert not single.dead.exists()
    assert single.live.is_dir()  # its lock is held: left alone
    own = _service_root(single.client.workers()[0], single.base)
    assert (own / ".lock").is_file()


def test_an_unreachable_task_reports_its_k_ranges(service):
    task = json.loads(TASK.read_text())
    for e in task["product"]["edges"]:
        e["start_mm"][0] += 3000
        e["end_mm"][0] += 3000
    with pytest.raises(ServiceError) as exc:
        service.client.request(json.dumps(task).encode(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=60)
    assert exc.value.code == "UNREACHABLE"
    assert exc.value.details["k_ranges"][0]["reason"] == "UNREACHABLE"


def _start_long(client, rid, seen, options=LONG):
    result = {}

    def run():
        try:
            result["doc"] = client.plan_file(PROJECT, options, timeout_s=120, progress=seen.append, request_id=rid)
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
    # the project was unpacked into a folder of the service (not of the worker) for this request
    root = _service_root(msg["worker"])
    folders = [d for d in root.iterdir() if d.is_dir()]
    assert len(folders) == 1 and (folders[0] / "square.aml").is_file()
    os.kill(msg["pid"], signal.SIGKILL)
    t.join(30)
    assert not t.is_alive()
    err = result["error"]
    assert err.code == "INTERNAL" and "killed by signal SIGKILL" in err.message and "replaced" in err.message
    assert err.details["signal"] == "SIGKILL" and err.details["exit_code"] == -signal.SIGKILL
    assert not folders[0].exists()  # the service removed it although its worker never finished
    # the worker slot has a new planning process: two requests at once (one per worker) show its new pid
    new = []
    with ThreadPoolExecutor(2) as pool:
        docs = list(pool.map(lambda i: service.client.plan_file(PROJECT, {"planner": "dp"}, timeout_s=60,
                                                               progress=new.append)[0], range(2)))
    assert all(d["summary"]["valid_motion"] for d in docs)
    pids = {m["pid"] for m in new if m["worker"] == msg["worker"]}
    assert pids and msg["pid"] not in pids


def test_two_workers_share_a_batch(service):
    with ThreadPoolExecutor(4) as pool:
        metas = list(pool.map(lambda i: service.client.plan_file(PROJECT, {"objective": "mean"}, timeout_s=90)[1],
                              range(4)))
    assert len({m["worker"] for m in metas}) == 2


def test_a_placement_search_over_the_service_equals_the_local_one(service, tmp_path):
    """Each candidate one request (options.placement, reply summary) spread over both workers: the same
    candidates as planned locally in forked processes; then `stiffmill place --connect` end to end."""
    from stiffmill.adapters.task_files import load_task
    from stiffmill.core.placement import Placement
    from stiffmill.core.planning import PlanOptions
    from stiffmill.plugin.client import pack_request
    from stiffmill.plugin.placement import LocalEvaluator, ServiceEvaluator

    batch = [Placement(), Placement(-0.15, 0.05), Placement(0.1, -0.1, 0.0, 30.0), Placement(2.5, 0.0)]
    options = {"dalpha_step_deg": 5, "objective": "mean"}
    payload, encoding, options = pack_request(TASK, options)
    seen = []
    remote = ServiceEvaluator(service.client, payload, encoding, options, progress=lambda p, c: seen.append(p))(batch)
    task = load_task(TASK).task
    with LocalEvaluator(task, PlanOptions(dalpha_step_deg=5, objective="mean"), workers=2) as local:
        here = local(batch)
    for r, h in zip(remote, here):
        assert r.placement == h.placement and r.valid == h.valid
        if h.ok:
            assert r.mean_mm == pytest.approx(h.mean_mm, rel=1e-9) and r.objective == pytest.approx(h.objective, rel=1e-9)
    assert not remote[-1].ok and remote[-1].reason and sorted(seen) == sorted(batch)
    out = tmp_path / "place"
    r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "place", str(TASK), "--region=-150:0,0:0",
                        "--step-mm", "150", "--levels", "0", "--connect", service.endpoint, "--out", str(out)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads((out / "placement.json").read_text())
    assert doc["evaluated"] == 2 and doc["settings"]["evaluated_on"] == "2 service workers"
    assert doc["best"]["dx_mm"] == -150.0 and (out / "best" / "plan.json").is_file()


def test_beyond_capacity_requests_get_busy(single):
    seen1, seen2 = [], []
    t1, r1 = _start_long(single.client, "busy-1", seen1, LONG5)
    _wait_for(seen1, "started")
    t2, r2 = _start_long(single.client, "busy-2", seen2, LONG5)
    _wait_for(seen2, "queued")  # the one queue slot is taken
    with pytest.raises(ServiceError) as exc:
        single.client.request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=30)
    assert exc.value.code == "BUSY"
    for rid in ("busy-1", "busy-2"):
        single.client.cancel(rid)
    t1.join(30)
    t2.join(30)
    assert r1["error"].code == r2["error"].code == "CANCELLED"


def test_a_full_worker_sends_the_client_on_to_one_with_room_and_a_client_that_gives_up_cancels():
    """Two workers of a queue of one each. A fresh client starts at the first worker: with that worker busy
    and its queue full, its BUSY sends the request on to the second. A client whose own timeout ends first
    answers TIMEOUT (not Zenoh's error text as INTERNAL) and cancels the request at the service."""
    svc = Service(workers=2, queue=1)
    cfg = _loopback_config("client", [], [svc.endpoint])
    clients = [PlannerClient(cfg, discovery_s=2.0) for _ in range(3)]
    try:
        first = min(clients[0].workers())
        assert all(min(c.workers()) == first for c in clients)  # each would start there
        seen = [[], []]
        t1, r1 = _start_long(clients[0], "full-1", seen[0], LONG5)
        _wait_for(seen[0], "started")
        t2, r2 = _start_long(clients[1], "full-2", seen[1], LONG5)
        queued = _wait_for(seen[1], "queued")
        assert queued["worker"] == first  # both long requests on the first worker: it is full
        t0 = time.monotonic()
        doc, meta = clients[2].request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=60)
        assert meta["worker"] != first and time.monotonic() - t0 < 30
        for rid in ("full-1", "full-2"):
            clients[0].cancel(rid)
        t1.join(30)
        t2.join(30)
        assert r1["error"].code == r2["error"].code == "CANCELLED"
        # the client gives up after 1 s though the service would allow 60: TIMEOUT, and the work is cancelled
        t0 = time.monotonic()
        with pytest.raises(ServiceError) as exc:
            clients[2].request(TASK.read_bytes(), ENCODING_JSON, dict(LONG5, timeout_s=60.0), timeout_s=1.0,
                               request_id="gave-up-1")
        assert exc.value.code == "TIMEOUT" and time.monotonic() - t0 < 10
        # the id is free again once the service has let the request go (running on, it would be refused for
        # tens of seconds)
        deadline, reused = time.monotonic() + 10, None
        while reused is None and time.monotonic() < deadline:
            try:
                reused, _ = clients[2].request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=30,
                                               request_id="gave-up-1")
            except ServiceError as again:
                assert again.code == "BAD_REQUEST" and "already queued or running" in again.message
                time.sleep(0.2)
        assert reused is not None and "summary" in reused
    finally:
        for c in clients:
            c.close()
        assert svc.stop() == 0


def test_a_client_that_gets_no_reply_sends_its_deadline_times_out_and_cancels():
    """A service that holds the query and never answers (a real Zenoh peer on loopback): the client sends
    its own timeout as options.timeout_s (the service stops there too), answers TIMEOUT at it (not Zenoh's
    'Timeout' as INTERNAL) and cancels the request; a timeout that is no time > 0 is the caller's error."""
    import zenoh

    from stiffmill.plugin.protocol import keys

    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    k = keys()
    held, cancels = [], []
    with zenoh.open(_loopback_config("peer", [endpoint], [])) as hub:
        qa = hub.declare_queryable(k["plan"], held.append)
        sub = hub.declare_subscriber(f"{k['cancel']}/*", lambda s: cancels.append(str(s.key_expr)))
        client = PlannerClient(_loopback_config("client", [], [endpoint]), discovery_s=0.5)
        try:
            for bad in (0, -1.0, float("nan"), float("inf"), True):
                with pytest.raises(ValueError, match="^timeout_s = .*: must be a finite number of seconds > 0"):
                    client.request(TASK.read_bytes(), ENCODING_JSON, {}, timeout_s=bad)
                with pytest.raises(ValueError, match="^options.timeout_s = .*: must be a finite number of seconds > 0"):
                    client.request(TASK.read_bytes(), ENCODING_JSON, {"timeout_s": bad}, timeout_s=5)
            assert not held  # refused before anything was sent
            t0 = time.monotonic()
            with pytest.raises(ServiceError) as exc:  # numpy's numbers are seconds too
                client.request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=np.float64(0.8),
                               request_id="held-1")
            waited = time.monotonic() - t0
            assert exc.value.code == "TIMEOUT" and "no reply within 0.8 s" in exc.value.message
            assert 0.7 < waited < 10
            deadline = time.monotonic() + 10
            while not cancels and time.monotonic() < deadline:
                time.sleep(0.05)
            assert cancels == [f"{k['cancel']}/held-1"]
            sent = json.loads(held[0].attachment.to_bytes())
            assert sent["request_id"] == "held-1" and sent["options"]["dalpha_step_deg"] == 5
            assert 0.5 < sent["options"]["timeout_s"] <= 0.8
        finally:
            client.close()
            sub.undeclare()
            qa.undeclare()
            held.clear()


def test_a_request_id_already_in_use_is_refused(single):
    seen = []
    t, result = _start_long(single.client, "dup-1", seen, LONG5)
    _wait_for(seen, "started")
    with pytest.raises(ServiceError) as exc:
        single.client.request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5}, timeout_s=30,
                              request_id="dup-1")
    assert exc.value.code == "BAD_REQUEST" and "already queued or running" in exc.value.message
    assert t.is_alive() and "error" not in result  # the first one goes on
    single.client.cancel("dup-1")
    t.join(30)
    assert result["error"].code == "CANCELLED"


def test_timeout_counts_from_arrival_and_expired_queued_requests_are_dropped(single):
    seen = []
    t, result = _start_long(single.client, "hog-1", seen, LONG5)
    _wait_for(seen, "started")
    t0 = time.monotonic()
    with pytest.raises(ServiceError) as exc:  # waits behind hog-1, which runs for tens of seconds
        single.client.request(TASK.read_bytes(), ENCODING_JSON, {"dalpha_step_deg": 5, "timeout_s": 1.0},
                              timeout_s=30)
    waited = time.monotonic() - t0
    assert exc.value.code == "TIMEOUT" and exc.value.details.get("queued") is True
    assert 0.9 < waited < 4.0 and t.is_alive()  # dropped from the queue while hog-1 still runs
    single.client.cancel("hog-1")
    t.join(30)
    assert result["error"].code == "CANCELLED"


def test_a_request_over_its_timeout_answers_timeout(service):
    t0 = time.monotonic()
    with pytest.raises(ServiceError) as exc:
        service.client.plan_file(PROJECT, dict(LONG, timeout_s=1.0), timeout_s=60)
    assert exc.value.code == "TIMEOUT"
    assert time.monotonic() - t0 < 10


def test_the_request_command_exit_codes(service, tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "request", *args, "--connect",
                               service.endpoint, "--timeout", "60", "--dalpha-step-deg", "5"], capture_output=True,
                              text=True, timeout=120)

    out = tmp_path / "out"
    r = run(str(PROJECT), "--out", str(out))
    assert r.returncode == 0, r.stderr
    assert np.load(out / "costmap.npz")["state_cost_mm"].shape == (401, 73)  # the 5 deg grid, drawn by the worker
    assert sorted(p.name for p in out.iterdir()) == ["cell.html", "cell.png", "costmap.npz", "costmap.png",
                                                     "deviation.png", "joints.csv", "plan.json", "square.dat",
                                                     "square.src"]
    local = tmp_path / "local"  # the same outputs as `stiffmill plan` with the same options
    r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "plan", str(PROJECT), "--out", str(local),
                        "--dalpha-step-deg", "5"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    for name in ("joints.csv", "square.src", "square.dat"):
        assert (out / name).read_bytes() == (local / name).read_bytes(), name
    r = run(str(PROJECT), "--out", str(tmp_path / "o2"), "--time-limit", "5000")  # over the schema's 3600 s
    assert r.returncode == 2 and "BAD_REQUEST" in r.stderr and "time_limit_s" in r.stderr
    task = json.loads(TASK.read_text())
    for e in task["product"]["edges"]:
        e["start_mm"][0] += 3000
        e["end_mm"][0] += 3000
    far = tmp_path / "far.json"
    far.write_text(json.dumps(task))
    r = run(str(far), "--out", str(tmp_path / "o3"))
    assert r.returncode == 3 and "UNREACHABLE" in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "o2").exists() and not (tmp_path / "o3").exists()


def test_the_request_command_sends_the_clearance_and_the_collision_switch(service, tmp_path):
    """--clearance-mm, --no-collisions and --compensate reach the worker: the fixture cell planned 7 mm
    from its clamp and compensated, then without checks (no clearance in plan.json)."""
    fixture = Path(__file__).resolve().parents[2] / "examples" / "fixture" / "task.json"

    def run(out, *extra):
        r = subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", "request", str(fixture), "--out", str(out),
                            "--connect", service.endpoint, "--timeout", "60", "--dalpha-step-deg", "5", *extra],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode == 0, r.stderr
        return json.loads((out / "plan.json").read_text())["summary"]

    summary = run(tmp_path / "seven", "--clearance-mm", "7", "--compensate")
    seven = summary["min_clearance_mm"]
    assert seven["required_mm"] == 7.0 and seven["value"] >= 7.0 - 1e-9 and "clamp" in seven["pair"]
    assert (tmp_path / "seven" / "cell.html").stat().st_size > 0
    assert summary["compensation"]["residual_max_mm"] < 1e-6  # --compensate reached the worker too
    off = run(tmp_path / "off", "--no-collisions")
    assert off["min_clearance_mm"] is None and "compensation" not in off


def _toolpath_options():
    from stiffmill.adapters.toolpath_task import ToolpathOptions

    return ToolpathOptions(part_frame_mm_deg=(1250.0, -20.0, 100.0, 0.0, 0.0, 0.0), depth_of_cut_mm=1.0, teeth=4,
                           tool_diameter_mm=8.0)


def test_a_gcode_payload_plans_as_the_local_toolpath_task(service, tmp_path):
    from stiffmill.adapters.toolpath_task import load_toolpath_task
    from stiffmill.adapters.units import rad_to_deg
    from stiffmill.core.planning import PlanOptions, plan_task
    from stiffmill.plugin.protocol import ENCODING_GCODE

    nc = tmp_path / "rect.nc"
    nc.write_text(GCODE)
    tf = load_toolpath_task(nc, _toolpath_options())
    local = plan_task(tf.task, tf.task.configuration, PlanOptions(dalpha_step_deg=5))
    assert local.path.valid
    with ThreadPoolExecutor(2) as pool:  # the wire format as a CAM tool writes it, and the client's own
        sent = pool.submit(service.client.request, GCODE.encode(), ENCODING_GCODE,
                           {"dalpha_step_deg": 5, "process": PROCESS}, timeout_s=60)
        packed = pool.submit(service.client.plan_file, nc, {"dalpha_step_deg": 5},
                             toolpath_options=_toolpath_options(), timeout_s=60)
        docs = [sent.result(90)[0], packed.result(90)[0]]
    for doc, name in zip(docs, ("payload.nc", "rect.nc")):  # the client sends the file's name as source_name
        sm = doc["summary"]
        assert sm["mean_deviation_mm"] == pytest.approx(local.path.mean_deviation_mm, rel=0, abs=1e-9)
        assert sm["max_deviation_mm"] == pytest.approx(local.path.max_deviation_mm, rel=0, abs=1e-9)
        np.testing.assert_allclose(doc["joint_path_deg"], rad_to_deg(local.path.q), rtol=0, atol=1e-9)
        assert doc["task"]["toolpath"]["source"] == name and doc["task"]["name"] == name[:-3]
        assert any(w.startswith(f"units: mm (from G21 at {name}:3)") for w in doc["warnings"])
    assert docs[0]["joint_path_deg"] == docs[1]["joint_path_deg"]


def test_bad_toolpath_requests_are_bad_requests_naming_the_line_or_the_option(service):
    from stiffmill.plugin.protocol import ENCODING_APT, ENCODING_GCODE, ENCODING_ZIP, zip_project

    bad_line = GCODE.replace("G1 X60 Y40", "G1 X60 Y40 Q@")
    line = bad_line.splitlines().index("G1 X60 Y40 Q@") + 1
    no_depth = {k: v for k, v in PROCESS.items() if k not in ("depth_of_cut_mm", "teeth")}
    asks = {
        "line": (bad_line.encode(), ENCODING_GCODE, {"process": PROCESS}),
        "missing": (GCODE.encode(), ENCODING_GCODE, {"process": no_depth}),
        "none": (GCODE.encode(), ENCODING_GCODE, {}),
        "typo": (GCODE.encode(), ENCODING_GCODE, {"process": {**no_depth, "depht_of_cut_mm": 1, "teeth": 4}}),
        "range": (GCODE.encode(), ENCODING_GCODE, {"process": dict(PROCESS, depth_of_cut_mm=2000)}),
        "robot": (GCODE.encode(), ENCODING_GCODE, {"process": dict(PROCESS, robot=str(REPO / "adapters" / "robots"
                                                                                      / "kuka_kr270_r2700_ultra"))}),
        "type": (GCODE.encode(), ENCODING_GCODE, {"process": [1, 2]}),
        "utf8": (b"G0 X0 Y0 Z5 (\xff)\n", ENCODING_GCODE, {"process": PROCESS}),
        "apt": (b"GOTO/1,2\n", ENCODING_APT, {"process": PROCESS}),
        "aml": (zip_project(PROJECT), ENCODING_ZIP, {"process": PROCESS}),
        "json": (TASK.read_bytes(), ENCODING_JSON, {"process": PROCESS}),
        "named": (bad_line.encode(), ENCODING_GCODE, {"process": PROCESS, "source_name": "rect v2.nc"}),
        "aml_named": (zip_project(PROJECT), ENCODING_ZIP, {"source_name": "square.aml"}),
        "path_named": (GCODE.encode(), ENCODING_GCODE, {"process": PROCESS, "source_name": "../etc/rect.nc"}),
    }

    def bad(payload, encoding, options):
        try:
            service.client.request(payload, encoding, dict(options, dalpha_step_deg=5), timeout_s=30)
        except ServiceError as exc:
            return exc
        raise AssertionError(f"{encoding} {options} was planned")

    with ThreadPoolExecutor(4) as pool:
        futures = {name: pool.submit(bad, *ask) for name, ask in asks.items()}
        got = {name: f.result(60) for name, f in futures.items()}
    assert {e.code for e in got.values()} == {"BAD_REQUEST"}, {n: (e.code, e.message) for n, e in got.items()}
    assert got["line"].message.startswith(f"payload.nc:{line} = G1 X60 Y40 Q@: cannot read 'Q@'")
    for name in ("missing", "none"):
        assert got[name].message.startswith("options.process.depth_of_cut_mm, options.process.teeth"), name
        assert "payload.nc does not state them" in got[name].message
    assert got["missing"].details["field"] == "options.process.depth_of_cut_mm, options.process.teeth"
    assert "warnings" not in got["missing"].details
    # what the request drew before it failed goes with the error: here the hint at the misspelt key
    assert got["typo"].message.startswith("options.process.depth_of_cut_mm: payload.nc does not state it")
    assert any("depht_of_cut_mm" in w and "did you mean 'depth_of_cut_mm'" in w for w in got["typo"].details["warnings"])
    assert got["range"].message.startswith("options.process.depth_of_cut_mm = 2000: outside the plausible range")
    assert "options.process.robot" in got["robot"].message and "is no robot of this service" in got["robot"].message
    assert "options/process" in got["type"].message  # the request schema: an object
    assert got["utf8"].message.startswith("payload.nc: is not UTF-8 text (byte 13)")
    assert got["apt"].message.startswith("payload.cl")
    for name in ("aml", "json"):
        assert "only toolpath payloads take options.process" in got[name].message, name
        assert got[name].details["field"] == "options.process"
    # the sender's file name in the messages, as its own plan would say them
    assert got["named"].message.startswith(f"rect v2.nc:{line} = G1 X60 Y40 Q@: cannot read 'Q@'")
    assert "only toolpath payloads take options.source_name" in got["aml_named"].message
    assert "options/source_name" in got["path_named"].message  # a name, not a path (the request schema)
    for e in got.values():  # no path of the server in what the client sees
        assert str(REPO) not in e.message and tempfile.gettempdir() not in e.message
    assert len(service.client.workers()) == 2


def test_the_grid_bound_holds_for_a_toolpath_payload(single):
    from stiffmill.plugin.projects import load_project, request_toolpath_options
    from stiffmill.plugin.protocol import ENCODING_GCODE
    from stiffmill.plugin.worker import grid_states

    task = load_project(GCODE.encode(), ENCODING_GCODE, toolpath_options=request_toolpath_options(PROCESS))
    assert grid_states(task, None, 5) == 67 * 73 <= 29_273  # rows per segment every 4 mm of cut
    doc, _ = single.client.request(GCODE.encode(), ENCODING_GCODE, {"dalpha_step_deg": 5, "process": PROCESS},
                                   timeout_s=60)
    assert doc["summary"]["max_deviation_mm"] > 0
    with pytest.raises(ServiceError) as exc:  # rows every 2 mm on the 1 deg grid: 132 x 361 states
        single.client.request(GCODE.encode(), ENCODING_GCODE, {"process": PROCESS, "k_step": 2}, timeout_s=60)
    assert exc.value.code == "BAD_REQUEST" and "k_step = 2, dalpha_step_deg = 1" in exc.value.message
    assert (exc.value.details["states"], exc.value.details["max_states"]) == (grid_states(task, 2, 1), 29_273)
    assert exc.value.details["states"] == 132 * 361


def test_the_request_command_sends_a_toolpath_and_writes_what_plan_writes(service, tmp_path):
    def cli(*args):
        return subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", *args], capture_output=True, text=True,
                              timeout=120)

    nc = tmp_path / "rect.nc"
    nc.write_text(GCODE)
    process = tmp_path / "rect.process.json"  # --process works as for plan: the command line overrides it
    process.write_text(json.dumps(dict(PROCESS, teeth=2, materal="S235JR")))
    args = [*TOOLPATH_ARGS, "--process", str(process), "--dalpha-step-deg", "5"]
    out, local = tmp_path / "out", tmp_path / "local"
    with ThreadPoolExecutor(2) as pool:
        remote = pool.submit(cli, "request", str(nc), *args, "--out", str(out), "--connect", service.endpoint,
                             "--timeout", "60")
        planned = pool.submit(cli, "plan", str(nc), *args, "--out", str(local))
        r, p = remote.result(150), planned.result(150)
    assert r.returncode == 0, r.stderr
    assert p.returncode == 0, p.stderr
    assert "materal: unknown key" in r.stderr  # the process file's warning, said before anything is sent
    # the service's notes are printed as plan prints its own (the unit, what each operation cuts with)
    # the service's notes name the file, as plan's do (request sends its name)
    assert "warning: units: mm (from G21 at rect.nc:" in r.stderr and "warning: units: mm (from G21 at rect.nc:" in p.stderr
    for name in ("joints.csv", "rect.src", "rect.dat"):
        assert (out / name).read_bytes() == (local / name).read_bytes(), name
    assert json.loads((out / "plan.json").read_text())["task"]["process"]["teeth"] == 4
    # a broken toolpath, or a missing option, fails locally with plan's message: exit 2, nothing sent (no service
    # listens on this endpoint: a request would exit 3)
    bad = tmp_path / "bad.nc"
    bad.write_text(GCODE.replace("G1 X60 Y40", "G1 X60 Y40 Q@"))
    nobody = f"tcp/127.0.0.1:{_free_port()}"
    with ThreadPoolExecutor(4) as pool:
        runs = [pool.submit(cli, cmd, str(f), *extra, "--out", str(tmp_path / f"o{i}"),
                            *(["--connect", nobody] if cmd == "request" else []))
                for i, (cmd, f, extra) in enumerate([("request", bad, TOOLPATH_ARGS), ("plan", bad, TOOLPATH_ARGS),
                                                     ("request", nc, TOOLPATH_ARGS[:2]), ("plan", nc, TOOLPATH_ARGS[:2])])]
        (rb, pb, rm, pm) = [f.result(150) for f in runs]
    for a, b in ((rb, pb), (rm, pm)):
        assert a.returncode == b.returncode == 2, (a.stderr, b.stderr)
        assert a.stderr == b.stderr and a.stderr.count("\n") == 1
    assert "bad.nc:9 = G1 X60 Y40 Q@" in rb.stderr and "--depth-mm, --teeth" in rm.stderr
    assert not any((tmp_path / f"o{i}").exists() for i in range(4))


class _FakeQuery:
    def __init__(self):
        self.errors, self.dropped = [], False

    def reply_err(self, payload, encoding=None):
        self.errors.append(json.loads(payload))

    def drop(self):
        self.dropped = True


def _job(rid="req-internal-1"):
    from stiffmill.plugin.service import _Job

    return _Job(_FakeQuery(), rid, b"x", ENCODING_JSON, {}, time.monotonic(), 30.0)


def test_an_internal_error_sends_the_request_id_and_logs_the_details(caplog):
    """What a worker reports as INTERNAL (a traceback with server paths) reaches the log, not the client."""
    import logging
    import multiprocessing as mp

    from stiffmill.plugin.service import PlannerService

    svc = PlannerService(None, workers=1)
    w = svc.workers[0]
    parent, child = mp.Pipe()
    w.conn = parent
    job = _job()
    trace = f'Traceback (most recent call last):\n  File "{REPO}/core/planning/dp.py", line 1\nZeroDivisionError'
    child.send(("error", job.request_id, "INTERNAL", f"ZeroDivisionError: in {REPO}/core/planning/dp.py",
                {"traceback": trace, "pid": 4242}))
    with caplog.at_level(logging.ERROR, logger="stiffmill.plugin.service"):
        w._wait(job)
    (body,) = job.query.errors
    assert body["code"] == "INTERNAL" and "req-internal-1" in body["message"]
    assert body["details"]["request_id"] == "req-internal-1"
    sent = json.dumps(body)
    assert "Traceback" not in sent and "ZeroDivisionError" not in sent and str(REPO) not in sent
    logged = caplog.text
    assert "req-internal-1" in logged and "Traceback" in logged and "4242" in logged
    parent.close()
    child.close()


def test_a_crashed_worker_is_reported_with_its_own_exit_code():
    import multiprocessing as mp

    from stiffmill.plugin.service import PlannerService

    svc = PlannerService(None, workers=1)
    w = svc.workers[0]
    w.spawn = lambda: None  # no replacement process in this test
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe()
    proc = ctx.Process(target=os._exit, args=(3,))  # a worker that dies on its own, with exit code 3
    proc.start()
    child.close()
    w.proc, w.conn, w.pid = proc, parent, proc.pid
    job = _job("crash-1")
    w._wait(job)
    (body,) = job.query.errors
    assert body["code"] == "INTERNAL" and "exit code 3" in body["message"] and body["details"]["exit_code"] == 3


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
        client = PlannerClient(_loopback_config("client", [], [router.endpoint]), discovery_s=2.0)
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


def test_the_shared_key_reaches_a_service_with_room():
    """8 queries at once on stiffmill/plan from a plain Zenoh client, two services of one worker (room for
    5 each) behind a router: Zenoh routes them all to one service; none may come back BUSY."""
    import zenoh

    router = Router()
    services = [_serve_via(router), _serve_via(router)]
    watcher = session = None
    try:
        watcher = _client_via(router, 2)  # both services are up and known at the router
        session = zenoh.open(_loopback_config("client", [], [router.endpoint]))
        payload = TASK.read_bytes()

        def ask(i):
            att = json.dumps({"request_id": f"burst-{i}", "options": {"dalpha_step_deg": 5}})
            out = []
            for r in session.get("stiffmill/plan", payload=payload, encoding=zenoh.Encoding(ENCODING_JSON),
                                 attachment=att, timeout=90):
                if r.ok is not None:
                    out.append(("OK", json.loads(r.ok.attachment.to_bytes())["worker"]))
                else:
                    out.append((json.loads(r.err.payload.to_bytes())["code"], None))
            return out

        start = threading.Barrier(8, timeout=30)
        with ThreadPoolExecutor(8) as pool:
            futures = [pool.submit(lambda i=i: (start.wait(), ask(i))[1]) for i in range(8)]
            answers = [f.result(120) for f in futures]
        assert all(len(a) == 1 for a in answers), answers
        codes = [a[0][0] for a in answers]
        assert codes == ["OK"] * 8, answers
        services_used = {a[0][1].rsplit("-", 1)[0] for a in answers}
        assert len(services_used) == 2, answers  # the burst was shared, through the shared key alone
    finally:
        if session is not None:
            session.close()
        if watcher is not None:
            watcher.close()
        for p in services:
            p.send_signal(signal.SIGTERM)
            try:
                p.wait(20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
        assert router.stop() == 0


def _children_of(pid: int) -> str:
    """The parent pid of a process (the service that owns a planning process), as text."""
    with open(f"/proc/{pid}/stat") as f:
        return f.read().rsplit(")", 1)[1].split()[1]
