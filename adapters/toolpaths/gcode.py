"""3-axis G-code (RS-274 as LinuxCNC and Fanuc mills read it) -> :class:`Toolpath`.

Read: G0/G1/G2/G3 (modal) with X Y Z; arc centres by I J K (incremental, the default, G91.1; absolute
with G90.1) or by R (negative R: the arc longer than half a turn); P on G2/G3 (LinuxCNC: number of turns);
G17/G18/G19 (the tool axis is the plane's normal: G17 +Z, G18 +Y, G19 +X from the tip to the spindle, so
the tool points along -Z, -Y, -X); G20/G21 (inch/mm); G90/G91; G94 with F per minute (G93 and G95 are
refused); S, M3/M4/M5; T with M6 (a tool change ends the cut); M2/M30 (the end: later lines are not
read); N words, ``( ... )`` and ``;`` comments, ``%`` lines, O program numbers. Accepted and ignored:
G54-G59 (no offsets applied), G40, G49, G80, G61, G61.1, G64, M0, M1, M7, M8, M9. Other G and M codes are
listed in one warning; canned cycles (G73, G76, G81-G89) are skipped, and the position after them is
unknown until the next complete move.

The operation name of a segment is the last whole-line comment before it starts; ``(OPERATION: name)``
and ``(OP: name)`` name an operation (``name``) and, like a tool change, end the cut in progress.
Arcs: G2 is clockwise and G3 counter-clockwise seen from the positive
end of the plane's normal (G18: from +Y, the plane ZX); helical arcs move linearly along the normal.
"""
from __future__ import annotations

import math
import re

import numpy as np

from stiffmill.core._checks import Shown
from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import LENGTH_UNITS, Tool, Toolpath

from ._segments import UNITS_FROM, Context, SegmentBuilder
from .arcs import ArcError, arc_frame, centre_from_radius, interpolate_arc

__all__ = ["read_gcode", "PLANES"]

# plane -> (normal index, in-plane offset words, normal (APT-style tool axis, tip to spindle))
PLANES = {17: (2, ("I", "J"), (0.0, 0.0, 1.0)), 18: (1, ("I", "K"), (0.0, 1.0, 0.0)),
          19: (0, ("J", "K"), (1.0, 0.0, 0.0))}
_IGNORED_G = frozenset({"G40", "G49", "G80", "G61", "G61.1", "G64", "G54", "G55", "G56", "G57", "G58", "G59",
                        "G59.1", "G59.2", "G59.3"})
_IGNORED_M = frozenset({0, 1, 7, 8, 9})
_CYCLES = frozenset({73, 76, 81, 82, 83, 84, 85, 86, 87, 88, 89})
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)"  # unambiguous: no backtracking blow-up
_WORD = re.compile(rf"([A-Za-z])\s*({_NUMBER})")
_BLOCK = re.compile(rf"(?:\s*[A-Za-z]\s*{_NUMBER})*\s*\Z")  # nothing but words
_PROGRAM_NUMBER = re.compile(r"[Oo]\s*\d+\s*\Z")
_COMMENT = re.compile(r"\(([^()]*)\)")
_OP_COMMENT = re.compile(r"^\s*(?:operation|op)\b\s*[:=]?\s*(.+?)\s*$", re.IGNORECASE)
_AXES = {"X": 0, "Y": 1, "Z": 2}
_ARC_WORDS = {"I": 0, "J": 1, "K": 2}


def read_gcode(text: str, *, source: str = "<gcode>", units: str | None = None,
               chord_tol_mm: float = 0.01, units_from: str = UNITS_FROM) -> Toolpath:
    """Read 3-axis G-code into a :class:`Toolpath`.

    ``units`` ("mm" or "inch") stands in for a missing G20/G21; contradicting the file's first G20/G21
    raises InputError. Errors name ``"<source>:<line>"`` and quote the block.
    """
    reader = _GcodeReader(source, units, chord_tol_mm, units_from)
    reader.run(text)
    segments, warnings = reader.builder.finish()
    unit = reader.first_unit or reader.given or "mm"
    return Toolpath(segments=tuple(segments), source=source, length_unit=unit,
                    warnings=tuple([reader.unit_note(), *reader.warnings(), *warnings]))


