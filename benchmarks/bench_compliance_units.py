"""Physical checks on the four readings of the compliance tables (seed Tables 1 and 2, Eq. 6).

The paper prints no units for its compliance tables. stiffmill reads them as torque unit N.m or N.mm
times deflection unit rad or deg (``JointCompliance.with_units``); the default is N.mm/deg. This script
evaluates the example task (examples/square, the paper's 86 mm square) on its full RMP grid
(k every 1, delta-alpha every 1 deg) under each reading and prints:

1. joint stiffness A1..A6 (N.m/rad) of the linear branches, 1/S_a and 1/S_c, against the literature
   (identified on 240-270 kg robots: of order 1e6-1e7 N.m/rad for A1-A3, lower for the wrist;
   Dumas et al., Robotics and CIM 2011, KUKA KR 240-2);
2. the Table 2 backlash bands [S_min, S_max] in N.m against the joint torques the example sees, and the
   branch of Eq. 6 those torques fall on; A1 carries no gravity torque, so its band should sit on its
   typical torques (about zero);
3. the TCP stiffness (N/um) seen by the process force, |F| / |dx_process| and along the force;
   heavy robots have about 1-2 N/um at the TCP;
4. the zero-torque offsets f(0) (Eq. 6 at tau = 0, mrad) and their share of the state cost;
5. whether the best delta-alpha per k agrees between the two deflection units, and the deviation
   magnitudes (mm).

"Of order" is taken as within a factor sqrt(10) (half a decade) of the quoted range; every threshold is
printed next to its check. Ends with one verdict line per reading.

    python benchmarks/bench_compliance_units.py
"""
from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from stiffmill.adapters.task_files import load_task
from stiffmill.core.compliance import COMPLIANCE_UNITS, DEFAULT_COMPLIANCE_UNITS
from stiffmill.core.cost import StateStatus, state_cost
from stiffmill.core.planning import Validity, ValidityThresholds
from stiffmill.core.planning.rmp import state_validity

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "square" / "task.json"
JOINTS = [f"A{i}" for i in range(1, 7)]
HALF_DECADE = np.sqrt(10.0)
# literature: A1-A3 of order 1e6-1e7 N.m/rad (Dumas et al. 2011, KR 240-2), wrist lower
ARM_RANGE = (1e6, 1e7)
# heavy robots: about 1-2 N/um at the TCP
TCP_RANGE = (1.0, 2.0)
# joint torque limits of the sibling KR 210 R3100 ultra (shared/reference/robot-kr270.md), N.m
SIBLING_TORQUE_LIMITS = np.array([9600.0, 9600.0, 6649.0, 2173.0, 2173.0, 1269.0])
# a gearbox's lost motion is of order 1 arcmin; a zero-torque constant far above it is not backlash
ARCMIN_MRAD = np.radians(1.0 / 60.0) * 1e3
# the paper's measured mean absolute depth deviations, mm (Section 6.2: 0.3208 optimised, 0.3865 not)
PAPER_DEPTH_MM = (0.3208, 0.3865)
# mid-edge states for the TCP stiffness table (k, delta-alpha deg)
PROBE_STATES = [(50.0, 0.0), (150.0, 0.0), (250.0, 0.0), (350.0, 0.0), (150.0, 90.0), (350.0, -90.0)]


def in_order(x, lo, hi) -> np.ndarray:
    """True where x is within half a decade of [lo, hi]."""
    x = np.asarray(x, dtype=float)
    return (x >= lo / HALF_DECADE) & (x <= hi * HALF_DECADE)


def e(x: float) -> str:
    return f"{x:9.2e}"


def with_units(task, units: str):
    res = task.resource
    return replace(task, resource=replace(res, compliance=res.compliance.with_units(units)))


def header(title: str) -> None:
    print()
    print(title)
    print("-" * len(title))


