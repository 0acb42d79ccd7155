"""The product of a CAM toolpath: the frame T_W^p(k) along cutting segments with a tool axis per point.

The generalisation of the seed's edge product (:class:`~stiffmill.core.product.ProductModel`):

* the product DoF ``k`` is the path length along the cut in mm (k = 0 at the first point). Between two
  cutting segments the tool leaves the part (a rapid or a retract); that link takes :data:`LINK_K_MM` of
  k, so k is the cut length to within 1e-6 mm per link, and the linking motion lasts its straight length
  at the rapid speed (``rapid_m_s``) -- the planner lets the spindle turn freely there, within the joint
  speeds;
* position and tool axis are interpolated linearly between the points (the axis renormalised);
* the reference direction of the product frame (its x, delta-alpha = 0) is the first cutting direction,
  carried along the tool axes by projection (rotation-minimising: it never turns about the tool axis by
  itself). So a constant delta-alpha is a constant spindle heading wherever the tool axis is constant,
  with no flips; where the axis tilts, the heading follows it by the least rotation;
* the feed frame (x = the path tangent, z = the tool axis) carries the process force, whose components
  are given as (feed, cross-feed, tool axis) as for an edge; the process force acts on cutting spans only.

Every segment is one "piece" (the edges of the seed): :meth:`edge_index` gives it. Corner angles are all
zero (the reference does not jump), so no stops to turn the spindle are needed inside a segment.
"""
from __future__ import annotations

import numpy as np

from ._checks import Shown, finite_array, finite_scalar, fmt_vector
from .errors import InputError
from .toolpath import Toolpath

__all__ = ["PathProduct", "LINK_K_MM", "DEFAULT_RAPID_M_S"]

LINK_K_MM = 1e-6  # k a link between two segments takes (mm): keeps k monotone, gives the link no weight
DEFAULT_RAPID_M_S = 0.25  # linking moves (LIN at this speed); KUKA's $VEL.CP limit is 2 m/s
_AXIAL_DEG = 10.0


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _transport(z: np.ndarray, x0: np.ndarray) -> np.ndarray:
    """x_i: x0 carried along the unit axes z (M, 3) by the least rotation that takes each axis to the next
    (rotation-minimising: no turn about the axis). An axis that flips by 180 deg in one step has no least
    rotation; the reference then keeps its direction (it is normal to both)."""
    x = np.empty_like(z)
    change = np.ones(len(z), dtype=bool)
    change[1:] = np.any(np.abs(np.diff(z, axis=0)) > 1e-15, axis=1)
    c0 = x0 - (x0 @ z[0]) * z[0]
    cx, cy, cz = (c0 / np.linalg.norm(c0)).tolist()
    starts = np.flatnonzero(change)
    ends = np.append(starts[1:], len(z))
    px, py, pz = z[0].tolist()
    # a sequential carry over thousands of 3-vectors: plain floats, numpy's per-call cost would dominate
    for a, b, (zx, zy, zz) in zip(starts.tolist(), ends.tolist(), z[starts].tolist()):
        vx, vy, vz = py * zz - pz * zy, pz * zx - px * zz, px * zy - py * zx  # prev x next
        s2, c = vx * vx + vy * vy + vz * vz, px * zx + py * zy + pz * zz
        if s2 > 1e-24:  # Rodrigues: R cur = c cur + v x cur + v (v . cur) (1 - c) / |v|^2
            f = (vx * cx + vy * cy + vz * cz) * (1.0 - c) / s2
            cx, cy, cz = (c * cx + (vy * cz - vz * cy) + vx * f, c * cy + (vz * cx - vx * cz) + vy * f,
                          c * cz + (vx * cy - vy * cx) + vz * f)
        d = cx * zx + cy * zy + cz * zz  # against rounding: exactly normal to the axis
        cx, cy, cz = cx - d * zx, cy - d * zy, cz - d * zz
        n = (cx * cx + cy * cy + cz * cz) ** 0.5
        cx, cy, cz = cx / n, cy / n, cz / n
        x[a:b] = (cx, cy, cz)
        px, py, pz = zx, zy, zz
    return x


