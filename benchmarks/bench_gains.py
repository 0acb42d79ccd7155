"""When does stiffness planning pay? Gains of the planned delta-alpha over the best constant spindle heading.

Table 1 -- five shapes (the paper's 86 mm square, a 150 x 60 mm rectangle, a 100 mm equilateral triangle,
a 400 mm straight line, the square on a face tilted 30 deg about the world x axis), each planned with every
objective of ``OBJECTIVES`` (planner "dp"). For each plan: total max/mean, contour mean/max, depth
mean/max, process-part mean and mechanical work; the two baselines (delta-alpha = 0 and constant
headings); and the gain (%) of the plan in each measure against the best constant heading *in that
measure*. The best constant heading per measure is found by an exact scan over headings (coarse, refined
to 1 deg around the best of each measure) joined with the constant headings ``plan_task`` picked itself.

Table 2 -- force sweep on the square and the rectangle: from a 0.2 mm finishing slot to a ~2 kN
roughing slot, the gain of the "mean", "contour" and "process" plans over the best constant heading in
their own measure and in the total mean deviation, and the absolute process part (mm).

    python benchmarks/bench_gains.py [--quick]

``--quick`` plans on a 2 deg / 2 k grid, scans headings coarser and sweeps three force levels only.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from stiffmill.adapters.task_files import load_task
from stiffmill.core.product import Edge, ProductModel
from stiffmill.core.planning import PlanOptions, RmpSpace, ValidityThresholds, evaluate_grid, evaluate_path, \
    invalid_k_ranges, plan_task
from stiffmill.core.planning.objectives import OBJECTIVES
from stiffmill.core.planning.path import constant_heading_samples

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "square" / "task.json"

# measure key -> (label, how to read it off an EvaluatedPath)
MEASURES = {
    "tot_max": ("tot max", lambda p: p.max_deviation_mm),
    "tot_mean": ("tot mean", lambda p: p.mean_deviation_mm),
    "cont_mean": ("cont mean", lambda p: p.figure("contour", "mean")),
    "cont_max": ("cont max", lambda p: p.figure("contour", "max")),
    "dep_mean": ("dep mean", lambda p: p.figure("depth", "mean")),
    "dep_max": ("dep max", lambda p: p.figure("depth", "max")),
    "proc_mean": ("proc mean", lambda p: p.figure("process", "mean")),
    "work": ("mech work", lambda p: p.mechanical_work),
}
# the measure each objective minimises (EvaluatedPath.objective_value)
OWN = {"mechanical-work": "work", "mean": "tot_mean", "max": "tot_max", "contour": "cont_mean",
       "depth": "dep_mean", "process": "proc_mean"}
SWEEP_OBJECTIVES = ("mean", "contour", "process")
TOL_PCT = 0.05  # a plan worse than the constant heading by more than this (in %) in its own measure is flagged

problems: list[str] = []


def pct(ref: float, val: float) -> float:
    if not (np.isfinite(ref) and np.isfinite(val)) or ref == 0:
        return float("nan")
    return (ref - val) / ref * 100.0


def measures(path) -> dict:
    return {key: float(f(path)) for key, (_, f) in MEASURES.items()}


def fmt(x: float, width: int = 9, digits: int = 3) -> str:
    return f"{'-':>{width}}" if x is None or not np.isfinite(x) else f"{x:{width}.{digits}f}"


def fpct(x: float, width: int = 9) -> str:
    return f"{'-':>{width}}" if x is None or not np.isfinite(x) else f"{x:+{width}.1f}"


# ----------------------------------------------------------------------------------------------- shapes

def polygon(points, z_dir, name_prefix: str, l: float = 100.0) -> ProductModel:
    """A closed polygon through ``points`` (m), tool pointing along ``z_dir``."""
    pts = [np.asarray(p, dtype=float) for p in points]
    edges = []
    for i, a in enumerate(pts):
        b = pts[(i + 1) % len(pts)]
        edges.append(Edge(a, b, np.asarray(z_dir, dtype=float), name=f"{name_prefix}{i + 1}"))
    return ProductModel(tuple(edges), l=l)


def square_centre(product: ProductModel) -> np.ndarray:
    return np.mean([e.start for e in product.edges], axis=0)


def line_product(length_m: float, centre: np.ndarray, tool_dir) -> ProductModel:
    a = centre + np.array([0.0, -length_m / 2, 0.0])
    b = centre + np.array([0.0, length_m / 2, 0.0])
    return ProductModel((Edge(a, b, np.asarray(tool_dir, dtype=float), name="line"),), l=100.0)


def shapes(task, configuration, opts_grid) -> list[tuple[str, object]]:
    base = task.product
    c = square_centre(base)  # (1.300, 0.000, 0.099)
    down = base.edges[0].tool_dir
    out = [("square 86 mm (example)", task)]

    w, h = 0.150, 0.060
    rect = polygon([c + [-w / 2, -h / 2, 0], c + [w / 2, -h / 2, 0], c + [w / 2, h / 2, 0], c + [-w / 2, h / 2, 0]],
                   down, "R")
    out.append(("rectangle 150 x 60 mm", replace(task, product=rect, name="rectangle 150 x 60 mm")))

    s = 0.100
    r_in = s / (2 * math.sqrt(3))  # centroid to side
    tri = polygon([c + [-s / 2, -r_in, 0], c + [s / 2, -r_in, 0], c + [0, 2 * r_in, 0]], down, "T")
    out.append(("triangle 100 mm (60 deg)", replace(task, product=tri, name="triangle 100 mm")))

    # the long line: shorten until every k has a valid state (and the plan exists)
    for length in (0.400, 0.350, 0.300, 0.250, 0.200):
        cand = replace(task, product=line_product(length, c, down), name=f"line {length * 1e3:.0f} mm")
        space = RmpSpace(cand, configuration, ValidityThresholds())
        grid = evaluate_grid(space, 2.0, 5.0)
        dead = invalid_k_ranges(grid)
        if not dead:
            out.append((f"line {length * 1e3:.0f} mm along y (x = 1.30)", cand))
            break
        print(f"  line {length * 1e3:.0f} mm: no valid state at k {dead} -> shortening")
    else:
        problems.append("the straight line has k without valid states even at 200 mm; left out")

    ang = math.radians(30.0)
    ex = np.array([1.0, 0.0, 0.0])
    ey = np.array([0.0, math.cos(ang), math.sin(ang)])       # Rx(30) y
    n_out = np.array([0.0, -math.sin(ang), math.cos(ang)])   # Rx(30) z: the face's outward normal
    half = 0.043
    tilted = polygon([c + half * (-ex - ey), c + half * (ex - ey), c + half * (ex + ey), c + half * (-ex + ey)],
                     -n_out, "S")
    out.append(("square 86 mm on a face tilted 30 deg about x", replace(task, product=tilted, name="tilted square")))
    return out


# ------------------------------------------------------------------------------- constant-heading scan

def heading_scan(task, configuration, k_step: float, coarse_deg: float) -> dict:
    """Exact evaluation of constant headings: coarse grid, then 1 deg around the best of each measure.

    Returns {measure: (best value, heading deg)} over the valid constant-heading motions, plus the count.
    """
    space = RmpSpace(task, configuration, ValidityThresholds())
    k = task.product.k_grid(k_step)
    lo, hi = np.degrees(space.bounds[1])
    cache: dict[int, dict | None] = {}

    def at(deg: float):
        key = int(round(deg))
        if key < lo - 1e-9 or key > hi + 1e-9:
            return None
        if key not in cache:
            p = evaluate_path(space, *constant_heading_samples(space, k, math.radians(key)))
            cache[key] = measures(p) if p.valid else None
        return cache[key]

    full = hi - lo >= 360 - 1e-9
    coarse = np.arange(lo, hi if full else hi + 1e-9, coarse_deg)
    for d in coarse:
        at(d)
    step = int(round(coarse_deg))
    for key in MEASURES:
        valid = {h: m for h, m in cache.items() if m is not None}
        if not valid:
            break
        best_h = min(valid, key=lambda h: valid[h][key])
        for dd in range(-step + 1, step):
            h = best_h + dd
            if full:  # wrap into [lo, hi)
                h = int(round(lo + (h - lo) % 360))
            at(h)
    valid = {h: m for h, m in cache.items() if m is not None}
    best = {}
    for key in MEASURES:
        if valid:
            h = min(valid, key=lambda hh: valid[hh][key])
            best[key] = (valid[h][key], float(h))
        else:
            best[key] = (float("nan"), float("nan"))
    return {"best": best, "evaluated": len(cache), "valid": len(valid)}


# ---------------------------------------------------------------------------------------------- planning

def run_plan(task, configuration, objective, opts_kw):
    t0 = time.perf_counter()
    try:
        plan = plan_task(task, configuration, PlanOptions(objective=objective, **opts_kw))
    except Exception as exc:  # noqa: BLE001 -- report and go on with the other plans
        wall = time.perf_counter() - t0
        problems.append(f"{task.name} / {objective}: plan_task raised {type(exc).__name__}: {exc}")
        return None, wall
    return plan, time.perf_counter() - t0


def constant_refs(plans: dict, scan: dict | None) -> dict:
    """Best constant-heading value of each measure: min over plan_task's picks and the scan."""
    refs = {}
    for key in MEASURES:
        cands = []
        for obj, plan in plans.items():
            if plan is None:
                continue
            ch = plan.baselines.get("constant_heading")
            if ch is not None and ch.valid:
                cands.append((measures(ch)[key], plan.constant_heading_deg, f"plan_task[{obj}]"))
        if scan is not None and np.isfinite(scan["best"][key][0]):
            cands.append((scan["best"][key][0], scan["best"][key][1], "scan"))
        refs[key] = min(cands, key=lambda c: c[0]) if cands else (float("nan"), float("nan"), "none")
    return refs