def main() -> None:
    t_start = time.perf_counter()
    tf = load_task(EXAMPLE)
    task0, cfg = tf.task, tf.configuration
    comp0 = task0.resource.compliance
    readings = list(COMPLIANCE_UNITS)
    k = task0.product.k_grid(1.0)
    lo, hi = task0.process.frame_constraints.dalpha_bounds
    a = np.radians(np.arange(np.degrees(lo), np.degrees(hi) + 0.5, 1.0))
    kk, aa = np.meshgrid(k, a, indexing="ij")
    shape = kk.shape

    print(f"example: {EXAMPLE.relative_to(EXAMPLE.parents[2])}  ({task0.product.n} edges, "
          f"configuration {cfg}, force model {task0.process.force_model})")
    print(f"grid: {k.size} k x {a.size} delta-alpha = {kk.size} states; file reading "
          f"{comp0.units}, stiffmill default {DEFAULT_COMPLIANCE_UNITS}; "
          f"counterbalance: {'yes' if task0.resource.counterbalance is not None else 'none modelled'}")

    runs = {}
    for u in readings:
        t0 = time.perf_counter()
        task = with_units(task0, u)
        s = state_cost(task, kk, aa, cfg, parts=True)
        runs[u] = (task, s, time.perf_counter() - t0)
    # validity (margins, singularities) depends on q only, which no reading changes
    s_ref = runs[readings[0]][1]
    validity = state_validity(task0, s_ref.q, s_ref.status != StateStatus.UNREACHABLE, ValidityThresholds())
    valid = (validity == Validity.VALID) & (s_ref.status == StateStatus.VALID)  # (N,) flat, like the states
    for u in readings:
        assert np.allclose(runs[u][1].tau_nm[valid], s_ref.tau_nm[valid]), "torques depend on the reading?"
    tau = s_ref.tau_nm[valid]
    force = s_ref.force_base_n[valid]
    fmag = np.linalg.norm(force, axis=-1)
    print(f"valid states (planner thresholds): {int(valid.sum())} of {kk.size}; "
          f"|F| = {fmag.min():.1f}..{fmag.max():.1f} N; state cost per reading took "
          + ", ".join(f"{runs[u][2]:.1f}" for u in readings) + " s")

    passes = {u: {} for u in readings}

    # ------------------------------------------------------------------ 1
    header("1. Joint stiffness from the linear slopes, N.m/rad (1/S_a upper branch, 1/S_c lower branch)")
    print(f"   literature: A1-A3 of order {ARM_RANGE[0]:.0e}-{ARM_RANGE[1]:.0e} (pass band "
          f"{ARM_RANGE[0] / HALF_DECADE:.1e}..{ARM_RANGE[1] * HALF_DECADE:.1e}), each wrist joint below the "
          f"softest of A1-A3")
    print(f"   {'reading':9s} {'slope':5s} " + " ".join(f"{j:>9s}" for j in JOINTS) + "   A1-A3 strict  order  wrist<arm  pass")
    for u in readings:
        c = runs[u][0].resource.compliance
        scale = c.torque_scale * c.deflection_scale
        ok_all = True
        for name, col in (("1/S_a", 0), ("1/S_c", 2)):
            kj = 1.0 / (c.coefficients[:, col] * scale)
            if col == 0:
                assert np.allclose(kj, c.linear_stiffness_nm_rad())
            strict = int(np.sum((kj[:3] >= ARM_RANGE[0]) & (kj[:3] <= ARM_RANGE[1])))
            order = bool(np.all(in_order(kj[:3], *ARM_RANGE)))
            wrist = bool(np.all(kj[3:] < kj[:3].min()))
            ok = order and wrist
            ok_all &= ok
            print(f"   {u:9s} {name:5s} " + " ".join(e(x) for x in kj)
                  + f"   {strict}/3 in      {'yes' if order else 'no ':3s}    {'yes' if wrist else 'no ':3s}      "
                  + ("PASS" if ok else "fail"))
        passes[u]["1 stiffness"] = ok_all

    # ------------------------------------------------------------------ 2
    header("2. Table 2 backlash bands in N.m vs the example's joint torques (valid states)")
    tmin, tmed, tmax = tau.min(axis=0), np.median(tau, axis=0), tau.max(axis=0)
    print(f"   {'':22s} " + " ".join(f"{j:>17s}" for j in JOINTS))
    print(f"   {'torque min..max N.m':22s} " + " ".join(f"{a_:>8.0f}..{b_:<7.0f}" for a_, b_ in zip(tmin, tmax)))
    print(f"   {'torque median N.m':22s} " + " ".join(f"{x:>17.1f}" for x in tmed))
    print(f"   {'max|tau|/sibling limit':22s} " + " ".join(f"{x:>17.2f}" for x in np.abs(tau).max(axis=0) / SIBLING_TORQUE_LIMITS))
    print(f"   {'sibling limit N.m':22s} " + " ".join(f"{x:>17.0f}" for x in SIBLING_TORQUE_LIMITS))
    for u in readings:
        c = runs[u][0].resource.compliance
        bmin, bmax = c.s_min / c.torque_scale, c.s_max / c.torque_scale
        t_tab = tau * c.torque_scale
        low = np.mean(t_tab < c.s_min, axis=0) * 100
        high = np.mean(t_tab > c.s_max, axis=0) * 100
        band = 100 - low - high
        print(f"   {u}:")
        print(f"   {'  band N.m':22s} " + " ".join(f"{a_:>8.4g}..{b_:<7.4g}" for a_, b_ in zip(bmin, bmax)))
        print(f"   {'  branch low/band/high%':22s} "
              + " ".join(f"{l_:>5.0f}/{b_:>3.0f}/{h_:<7.0f}" for l_, b_, h_ in zip(low, band, high)))
        cap = np.maximum(np.abs(bmin), np.abs(bmax)) / SIBLING_TORQUE_LIMITS
        print(f"   {'  max|limit|/sib.limit':22s} " + " ".join(f"{x:>17.3g}" for x in cap))
        centre, half = (bmin[0] + bmax[0]) / 2, (bmax[0] - bmin[0]) / 2
        a1_in = band[0]
        a1_spread = max(abs(tmin[0]), abs(tmax[0]))
        a1_typ = float(np.mean(tau[:, 0]))  # A1 torques come from the force alone: +- about a zero mean
        centred = abs(centre - a1_typ) <= half
        print(f"     A1: band centre {centre:.4g} N.m vs A1 mean torque {a1_typ:.1f} N.m (mid-range "
              f"{(tmin[0] + tmax[0]) / 2:.1f}) -> {'centred' if centred else 'NOT centred'}; half-width {half:.4g} N.m "
              f"= {half / a1_spread:.3g} x the largest |tau_A1| ({a1_spread:.0f} N.m); {a1_in:.0f}% of A1 torques "
              f"fall in the band")
        within = bool(np.all(cap <= 1.0))
        passes[u]["2 bands"] = within and centred
        print(f"     bands within the torque capacity: {'yes' if within else 'no'}; A1 band centred: "
              f"{'yes' if centred else 'no'} -> {'PASS' if within and centred else 'fail'}")

    # ------------------------------------------------------------------ 3
    header("3. TCP stiffness seen by the process force, N/um")
    print(f"   |F|/|dx_process| and |F|^2/(F.dx_process) (along F); heavy robots ~{TCP_RANGE[0]:g}-{TCP_RANGE[1]:g} "
          f"N/um (pass: median |F|/|dx_p| in {TCP_RANGE[0] / HALF_DECADE:.2f}..{TCP_RANGE[1] * HALF_DECADE:.1f})")
    idx = []
    for kq, aq in PROBE_STATES:
        i = int(np.argmin(np.abs(k - kq)))
        j = int(np.argmin(np.abs(np.degrees(a) - aq)))
        idx.append(np.ravel_multi_index((i, j), shape))
    idx = np.array(idx)
    print(f"   {'reading':9s} " + " ".join(f"{'k=%g da=%+g' % (kq, aq):>17s}" for kq, aq in PROBE_STATES)
          + "  all valid states |F|/|dx_p| min/median/max   pass")
    for u in readings:
        s = runs[u][1]
        p_all = s.parts.process_m
        f_all = s.force_base_n
        with np.errstate(divide="ignore", invalid="ignore"):
            k_mag = np.linalg.norm(f_all, axis=-1) / np.linalg.norm(p_all, axis=-1) * 1e-6
            k_dir = np.sum(f_all * f_all, axis=-1) / np.sum(f_all * p_all, axis=-1) * 1e-6
        cells = [f"{k_mag[i]:7.3g} /{k_dir[i]:7.3g}" if valid.ravel()[i] else f"{'invalid':>17s}" for i in idx]
        kv = k_mag[valid.ravel()]
        med = float(np.median(kv))
        ok = bool(in_order(med, *TCP_RANGE))
        passes[u]["3 TCP"] = ok
        print(f"   {u:9s} " + " ".join(f"{c_:>17s}" for c_ in cells)
              + f"  {kv.min():9.3g} {med:9.3g} {kv.max():9.3g}            {'PASS' if ok else 'fail'}")
    print("   force at those states, N: " + "; ".join(
        f"|F| {np.linalg.norm(s_ref.force_base_n[i]):.0f}" for i in idx))

    # ------------------------------------------------------------------ 4
    header("4. Zero-torque offsets f(0) (Eq. 6 at tau = 0) and their share of the state cost")
    print(f"   pass: max |f(0)| <= 1 arcmin ({ARCMIN_MRAD:.2f} mrad, the order of gearbox lost motion) and the "
          f"offset part below half of |dx| (median)")
    print(f"   {'reading':9s} " + " ".join(f"{j + ' mrad':>9s}" for j in JOINTS)
          + "   |off|/|dx| med  max   proj.share  |wt|/|dx| |proc|/|dx|  pass")
    for u in readings:
        task, s, _ = runs[u]
        c = task.resource.compliance
        f0 = c.evaluate(np.zeros(6)) * c.deflection_scale * 1e3
        v = valid.ravel()
        dx = s.deviation_m[v]
        n2 = np.sum(dx * dx, axis=-1)
        cost = np.sqrt(n2)
        off, wt, pr = (np.linalg.norm(getattr(s.parts, n)[v], axis=-1) / cost
                       for n in ("offset_m", "weight_m", "process_m"))
        proj = np.sum(s.parts.offset_m[v] * dx, axis=-1) / n2
        ok = bool(np.max(np.abs(f0)) <= ARCMIN_MRAD and np.median(off) < 0.5)
        passes[u]["4 offsets"] = ok
        print(f"   {u:9s} " + " ".join(f"{x:9.4f}" for x in f0)
              + f"   {np.median(off) * 100:9.1f}% {off.max() * 100:5.0f}%  {np.mean(proj) * 100:8.1f}%"
              + f"  {np.median(wt) * 100:8.1f}% {np.median(pr) * 100:9.1f}%     {'PASS' if ok else 'fail'}")
    c = comp0
    branch0 = np.where(0 < c.s_min, "low", np.where(0 > c.s_max, "high", "band"))
    print("   tau = 0 falls on branch: " + ", ".join(f"{j} {b}" for j, b in zip(JOINTS, branch0))
          + " (the same in every reading: the limits scale with the torque unit)")

    # ------------------------------------------------------------------ 5
    header("5. Best delta-alpha per k, and deviation magnitudes")
    ncol = a.size - 1 if abs(a[-1] - a[0] - 2 * np.pi) < 1e-9 else a.size  # +-180 deg is one state
    cost_grid = {}
    for u in readings:
        cg = np.where(valid.reshape(shape), runs[u][1].cost_m.reshape(shape), np.nan)[:, :ncol] * 1e3
        cost_grid[u] = cg
    rows = np.any(np.isfinite(cost_grid[readings[0]]), axis=1)  # k rows with at least one valid state

    def best(u):
        return np.array([np.nanargmin(r) for r in cost_grid[u][rows]])

    def compare(u, w):
        bu, bw = best(u), best(w)
        d = np.abs(((np.degrees(a[bu] - a[bw]) + 180.0) % 360.0) - 180.0)
        cu = cost_grid[u][rows]
        regret = cu[np.arange(cu.shape[0]), bw] / cu[np.arange(cu.shape[0]), bu] - 1.0
        return d, regret

    pair_ok = {}
    for tu in ("N.mm", "N.m"):
        u, w = f"{tu}/rad", f"{tu}/deg"
        d, regret = compare(u, w)
        same = float(np.mean(d == 0) * 100)
        near = float(np.mean(d <= 1.0) * 100)
        ratio = np.nanmedian(cost_grid[u]) / np.nanmedian(cost_grid[w])
        print(f"   {u} vs {w}: argmin delta-alpha identical in {same:.1f}% of {d.size} k rows, within 1 deg in "
              f"{near:.1f}%, max difference {d.max():.0f} deg; the {w} choice costs {u} at most "
              f"{regret.max() * 100:.2f}% more (mean {regret.mean() * 100:.3f}%); median cost ratio {ratio:.1f}")
        pair_ok[tu] = near >= 95.0
    # fixed-unit pairs too, for contrast
    for du in ("deg", "rad"):
        d, regret = compare(f"N.m/{du}", f"N.mm/{du}")
        print(f"   N.m/{du} vs N.mm/{du}: argmin identical in {np.mean(d == 0) * 100:.1f}% of k rows, within 1 deg in "
              f"{np.mean(d <= 1.0) * 100:.1f}%, max difference {d.max():.0f} deg")
    band = (PAPER_DEPTH_MM[0] / HALF_DECADE, PAPER_DEPTH_MM[1] * HALF_DECADE)
    print(f"   state cost |dx| over the valid grid, mm (order check vs the paper's measured mean depth deviations "
          f"{PAPER_DEPTH_MM[0]}-{PAPER_DEPTH_MM[1]} mm: median in {band[0]:.2f}..{band[1]:.2f})")
    print(f"   {'reading':9s} {'min':>8s} {'median':>8s} {'max':>8s}  {'da=0 mean':>9s} {'best mean':>9s}  gain   "
          f"5a same argmin as other deg/rad (>=95% of k within 1 deg)  5b magnitude")
    j0 = int(np.argmin(np.abs(a[:ncol])))
    for u in readings:
        cg = cost_grid[u]
        med = float(np.nanmedian(cg))
        base = float(np.nanmean(cg[rows, j0]))
        bestm = float(np.nanmean(np.nanmin(cg[rows], axis=1)))
        mag = bool(band[0] <= med <= band[1])
        same = pair_ok[u.split("/")[0]]
        passes[u]["5a same best da"] = same
        passes[u]["5b size"] = mag
        print(f"   {u:9s} {np.nanmin(cg):8.3f} {med:8.3f} {np.nanmax(cg):8.3f}  {base:9.3f} {bestm:9.3f}  "
              f"{(1 - bestm / base) * 100:4.1f}%  {'PASS' if same else 'fail'}"
              f"                              {'PASS' if mag else 'fail'}")

    # ------------------------------------------------------------------ verdict
    header("Verdict")
    for u in readings:
        p = passes[u]
        got = [n for n, ok in p.items() if ok]
        miss = [n for n, ok in p.items() if not ok]
        tag = " (default)" if u == DEFAULT_COMPLIANCE_UNITS else ""
        print(f"   {u:9s}{tag:10s} passes {len(got)}/{len(p)}: {', '.join(got) or '-'}"
              + (f"; fails: {', '.join(miss)}" if miss else ""))
    print("   weak checks: 5a cannot separate deg from rad (it is a uniform scale of dq) and 1's A1 band centring "
          "cannot separate anything (Table 2's A1 limits are symmetric); 5b compares |dx|, mostly weight sag, with "
          "the paper's measured depth errors over a wide band. The separating checks are 1, 2 (capacity), 3 and 4.")
    print(f"\n(total {time.perf_counter() - t_start:.1f} s)")


if __name__ == "__main__":
    main()
