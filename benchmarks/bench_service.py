"""The planner service over Zenoh on loopback: its overhead over the plan itself, and batch throughput.

Starts `stiffmill serve` processes on 127.0.0.1 (multicast and gossip scouting off), sends the bundled
example, and prints: the round trip per request, the worker's own compute time (import + plan + document)
and their difference (target: median overhead < 5 ms); the wall time of the commands a user runs,
`stiffmill request` against `stiffmill plan`, each writing all outputs (target: request <= plan + 0.5 s);
then the time for a batch of plans with 1 and 2 workers on this machine.

    python benchmarks/bench_service.py [--requests 20] [--batch 8] [--commands 3]
"""
from __future__ import annotations

import argparse
import json
import signal
import socket
import statistics
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from stiffmill.plugin.client import PlannerClient
from stiffmill.plugin.protocol import ENCODING_ZIP, zip_project
from stiffmill.plugin.zconfig import zenoh_config

PROJECT = Path(__file__).resolve().parents[1] / "examples" / "square" / "square.aml"


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start(workers: int):
    ep = f"tcp/127.0.0.1:{_port()}"
    proc = subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "serve", "--listen", ep, "--workers",
                             str(workers), "--queue", "16"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            client = PlannerClient(zenoh_config("client", [], [ep]), discovery_s=2.0)
        except Exception:
            time.sleep(0.3)
            continue
        if len(client.workers()) == workers:
            return proc, client
        client.close()
        time.sleep(0.3)
    proc.kill()
    raise RuntimeError("service did not start")


def stop(proc, client):
    client.close()
    proc.send_signal(signal.SIGTERM)
    proc.wait(30)


def _wall(args: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "stiffmill.plugin.cli", *args], check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=300)
    return time.perf_counter() - t0


def commands(runs: int, out: Path) -> None:
    """`stiffmill request` (to a warm one-worker service) against `stiffmill plan`, alternating."""
    proc, client = start(1)
    ep = proc.args[proc.args.index("--listen") + 1]
    try:
        _wall(["request", str(PROJECT), "--connect", ep, "--out", str(out / "warm")])
        local, remote = [], []
        for i in range(runs):
            local.append(_wall(["plan", str(PROJECT), "--out", str(out / f"plan{i}")]))
            remote.append(_wall(["request", str(PROJECT), "--connect", ep, "--out", str(out / f"request{i}")]))
    finally:
        stop(proc, client)
    lm, rm = statistics.median(local), statistics.median(remote)
    print(f"commands, {runs} runs each, wall time with all outputs written: stiffmill plan median {lm:.2f} s "
          f"(min {min(local):.2f}), stiffmill request median {rm:.2f} s (min {min(remote):.2f}); request - plan "
          f"{rm - lm:+.2f} s (target <= +0.50 s)")


def main(requests: int, batch: int) -> None:
    payload = zip_project(PROJECT)
    options = {"planner": "dp", "objective": "mean"}
    proc, client = start(1)
    try:
        client.request(payload, ENCODING_ZIP, options, timeout_s=60)  # warm-up
        rtt, compute, decode, size = [], [], [], 0
        for _ in range(requests):
            t0 = time.perf_counter()
            body, meta = client.request(payload, ENCODING_ZIP, options, timeout_s=60, decode=False)
            rtt.append(time.perf_counter() - t0)
            compute.append(meta["compute_time_s"])
            t1 = time.perf_counter()
            json.loads(body)
            decode.append(time.perf_counter() - t1)
            size = len(body)
        over = [(r - c) * 1e3 for r, c in zip(rtt, compute)] or [float("nan")]
        rtt, compute, decode = rtt or [float("nan")], compute or [float("nan")], decode or [float("nan")]
        print(f"{requests} sequential requests (payload {len(payload)} bytes zipped, reply {size} bytes, DP mean): "
              f"round trip median {statistics.median(rtt) * 1e3:.1f} ms, worker compute (import + plan + document) median "
              f"{statistics.median(compute) * 1e3:.1f} ms; service overhead median {statistics.median(over):.2f} ms "
              f"(min {min(over):.2f}, max {max(over):.2f}; target < 5 ms); the client's JSON decoding adds "
              f"{statistics.median(decode) * 1e3:.2f} ms")
        t0 = time.perf_counter()
        with ThreadPoolExecutor(batch) as pool:
            list(pool.map(lambda _: client.request(payload, ENCODING_ZIP, options, timeout_s=120), range(batch)))
        one = time.perf_counter() - t0
    finally:
        stop(proc, client)
    proc, client = start(2)
    try:
        client.request(payload, ENCODING_ZIP, options, timeout_s=60)
        t0 = time.perf_counter()
        with ThreadPoolExecutor(batch) as pool:
            metas = list(pool.map(lambda _: client.request(payload, ENCODING_ZIP, options, timeout_s=120)[1], range(batch)))
        two = time.perf_counter() - t0
        used = {m["worker"] for m in metas}
    finally:
        stop(proc, client)
    print(f"batch of {batch} plans: 1 worker {one:.2f} s ({batch / one:.2f} plans/s), 2 workers {two:.2f} s "
          f"({batch / two:.2f} plans/s, {len(used)} workers used); speed-up {one / two:.2f}x on this 2-core machine")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--requests", type=int, default=20)
    p.add_argument("--batch", type=int, default=8)
    p.add_argument("--commands", type=int, default=3, help="runs of each command (0: skip)")
    a = p.parse_args()
    if a.commands:
        import tempfile

        with tempfile.TemporaryDirectory() as d:
            commands(a.commands, Path(d))
    main(a.requests, a.batch)