COLS = ("tot_max", "tot_mean", "cont_mean", "cont_max", "dep_mean", "dep_max", "proc_mean", "work")


def table1(shape_name, task, configuration, opts_kw, coarse_deg, timings):
    print()
    print("=" * 132)
    print(f"Table 1 -- {shape_name}: {task.product.n} edge{'s' if task.product.n != 1 else ''}, "
          f"{sum(e.length for e in task.product.edges) * 1e3:.0f} mm, k 0..{task.product.k_max:g}, "
          f"|F| = {task.process.force_magnitude_n:.0f} N")
    print("=" * 132)
    plans, walls = {}, {}
    for obj in OBJECTIVES:
        plans[obj], walls[obj] = run_plan(task, configuration, obj, opts_kw)
        timings.append((f"{shape_name} / {obj}", walls[obj]))
    t0 = time.perf_counter()
    scan = heading_scan(task, configuration, opts_kw.get("k_step", 1.0), coarse_deg)
    scan_s = time.perf_counter() - t0
    timings.append((f"{shape_name} / constant-heading scan", scan_s))
    refs = constant_refs(plans, scan)

    head = f"{'path':34s}{'valid':>6s}" + "".join(f"{MEASURES[c][0]:>10s}" for c in COLS) + f"{'wall s':>8s}"
    print("deviations in mm (mean over k / max), mechanical work of Eq. 12")
    print(head)
    print("-" * len(head))
    any_plan = next((p for p in plans.values() if p is not None), None)
    for obj in OBJECTIVES:
        p = plans[obj]
        if p is None:
            print(f"{'plan ' + obj:34s}{'ERROR':>6s}")
            continue
        m = measures(p.path)
        print(f"{'plan ' + obj:34s}{('yes' if p.path.valid else 'NO'):>6s}"
              + "".join(f" {fmt(m[c])}" for c in COLS) + f"{walls[obj]:8.2f}")
        if not p.path.valid:
            problems.append(f"{shape_name} / {obj}: planned path INVALID: {'; '.join(p.path.violations)}")
    if any_plan is not None:
        b = any_plan.baselines.get("delta_alpha_zero") or any_plan.baseline
        m = measures(b)
        print(f"{'baseline delta-alpha = 0':34s}{('yes' if b.valid else 'NO'):>6s}" + "".join(f" {fmt(m[c])}" for c in COLS))
        if not b.valid:
            print(f"    (delta-alpha = 0 is not a valid motion: {'; '.join(b.violations)})")
        # the library's constant headings, one row per distinct heading
        seen = {}
        for obj in OBJECTIVES:
            p = plans[obj]
            if p is None:
                continue
            ch = p.baselines.get("constant_heading")
            if ch is None:
                seen.setdefault(None, []).append(obj)
                continue
            seen.setdefault(round(p.constant_heading_deg, 3), []).append(obj)
        for h, objs in seen.items():
            if h is None:
                print(f"{'constant heading':34s}{'-':>6s}  none valid (plan_task for {', '.join(objs)})")
                continue
            p = plans[objs[0]]
            ch = p.baselines["constant_heading"]
            m = measures(ch)
            label = f"const {h:+.0f} deg [{','.join(o[:4] for o in objs)}]"
            print(f"{label:34s}{('yes' if ch.valid else 'NO'):>6s}" + "".join(f" {fmt(m[c])}" for c in COLS))
        print(f"{'best constant heading per measure':34s}{'':>6s}" + "".join(f" {fmt(refs[c][0])}" for c in COLS))
        print(f"{'  at heading (deg)':34s}{'':>6s}" + "".join(f" {fmt(refs[c][1], 9, 0)}" for c in COLS))
        print(f"  (scan: {scan['evaluated']} headings evaluated exactly, {scan['valid']} valid motions, {scan_s:.1f} s)")

    print()
    print("gain (%) of each plan against the best constant heading in each measure (+ = plan better); "
          "* = the objective's own measure")
    print(f"{'plan':34s}{'':>6s}" + "".join(f"{MEASURES[c][0]:>10s}" for c in COLS) + "   plan.improvement[objective] / gain_note")
    for obj in OBJECTIVES:
        p = plans[obj]
        if p is None:
            continue
        m = measures(p.path)
        cells = []
        for c in COLS:
            g = pct(refs[c][0], m[c])
            cell = fpct(g, 9)
            cells.append((cell + "*") if c == OWN[obj] else (cell + " "))
        lib = p.improvement.get("objective", float("nan"))
        print(f"{'plan ' + obj:34s}{'':>6s}" + "".join(cells)
              + f"   {fpct(lib, 6)} / {p.gain_note}")
        own = pct(refs[OWN[obj]][0], m[OWN[obj]])
        if np.isfinite(own) and own < -TOL_PCT:
            problems.append(f"{shape_name} / {obj}: plan is WORSE than the best constant heading in its own measure "
                            f"{MEASURES[OWN[obj]][0]}: plan {m[OWN[obj]]:.4f} vs constant {refs[OWN[obj]][0]:.4f} "
                            f"at {refs[OWN[obj]][1]:+.0f} deg ({refs[OWN[obj]][2]}) = {own:+.2f} %; "
                            f"plan.improvement[objective] = {lib:+.2f} %")
        if np.isfinite(lib) and lib < -TOL_PCT:
            problems.append(f"{shape_name} / {obj}: plan.improvement['objective'] = {lib:+.2f} % (< 0) against "
                            f"plan_task's own constant heading {p.constant_heading_deg:+.0f} deg; gain_note says: "
                            f"\"{p.gain_note}\"")

    valid = {o: measures(p.path) for o, p in plans.items() if p is not None and p.path.valid}
    print()
    for key, label in (("cont_mean", "mean contour"), ("dep_mean", "mean depth"), ("tot_mean", "total mean"),
                       ("tot_max", "total max")):
        if not valid:
            break
        best = min(valid, key=lambda o: valid[o][key])
        ties = [o for o in valid if o != best and valid[o][key] <= valid[best][key] * (1 + TOL_PCT / 100)]
        names = best + (f" (tied: {', '.join(ties)})" if ties else "")
        print(f"  smallest {label:13s}: {names:40s} {valid[best][key]:.4f} mm "
              f"(best constant heading {refs[key][0]:.4f} mm at {refs[key][1]:+.0f} deg, "
              f"gain {pct(refs[key][0], valid[best][key]):+.1f} %)")
    return plans, walls


