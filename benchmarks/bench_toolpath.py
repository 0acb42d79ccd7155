"""A CAM toolpath planned end to end at CAM scale: time and peak memory against the number of points.

The real NX CL file (``../shared/toolpaths/apt_project2_inch.cl``: 15 operations, 10,585 GOTOs, 26.5 m of
cut) is cut to its first 1k, 3k and all of its points (whole segments, the last one shortened), and each
is planned by ``stiffmill plan`` in its own process (so that peak RSS is that plan's): DP, mean
deviation, delta-alpha at 1 deg. Printed per size: points, cut length, wall time (import + plan +
outputs; the median of ``--repeat`` runs, the machine's noise is +-0.5 s) and peak RSS, the stages (cost
map, planning, evaluation), and the slope of time against points (linear in path length, not
quadratic). Then the planning resolution: the whole program planned with rows every 1, 2, 4 and 8 mm
(``--k-steps``), the exact mean deviation of each plan (evaluated at every CL point) and its time; and
the default coarse evaluation (rows every 4 mm, state cost exact every 12 deg) against exact evaluation
(0.5 mm rows, every 1 deg) on the first 1k points.

    python benchmarks/bench_toolpath.py [--sizes 1000,3000,0] [--repeat 3] [--k-steps 1,2,4,8]
                                        [--part-frame 1250,-50,0,0,0,0]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CL = Path(__file__).resolve().parents[2] / "shared" / "toolpaths" / "apt_project2_inch.cl"
ARGS = ["--depth-mm", "1", "--teeth", "4", "--spindle-rpm", "8000"]


def first_points(n: int, out: Path) -> Path:
    """The CL file cut after its n-th GOTO (0: all): a valid CL file of the same operations."""
    if n <= 0:
        return CL
    lines, gotos = [], 0
    for line in CL.read_text().splitlines():
        lines.append(line)
        if line.startswith("GOTO/"):
            gotos += 1
            if gotos >= n:
                break
    lines.append("END-OF-PATH")
    p = out / f"first_{n}.cl"
    p.write_text("\n".join(lines) + "\n")
    return p


def plan(path: Path, out: Path, part_frame: str, extra=()) -> dict:
    """``stiffmill plan`` of ``path`` in its own process: wall time, peak RSS (os.wait4's rusage of that
    process: the larger of its own and its pictures' child's) and plan.json."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen([sys.executable, "-m", "stiffmill.plugin.cli", "plan", str(path), "--part-frame",
                                 part_frame, *ARGS, *extra, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            err.seek(0)
            raise SystemExit(f"plan failed: {err.read().decode()[-2000:]}")
    doc = json.loads((out / "plan.json").read_text())
    return {"wall_s": wall, "rss_mb": usage.ru_maxrss / 1024, "doc": doc}


def main(sizes: list[int], part_frame: str, repeat: int, k_steps: list[float]) -> None:
    if not CL.is_file():
        raise SystemExit(f"{CL} is not there (the shared data of the workplace); nothing to measure")
    rows = []
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        for n in sizes:
            src = first_points(n, tmp)
            runs = [plan(src, tmp / f"out_{n}_{r}", part_frame) for r in range(repeat)]
            walls = sorted(r["wall_s"] for r in runs)
            r = min(runs, key=lambda x: abs(x["wall_s"] - walls[len(walls) // 2]))  # the median run
            doc = r["doc"]
            tp = doc["task"]["toolpath"]
            t = doc["timings"]
            length = tp["segments"][-1]["k_to"]
            rss = max(x["rss_mb"] for x in runs)
            rows.append((tp["points"], length, r["wall_s"], rss))
            print(f"{tp['points']:6d} points, {length / 1e3:6.2f} m of cut, {len(tp['operations'])} operations: "
                  f"wall {r['wall_s']:6.2f} s (median of {repeat}: {', '.join(f'{w:.2f}' for w in walls)}), "
                  f"peak RSS {rss:7.0f} MB | import {t.get('import', 0):.2f} s, cost map {t['cost_map']:.2f} s, "
                  f"planning {t['planning']:.2f} s, evaluation {t['evaluation']:.2f} s; "
                  f"mean deviation {doc['summary']['mean_deviation_mm']:.4f} mm", flush=True)
        if len(rows) >= 2:
            (p0, _, w0, _), (p1, _, w1, _) = rows[0], rows[-1]
            print(f"slope {(w1 - w0) / (p1 - p0) * 1e3:.3f} s per 1k points between {p0} and {p1} points "
                  f"(time ratio {w1 / w0:.2f} for a point ratio {p1 / p0:.2f})")
        if k_steps:
            print("planning resolution, the whole program (each plan evaluated exactly at every CL point):")
            by_step = {}
            for ks in k_steps:
                r = plan(CL, tmp / f"ks_{ks:g}", part_frame, ["--k-step", f"{ks:g}"])
                sm, t = r["doc"]["summary"], r["doc"]["timings"]
                by_step[ks] = sm["mean_deviation_mm"]
                print(f"  rows every {ks:g} mm: mean deviation {sm['mean_deviation_mm']:.6f} mm, max "
                      f"{sm['max_deviation_mm']:.6f} mm; wall {r['wall_s']:.2f} s (cost map {t['cost_map']:.2f} s, "
                      f"planning {t['planning']:.2f} s)", flush=True)
            lo, hi = min(by_step.values()), max(by_step.values())
            print(f"  the plans' mean deviations span {(hi - lo) / lo * 100:.4f} % of the least")
        src = first_points(1000, tmp)
        coarse = plan(src, tmp / "coarse", part_frame)
        fine = plan(src, tmp / "fine", part_frame, ["--k-step", "0.5", "--exact-dalpha-step-deg", "1"])
        for name, r in (("default (4 mm rows, exact every 12 deg)", coarse), ("exact (0.5 mm rows, every 1 deg)", fine)):
            sm = r["doc"]["summary"]
            print(f"first 1k points, {name}: wall {r['wall_s']:.2f} s; planned path (evaluated exactly at every CL "
                  f"point) mean {sm['mean_deviation_mm']:.5f} mm, max {sm['max_deviation_mm']:.5f} mm")
        a, b = coarse["doc"]["summary"]["mean_deviation_mm"], fine["doc"]["summary"]["mean_deviation_mm"]
        print(f"the default plan's mean deviation is {(a - b) / b * 100:+.3f} % of the exact grid's")


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="1000,3000,0", help="GOTOs of the file to plan, 0 for all")
    p.add_argument("--repeat", type=int, default=3, help="runs per size (the median is printed)")
    p.add_argument("--k-steps", default="1,2,4,8", help="row spacings (mm) to plan the whole program at; '' for none")
    p.add_argument("--part-frame", default="1250,-50,0,0,0,0")
    a = p.parse_args()
    main([int(x) for x in a.sizes.split(",")], a.part_frame, max(1, a.repeat),
         [float(x) for x in a.k_steps.split(",") if x.strip()])
