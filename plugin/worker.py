"""The planning process behind one worker of the service: it receives jobs on a pipe and plans them.

Run as its own process so that a crash of a native library ends one request, not the service. Messages
from the service: ``("plan", request_id, payload, encoding, options)`` or ``("stop",)``. Messages back:
``("progress", request_id, stage, fraction)``, ``("done", request_id, plan_json_bytes, planning_s, compute_s)``
(compute_s: import, planning and the document together),
``("error", request_id, code, message, details)``.
"""
from __future__ import annotations

import os
import time
import traceback
from dataclasses import replace

__all__ = ["worker_main", "plan_request"]


def plan_request(payload: bytes, encoding: str, options: dict, progress=None) -> tuple[bytes, float]:
    """Plan one request: (plan document as JSON bytes, planning seconds). Raises ServiceError/PlanningError."""
    from stiffmill.adapters.plan_json import plan_json, plan_to_dict
    from stiffmill.core.errors import InputError
    from stiffmill.core.planning.plan import PlanOptions, plan_task

    from .protocol import ServiceError, load_project

    task, cfg = load_project(payload, encoding)
    o = dict(options)
    if "compliance_units" in o:
        res = task.resource
        comp = res.compliance.with_units(o.pop("compliance_units"), "options.compliance_units")
        task = replace(task, resource=replace(res, compliance=comp))
    cfg = o.pop("configuration", cfg)
    include_map = bool(o.pop("include_cost_map", False))
    o.pop("timeout_s", None)
    try:
        opts = PlanOptions(**o)
    except InputError as exc:
        raise ServiceError("BAD_REQUEST", str(exc), {"field": exc.field}) from None
    plan = plan_task(task, cfg, opts, progress)
    return plan_json(plan_to_dict(plan, include_cost_map=include_map)).encode(), plan.planning_time_s


def worker_main(conn) -> None:
    """The loop of a worker process (a multiprocessing target)."""
    from stiffmill.core.errors import PlanningError
    from stiffmill.core.planning.trrt import die_with_parent

    die_with_parent()
    try:
        os.setpgid(0, 0)  # its own process group: the service ends it together with its T-RRT children
    except OSError:
        pass

    from .protocol import ServiceError, planning_error_details

    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg[0] == "stop":
            return
        _, rid, payload, encoding, options = msg
        t0 = time.perf_counter()
        try:
            doc, seconds = plan_request(payload, encoding, options,
                                        lambda stage, fraction: conn.send(("progress", rid, stage, fraction)))
            conn.send(("done", rid, doc, seconds, time.perf_counter() - t0))
        except ServiceError as exc:
            conn.send(("error", rid, exc.code, exc.message, exc.details))
        except PlanningError as exc:
            conn.send(("error", rid, "UNREACHABLE", str(exc), planning_error_details(exc)))
        except Exception as exc:  # a bug must answer INTERNAL, not kill the worker
            conn.send(("error", rid, "INTERNAL", f"{type(exc).__name__}: {exc}",
                       {"traceback": traceback.format_exc(limit=5), "pid": os.getpid()}))