# --------------------------------------------------------------------------------------------- force sweep

def cut(task, name, d_mm, ap_mm, ae_mm, teeth=None, feed_mm_s=None):
    c = task.process.cutting
    cc = replace(c, tool_diameter_m=d_mm / 1e3, depth_of_cut_m=ap_mm / 1e3, width_of_cut_m=ae_mm / 1e3,
                 teeth=c.teeth if teeth is None else teeth,
                 feed_rate_m_s=c.feed_rate_m_s if feed_mm_s is None else feed_mm_s / 1e3)
    return name, replace(task, process=replace(task.process, cutting=cc))


def force_levels(task, quick: bool):
    c = task.process.cutting
    d0, ap0 = c.tool_diameter_m * 1e3, c.depth_of_cut_m * 1e3
    levels = [cut(task, "finish a_p 0.2 slot", d0, 0.2, d0),
              cut(task, "paper a_p 1 slot", d0, ap0, d0),
              cut(task, "a_p 2 slot", d0, 2.0, d0),
              cut(task, "rough d16 a_p 4.2 slot", 16.0, 4.2, 16.0),
              cut(task, "rough d20 a_p 8.5 slot", 20.0, 8.5, 20.0)]
    if quick:
        levels = [levels[0], levels[1], levels[4]]
    return levels


