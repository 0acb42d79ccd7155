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
    paths = [(doc["baseline_path"]["rmp_path"], dict(color="white", ls="--", lw=1.2), "delta-alpha = 0 (paper)")]
    if "constant_heading_path" in doc:
        paths.append((doc["constant_heading_path"]["rmp_path"], dict(color="orange", ls="-.", lw=1.2),
                      f"best constant heading ({sm['baselines']['constant_heading']['heading_deg']:.0f} deg)"))
    paths.append((doc["rmp_path"], dict(color="red", lw=1.6), f"planned ({sm['planner']}, {sm['objective']})"))
    for rmp, style, label in paths:
        r = _arr(rmp)
        ax.plot(*_wrap_breaks(r[:, 0], r[:, 1]), label=label, **style)
    _corners(ax, doc)
    ax.set_xlabel("k (product DoF)")
    ax.set_ylabel("delta-alpha (deg)")
    ax.set_title(f"RMP cost map ({sm.get('compliance_units', '?')} reading); grey: invalid states")
    ax.legend(loc="upper right", fontsize=8)
    return _png(plt, fig)


def deviation_png(doc: dict) -> bytes:
    """The deviation along k in the part's terms (seed Figure 14, as contour, depth and feed errors) and
    the part the process force adds, planned (solid) against the headline baseline (dotted)."""
    plt = _figure()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(10, 7.5), dpi=110, sharex=True)
    sm = doc["summary"]
    against = sm.get("improvement_against", "delta_alpha_zero")
    ref = doc.get("constant_heading_path") if against == "constant_heading" else doc["baseline_path"]
    ref_name = "constant heading" if against == "constant_heading" else "delta-alpha = 0"
    pk = _arr(doc["rmp_path"])[:, 0]
    rk = _arr(ref["rmp_path"])[:, 0]
    pd, rd = _arr(doc["tcp_deviation_product_mm"]), _arr(ref["tcp_deviation_product_mm"])
    for j, (name, color) in enumerate((("feed", "tab:green"), ("contour", "tab:red"), ("depth", "tab:blue"))):
        ax.plot(pk, pd[:, j], color=color, label=f"{name} planned")
        ax.plot(rk, rd[:, j], color=color, ls=":", lw=1, label=f"{name} {ref_name}")
    _corners(ax, doc)
    ax.set_ylabel("TCP deviation (mm, part frame)")
    r = sm["baselines"][against] if sm.get("baselines", {}).get(against) else sm["baseline"]
    ax.set_title(f"|dx|: planned max {sm['max_deviation_mm']:.3f} mm, mean {sm['mean_deviation_mm']:.3f} mm; "
                 f"{ref_name} max {r['max_deviation_mm']:.3f}, mean {r['mean_deviation_mm']:.3f}", fontsize=10)
    ax.legend(ncol=3, fontsize=8)
    ax.grid(alpha=0.3)
    parts = doc["tcp_deviation_parts_mm"]
    for name, color in (("offset", "0.5"), ("weight", "tab:purple"), ("process", "tab:orange")):
        bx.plot(pk, np.linalg.norm(_arr(parts[name]), axis=1), color=color, label=f"{name} part, planned")
    bx.plot(rk, np.array([np.nan if x is None else x for x in ref["process_part_mm"]]), color="tab:orange", ls=":",
            lw=1, label=f"process part, {ref_name}")
    _corners(bx, doc)
    bx.set_xlabel("k (product DoF)")
    bx.set_ylabel("|part of dx| (mm)")
    bx.set_title(f"by load ({sm.get('compliance_units', '?')} reading, {sm.get('force_model', '?')} force): the offset "
                 "of Eq. 6 and the weight sag are static; the process part is what planning acts on", fontsize=9)
    bx.legend(ncol=2, fontsize=8)
    bx.grid(alpha=0.3)
    return _png(plt, fig)
