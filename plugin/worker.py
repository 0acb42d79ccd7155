"""The planning process behind one worker of the service: it receives jobs on a pipe and plans them.

Run as its own process so that a crash of a native library ends one request, not the service. Messages
from the service: ``("plan", request_id, payload, encoding, options, workdir, max_states)`` or ``("stop",)``;
``workdir`` is an empty folder the service made for this request and removes when the request ends (also
when this process is killed). Messages back: ``("progress", request_id, stage, fraction)``,
``("done", request_id, body, planning_s, compute_s)`` (the plan document or the zipped output files, see
:func:`plan_request`; compute_s: import, planning and the body together), ``("error", request_id, code, message, details)``. For INTERNAL, ``details`` holds the
traceback for the service's log; the service never sends it to the client.
"""
from __future__ import annotations

import math
import os
import time
import traceback

from stiffmill.adapters.units import deg_to_rad, rad_to_deg

__all__ = ["worker_main", "plan_request", "grid_states", "DEFAULT_MAX_STATES"]

DEFAULT_MAX_STATES = 2_000_000


def grid_states(task, k_step: float | None, dalpha_step_deg: float) -> int:
    """How many (k, delta-alpha) states the planner's grid holds: (k_max/k_step + 1) x (range/step + 1)
    (``k_step`` None: the product's default).

    Computed without building the grid; steps that do not divide their range into whole steps raise
    :class:`~stiffmill.core.errors.InputError` (as the planner would, after allocating). On a toolpath
    the rows are counted per segment (each gets whole steps).
    """
    from stiffmill.core.errors import InputError
    from stiffmill.core.product import ProductModel

    if k_step is None:
        k_step = task.product.default_k_step

    for name, v in (("k_step", k_step), ("dalpha_step_deg", dalpha_step_deg)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise InputError(f"options.{name}", v, "must be a finite number > 0")
    k_max = float(task.product.k_max)
    lo, hi = task.process.frame_constraints.dalpha_bounds
    nk = k_max / k_step
    na = (hi - lo) / float(deg_to_rad(dalpha_step_deg))
    if not (math.isfinite(nk) and math.isfinite(na)) or nk > 1e15 or na > 1e15:
        return 2 ** 63  # beyond any limit
    if not isinstance(task.product, ProductModel):  # a toolpath: the planner's own rows (counted, not built, when absurd)
        nk = float(task.product.k_grid(k_step).size - 1) if nk < 1e7 else nk + task.product.n
    elif abs(nk - round(nk)) > 1e-9:
        raise InputError("options.k_step", k_step, f"does not divide n*l = {k_max:g} into whole steps")
    if hi > lo and (abs(na - round(na)) > 1e-6 or round(na) < 1):
        raise InputError("options.dalpha_step_deg", dalpha_step_deg,
                         f"does not divide the delta-alpha range [{float(rad_to_deg(lo)):.9g}, {float(rad_to_deg(hi)):.9g}] deg "
                         "into whole steps")
    return (int(round(nk)) + 1) * (int(round(na)) + 1)


def _with_warnings(details: dict, exc: Exception) -> dict:
    """A BAD_REQUEST's details with the warnings the request had drawn before it failed (``warnings``)."""
    w = getattr(exc, "request_warnings", ())
    return {**details, "warnings": list(w)} if w else details


def plan_request(payload: bytes, encoding: str, options: dict, progress=None, workdir=None,
                 max_states: int = DEFAULT_MAX_STATES) -> tuple[bytes, float]:
    """Plan one request: (reply body, planning seconds). The body is the plan document as JSON, or with
    ``options.reply = "files"`` all output files of ``stiffmill plan`` zipped (KRL program named
    ``options.program_name``).

    A toolpath payload (``text/x-apt``, ``text/x-gcode``, ``text/csv``) is built with ``options.process``
    (a ``stiffmill.process/1`` document: depth of cut, teeth, part frame, ...) and its task is named
    ``options.program_name`` where given (as ``stiffmill plan`` names it after the file), else "payload";
    other payloads take no ``options.process``.

    Raises InputError (bad project or options: BAD_REQUEST), ServiceError or PlanningError.
    """
    from dataclasses import replace

    from stiffmill.adapters.outputs import pack_files, plan_files
    from stiffmill.adapters.plan_json import plan_json_text
    from stiffmill.core.planning.plan import PlanOptions, plan_task
    from stiffmill.core.errors import StiffmillError
    from stiffmill.core.planning.rmp import ValidityThresholds

    from .projects import load_project, project_kind, request_toolpath_options, with_compliance_units
    from .protocol import ServiceError

    warnings: list[str] = []
    o = dict(options)
    process = o.pop("process", None)
    program = o.pop("program_name", None)
    source_name = o.pop("source_name", None)
    toolpath = project_kind("", encoding) == "toolpath"
    for key, given in (("process", process), ("source_name", source_name)):
        if given is not None and not toolpath:
            raise ServiceError("BAD_REQUEST", f"options.{key}: only toolpath payloads take options.{key} (text/x-apt, "
                                              f"text/x-gcode, text/csv), not {encoding}", {"field": f"options.{key}"})
    try:
        toolpath_options = request_toolpath_options(process, warnings) if toolpath else None
        task = load_project(payload, encoding, workdir=workdir, warnings=warnings, toolpath_options=toolpath_options,
                            source_name=source_name)
    except StiffmillError as exc:  # the warnings so far explain it (a misspelt key of options.process)
        exc.request_warnings = tuple(warnings)  # type: ignore[attr-defined]
        raise
    if toolpath and program:
        task = replace(task, name=program)
    cfg = task.configuration
    task = with_compliance_units(task, o.pop("compliance_units", None), "options.compliance_units")
    placement = o.pop("placement", None)
    if placement is not None:  # one candidate of a placement search: the part moved (stiffmill place)
        from stiffmill.core.placement import placed

        from .placement import placement_from_option

        task = placed(task, placement_from_option(placement))
    cfg = o.pop("configuration", cfg)
    reply = o.pop("reply", "plan")
    program = program or "stiffmill"
    o.pop("timeout_s", None)
    # as sent: ValidityThresholds checks them (a string "false" is no switch, null no clearance)
    thresholds = ValidityThresholds(clearance_mm=o.pop("clearance_mm", ValidityThresholds.clearance_mm),
                                    collisions=o.pop("collisions", True))
    opts = PlanOptions(**o, thresholds=thresholds)
    states = grid_states(task, opts.k_step, opts.dalpha_step_deg)
    if states > max_states:
        shown = f"{states:,}" if states < 2 ** 63 else "more than 10^15"
        k_step = task.product.default_k_step if opts.k_step is None else opts.k_step
        raise ServiceError("BAD_REQUEST", f"the grid of k_step = {k_step:g}, dalpha_step_deg = "
                                          f"{opts.dalpha_step_deg:g} has {shown} states, over this service's limit "
                                          f"of {max_states:,}; use coarser steps",
                           {"field": "options", "states": min(states, 2 ** 63), "max_states": max_states})
    plan = plan_task(task, cfg, opts, progress)
    if reply == "files":
        return pack_files(plan_files(plan, program, warnings=warnings)), plan.planning_time_s
    if reply == "summary":  # the figures only (a placement search's candidate)
        import json

        from stiffmill.adapters.plan_json import plan_summary

        from stiffmill.core.placement import placement_objective

        value = placement_objective(plan.path, opts.objective)
        return json.dumps({"summary": plan_summary(plan), "objective": value if math.isfinite(value) else None},
                          allow_nan=False).encode(), plan.planning_time_s
    return plan_json_text(plan, warnings=warnings).encode(), plan.planning_time_s


def worker_main(conn) -> None:
    """The loop of a worker process (a multiprocessing target)."""
    from stiffmill.aml.errors import AmlError
    from stiffmill.core.errors import InputError, PlanningError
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
        _, rid, payload, encoding, options, workdir, max_states = msg
        t0 = time.perf_counter()
        try:
            doc, seconds = plan_request(payload, encoding, options,
                                        lambda stage, fraction: conn.send(("progress", rid, stage, fraction)),
                                        workdir, max_states)
            conn.send(("done", rid, doc, seconds, time.perf_counter() - t0))
        except ServiceError as exc:
            conn.send(("error", rid, exc.code, exc.message, exc.details))
        except AmlError as exc:
            conn.send(("error", rid, "BAD_REQUEST", str(exc), _with_warnings({"problems": [str(p) for p in exc.problems]},
                                                                               exc)))
        except InputError as exc:
            conn.send(("error", rid, "BAD_REQUEST", str(exc), _with_warnings({"field": str(exc.field)}, exc)))
        except PlanningError as exc:
            conn.send(("error", rid, "UNREACHABLE", str(exc), planning_error_details(exc)))
        except Exception as exc:  # a bug must answer INTERNAL, not kill the worker
            conn.send(("error", rid, "INTERNAL", f"{type(exc).__name__}: {exc}",
                       {"traceback": traceback.format_exc(limit=8), "pid": os.getpid()}))
