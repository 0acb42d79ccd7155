"""A CAM toolpath, the general source of the product: cutting segments between rapids and retracts.

The readers of APT CL data, G-code and point lists (``adapters/toolpaths``) build a :class:`Toolpath`;
:mod:`stiffmill.core.path_product` turns one into the product of the RMP space. The seed's straight
edges are the special case of one segment per edge.

Conventions (SI inside, like all of core):

* positions are TCP positions in the toolpath's own frame (the CL/G-code origin, MSYS applied), in m;
* ``tool_dirs`` is the direction the tool points, from the spindle to the tip -- the product frame's z
  (an edge's ``tool_dir``). APT's ``GOTO/x,y,z,i,j,k`` gives the opposite (tip to spindle): readers
  negate it; a 3-axis G17 program points along -z;
* ``feed_m_s[i]`` is the programmed feed of the move that ends at point ``i`` (entry 0 repeats entry 1);
* ``lines[i]`` is the 1-based line of the file that put point ``i`` there (for messages in the file's
  terms), ``length_unit`` the unit the file states ("mm" or "inch").
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._checks import Shown, finite_array, plain
from .errors import InputError

__all__ = ["Tool", "CuttingSegment", "Toolpath", "LENGTH_UNITS"]

LENGTH_UNITS = {"mm": 1e-3, "inch": 0.0254}  # m per unit


@dataclass(frozen=True)
class Tool:
    """The cutter of a segment as the toolpath states it (TLDATA, CUTTER, a T word); None where unknown."""

    name: str = ""
    number: int | None = None
    diameter_m: float | None = None
    corner_radius_m: float | None = None
    length_m: float | None = None


@dataclass(frozen=True)
class CuttingSegment:
    """One continuous cut: N >= 2 TCP positions with the tool's pointing direction and the feed.

    ``operation`` names the operation it belongs to (``TOOL PATH/<name>``, a G-code comment, ...);
    ``tool``, ``spindle_rpm`` and ``spindle_direction`` ("cw" for M03/CLW, "ccw") are what the toolpath
    states, None where it does not.
    """

    points_m: np.ndarray
    tool_dirs: np.ndarray
    feed_m_s: np.ndarray
    lines: np.ndarray
    operation: str = ""
    tool: Tool | None = None
    spindle_rpm: float | None = None
    spindle_direction: str | None = None

    def __post_init__(self):
        label = f"segment of {self.operation!r}" if self.operation else "segment"
        p = finite_array(f"{label}.points_m", self.points_m, (3,), "(N, 3)")
        if p.ndim != 2 or len(p) < 2:
            raise InputError(f"{label}.points_m", Shown(f"<{len(p) if p.ndim == 2 else 0} points>"),
                             "a cutting segment needs at least 2 points")
        n = len(p)
        z = finite_array(f"{label}.tool_dirs", self.tool_dirs, (3,), "(N, 3)")
        if z.shape != (n, 3):
            raise InputError(f"{label}.tool_dirs", Shown(f"<array {z.shape}>"), f"must be ({n}, 3) like points_m")
        norm = np.linalg.norm(z, axis=1)
        if np.any(norm < 1e-9):
            i = int(np.argmax(norm < 1e-9))
            raise InputError(f"{label}.tool_dirs[{i}]", plain(z[i]), "is a zero vector")
        f = finite_array(f"{label}.feed_m_s", self.feed_m_s)
        if f.shape != (n,) or np.any(f <= 0):
            raise InputError(f"{label}.feed_m_s", Shown(f"<array {f.shape}>"), f"must be ({n},) feeds > 0")
        lines = np.asarray(self.lines)
        if lines.shape != (n,) or not np.issubdtype(lines.dtype, np.integer):
            raise InputError(f"{label}.lines", Shown(f"<array {lines.shape}>"), f"must be ({n},) line numbers")
        if self.spindle_direction not in (None, "cw", "ccw"):
            raise InputError(f"{label}.spindle_direction", self.spindle_direction, "must be 'cw', 'ccw' or None")
        object.__setattr__(self, "points_m", p)
        object.__setattr__(self, "tool_dirs", z / norm[:, None])
        object.__setattr__(self, "feed_m_s", f)
        object.__setattr__(self, "lines", lines.astype(np.int64))

    @property
    def length_m(self) -> float:
        """Path length of the segment (m)."""
        return float(np.linalg.norm(np.diff(self.points_m, axis=0), axis=1).sum())


@dataclass(frozen=True)
class Toolpath:
    """The cutting segments of a toolpath file in program order, with where they came from.

    ``warnings`` lists what the reader did not use (unknown records, one line each, ``file:line: ...``).
    """

    segments: tuple[CuttingSegment, ...]
    source: str = "<toolpath>"
    length_unit: str = "mm"
    warnings: tuple[str, ...] = ()

    def __post_init__(self):
        segs = tuple(self.segments)
        if not segs:
            raise InputError(f"{self.source}", Shown("<no cutting moves>"),
                             "the toolpath holds no cutting segment (only rapids, or nothing)")
        for i, s in enumerate(segs):
            if not isinstance(s, CuttingSegment):
                raise InputError(f"{self.source}: segments[{i}]", plain(s), "must be a CuttingSegment")
        if self.length_unit not in LENGTH_UNITS:
            raise InputError(f"{self.source}: length_unit", self.length_unit, f"must be one of {', '.join(LENGTH_UNITS)}")
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "warnings", tuple(self.warnings))

    @property
    def points(self) -> int:
        """Number of points over all segments."""
        return sum(len(s.points_m) for s in self.segments)

    @property
    def operations(self) -> list[str]:
        """The operation names in program order, each once."""
        return list(dict.fromkeys(s.operation for s in self.segments))

    def in_file_units(self, value_m) -> np.ndarray:
        """A length (or position) in m written in the file's unit."""
        return np.asarray(value_m, dtype=float) / LENGTH_UNITS[self.length_unit]
