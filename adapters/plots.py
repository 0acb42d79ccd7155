"""Pictures of a plan: the RMP cost map with the planned path and the baseline (seed Figures 11 and 13),
and the TCP deviations along the path (seed Figure 14). PNG bytes, drawn with matplotlib's Agg backend."""
from __future__ import annotations

import io

import numpy as np

from stiffmill.core.planning.plan import Plan

__all__ = ["costmap_png", "deviation_png"]


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _wrap_breaks(k: np.ndarray, a_deg: np.ndarray):
    """Insert gaps where delta-alpha wraps around +-180 so lines do not cross the picture."""
    a = np.asarray(a_deg, dtype=float).copy()
    jumps = np.flatnonzero(np.abs(np.diff(a)) > 180)
    return np.insert(k.astype(float), jumps + 1, np.nan), np.insert(a, jumps + 1, np.nan)


def costmap_png(plan: Plan) -> bytes:
    plt = _figure()
    g = plan.grid
    fig, ax = plt.subplots(figsize=(10, 5.2), dpi=110)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.75")
    im = ax.imshow(np.ma.masked_invalid(g.cost_mm.T), origin="lower", aspect="auto", cmap=cmap,
                   extent=[g.k[0], g.k[-1], np.degrees(g.dalpha[0]), np.degrees(g.dalpha[-1])])
    fig.colorbar(im, ax=ax, label="state cost |dx| (mm)")
    for path, style, label in ((plan.baseline, dict(color="white", ls="--", lw=1.2), "baseline delta-alpha = 0"),
                               (plan.path, dict(color="red", lw=1.6), f"planned ({plan.options.planner}, {plan.options.objective})")):
        k, a = _wrap_breaks(path.k, np.degrees(path.dalpha))
        ax.plot(k, a, label=label, **style)
    for m in range(1, plan.task.product.n):
        ax.axvline(m * plan.task.product.l, color="k", lw=0.6, alpha=0.5)
    ax.set_xlabel("k (product DoF)")
    ax.set_ylabel("delta-alpha (deg)")
    ax.set_title(f"RMP cost map ({plan.task.resource.compliance.torque_unit} reading); grey: invalid states")
    ax.legend(loc="upper right", fontsize=8)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def deviation_png(plan: Plan) -> bytes:
    plt = _figure()
    fig, ax = plt.subplots(figsize=(10, 4.5), dpi=110)
    p, b = plan.path, plan.baseline
    for j, (name, color) in enumerate((("dx", "tab:red"), ("dy", "tab:green"), ("dz", "tab:blue"))):
        ax.plot(p.k, p.deviation_m[:, j] * 1e3, color=color, label=f"{name} planned")
        ax.plot(b.k, b.deviation_m[:, j] * 1e3, color=color, ls=":", lw=1, label=f"{name} baseline")
    for m in range(1, plan.task.product.n):
        ax.axvline(m * plan.task.product.l, color="k", lw=0.6, alpha=0.5)
    ax.set_xlabel("k (product DoF)")
    ax.set_ylabel("TCP deviation (mm, robot base frame)")
    ax.set_title(f"Translation deviations: planned max {p.max_deviation_mm:.3f} mm, mean {p.mean_deviation_mm:.3f} mm; "
                 f"baseline max {b.max_deviation_mm:.3f}, mean {b.mean_deviation_mm:.3f}")
    ax.legend(ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()