class PathProduct:
    """The product of a :class:`~stiffmill.core.toolpath.Toolpath` placed in the world by ``part_in_world``
    (4, 4; m): see the module docstring. ``rapid_m_s`` is the speed of the linking moves."""

    def __init__(self, toolpath: Toolpath, part_in_world=None, rapid_m_s: float = DEFAULT_RAPID_M_S):
        if not isinstance(toolpath, Toolpath):
            raise InputError("product.toolpath", type(toolpath).__name__, "must be a Toolpath")
        t = np.eye(4) if part_in_world is None else finite_array("part_frame", part_in_world, (4, 4), "(4, 4)")
        r = t[:3, :3]
        if t.shape != (4, 4) or not np.allclose(r.T @ r, np.eye(3), atol=1e-9) or np.linalg.det(r) < 0:
            raise InputError("part_frame", Shown("<matrix>"), "must be a rigid transform (a rotation and a translation)")
        self.toolpath, self.part_in_world = toolpath, t
        self.rapid_m_s = finite_scalar("rapid_m_s", rapid_m_s, positive=True)
        segs = toolpath.segments
        pts = np.concatenate([s.points_m for s in segs]) @ r.T + t[:3, 3]
        z = _unit(np.concatenate([s.tool_dirs for s in segs]) @ r.T)
        seg = np.concatenate([np.full(len(s.points_m), i) for i, s in enumerate(segs)])
        feed = np.concatenate([s.feed_m_s for s in segs])
        step = np.linalg.norm(np.diff(pts, axis=0), axis=1) * 1e3  # mm
        link = seg[1:] != seg[:-1]  # span i -> i+1 leaves one segment for the next
        dk = np.where(link, LINK_K_MM, step)
        lines = np.concatenate([s.lines for s in segs])
        if np.any(dk[~link] <= 0):
            i = int(np.flatnonzero((dk <= 0) & ~link)[0])
            raise InputError(f"{toolpath.source}:{lines[i + 1]}", Shown(fmt_vector(pts[i + 1] * 1e3, "mm")),
                             "two successive points of a segment coincide")
        self.points, self.tool_dirs, self.segment_of_node, self.lines = pts, z, seg, lines
        self.k_nodes = np.concatenate([[0.0], np.cumsum(dk)])
        self.link_spans = link  # (M-1,) True where span i is a link
        self.link_seconds = np.where(link, step * 1e-3 / self.rapid_m_s, 0.0)
        self.span_feed_m_s = feed[1:]
        tangent = np.diff(pts, axis=0)
        # a link carries no cut; its end point is the first point of the next segment (k there belongs to
        # the span that ends there), whose feed direction is that of the next segment's first move
        for span in np.flatnonzero(link).tolist():
            tangent[span] = tangent[span + 1]
        tz = z[1:]
        along = np.abs(np.einsum("ij,ij->i", _unit(tangent), tz))
        if np.any(along[~link] > np.cos(np.radians(_AXIAL_DEG))):
            i = int(np.flatnonzero((along > np.cos(np.radians(_AXIAL_DEG))) & ~link)[0])
            raise InputError(f"{toolpath.source}:{lines[i + 1]}", Shown(fmt_vector(pts[i + 1] * 1e3, "mm")),
                             f"the cut moves along the tool axis (within {_AXIAL_DEG:g} deg): a plunge or retract "
                             "is a linking move, not a cutting one")
        self.span_tangent = _unit(tangent)
        self.x_ref = _transport(z, self.span_tangent[0])
        starts = np.flatnonzero(np.concatenate([[True], link]))
        self.segment_k = np.stack([self.k_nodes[starts], self.k_nodes[np.append(starts[1:] - 1, len(pts) - 1)]], axis=1)

    # ---- the interface of the product the RMP space uses (the edge product has the same) ----------
    #: no stops inside a cut: the reference does not jump; the spindle re-orients during the links
    stops_at_corners = False

    @property
    def n(self) -> int:
        """Number of pieces: the cutting segments."""
        return len(self.toolpath.segments)

    @property
    def k_max(self) -> float:
        return float(self.k_nodes[-1])

    @property
    def corner_angles(self) -> np.ndarray:
        """(n - 1,) zeros: the reference direction does not jump from one segment to the next."""
        return np.zeros(self.n - 1)

    @property
    def corner_k(self) -> np.ndarray:
        """(n - 1,) k where segment m ends (the link to segment m + 1 follows)."""
        return self.segment_k[:-1, 1].copy()

    def _check_k(self, k) -> np.ndarray:
        k = finite_array("k", k)
        tol = 1e-9 * max(self.k_max, 1.0)
        if np.any(k < -tol) or np.any(k > self.k_max + tol):
            bad = k[(k < -tol) | (k > self.k_max + tol)].ravel()[0]
            raise InputError("k", float(bad), f"outside the product bounds [0, {self.k_max:g}] mm of path length")
        return np.clip(k, 0.0, self.k_max)

    def _span(self, k: np.ndarray):
        """Span index (the span ends at or after k; k at a point belongs to the span that ends there) and
        the local parameter u in [0, 1]."""
        i = np.clip(np.searchsorted(self.k_nodes, k, side="left") - 1, 0, len(self.k_nodes) - 2)
        k0, k1 = self.k_nodes[i], self.k_nodes[i + 1]
        return i, (k - k0) / (k1 - k0)

    def edge_index(self, k) -> np.ndarray:
        """0-based segment of each k (inside a link: the segment it leaves; at its end: the next one)."""
        i, u = self._span(self._check_k(k))
        return np.where(self.link_spans[i] & (u >= 1.0), self.segment_of_node[np.minimum(i + 1, len(self.k_nodes) - 1)],
                        self.segment_of_node[i])

    def is_link(self, k) -> np.ndarray:
        """True where k lies inside a link between two segments (the tool is off the part)."""
        i, u = self._span(self._check_k(k))
        return self.link_spans[i] & (u > 0) & (u < 1)

    def links_between(self, k) -> np.ndarray:
        """(N - 1,) True where successive samples k[i] -> k[i+1] span a link between two segments."""
        k = np.asarray(k, dtype=float)
        return self.is_link(0.5 * (k[:-1] + k[1:]))

    def position(self, k) -> np.ndarray:
        i, u = self._span(self._check_k(k))
        return self.points[i] + u[..., None] * (self.points[i + 1] - self.points[i])

    def _axes(self, k: np.ndarray):
        i, u = self._span(k)
        z = _unit(self.tool_dirs[i] + u[..., None] * (self.tool_dirs[i + 1] - self.tool_dirs[i]))
        x = self.x_ref[i] + u[..., None] * (self.x_ref[i + 1] - self.x_ref[i])
        return i, u, z, x

    @staticmethod
    def _frame_rot(x: np.ndarray, z: np.ndarray) -> np.ndarray:
        x = _unit(x - np.einsum("...i,...i->...", x, z)[..., None] * z)
        return np.stack([x, np.cross(z, x), z], axis=-1)

    def rotation(self, k) -> np.ndarray:
        """Rotation world <- product frame (x = the reference direction, z = the tool axis): (...) -> (..., 3, 3)."""
        _, _, z, x = self._axes(self._check_k(k))
        return self._frame_rot(x, z)

    def feed_rotation(self, k) -> np.ndarray:
        """Rotation world <- feed frame (x = the path tangent, z = the tool axis): (...) -> (..., 3, 3)."""
        i, _, z, _ = self._axes(self._check_k(k))
        return self._frame_rot(self.span_tangent[i], z)

    def where(self, k: float) -> str:
        """k in a message in the file's terms: the operation, the point (or the move between two) with its
        line, and the position in the file's unit and frame, e.g. ``k = 19151.5 mm (operation 'SLOT1',
        point 1 of 101, line 4475, at (-0.023, 1.7795, 1.9004) inch)``."""
        kk = float(self._check_k(np.array([k]))[0])
        i = int(np.clip(np.searchsorted(self.k_nodes, kk, side="right") - 1, 0, len(self.k_nodes) - 1))
        s = int(self.segment_of_node[i])
        first = int(np.searchsorted(self.segment_of_node, s))
        seg, tp = self.toolpath.segments[s], self.toolpath
        inv = np.linalg.inv(self.part_in_world)
        p = tp.in_file_units(inv[:3, :3] @ self.position(np.array([kk]))[0] + inv[:3, 3])
        at = f"at ({', '.join(f'{x:.6g}' for x in p)}) {tp.length_unit}"
        # points are counted as the file's records: an arc's interpolated points are its one record
        lines = self.lines[first:first + len(seg.points_m)]
        record = np.cumsum(np.concatenate([[True], lines[1:] != lines[:-1]]))
        j, last = i - first, len(lines) - 1
        if abs(self.k_nodes[i] - kk) < 1e-6 and (j == last or lines[j + 1] != lines[j]) or j == last:
            spot = f"point {record[j]} of {record[-1]}, line {int(lines[j])}"
        else:
            spot = f"on the move to point {record[j + 1]} of {record[-1]}, line {int(lines[j + 1])}"
        return f"k = {kk:g} mm (operation {seg.operation!r}, {spot}, {at})"

    def cutting(self, k) -> np.ndarray:
        """1.0 where the tool cuts at k, 0.0 inside a link (no process force there)."""
        return np.where(self.is_link(k), 0.0, 1.0)

    def frame(self, k) -> np.ndarray:
        """T_W^p(k): (...) -> (..., 4, 4)."""
        k = self._check_k(k)
        i, u, z, x = self._axes(k)
        t = np.zeros(k.shape + (4, 4))
        t[..., :3, :3] = self._frame_rot(x, z)
        t[..., :3, 3] = self.points[i] + u[..., None] * (self.points[i + 1] - self.points[i])
        t[..., 3, 3] = 1.0
        return t

    def seconds_per_k(self, k_to, feed_m_s: float | None = None) -> np.ndarray:
        """Time (s) per mm of k on the span that ends at ``k_to``: the programmed feed on a cut (``feed_m_s``,
        the process's, is not used: the program states its own), the link's whole time over its k on a link."""
        i, _ = self._span(self._check_k(k_to))
        with np.errstate(divide="ignore"):
            return np.where(self.link_spans[i], self.link_seconds[i] / LINK_K_MM, 1e-3 / self.span_feed_m_s[i])

    #: planning rows every this many mm of cut unless told otherwise (the edge product: 1 per k). The plan is
    #: evaluated exactly at every point of the toolpath; rows 1 to 8 mm apart give plans of the same mean
    #: deviation to 0.006 % on the real NX program (first 3,000 points and whole), 4 mm takes half the time
    #: of 2 mm (benchmarks/bench_toolpath.py --k-steps)
    default_k_step = 4.0
    #: the state cost is exact every 12 deg of delta-alpha, interpolated between (0.03 % of the cost at
    #: most from 6 deg on the seed's square; plans within 0.002 % of the exact grid's on the real NX program,
    #: benchmarks/bench_toolpath.py)
    default_exact_dalpha_step_deg = 12.0
    #: the DP turns the spindle by at most 2 deg per mm within a cut (8 deg per 4 mm row): the joints
    #: would allow tens of degrees per row at CAM feeds, which would cost memory and time for turns a
    #: stiff plan does not make; the links between cuts are free
    max_turn_deg_per_k = 2.0

    def k_grid(self, step: float = 1.0) -> np.ndarray:
        """The planning rows: each segment from its first to its last point in equal steps of at most
        ``step`` mm (no rows inside links). The points of the toolpath themselves are :attr:`k_nodes`;
        a plan is evaluated there (:meth:`samples`)."""
        step = finite_scalar("k_step", step, positive=True)
        a, b = self.segment_k[:, 0], self.segment_k[:, 1]
        n = np.maximum(np.ceil((b - a) / step - 1e-9).astype(np.int64), 1)
        seg = np.repeat(np.arange(a.size), n + 1)
        j = np.arange(seg.size) - np.repeat(np.cumsum(n + 1) - (n + 1), n + 1)
        # a segment's last row exactly at its end (a + (b - a) n / n may round past it, into the link)
        return np.where(j == n[seg], b[seg], a[seg] + (b - a)[seg] * j / n[seg])

    def samples(self, k_rows) -> np.ndarray:
        """The k a plan on the rows ``k_rows`` is evaluated at: the rows and every point of the toolpath."""
        return np.union1d(np.asarray(k_rows, dtype=float), self.k_nodes)
