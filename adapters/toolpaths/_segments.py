"""The cutting-segment builder that the APT, G-code and CSV readers feed, move by move.

A cutting segment is a run of consecutive feed moves. It ends at a rapid move, at a change of operation,
tool or spindle state (the *context*), at an explicit break (a tool change record) and before a linking
move: a straight feed move within :data:`AXIAL_DEG` of the tool axis (a plunge or a retract); the next
segment starts where such a move ends. Arcs are always cutting moves. Moves of zero length are skipped
(counted in one warning); segments shorter than 2 points or of zero length are dropped (one warning).

Positions are in m and tool directions unit vectors from the spindle to the tip; the readers convert.
Straight moves are handled with plain floats (no numpy per point), or many at once as arrays
(:meth:`SegmentBuilder.feed_many`, with the same result); arcs arrive as arrays.
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import PurePath

import numpy as np

from stiffmill.core._checks import Shown
from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import CuttingSegment, Tool

# how a reader's caller gives the length unit, for its messages (the command line says "--units")
UNITS_FROM = "the units argument"

__all__ = ["AXIAL_DEG", "ZERO_LENGTH_M", "Context", "SegmentBuilder"]

AXIAL_DEG = 10.0  # a straight move within this angle of the tool axis is a plunge or retract
ZERO_LENGTH_M = 1e-9  # moves shorter than this (1 nm) are skipped
_COS_AXIAL = math.cos(math.radians(AXIAL_DEG))


@dataclass(frozen=True)
class Context:
    """What a segment shares over all its points: operation, tool and spindle state."""

    operation: str = ""
    tool: Tool | None = None
    spindle_rpm: float | None = None
    spindle_direction: str | None = None


class SegmentBuilder:
    """Collects moves in program order and cuts them into :class:`CuttingSegment` objects.

    ``source`` names the file in messages; ``no_feed_problem`` is the message of the InputError raised
    when a cutting move has no feed rate (feed ``None``).
    """

    def __init__(self, source: str, no_feed_problem: str = "a cutting move before any feed rate is set"):
        self.source = source
        self.no_feed_problem = no_feed_problem
        self.context = Context()
        self.segments: list[CuttingSegment] = []
        self._cur: tuple[float, float, float] | None = None  # current position (m), None while unknown
        self._cur_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)
        self._cur_line = 0
        self._open = False
        self._ctx: Context | None = None
        self._run: list = []  # straight moves of the open segment: (point, tool dir, feed, line)
        self._chunks: list = []  # arrays (points, dirs, feeds, lines) of the open segment, in order
        self._n_zero = 0
        self._first_zero = 0
        self._dropped: list[int] = []
        self._unknown_start: list[int] = []
        self._started = False  # True once any position was known

    # -- state -------------------------------------------------------------------------------------------
    @property
    def position(self) -> tuple[float, float, float] | None:
        """The current position (m), None before the first move."""
        return self._cur

    @property
    def is_open(self) -> bool:
        """True while a cutting segment is being collected."""
        return self._open

    @property
    def tool_dir(self) -> tuple[float, float, float]:
        """The tool direction at the current position."""
        return self._cur_dir

    def set_context(self, context: Context) -> None:
        """Operation, tool and spindle from now on; a cut in another context ends before the next move."""
        self.context = context

    def forget_position(self) -> None:
        """The position is no longer known (e.g. after a G-code canned cycle): end the cut."""
        self.break_()
        self._cur = None

    def break_(self) -> None:
        """End the current segment (a tool change, the end of an operation)."""
        if self._open:
            self._close()

    # -- moves -------------------------------------------------------------------------------------------
    def rapid_to(self, p, d, line: int) -> None:
        """A rapid move to ``p`` (3 floats, m) with tool direction ``d``: ends the current segment."""
        self.break_()
        self._cur = (float(p[0]), float(p[1]), float(p[2]))
        self._cur_dir = (float(d[0]), float(d[1]), float(d[2]))
        self._cur_line = line
        self._started = True

    def feed_to(self, p, d, feed: float | None, line: int, record: str = "") -> None:
        """A straight feed move to ``p`` with tool direction ``d`` (unit) at ``feed`` (m/s); tuples of floats.

        A move from an unknown position only sets the position (reported, except for the program's first
        move); one along the tool axis is a linking move. ``record`` is the source text, quoted when the feed
        is missing.
        """
        cur = self._cur
        if cur is None:
            if self._started:  # the program's first move only sets the start; later ones are reported
                self._unknown_start.append(line)
            self._started = True
            self._cur, self._cur_dir, self._cur_line = p, d, line
            return
        dx, dy, dz = p[0] - cur[0], p[1] - cur[1], p[2] - cur[2]
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        if length <= ZERO_LENGTH_M:
            self._zero(line)
            self._cur_dir = d
            return
        if abs(dx * d[0] + dy * d[1] + dz * d[2]) >= _COS_AXIAL * length:
            self.break_()  # plunge or retract: a linking move
        else:
            self._begin(line, feed, record)
            self._run.append((p, d, feed, line))
        self._cur, self._cur_dir, self._cur_line = p, d, line

    def feed_many(self, pts: np.ndarray, dirs: np.ndarray, feed: float | None, lines: np.ndarray,
                  record: Callable[[int], str]) -> None:
        """Straight feed moves to the rows of ``pts`` (k, 3) with ``dirs`` (k, 3): what ``feed_to`` does for
        each row in turn, vectorised. ``lines`` (k,) int64 per row; ``record(i)`` the source text of row i
        (asked for only for messages and the rare row that goes through ``feed_to``).
        """
        k, i = len(pts), 0
        if not k:
            return
        if self._cur is None:
            self._feed_row(pts, dirs, feed, lines, record, 0)  # only sets the position
            i = 1
        # each move against the previous row; right wherever that row was kept (not a zero-length move)
        delta = pts - np.concatenate((np.array([self._cur]), pts[:-1]))
        sq, along = delta * delta, delta * dirs
        length = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
        axial = np.abs(along[:, 0] + along[:, 1] + along[:, 2]) >= _COS_AXIAL * length
        zeros = (length <= ZERO_LENGTH_M).nonzero()[0].tolist() + [k]
        z = 0
        while i < k:
            while zeros[z] < i:
                z += 1
            if zeros[z] > i:
                self._feed_rows(pts, dirs, feed, lines, record, axial, i, zeros[z])
                i = zeros[z]
            # a zero-length move, and the moves after it one by one until one is kept (the start moved)
            while i < k:
                skipped = self._n_zero
                self._feed_row(pts, dirs, feed, lines, record, i)
                i += 1
                if self._n_zero == skipped:
                    break

    def feed_arc(self, pts: np.ndarray, dirs: np.ndarray, feed: float | None, lines: np.ndarray,
                 first_line: int, record: str = "") -> None:
        """An interpolated arc: ``pts`` (k, 3) m after the current point, ``dirs`` (k, 3), ``lines`` (k,).

        ``first_line`` is the line of the record that made the arc (for messages).
        """
        cur = self._cur
        if cur is None:
            raise InputError(f"{self.source}:{first_line}", Shown(record), "an arc needs a start point: "
                             "no move before it")
        last = pts[-1]
        if len(pts) == 1 and math.dist(cur, last) <= ZERO_LENGTH_M:
            self._zero(first_line)
            return
        self._begin(first_line, feed, record)
        self._flush()
        self._chunks.append((np.asarray(pts, dtype=float), np.asarray(dirs, dtype=float),
                             np.full(len(pts), feed, dtype=float), np.asarray(lines, dtype=np.int64)))
        self._cur = (float(last[0]), float(last[1]), float(last[2]))
        dl = dirs[-1]
        self._cur_dir = (float(dl[0]), float(dl[1]), float(dl[2]))
        self._cur_line = int(lines[-1])

    # -- result ------------------------------------------------------------------------------------------
    def finish(self) -> tuple[list[CuttingSegment], list[str]]:
        """The segments, and the builder's warnings (skipped moves, dropped segments, unknown starts)."""
        self.break_()
        src, warnings = self.source, []
        if self._n_zero:
            warnings.append(f"{src}:{self._first_zero}: {self._n_zero} move(s) of zero length skipped "
                            f"(first at line {self._first_zero})")
        if self._unknown_start:
            first = self._unknown_start[0]
            warnings.append(f"{src}:{first}: {len(self._unknown_start)} feed move(s) from an unknown position "
                            f"taken as positioning, not cut (lines {_line_list(self._unknown_start)})")
        if self._dropped:
            warnings.append(f"{src}:{self._dropped[0]}: {len(self._dropped)} segment(s) with fewer than 2 points "
                            f"or of zero length dropped (starting at lines {_line_list(self._dropped)})")
        # an operation the file does not name is named after its tool (T2; a cutter known by its diameter
        # only: the file and the diameter), else the file: each operation has its own cutter, and messages
        # and plots name it
        stem = PurePath(src).stem or "program"
        for i, seg in enumerate(self.segments):
            if not seg.operation:
                t = seg.tool
                if t is not None and t.number is not None:
                    name = f"T{t.number}"
                elif t is not None and t.name:
                    name = t.name
                elif t is not None and t.diameter_m is not None:
                    name = f"{stem} D{t.diameter_m * 1e3:g}mm"
                else:
                    name = stem
                self.segments[i] = replace(seg, operation=name)
        return self.segments, warnings

    # -- internals ---------------------------------------------------------------------------------------
    def _zero(self, line: int) -> None:
        if not self._n_zero:
            self._first_zero = line
        self._n_zero += 1

    def _feed_row(self, pts, dirs, feed, lines, record, i: int) -> None:
        """Row i of a :meth:`feed_many` through ``feed_to``."""
        self.feed_to(tuple(pts[i].tolist()), tuple(dirs[i].tolist()), feed, int(lines[i]), record(i))

    def _feed_rows(self, pts, dirs, feed, lines, record, axial, a: int, b: int) -> None:
        """``feed_to`` for rows a..b-1, none of zero length: runs of cutting moves between linking moves."""
        linking = axial[a:b]
        if linking.any():
            edges = (np.diff(np.concatenate(([1], linking, [1])).astype(np.int8)).nonzero()[0] + a).tolist()
        else:
            edges = [a, b]
        for s, e in zip(edges[::2], edges[1::2]):  # cutting moves s..e-1; rows before s are linking moves
            if s > a:
                self.break_()
                self._set_cur(pts, dirs, lines, s - 1)
            self._begin(int(lines[s]), feed, record(s))
            self._flush()
            self._chunks.append((pts[s:e], dirs[s:e], np.full(e - s, feed, dtype=float), lines[s:e]))
        if axial[b - 1]:
            self.break_()
        self._set_cur(pts, dirs, lines, b - 1)

    def _set_cur(self, pts, dirs, lines, i: int) -> None:
        self._cur, self._cur_dir, self._cur_line = tuple(pts[i].tolist()), tuple(dirs[i].tolist()), int(lines[i])

    def _begin(self, line: int, feed: float | None, record: str) -> None:
        """Check the feed; open a segment at the current point unless one in this context is open."""
        if feed is None or not feed > 0:
            raise InputError(f"{self.source}:{line}", Shown(record), self.no_feed_problem)
        if self._open and self._ctx is not self.context and self._ctx != self.context:
            self._close()
        if not self._open:
            self._open, self._ctx = True, self.context
            self._chunks = []
            self._run = [(self._cur, self._cur_dir, feed, self._cur_line)]

    def _flush(self) -> None:
        """Turn the run of straight moves into arrays on the chunk list."""
        if self._run:
            p, d, f, n = zip(*self._run)
            self._chunks.append((np.array(p, dtype=float), np.array(d, dtype=float), np.array(f, dtype=float),
                                 np.array(n, dtype=np.int64)))
            self._run = []

    def _close(self) -> None:
        """Turn the open segment into a CuttingSegment (or count it as dropped)."""
        self._flush()
        chunks = self._chunks
        pts, dirs, feeds, lines = (np.concatenate(c) for c in zip(*chunks))
        ctx = self._ctx or Context()
        self._open, self._ctx, self._chunks = False, None, []
        # (a first step surely over the limit makes the sum longer: no need to add the steps up)
        if len(pts) < 2 or (math.dist(pts[0], pts[1]) <= 2 * ZERO_LENGTH_M
                            and float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) <= ZERO_LENGTH_M):
            self._dropped.append(int(lines[0]))
            return
        feeds[0] = feeds[1]
        self.segments.append(CuttingSegment(points_m=pts, tool_dirs=dirs, feed_m_s=feeds,
                                            lines=lines.astype(np.int64), operation=ctx.operation, tool=ctx.tool,
                                            spindle_rpm=ctx.spindle_rpm, spindle_direction=ctx.spindle_direction))


def _line_list(lines: list[int], most: int = 8) -> str:
    """``"3, 17, 40"`` or ``"3, 17, ... (12 in all)"``."""
    shown = ", ".join(str(n) for n in lines[:most])
    return shown + (f", ... ({len(lines)} in all)" if len(lines) > most else "")
