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

import numpy as np

from stiffmill.core.errors import InputError
from stiffmill.core.planning.plan import Plan

from .plan_json import plan_json
from .units import m_to_mm, rad_to_deg

__all__ = ["joints_csv", "write_outputs"]


def joints_csv(plan: Plan) -> str:
    """One row per path sample: k, delta-alpha, A1..A6 (deg), state cost and TCP deviation (mm)."""
    p = plan.path
    out = io.StringIO()
    w = csv.writer(out, lineterminator="\n")
    w.writerow(["k", "dalpha_deg", "A1_deg", "A2_deg", "A3_deg", "A4_deg", "A5_deg", "A6_deg", "cost_mm",
                "dx_mm", "dy_mm", "dz_mm"])
    q = rad_to_deg(p.q)
    dev = m_to_mm(p.deviation_m)
    for i in range(p.k.size):
        w.writerow([f"{p.k[i]:.6g}", f"{np.degrees(p.dalpha[i]):.6f}", *(f"{x:.6f}" for x in q[i]),
                    f"{p.cost_mm[i]:.6f}", *(f"{x:.6f}" for x in dev[i])])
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


def plan_files(plan: Plan, name: str = "stiffmill", timings: dict | None = None) -> dict[str, str | bytes]:
    """All outputs of a plan by file name: plan.json, joints.csv, the KRL program, the two pictures."""
    import time

    from .krl import krl_program
    from .plots import costmap_png, deviation_png

    t0 = time.perf_counter()
    src, dat = krl_program(plan, name)
    files: dict[str, str | bytes] = {"joints.csv": joints_csv(plan), f"{name}.src": src, f"{name}.dat": dat,
                                     "costmap.png": costmap_png(plan), "deviation.png": deviation_png(plan)}
    all_timings = dict(timings or {})
    all_timings["output"] = round(time.perf_counter() - t0, 6)
    files["plan.json"] = plan_json(plan, all_timings)
    return files