class _GcodeReader:
    """The modal state of a G-code program while its blocks are read."""

    def __init__(self, source: str, units: str | None, chord_tol_mm: float, units_from: str = UNITS_FROM):
        if not chord_tol_mm > 0:
            raise InputError("chord_tol_mm", chord_tol_mm, "must be > 0")
        self.source = source
        self.units_from = units_from
        self.tol = chord_tol_mm * 1e-3
        self.given = None
        if units is not None:
            u = {"mm": "mm", "inch": "inch", "in": "inch", "inches": "inch"}.get(str(units).strip().lower())
            if u is None:
                raise InputError(f"{source}: units", units, "must be 'mm' or 'inch'")
            self.given = u
        self.unit = self.given  # current unit (G20/G21), None while unknown
        self.first_unit: str | None = None
        self.first_unit_line = 0
        self.mixed_units = False
        self.builder = SegmentBuilder(source, "a cutting move before any feed rate F")
        self.pos = [math.nan, math.nan, math.nan]  # m, NaN while unknown
        self.plane = 17
        self.absolute = True
        self.arc_absolute = False
        self.motion: int | None = None
        self.feed: float | None = None  # m/s
        self.rpm: float | None = None
        self.spindle: str | None = None  # "cw", "ccw" or None (off)
        self.next_tool: int | None = None
        self.tool: int | None = None
        self.operation = ""  # the name of the segments from now on
        self.pending_name: str | None = None  # a comment seen during a cut: names the next segment
        self.other: dict[str, list] = {}
        self.ended_at = 0
        self._ctx_key: tuple | None = None
        self.after_end = 0

    # -- reporting ---------------------------------------------------------------------------------------
    def unit_note(self) -> str:
        src = self.source
        if self.first_unit is None:
            return f"units: {self.given or 'mm'} (from {self.units_from}; {src} has no G20/G21)"
        code = "G20" if self.first_unit == "inch" else "G21"
        note = f"units: {self.first_unit} (from {code} at {src}:{self.first_unit_line})"
        return note + ("; the program switches units later (each move converted in its own unit)"
                       if self.mixed_units else "")

    def warnings(self) -> list[str]:
        out = []
        if self.other:
            items = sorted(self.other.items(), key=lambda kv: kv[1][1])
            listed = ", ".join(f"{code} x{cnt} (first at line {first})" for code, (cnt, first) in items)
            out.append(f"{self.source}:{items[0][1][1]}: codes not understood, ignored: {listed}")
        if self.after_end:
            out.append(f"{self.source}:{self.ended_at}: {self.after_end} line(s) after the program end "
                       f"(M2/M30 at line {self.ended_at}) not read")
        return out

    def _error(self, line: int, block: str, problem: str) -> InputError:
        return InputError(f"{self.source}:{line}", Shown(block.strip()), problem)

    def _other(self, code: str, line: int) -> None:
        entry = self.other.setdefault(code, [0, line])
        entry[0] += 1

    # -- blocks ------------------------------------------------------------------------------------------
    def run(self, text: str) -> None:
        for n, raw in enumerate(text.splitlines(), 1):
            if self.ended_at:
                if raw.strip() and raw.strip() != "%":
                    self.after_end += 1
                continue
            self._block(n, raw)

    def _block(self, n: int, raw: str) -> None:
        comments: list[str] = []
        code = raw
        if "(" in code or ";" in code or ")" in code:
            comments = [c.strip() for c in _COMMENT.findall(code)]
            body = _COMMENT.sub(" ", code).split(";", 1)
            code = body[0]
            if len(body) > 1 and body[1].strip():
                comments.append(body[1].strip())
            if "(" in code or ")" in code:
                raise self._error(n, raw, "unbalanced parentheses (comments are '( ... )')")
        code = code.strip()
        if not code or code == "%":
            if comments and comments[-1]:
                self._comment_line(comments[-1])
            return
        if code[0] == "/":
            code = code[1:]  # block delete: read as if the switch is off
        if code[0] in "Oo" and _PROGRAM_NUMBER.match(code):
            return
        if not _BLOCK.match(code):
            bad = _WORD.sub(" ", code).split()[0]
            raise self._error(n, raw, f"cannot read {bad!r}: expressions, parameters and O-word control flow "
                                      "are not supported (plain words like G1 X10 F200 only)")
        self._execute(n, raw, _WORD.findall(code))

    def _comment_line(self, text: str) -> None:
        """A whole-line comment: ``(OPERATION: name)`` starts an operation (a new segment); any other
        comment names the next segment that starts."""
        m = _OP_COMMENT.match(text)
        if m:
            self.operation, self.pending_name = m.group(1), None
        else:
            self.pending_name = text

    def _execute(self, n: int, raw: str, words: list[tuple[str, str]]) -> None:
        """One block: modal codes first, then F/S/T/M, then the motion (RS-274 order of execution)."""
        vals: dict[str, float] = {}
        gcodes: list[float] = []
        mcodes: list[int] = []
        for letter, text in words:
            letter = letter.upper()
            v = float(text)
            if letter == "G":
                gcodes.append(v)
            elif letter == "M":
                mcodes.append(int(round(v)))
            elif letter == "N":
                continue
            elif letter in vals:
                raise self._error(n, raw, f"the word {letter} appears twice in the block")
            elif letter in "ABCUVW":
                raise self._error(n, raw, f"{letter}: rotary and extra axes are not supported (3-axis X Y Z only)")
            else:
                vals[letter] = v
        motion = None
        for g in gcodes:
            name = f"G{g:g}"
            gi = int(g) if g == int(g) else None
            if gi in (0, 1, 2, 3):
                motion = gi
            elif gi in PLANES:
                self.plane = gi
            elif gi in (20, 21):
                self._set_unit("inch" if gi == 20 else "mm", n, raw)
            elif gi == 90:
                self.absolute = True
            elif gi == 91:
                self.absolute = False
            elif name == "G90.1":
                self.arc_absolute = True
            elif name == "G91.1":
                self.arc_absolute = False
            elif gi == 94:
                pass
            elif gi in (93, 95):
                raise self._error(n, raw, f"{name} (feed {'inverse time' if gi == 93 else 'per revolution'}) "
                                          "is not supported: use G94, feed per minute")
            elif gi in _CYCLES:
                motion = gi
            elif name in _IGNORED_G:
                if gi == 80:
                    self.motion = None
            else:
                self._other(name, n)
        if "F" in vals:
            if not vals["F"] > 0:
                raise self._error(n, raw, "the feed F must be > 0")
            if self.unit is None:
                raise self._no_unit(n, raw)
            self.feed = vals["F"] * LENGTH_UNITS[self.unit] / 60.0
        if "S" in vals:
            self.rpm = vals["S"]
        if "T" in vals:
            self.next_tool = int(vals["T"])
        for m in mcodes:
            if m in (3, 4):
                self.spindle = "cw" if m == 3 else "ccw"
            elif m == 5:
                self.spindle = None
            elif m == 6:
                self.builder.break_()
                self.tool = self.next_tool
            elif m in (2, 30):
                self.ended_at = n
            elif m not in _IGNORED_M:
                self._other(f"M{m}", n)
        if motion is not None:
            self.motion = motion
        if self.pending_name is not None and not self.builder.is_open:
            self.operation, self.pending_name = self.pending_name, None
        ctx_key = (self.operation, self.tool, self.rpm, self.spindle)
        if ctx_key != self._ctx_key:
            self._ctx_key = ctx_key
            self.builder.set_context(self._context())
        has_axes = any(k in vals for k in "XYZ")
        if self.motion in _CYCLES:
            if has_axes:
                self._other(f"G{self.motion} (canned cycle, skipped)", n)
                self.pos = [math.nan] * 3
                self.builder.forget_position()
            return
        if not has_axes and not (self.motion in (2, 3) and any(k in vals for k in "IJKR")):
            return
        if self.motion is None:
            raise self._error(n, raw, "coordinates without a motion mode (G0, G1, G2 or G3)")
        if self.unit is None:
            raise self._no_unit(n, raw)
        if self.motion in (1, 2, 3) and self.feed is None:
            raise self._error(n, raw, f"G{self.motion} before any feed rate F")
        self._move(n, raw, vals)

    def _set_unit(self, unit: str, n: int, raw: str) -> None:
        if self.first_unit is None:
            if self.given is not None and self.given != unit:
                raise self._error(n, raw, f"the program is in {unit}, but {self.units_from} gives {self.given!r}")
            self.first_unit, self.first_unit_line = unit, n
        elif unit != self.first_unit:
            self.mixed_units = True
        self.unit = unit

    def _no_unit(self, n: int, raw: str) -> InputError:
        return self._error(n, raw, "no G20 (inch) or G21 (mm) before the first move or feed: "
                                   f"add one, or give the unit with {self.units_from} (mm or inch)")

    def _context(self) -> Context:
        tool = Tool(name=f"T{self.tool}", number=self.tool) if self.tool is not None else None
        return Context(self.operation, tool, self.rpm if self.spindle else None, self.spindle)

    def _tool_dir(self) -> tuple[float, float, float]:
        a = PLANES[self.plane][2]
        return (-a[0], -a[1], -a[2])

    # -- motion ------------------------------------------------------------------------------------------
    def _move(self, n: int, raw: str, vals: dict[str, float]) -> None:
        f = LENGTH_UNITS[self.unit]
        start = list(self.pos)
        end = list(start)
        for letter, k in _AXES.items():
            if letter in vals:
                end[k] = vals[letter] * f if self.absolute else start[k] + vals[letter] * f
        d = self._tool_dir()
        known = not any(math.isnan(c) for c in end)
        self.pos = end
        if not known:
            self.builder.forget_position()
            return
        p = (end[0], end[1], end[2])
        if self.motion == 0:
            self.builder.rapid_to(p, d, n)
        elif self.motion == 1:
            if any(math.isnan(c) for c in start):
                self.builder.forget_position()
            self.builder.feed_to(p, d, self.feed, n, raw.strip())
        else:
            if any(math.isnan(c) for c in start) or self.builder.position is None:
                raise self._error(n, raw, "an arc from an unknown position: move to a full X Y Z position first")
            self._arc(n, raw, vals, np.array(start), np.array(end), d, f)

    def _arc(self, n: int, raw: str, vals: dict[str, float], start: np.ndarray, end: np.ndarray, d: tuple,
             f: float) -> None:
        normal_k, offset_words, normal = PLANES[self.plane]
        axis = np.array(normal) * (1.0 if self.motion == 3 else -1.0)  # G3: right-handed about +normal
        for letter in _ARC_WORDS:
            if letter in vals and letter not in offset_words:
                raise self._error(n, raw, f"{letter} is not an arc-centre word in the G{self.plane} plane "
                                          f"(use {' and '.join(offset_words)})")
        has_r = "R" in vals
        has_ijk = any(w in vals for w in offset_words)
        if has_r and has_ijk:
            raise self._error(n, raw, "give the arc's centre (I J K) or its radius R, not both")
        if not has_r and not has_ijk:
            raise self._error(n, raw, f"G{self.motion} needs the centre ({' '.join(offset_words)}) or R")
        turns = 1
        if "P" in vals:
            turns = int(vals["P"])
            if turns != vals["P"] or turns < 1:
                raise self._error(n, raw, "P (number of turns) must be a whole number >= 1")
        try:
            if has_r:
                r = vals["R"]  # in the file's unit, so that messages show the file's numbers
                centre = f * centre_from_radius(start / f, end / f, axis, r, max(1e-3, 1e-3 * abs(r)))
            else:
                centre = start.copy()  # a missing offset is 0 (incremental) or the start's (absolute)
                for letter in offset_words:
                    if letter in vals:
                        k = _ARC_WORDS[letter]
                        centre[k] = vals[letter] * f + (0.0 if self.arc_absolute else start[k])
                centre[normal_k] = start[normal_k]
            frame = arc_frame(start, end, centre, axis)
        except ArcError as exc:
            raise self._error(n, raw, str(exc)) from None
        slack = max(1e-3 * f, 0.01 * frame.r0)
        if abs(frame.r1 - frame.r0) > slack:
            raise self._error(n, raw, f"the end point is {frame.r1 / f:.6g} from the centre, the start "
                                      f"{frame.r0 / f:.6g} ({self.unit}; allowed difference {slack / f:.3g})")
        sweep = (2 * math.pi if frame.closed else frame.partial) + 2 * math.pi * (turns - 1)
        t, pts = interpolate_arc(frame, end, sweep, self.tol)
        dirs = np.broadcast_to(np.asarray(d, dtype=float), (len(t), 3)).copy()
        self.builder.feed_arc(pts, dirs, self.feed, np.full(len(t), n, dtype=np.int64), n, raw.strip())
