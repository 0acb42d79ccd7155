"""Product model: the milling edges and the frame T_W^p(k) of seed Algorithm 1 / Eq. (1).

The product DoF is the path parameter ``k``. Edge ``m`` (1-based, as in the paper) covers
``k in [0, l]`` for m = 1 and ``k in ((m-1)*l, m*l]`` for m > 1, so

* ``k = 0`` is the start of edge 1 and ``k = n*l`` the end of edge n;
* exactly at a corner ``k = m*l`` (1 <= m < n) the frame belongs to edge m: the position is the end
  point of edge m and the orientation is still edge m's. Edge m+1's orientation applies for any
  ``k > m*l``; the state cost therefore steps at the corners (seed Section 6.1, Figure 11).

Inside edge m the position is ``V_S + u (V_E - V_S)`` with the local parameter ``u = (k - (m-1) l) / l``
(the paper writes ``k/l`` for every edge; the local form is what makes each edge span its own
interval). The rotation has x = machining (feed) direction and z = the direction the tool points;
x is made orthogonal to z, y = z x x.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ._checks import Shown, finite_array, finite_scalar, fmt_number, fmt_vector, plain, unit_vector
from .errors import InputError, RangeError
from .frames import frame_from_axes

__all__ = ["Edge", "ProductModel", "Workpiece", "edge_label"]


def edge_label(index: int, count: int, name: str = "") -> str:
    """How messages name edge ``index`` (0-based) of ``count``: 1-based, with its name (``edge 2 of 4 'B-C'``)."""
    return f"edge {index + 1} of {count}" + (f" {name!r}" if name and name != str(index + 1) else "")


@dataclass(frozen=True)
class Workpiece:
    """The workpiece geometry: a triangle mesh in world coordinates (m)."""

    name: str
    vertices: np.ndarray
    triangles: np.ndarray

    def __post_init__(self):
        v = finite_array(f"workpiece {self.name!r}.vertices", self.vertices, (3,), "(n, 3)")
        t = np.asarray(self.triangles)
        if v.ndim != 2 or t.ndim != 2 or t.shape[1:] != (3,) or not np.issubdtype(t.dtype, np.integer):
            raise InputError(f"workpiece {self.name!r}", Shown(f"vertices {v.shape}, triangles {t.shape}"),
                             "needs vertices (n, 3) and integer triangles (m, 3)")
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise InputError(f"workpiece {self.name!r}.triangles", int(t.max()), f"indexes beyond the {len(v)} vertices")
        object.__setattr__(self, "vertices", v)
        object.__setattr__(self, "triangles", t.astype(np.int64))

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corner of the bounding box (m)."""
        return np.stack([self.vertices.min(axis=0), self.vertices.max(axis=0)])


# plausible ranges of the product (see Edge and ProductModel)
EDGE_LENGTH_MM = (0.01, 20_000.0)
POINT_LIMIT_M = 1000.0
L_RANGE = (0.1, 10_000.0)
UPWARD_TOOL_Z = 0.1


