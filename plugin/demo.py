"""The state-cost demonstration: evaluate the RMP cost map of a task and summarise it (what `make run` shows)."""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from stiffmill.adapters.units import deg_to_rad, m_s_to_m_min, m_to_mm, pa_to_n_mm2, rad_to_deg
from stiffmill.core.cost import CostMap, cost_map
from stiffmill.core.product import ProductModel
from stiffmill.core.force import (cutting_speed_m_s, entry_angle_rad, feed_per_tooth_m, mean_chip_thickness_m,
                                  specific_cutting_force_n_m2)
from stiffmill.core.task import MillingTask

__all__ = ["CostMapSummary", "summarise_cost_map", "format_summary"]


@dataclass(frozen=True)
class CostMapSummary:
    """Figures of a cost map over the (k, delta_alpha) grid (deviations in mm)."""

    states: int
    seconds: float
    valid_fraction: float
    baseline_valid: bool
    baseline_mean_mm: float
    baseline_max_mm: float
    best_mean_mm: float
    best_max_mm: float
    map_min_mm: float
    map_max_mm: float
    cost_map: CostMap


def summarise_cost_map(task: MillingTask, configuration: int, k_step: float = 1.0,
                       dalpha_step_deg: float = 1.0) -> CostMapSummary:
    """Evaluate the cost map on the grid and compare delta_alpha = 0 (baseline) with the best delta_alpha per k.

    The per-k best is a lower bound of what any motion can reach (it ignores how fast delta_alpha may
    change); planning proper is a later stage.
    """
    k = task.product.k_grid(k_step)
    lo, hi = task.process.frame_constraints.dalpha_bounds
    n_a = int(round((hi - lo) / float(deg_to_rad(dalpha_step_deg)))) + 1
    a = np.linspace(lo, hi, n_a)
    t0 = time.perf_counter()
    cm = cost_map(task, k, a, configuration)
    seconds = time.perf_counter() - t0
    i0 = int(np.argmin(np.abs(a)))
    base = cm.cost_m[:, i0] if abs(a[i0]) < 1e-12 else np.full(k.size, np.nan)
    with np.errstate(all="ignore"):
        best = np.where(cm.valid.any(axis=1), np.nanmin(np.where(cm.valid, cm.cost_m, np.inf), axis=1), np.nan)
    mm = 1e3

    def _stat(f, x):
        return float(f(x)) * mm if np.any(np.isfinite(x)) else float("nan")

    return CostMapSummary(
        states=int(cm.cost_m.size), seconds=seconds, valid_fraction=float(cm.valid.mean()),
        baseline_valid=bool(np.all(np.isfinite(base))),
        baseline_mean_mm=_stat(np.nanmean, base), baseline_max_mm=_stat(np.nanmax, base),
        best_mean_mm=_stat(np.nanmean, best), best_max_mm=_stat(np.nanmax, best),
        map_min_mm=_stat(np.nanmin, cm.cost_m), map_max_mm=_stat(np.nanmax, cm.cost_m), cost_map=cm)


def _force_line(p) -> str:
    f = p.force_product_n
    if p.force_model == "paper":
        return (f"F {p.force_magnitude_n:.1f} N (paper model, {p.teeth_engaged}), direction {list(p.force_direction)} "
                "in the product frame")
    m = p.material
    return (f"F {p.force_magnitude_n:.1f} N (mechanistic mean force, K_r/K_t {m.radial_ratio:g}, "
            f"{p.cutting.milling_mode} milling, spindle {p.cutting.spindle_direction}): feed {f[0]:.1f}, "
            f"cross-feed {f[1]:.1f}, axial {f[2]:.1f} N")


def _product_line(task: MillingTask) -> str:
    prod = task.product
    if isinstance(prod, ProductModel):
        return f"{prod.n} edges, l = {prod.l:g}, k in [0, {prod.k_max:g}]"
    tp = prod.toolpath
    return (f"toolpath {tp.source}: {tp.points} points in {prod.n} cutting segments, {len(tp.operations)} operations, "
            f"k (path length along the cut) in [0, {prod.k_max:g}] mm")


def format_summary(task: MillingTask, configuration: int, s: CostMapSummary) -> str:
    """A short human-readable report of the task's process force and its state-cost map."""
    p = task.process
    c = p.cutting
    res = task.resource
    lines = [
        f"task: {task.name or '(unnamed)'}",
        f"  product: {_product_line(task)}",
        f"  process: {p.material.name} (kc1.1 {p.material.kc1_1_n_mm2:g} N/mm^2, mc {p.material.mc:g}), "
        f"n {c.spindle_speed_rpm:g} 1/min, V_f {m_to_mm(c.feed_rate_m_s):g} mm/s, a_p {m_to_mm(c.depth_of_cut_m):g} mm, "
        f"a_e {m_to_mm(c.width_of_cut_m):g} mm, d {m_to_mm(c.tool_diameter_m):g} mm, z {c.teeth}",
        f"    V_c {m_s_to_m_min(cutting_speed_m_s(c)):.2f} m/min, f_z {m_to_mm(feed_per_tooth_m(c)):.4f} mm, "
        f"dphi {rad_to_deg(entry_angle_rad(c)):.1f} deg, h_m {m_to_mm(mean_chip_thickness_m(c)):.4f} mm, "
        f"K_c {pa_to_n_mm2(specific_cutting_force_n_m2(p.material, mean_chip_thickness_m(c))):.0f} N/mm^2",
        f"    {_force_line(p)}",
        f"  resource: {res.robot.name}, tool {res.tool.name}, compliance read in {res.compliance.units}, "
        f"configuration (KUKA Status) {configuration}",
        f"state cost over {s.cost_map.k.size} k x {s.cost_map.dalpha.size} delta-alpha = {s.states} states "
        f"in {s.seconds:.3f} s ({s.states / s.seconds:,.0f} states/s)",
        f"  valid states: {s.valid_fraction * 100:.1f} %  (others unreachable or beyond joint limits)",
        f"  |dx| over the map: {s.map_min_mm:.3f} .. {s.map_max_mm:.3f} mm",
        f"  baseline delta-alpha = 0: mean {s.baseline_mean_mm:.3f} mm, max {s.baseline_max_mm:.3f} mm"
        + ("" if s.baseline_valid else "  (NOT valid everywhere along the path)"),
        f"  best delta-alpha per k (lower bound for any motion): mean {s.best_mean_mm:.3f} mm, max {s.best_max_mm:.3f} mm",
    ]
    return "\n".join(lines)