def sweep(shape_name, task, configuration, opts_kw, reuse, timings):
    print()
    print("=" * 132)
    print(f"Table 2 -- force sweep on the {shape_name}: gains over the best constant heading")
    print("  own% = gain in the objective's own measure, d own mm = the same in mm; tot% = gain in total mean deviation "
          "(vs the constant heading best in total mean);\n  proc mm = mean process part of the plan, c.proc = of the "
          "constant heading best in it; '!' = invalid plan")
    print("=" * 132)
    print(f"{'cut':24s}{'|F| N':>7s}{'F feed,cross,axial N':>24s} |"
          + "".join(f"{'plan ' + o:^38s}|" for o in SWEEP_OBJECTIVES))
    print(f"{'':24s}{'':7s}{'':24s} |"
          + "".join(f"{'own%':>7s}{'d own mm':>9s}{'tot%':>7s}{'proc mm':>8s}{'c.proc':>7s}|" for _ in SWEEP_OBJECTIVES))
    print("-" * 173)
    rows = []
    for name, t in force_levels(task, opts_kw.get("quick_levels", False)):
        f = t.process.force_product_n
        is_paper = (t.process.cutting == task.process.cutting)
        plans = {}
        for obj in SWEEP_OBJECTIVES:
            if is_paper and reuse.get(obj) is not None:
                plans[obj] = reuse[obj]
            else:
                plans[obj], wall = run_plan(t, configuration, obj, {k: v for k, v in opts_kw.items() if k != "quick_levels"})
                timings.append((f"sweep {shape_name} / {name} / {obj}", wall))
        refs = constant_refs(plans, None)
        line = f"{name:24s}{t.process.force_magnitude_n:7.0f}{'(' + ', '.join(f'{x:.0f}' for x in f) + ')':>24s} |"
        for obj in SWEEP_OBJECTIVES:
            p = plans[obj]
            if p is None:
                line += f"{'ERROR':>37s}|"
                continue
            m = measures(p.path)
            own = OWN[obj]
            g_own = pct(refs[own][0], m[own])
            g_tot = pct(refs["tot_mean"][0], m["tot_mean"])
            flag = "" if p.path.valid else "!"
            line += (f"{fpct(g_own, 7)}{fmt(refs[own][0] - m[own], 9, 4)}{fpct(g_tot, 7)}{fmt(m['proc_mean'], 8, 4)}"
                     f"{fmt(refs['proc_mean'][0], 7, 4)}{flag or '|'}")
            if not p.path.valid:
                problems.append(f"sweep {shape_name} / {name} / {obj}: planned path INVALID: {'; '.join(p.path.violations)}")
            if np.isfinite(g_own) and g_own < -TOL_PCT:
                problems.append(f"sweep {shape_name} / {name} / {obj}: WORSE than the constant heading in its own measure "
                                f"({m[own]:.4f} vs {refs[own][0]:.4f} mm, {g_own:+.2f} %)")
        print(line)
        rows.append((name, t.process.force_magnitude_n, plans, refs))
    # plain-language summary per force level
    print()
    for name, fmag, plans, refs in rows:
        p = plans.get("mean")
        if p is None:
            continue
        b = p.baseline
        print(f"  {name:24s} |F| {fmag:5.0f} N: total mean  delta-alpha=0 {b.mean_deviation_mm:.3f}, "
              f"best constant {refs['tot_mean'][0]:.3f}, planned(mean) {p.path.mean_deviation_mm:.3f} mm; "
              f"process part of the best constant heading {refs['proc_mean'][0]:.3f} mm "
              f"= {100 * refs['proc_mean'][0] / refs['tot_mean'][0]:.0f} % of its total mean")