@dataclass(frozen=True)
class Edge:
    """One straight milling edge, in world coordinates (m).

    Parameters
    ----------
    start, end : (3,) float
        Start and end point V_S, V_E of the edge (m), each within 1 km of the world origin.
    tool_dir : (3,) float
        Direction in which the milling tool points (z of the product frame).
    feed_dir : (3,) float, optional
        Machining direction (x of the product frame); defaults to ``end - start``.
    name : str
        The user's name of the edge, used in messages.
    allow_upward_tool : bool
        Accept a tool pointing upward on this edge (see :class:`ProductModel`).

    Plausible ranges: the edge is 0.01 mm .. 20 m long (a :class:`~stiffmill.core.errors.RangeError` otherwise).
    """

    start: np.ndarray
    end: np.ndarray
    tool_dir: np.ndarray
    feed_dir: np.ndarray | None = None
    name: str = ""
    allow_upward_tool: bool = False

    def __post_init__(self):
        label = f"edge {self.name!r}" if self.name else "edge"
        start = finite_array(f"{label}.start", self.start, (3,), "(3,)")
        end = finite_array(f"{label}.end", self.end, (3,), "(3,)")
        if start.shape != (3,) or end.shape != (3,):
            raise InputError(f"{label}.start/end", (Shown(fmt_vector(start)), Shown(fmt_vector(end))),
                             "must be 3-vectors")
        for which, p in (("start", start), ("end", end)):
            if float(np.max(np.abs(p))) > POINT_LIMIT_M:
                raise InputError(f"{label}.{which}", Shown(fmt_vector(p, "m")),
                                 f"lies more than {fmt_number(POINT_LIMIT_M)} m from the world origin; "
                                 "the world frame of a milling cell is a few metres across")
        length = float(np.linalg.norm(end - start))
        if length < 1e-9:
            raise InputError(f"{label}.end", Shown(fmt_vector(end, "m")), "edge has zero length (end equals start)")
        lo, hi = EDGE_LENGTH_MM
        if not lo <= length * 1e3 <= hi:
            raise RangeError(f"{label}.length", Shown(f"{fmt_number(length * 1e3)} mm"), "length of an edge",
                             f"{fmt_number(lo)} mm..{fmt_number(hi / 1e3)} m",
                             context=f"from {fmt_vector(start * 1e3)} to {fmt_vector(end * 1e3)} mm")
        z = unit_vector(f"{label}.tool_dir", self.tool_dir)
        x = unit_vector(f"{label}.feed_dir", end - start if self.feed_dir is None else self.feed_dir)
        if abs(float(x @ z)) > 1.0 - 1e-9:
            raise InputError(f"{label}.tool_dir", Shown(fmt_vector(self.tool_dir)),
                             f"is parallel to the feed direction {fmt_vector(x)}; the product frame is undefined")
        if not isinstance(self.allow_upward_tool, (bool, np.bool_)):
            raise InputError(f"{label}.allow_upward_tool", plain(self.allow_upward_tool), "must be True or False")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "tool_dir", z)
        object.__setattr__(self, "feed_dir", x)
        object.__setattr__(self, "allow_upward_tool", bool(self.allow_upward_tool))

    @property
    def length(self) -> float:
        """Length of the edge (m)."""
        return float(np.linalg.norm(self.end - self.start))

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation world -> product frame of this edge (the paper's R_q(q_m))."""
        return frame_from_axes(self.feed_dir, self.tool_dir)


@dataclass(frozen=True)
class ProductModel:
    """The user's sequence of milling edges with the normalisation constant ``l`` (seed Section 4.1).

    ``l`` (the paper's normalisation, k per edge) is 0.1 .. 10,000: the cost grid has n l / k_step + 1
    k values. A tool pointing upward -- ``tool_dir`` with a world z component above 0.1, i.e. against
    gravity, a spindle below the part pointing up -- is refused unless ``allow_upward_tool`` is set on
    the product or on that edge: with the world z up it is almost always a flipped tool axis.
    The edges form one path: each starts where the one before ends (to 1 µm).
    Errors about one edge name it 1-based (``edge 2 of 4 'B-C'``) and carry ``edge_number`` (1-based).
    """

    edges: tuple[Edge, ...]
    l: float = 100.0
    workpiece: Workpiece | None = None
    allow_upward_tool: bool = False
    _starts: np.ndarray = field(init=False, repr=False, compare=False)
    _deltas: np.ndarray = field(init=False, repr=False, compare=False)
    _rotations: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        edges = tuple(self.edges)
        if not edges:
            raise InputError("product.edges", Shown("()"), "at least one milling edge is needed")
        for i, e in enumerate(edges):
            if not isinstance(e, Edge):
                raise InputError(f"product.edges[{i}]", plain(e), "must be an Edge")
        lo, hi = L_RANGE
        l_norm = finite_scalar("product.l", self.l, positive=True)
        if not lo <= l_norm <= hi:
            raise RangeError("product.l", plain(self.l), "edge normalisation l (k per edge)",
                             f"{fmt_number(lo)}..{fmt_number(hi)}")
        if not isinstance(self.allow_upward_tool, (bool, np.bool_)):
            raise InputError("product.allow_upward_tool", plain(self.allow_upward_tool), "must be True or False")
        for i, e in enumerate(edges):
            if e.tool_dir[2] > UPWARD_TOOL_Z and not (self.allow_upward_tool or e.allow_upward_tool):
                exc = InputError(f"{edge_label(i, len(edges), e.name)}.tool_dir", Shown(fmt_vector(e.tool_dir)),
                                 f"the tool points upward (world z component {e.tool_dir[2]:.3g} > {UPWARD_TOOL_Z:g}, "
                                 "against gravity: a spindle below the part pointing up); if that is meant, set "
                                 "allow_upward_tool on the edge or the product")
                exc.edge_number = i + 1
                raise exc
        for i in range(1, len(edges)):  # one path: each edge starts where the last ended
            gap = float(np.linalg.norm(edges[i].start - edges[i - 1].end))
            if gap > 1e-6:
                exc = InputError(f"{edge_label(i, len(edges), edges[i].name)}.start",
                                 Shown(fmt_vector(edges[i].start * 1e3, "mm")),
                                 f"is {gap * 1e3:.3f} mm from the end of {edge_label(i - 1, len(edges), edges[i - 1].name)}: "
                                 "a milling path must be continuous")
                exc.edge_number = i + 1
                raise exc
        object.__setattr__(self, "edges", edges)
        object.__setattr__(self, "l", l_norm)
        object.__setattr__(self, "allow_upward_tool", bool(self.allow_upward_tool))
        object.__setattr__(self, "_starts", np.stack([e.start for e in edges]))
        object.__setattr__(self, "_deltas", np.stack([e.end - e.start for e in edges]))
        object.__setattr__(self, "_rotations", np.stack([e.rotation for e in edges]))

    @property
    def n(self) -> int:
        """Number of edges."""
        return len(self.edges)

    @property
    def k_max(self) -> float:
        """Upper bound of the product DoF, ``n * l`` (k_min = 0)."""
        return self.n * self.l

    def _check_k(self, k) -> np.ndarray:
        k = finite_array("k", k)
        tol = 1e-9 * self.k_max
        if np.any(k < -tol) or np.any(k > self.k_max + tol):
            bad = k[(k < -tol) | (k > self.k_max + tol)].ravel()[0]
            raise InputError("k", float(bad), f"outside the product bounds [0, {self.k_max:g}]")
        return np.clip(k, 0.0, self.k_max)

    def edge_index(self, k) -> np.ndarray:
        """0-based edge index for each ``k`` (...) -> (...) int, per Algorithm 1's intervals."""
        k = self._check_k(k)
        return np.clip(np.ceil(k / self.l).astype(np.int64) - 1, 0, self.n - 1)

    def local_parameter(self, k) -> np.ndarray:
        """Position along the edge, ``u in [0, 1]``, for each ``k`` (...) -> (...)."""
        k = self._check_k(k)
        return k / self.l - self.edge_index(k)

    def rotation(self, k) -> np.ndarray:
        """Rotation world -> product frame for each ``k``: (...) -> (..., 3, 3)."""
        return self._rotations[self.edge_index(k)]

    def position(self, k) -> np.ndarray:
        """Point of the path for each ``k`` (m): (...) -> (..., 3)."""
        m = self.edge_index(k)
        u = self.local_parameter(k)
        return self._starts[m] + u[..., None] * self._deltas[m]

    def frame(self, k) -> np.ndarray:
        """T_W^p(k) of Eq. (1): (...) -> (..., 4, 4)."""
        k = self._check_k(k)
        m = self.edge_index(k)
        u = k / self.l - m
        t = np.zeros(k.shape + (4, 4))
        t[..., :3, :3] = self._rotations[m]
        t[..., :3, 3] = self._starts[m] + u[..., None] * self._deltas[m]
        t[..., 3, 3] = 1.0
        return t

    # ---- the interface the RMP space uses, shared with the toolpath product (core/path_product.py) ----
    @property
    def corner_angles(self) -> np.ndarray:
        """(n - 1,) angle phi_m (rad) the product frame turns about the tool axis at corner m (k = m l)."""
        rots = self._rotations
        rel = np.swapaxes(rots[:-1], -1, -2) @ rots[1:]
        return np.arctan2(rel[:, 1, 0], rel[:, 0, 0])

    #: the tool may stop at a corner to turn about its axis (seed Figure 9)
    stops_at_corners = True
    #: planning rows every this much k unless told otherwise
    default_k_step = 1.0
    #: the state cost is exact at every grid column (the paper's)
    default_exact_dalpha_step_deg = None
    #: turns of the spindle within a cut are bounded by the joint speeds only
    max_turn_deg_per_k = None

    def samples(self, k_rows) -> np.ndarray:
        """The k a plan on the rows ``k_rows`` is evaluated at: the rows themselves."""
        return np.asarray(k_rows, dtype=float)

    @property
    def corner_k(self) -> np.ndarray:
        """(n - 1,) k of the corners, m l."""
        return np.arange(1, self.n) * self.l

    def feed_rotation(self, k) -> np.ndarray:
        """Rotation world <- feed frame; on an edge the product frame is the feed frame (x = feed)."""
        return self.rotation(k)

    def where(self, k: float) -> str:
        """k in a message: ``k = 150 (edge 2 of 4 'B-C')``."""
        m = int(self.edge_index(np.array([k]))[0])
        return f"k = {float(k):g} ({edge_label(m, self.n, self.edges[m].name)})"

    def cutting(self, k) -> np.ndarray:
        """1.0 everywhere: the edges are cut end to end."""
        return np.ones(np.shape(k))

    def is_link(self, k) -> np.ndarray:
        """False everywhere: the edges join without links (a toolpath's segments have them)."""
        return np.zeros(np.shape(k), dtype=bool)

    def links_between(self, k) -> np.ndarray:
        """(N - 1,) False: no links between an edge task's samples."""
        return np.zeros(max(np.size(k) - 1, 0), dtype=bool)

    def seconds_per_k(self, k_to, feed_m_s: float) -> np.ndarray:
        """Time (s) the feed ``feed_m_s`` needs per unit of k on the edge the stretch ending at ``k_to`` lies on."""
        lengths = np.array([e.length for e in self.edges])
        return lengths[self.edge_index(k_to)] / self.l / feed_m_s

    def k_grid(self, step: float = 1.0) -> np.ndarray:
        """k values from 0 to n*l inclusive, every ``step`` (must divide l into whole steps)."""
        step = finite_scalar("k_step", step, positive=True)
        count = self.k_max / step
        if abs(count - round(count)) > 1e-9:
            raise InputError("k_step", step, f"does not divide n*l = {self.k_max:g} into whole steps")
        return np.linspace(0.0, self.k_max, int(round(count)) + 1)
