"""Write a plan's output files into a folder, all or nothing.

Every file is first written into a temporary folder next to the target; only when all are complete are
they moved into place (each move atomic), so an existing output is never left half-overwritten.
"""
from __future__ import annotations

import csv
import io
import os
import shutil
import tempfile
from pathlib import Path

from stiffmill.core.errors import InputError
from stiffmill.core.planning.plan import Plan

from .plan_json import plan_json

__all__ = ["joints_csv", "write_outputs", "files_from_document", "plan_files"]


def joints_csv(doc: dict) -> str:
    """One row per path sample of a plan document: k, delta-alpha, A1..A6 (deg), state cost and deviation (mm)."""
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["k", "dalpha_deg", "A1_deg", "A2_deg", "A3_deg", "A4_deg", "A5_deg", "A6_deg", "cost_mm",
                "dx_mm", "dy_mm", "dz_mm"])

    def f(x):
        return "" if x is None else f"{x:.6f}"

    for (k, a), q, c, d in zip(doc["rmp_path"], doc["joint_path_deg"], doc["state_cost_mm"], doc["tcp_deviation_mm"]):
        w.writerow([f"{k:.6g}", f(a), *(f(x) for x in q), f(c), *(f(x) for x in d)])
    return out.getvalue()


def write_outputs(files: dict[str, str | bytes], out_dir: str | Path) -> list[Path]:
    """Write ``{name: content}`` into ``out_dir`` (created if needed), all or nothing."""
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError("--out", str(out), "exists and is not a folder")
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".stiffmill-", dir=out))
    try:
        for name, content in files.items():
            if Path(name).name != name:
                raise InputError("output name", name, "must be a plain file name")
            mode = "wb" if isinstance(content, bytes) else "w"
            with open(tmp / name, mode, **({} if mode == "wb" else {"encoding": "utf-8", "newline": ""})) as f:
                f.write(content)
                f.flush()
                os.fsync(f.fileno())
        written = []
        for name in files:
            os.replace(tmp / name, out / name)
            written.append(out / name)
        return written
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def files_from_document(doc: dict, name: str = "stiffmill") -> dict[str, str | bytes]:
    """All outputs of a plan document by file name: plan.json, joints.csv, the KRL program, the pictures.

    The same for a local plan and for one received from the planner service.
    """
    from .krl import krl_program
    from .plots import costmap_png, deviation_png

    src, dat = krl_program(doc, name)
    files: dict[str, str | bytes] = {"plan.json": plan_json(doc), "joints.csv": joints_csv(doc),
                                     f"{name}.src": src, f"{name}.dat": dat, "deviation.png": deviation_png(doc)}
    if "cost_map" in doc:
        files["costmap.png"] = costmap_png(doc)
    return files


def plan_files(plan: Plan, name: str = "stiffmill", timings: dict | None = None,
               warnings: list[str] | None = None) -> dict[str, str | bytes]:
    """All outputs of a local plan by file name (see :func:`files_from_document`); ``warnings`` of the
    import are recorded in plan.json."""
    from .plan_json import plan_to_dict

    return files_from_document(plan_to_dict(plan, timings, include_cost_map=True, warnings=warnings), name)