# ------------------------------------------------------------------------------------------------------ main

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 deg / 2 k grid, coarser heading scan, 3 force levels")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    opts_kw = {"k_step": 2.0, "dalpha_step_deg": 2.0} if args.quick else {}
    coarse_deg = 10.0 if args.quick else 5.0

    tf = load_task(EXAMPLE)
    task, cfg = tf.task, tf.configuration
    c = task.process.cutting
    print(f"stiffmill gains benchmark{' (--quick)' if args.quick else ''}: planner dp, grid k_step "
          f"{opts_kw.get('k_step', 1.0):g}, delta-alpha step {opts_kw.get('dalpha_step_deg', 1.0):g} deg; "
          f"configuration {cfg}")
    print(f"cut of Table 1 (the example's): d {c.tool_diameter_m * 1e3:g} mm, {c.teeth} teeth, "
          f"{c.spindle_speed_rpm:g} rpm, {c.feed_rate_m_s * 1e3:g} mm/s, a_p {c.depth_of_cut_m * 1e3:g} mm, "
          f"a_e {c.width_of_cut_m * 1e3:g} mm, {task.process.force_model} force "
          f"F = ({', '.join(f'{x:.1f}' for x in task.process.force_product_n)}) N (feed, cross-feed, axial), "
          f"|F| = {task.process.force_magnitude_n:.1f} N")
    timings: list[tuple[str, float]] = []
    all_shapes = shapes(task, cfg, opts_kw)
    results = {}
    for name, t in all_shapes:
        results[name] = table1(name, t, cfg, opts_kw, coarse_deg, timings)

    for name in ("square 86 mm (example)", "rectangle 150 x 60 mm"):
        t = dict(all_shapes)[name]
        sweep(name, t, cfg, {**opts_kw, "quick_levels": args.quick}, results[name][0], timings)

    print()
    print("=" * 132)
    print("wall time per plan (s; cost map + DP + exact evaluation of the plan and the baselines)")
    for label, s in timings:
        print(f"  {label:70s} {s:7.2f}")
    plan_s = sum(s for label, s in timings if "scan" not in label)
    total = time.perf_counter() - t_start
    print(f"  plans: {sum(1 for label, _ in timings if 'scan' not in label)}, {plan_s:.1f} s; "
          f"heading scans {sum(s for label, s in timings if 'scan' in label):.1f} s; total wall time {total:.1f} s")
    print()
    if problems:
        print(f"PROBLEMS ({len(problems)}):")
        for p in problems:
            print(f"  - {p}")
    else:
        print("no problems: every plan valid and no worse than the best constant heading in its own measure")
    return 0


if __name__ == "__main__":
    sys.exit(main())
