"""Pictures of a plan document: the RMP cost map with the planned path and the baseline (seed Figures 11
and 13), and the TCP deviations along the path (seed Figure 14). PNG bytes, matplotlib's Agg backend."""
from __future__ import annotations

import io

import numpy as np

__all__ = ["costmap_png", "deviation_png"]


def _figure():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _wrap_breaks(k, a_deg):
    """Insert gaps where delta-alpha wraps around +-180 so lines do not cross the picture."""
    k, a = np.asarray(k, dtype=float), np.asarray(a_deg, dtype=float)
    jumps = np.flatnonzero(np.abs(np.diff(a)) > 180)
    return np.insert(k, jumps + 1, np.nan), np.insert(a, jumps + 1, np.nan)


def _arr(rows):
    return np.array([[np.nan if x is None else x for x in r] for r in rows], dtype=float)


def _corners(ax, doc):
    l, n = doc["task"]["l"], len(doc["task"]["edges"])
    for m in range(1, n):
        ax.axvline(m * l, color="k", lw=0.6, alpha=0.5)


def _png(plt, fig) -> bytes:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def costmap_png(doc: dict) -> bytes:
    """The cost map (needs the document's ``cost_map``) with the planned path and the baseline."""
    plt = _figure()
    cm = doc["cost_map"]
    k, a = np.array(cm["k"]), np.array(cm["dalpha_deg"])
    cost = _arr(cm["state_cost_mm"])
    fig, ax = plt.subplots(figsize=(10, 5.2), dpi=110)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.75")
    im = ax.imshow(np.ma.masked_invalid(cost.T), origin="lower", aspect="auto", cmap=cmap,
                   extent=[k[0], k[-1], a[0], a[-1]])
    fig.colorbar(im, ax=ax, label="state cost |dx| (mm)")
    sm = doc["summary"]
    for rmp, style, label in ((doc["baseline_path"]["rmp_path"], dict(color="white", ls="--", lw=1.2), "baseline delta-alpha = 0"),
                              (doc["rmp_path"], dict(color="red", lw=1.6), f"planned ({sm['planner']}, {sm['objective']})")):
        r = _arr(rmp)
        ax.plot(*_wrap_breaks(r[:, 0], r[:, 1]), label=label, **style)
    _corners(ax, doc)
    ax.set_xlabel("k (product DoF)")
    ax.set_ylabel("delta-alpha (deg)")
    ax.set_title(f"RMP cost map ({sm.get('torque_unit', '?')} reading); grey: invalid states")
    ax.legend(loc="upper right", fontsize=8)
    return _png(plt, fig)


def deviation_png(doc: dict) -> bytes:
    """dx, dy, dz along k, planned (solid) and baseline (dotted)."""
    plt = _figure()
    fig, ax = plt.subplots(figsize=(10, 4.5), dpi=110)
    sm = doc["summary"]
    pk, pd = _arr(doc["rmp_path"])[:, 0], _arr(doc["tcp_deviation_mm"])
    bk, bd = _arr(doc["baseline_path"]["rmp_path"])[:, 0], _arr(doc["baseline_path"]["tcp_deviation_mm"])
    for j, (name, color) in enumerate((("dx", "tab:red"), ("dy", "tab:green"), ("dz", "tab:blue"))):
        ax.plot(pk, pd[:, j], color=color, label=f"{name} planned")
        ax.plot(bk, bd[:, j], color=color, ls=":", lw=1, label=f"{name} baseline")
    _corners(ax, doc)
    b = sm["baseline"]
    ax.set_xlabel("k (product DoF)")
    ax.set_ylabel("TCP deviation (mm, robot base frame)")
    ax.set_title(f"Translation deviations: planned max {sm['max_deviation_mm']:.3f} mm, mean {sm['mean_deviation_mm']:.3f} mm; "
                 f"baseline max {b['max_deviation_mm']:.3f}, mean {b['mean_deviation_mm']:.3f}")
    ax.legend(ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    return _png(plt, fig)
