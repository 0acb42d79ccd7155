"""``cell.png``: the robot cell from above and from the side, drawn from the collision shapes.

The robot at the start, the middle and the end of the cut (its link and tool capsules as outlines), the
table, fixtures and workpiece (their boxes), and the TCP path coloured by the predicted deviation. All in
the robot's base frame (mm), as the collision checks see them.
"""
from __future__ import annotations

import numpy as np

from stiffmill.core.collision import part_ends
from stiffmill.core.planning.plan import Plan

from .plots import _figure, _png
from .units import m_to_mm

__all__ = ["cell_png"]

# the three poses drawn, and their colours
POSES = (("start", 0.0, "tab:blue"), ("middle", 0.5, "tab:green"), ("end", 1.0, "tab:red"))
BOX_COLOURS = {"table": "0.55", "fixture": "tab:orange", "workpiece": "tab:brown"}


def _stadium(a: np.ndarray, b: np.ndarray, r: float, n: int = 16) -> np.ndarray:
    """The outline (m, 2) of a capsule a-b of radius r seen along the projection: two half circles joined."""
    d = b - a
    theta = float(np.arctan2(d[1], d[0])) if np.hypot(*d) > 1e-12 else 0.0
    t1 = theta + np.linspace(-np.pi / 2, np.pi / 2, n)
    t2 = theta + np.linspace(np.pi / 2, 3 * np.pi / 2, n)
    return np.concatenate([b + r * np.column_stack([np.cos(t1), np.sin(t1)]),
                           a + r * np.column_stack([np.cos(t2), np.sin(t2)])])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (monotone chain) of 2-D points, in order."""
    pts = sorted(map(tuple, np.round(points, 9)))
    if len(pts) <= 2:
        return np.array(pts)

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _per_pixel(ax, x: np.ndarray, y: np.ndarray, c: np.ndarray):
    """The path's points as the picture shows them: of the points in one half-pixel cell of the axes
    (their scale once the aspect is equal, the path and the patches drawn so far), the one of greatest
    deviation; a toolpath's 10k+ markers cost matplotlib seconds, the cells a few hundred."""
    if x.size <= 2000:
        return x, y, c
    box = ax.dataLim
    lo = np.array([min(box.x0, np.nanmin(x)), min(box.y0, np.nanmin(y))])
    hi = np.array([max(box.x1, np.nanmax(x)), max(box.y1, np.nanmax(y))])
    pitch = max((hi - lo) / np.array([ax.bbox.width, ax.bbox.height])) / 2
    cell = np.floor((np.column_stack([x, y]) - lo) / max(pitch, 1e-12)).astype(np.int64)
    key = cell[:, 0] * (int(cell[:, 1].max(initial=0)) + 1) + cell[:, 1]
    order = np.lexsort((np.nan_to_num(c, nan=-np.inf), key))  # by cell, the greatest deviation last
    last = order[np.r_[key[order][1:] != key[order][:-1], True]]
    last = last[np.argsort(np.nan_to_num(c[last], nan=-np.inf), kind="stable")]  # greatest drawn on top
    return x[last], y[last], c[last]


def cell_png(plan: Plan) -> bytes | None:
    """The picture of the plan's cell, or None where the robot has no collision shapes."""
    from matplotlib import rcParams
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Polygon

    task = plan.task
    model = task.collision_model(plan.options.thresholds.clearance_mm / 1000.0)
    if model is None:
        return None
    path = plan.path
    reach = np.flatnonzero(np.isfinite(path.q).all(axis=1))
    fig = _figure(12, 5.6)
    views = ((fig.add_axes((0.05, 0.1, 0.39, 0.8)), (0, 1), "from above: x, y (mm, robot base)"),
             (fig.add_axes((0.49, 0.1, 0.39, 0.8)), (0, 2), "from the side: x, z (mm, robot base)"))
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)
    tcp_mm = m_to_mm(path.tcp_frames[:, :3, 3])
    dev_mm = m_to_mm(np.linalg.norm(path.deviation_m, axis=-1))
    seen = dev_mm[np.isfinite(dev_mm)]
    scale = dict(vmin=float(seen.min()), vmax=float(seen.max())) if seen.size else {}
    # a point as scatter's s=4 draws it (a disc 2 pt across under an edge of patch.linewidth in its colour)
    # as the filled disc of that outer size alone: the same pixels but for a few levels of antialiasing,
    # in half the time (stroking thousands of small circles was most of the picture's drawing)
    dot = (np.sqrt(4.0) + float(rcParams["patch.linewidth"])) ** 2
    picks = [(name, int(reach[int(round(f * (reach.size - 1)))]), colour) for name, f, colour in POSES] if reach.size else []
    ends = part_ends(task, model, path.q[[i for _, i, _ in picks]]) if picks else []
    for ax, (u, v), title in views:
        for box in model.obstacles:
            world = m_to_mm((corners * box.half_m) @ box.pose[:3, :3].T + box.pose[:3, 3])
            ax.add_patch(Polygon(_hull(world[:, [u, v]]), closed=True, facecolor=BOX_COLOURS[box.kind], alpha=0.45,
                                 edgecolor="k", lw=0.6,
                                 label=box.kind if box.name == box.kind else f"{box.kind} {box.name}"))
        for n, (name, i, colour) in enumerate(picks):  # a pose's outlines in one collection (not a patch each)
            ax.add_collection(PolyCollection(
                [_stadium(m_to_mm(ends[m][0][[u, v], n]), m_to_mm(ends[m][1][[u, v], n]), m_to_mm(c.radius_m))
                 for m, (_, c) in enumerate(model.parts)], closed=True, facecolors="none", edgecolors=colour,
                linewidths=0.8, label=f"robot at the {name} (k {path.k[i]:g})"))
        x, y, c = _per_pixel(ax, tcp_mm[:, u], tcp_mm[:, v], dev_mm)
        sc = ax.scatter(x, y, c=c, s=dot, linewidths=0, cmap="viridis", zorder=3, **scale)  # the colours of every point
        ax.set_aspect("equal")
        ax.autoscale_view()
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    views[0][0].legend(loc="upper left", fontsize=7, framealpha=0.8)
    fig.colorbar(sc, cax=fig.add_axes((0.9, 0.1, 0.015, 0.8)), label="predicted TCP deviation |dx| (mm)")
    c = path.clearance
    if c is not None:
        fig.suptitle(f"cell: least clearance {c.min_mm:.1f} mm ({c.pair}), asked {c.required_mm:g} mm"
                     if c.k is not None else "cell: no obstacles", fontsize=10)
    return _png(fig)
