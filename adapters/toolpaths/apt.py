"""APT CL data (ISO 4343 / CLDATA listings as Siemens NX and CATIA write them) -> :class:`Toolpath`.

Records read: ``GOTO/x,y,z[,i,j,k]`` (the tool vector i,j,k points from the tip to the spindle and persists;
it starts as (0,0,1)); ``FROM/x,y,z[,i,j,k]`` (a start position, not cut); ``GODLTA/dx,dy,dz`` and
``GODLTA/d`` (d along the tool vector); ``RAPID`` (the next motion only); ``FEDRAT/[IPM|MMPM,]v[,IPM|MMPM]``;
``CIRCLE/xc,yc,zc,i,j,k,r[,tol,...][,TIMES,n]`` followed by the ``GOTO`` of the arc's end point;
``MSYS/x,y,z,xi,xj,xk,yi,yj,yk``; ``UNITS/MM|INCH|INCHES``; ``TOOL PATH/<operation>,TOOL,<tool>`` ...
``END-OF-PATH``; ``TLDATA/MILL,d,r,length,...``; ``CUTTER/d[,r,...]``; ``LOADTL/n``; ``LOAD/TOOL,n,...``;
``SPINDL/[RPM,]n[,CLW|CCLW]``, ``SPINDL/OFF|ON``. Ignored without a warning: ``PAINT``, ``PPRINT``,
``INSERT``, ``COOLNT``, ``SELCTL``, ``CUTCOM``, ``MULTAX``, ``FINI``, ``STOP``, ``PARTNO``, ``CLPRNT``,
``TPRINT``. Any other record is listed in one warning. ``$$`` starts a comment; a record line ending in a
single ``$`` continues on the next line. Lines that are not records (the header of an NX "Information
listing") are skipped with one warning.

Conventions this reader settles (see the module's tests):

* **CIRCLE direction.** NX documents the CIRCLE axis "assuming a clockwise direction": the tool travels
  clockwise about (i,j,k) seen from its tip, i.e. by the right-hand rule about -(i,j,k). So in a 3-axis
  program the axis (0,0,-1) is a counter-clockwise arc seen from +z (G3). Every CIRCLE of the NX sample
  ``apt_project2_inch.cl`` whose neighbouring moves show the direction agrees (144 of 146 arcs; two are
  undecided, none disagrees), and the right-hand reading would turn its 90-degree pocket corners into
  270-degree loops. :data:`CIRCLE_AXIS_SENSE` records the choice.
* **TIMES,n** (an NX helix): n whole turns on top of the angle from the start to the end point; when the
  end point lies at the start's angle, n turns in all. Without TIMES such a CIRCLE is one full turn.
* **MSYS** gives the origin and the x and y axes of a coordinate system in the file's absolute frame;
  points, vectors, centres and axes after it are in that system and are mapped with
  ``p_abs = origin + [x y z] p`` (z = x cross y).
* **Units**: from ``UNITS``, else implied by the first ``FEDRAT/IPM`` (inch) or ``FEDRAT/MMPM`` (mm), else
  the ``units=`` argument; the rule that decided is the ``"units: ..."`` line of ``Toolpath.warnings``.
"""
from __future__ import annotations

import itertools
import math
import re
from typing import NamedTuple

import numpy as np

from stiffmill.core._checks import Shown
from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import LENGTH_UNITS, Tool, Toolpath

from ._segments import UNITS_FROM, Context, SegmentBuilder
from .arcs import ArcError, arc_frame, interpolate_arc

__all__ = ["read_apt", "CIRCLE_AXIS_SENSE", "IGNORED_RECORDS"]

CIRCLE_AXIS_SENSE = -1.0  # travel is right-handed about CIRCLE_AXIS_SENSE * (i, j, k): NX's clockwise
IGNORED_RECORDS = frozenset({"PAINT", "PPRINT", "INSERT", "COOLNT", "SELCTL", "CUTCOM", "MULTAX", "FINI", "STOP",
                             "PARTNO", "CLPRNT", "TPRINT"})
_MOTION = frozenset({"GOTO", "CIRCLE", "FROM", "GODLTA"})
_KNOWN = frozenset({"GOTO", "CIRCLE", "FROM", "GODLTA", "RAPID", "FEDRAT", "MSYS", "UNITS", "TOOL PATH",
                    "END-OF-PATH", "TLDATA", "CUTTER", "LOADTL", "LOAD", "SPINDL"}) | IGNORED_RECORDS
_UNIT_WORDS = {"MM": "mm", "MILLIMETERS": "mm", "MILLIMETRES": "mm", "INCH": "inch", "INCHES": "inch", "IN": "inch"}
_FEED_WORDS = {"IPM": "inch", "MMPM": "mm"}
_PER_REV = frozenset({"IPR", "MMPR"})
_RECORD = re.compile(r"(?:(?P<w2>[A-Za-z][\w-]*[ \t]+[A-Za-z][\w-]*)\s*/(?P<a2>.*)"
                     r"|(?P<w1>[A-Za-z][\w-]*)\s*(?:/(?P<a1>.*))?)\Z")
_FIRST_WORD = re.compile(r"[A-Za-z][\w-]*")


class _Record(NamedTuple):
    line: int  # 1-based line of the record's first line
    name: str  # major word, upper case ("TOOL PATH" for NX's two-word record)
    args: str  # the text after '/', comments removed, continuation lines joined
    text: str  # the whole record as written (for messages)


class _Gotos:
    """The plain one-line GOTO records up to the next record that does something (the bulk of a file).

    ``args`` are their texts after ``GOTO/`` (each record is ``"GOTO/" + args``, as written, right-stripped);
    ``nums`` is what :func:`_read_gotos` read from them: x,y,z (k, 3), the mask of 6-number GOTOs, their
    i,j,k (m, 3) and the line numbers, as arrays; None when one of them is not clean or the block is too
    short to be read at once.
    """

    __slots__ = ("lines", "args", "nums")
    name = "GOTO*"  # not a record word

    def __init__(self, lines: list[int], args: list[str]):
        self.lines, self.args, self.nums = lines, args, None

    def text(self, k: int) -> str:
        return "GOTO/" + self.args[k]

    def record(self, k: int) -> _Record:
        # (_parse_line would strip the arguments too: float() ignores the spaces)
        return _Record(self.lines[k], "GOTO", self.args[k], "GOTO/" + self.args[k])


def read_apt(text: str, *, source: str = "<apt>", units: str | None = None,
             chord_tol_mm: float = 0.01, units_from: str = UNITS_FROM) -> Toolpath:
    """Read APT CL data (the text of a ``.cl``/``.apt``/``.cls`` file) into a :class:`Toolpath`.

    ``units`` ("mm" or "inch") is needed only when the file states no unit; if it contradicts the file,
    InputError. Arcs are interpolated to ``chord_tol_mm``. Malformed records raise InputError whose
    field is ``"<source>:<line>"`` and whose value is the record text.
    """
    records, listing = _records(text, source)
    unit, unit_note = _decide_units(records, source, units, units_from)
    reader = _AptReader(source, unit, chord_tol_mm)
    reader.run(records)
    segments, warnings = reader.builder.finish()
    notes = [unit_note]
    if listing:
        notes.append(f"{source}:{listing[0]}: {len(listing)} line(s) of listing text, not CL records, skipped "
                     f"(lines {_ranges(listing)})")
    notes.extend(reader.warnings())
    notes.extend(warnings)
    return Toolpath(segments=tuple(segments), source=source, length_unit=unit, warnings=tuple(notes))


# -- lines -> records ----------------------------------------------------------------------------------------
def _records(text: str, source: str) -> tuple[list, list[int]]:
    """Split the text into records (comments stripped, continuations joined) and listing-text line numbers.

    The plain GOTOs up to the next other record are collected in one :class:`_Gotos` (making a record for
    each costs more than reading it); records that change nothing (:data:`_NO_OPS`) are checked and dropped.
    """
    records: list = []
    listing: list[int] = []
    pending: list[str] = []  # parts of a continued record
    start = 0
    lines, args = [], []  # the plain GOTOs since the last other record
    add_line, add_args = lines.append, args.append
    for n, raw in enumerate(text.splitlines(), 1):
        if raw.startswith("GOTO/") and not pending:  # the bulk of a file: the text _parse_line would give
            if "$" not in raw:
                add_line(n)
                add_args(raw[5:].rstrip())
                continue
            cut = raw.find("$")
            if raw.startswith("$$", cut):  # a trailing comment (NX's contact points)
                add_line(n)
                add_args(raw[5:cut].rstrip())
                continue
        if raw.startswith(_NO_OP_HEADS) and "$" not in raw and not pending:
            continue  # what _parse_line would read as a record to drop (NX's PAINT/COLOR)
        cut = raw.find("$$")
        body = (raw if cut < 0 else raw[:cut]).strip()
        if not body:
            continue  # blank or comment line (also inside a continued record)
        if body.endswith("$"):
            if not pending:
                start = n
            pending.append(body[:-1])
            continue
        if pending:
            body, pending, first = "".join(pending) + body, [], start
        else:
            first = n
        rec = _parse_line(body, first, source)
        if rec is None:
            listing.append(first)
        elif rec.name not in _NO_OPS:
            if lines:
                records.append(_Gotos(lines, args))
                lines, args = [], []
                add_line, add_args = lines.append, args.append
            records.append(rec)
    if pending:
        raise InputError(f"{source}:{start}", Shown("".join(pending) + "$"),
                         "the record continues ('$' at the end) past the end of the file")
    if lines:
        records.append(_Gotos(lines, args))
    return records, listing


def _parse_line(body: str, line: int, source: str) -> _Record | None:
    """The record on one (joined) line, or None for listing text; a known word without '/' is an error."""
    m = _RECORD.match(body)
    if m is None:
        word = _FIRST_WORD.match(body)
        name = word.group(0).upper() if word else ""
        if name in _KNOWN:
            raise InputError(f"{source}:{line}", Shown(body), f"malformed {name} record: expected {name}/...")
        return None
    if m.group("w2") is not None:
        name, args = " ".join(m.group("w2").upper().split()), m.group("a2")
    else:
        name, args = m.group("w1").upper(), m.group("a1") or ""
    return _Record(line, name, args.strip(), body)


# -- units ---------------------------------------------------------------------------------------------------
def _decide_units(records: list[_Record], source: str, units: str | None, units_from: str) -> tuple[str, str]:
    """The file's length unit and the note saying what decided it."""
    stated = None  # (unit, note, line)
    implied = None
    for r in records:
        if r.name == "UNITS":
            word = r.args.strip().upper()
            if word not in _UNIT_WORDS:
                raise InputError(f"{source}:{r.line}", Shown(r.text), "UNITS must be MM, INCH or INCHES")
            u = _UNIT_WORDS[word]
            if stated and stated[0] != u:
                raise InputError(f"{source}:{r.line}", Shown(r.text),
                                 f"contradicts UNITS ({stated[0]}) at line {stated[2]}")
            stated = stated or (u, f"UNITS/{word} at {source}:{r.line}", r.line)
        elif r.name == "FEDRAT":
            for tok in r.args.upper().split(","):
                tok = tok.strip()
                if tok not in _FEED_WORDS:
                    continue
                if implied is None:
                    implied = (_FEED_WORDS[tok], f"FEDRAT/{tok} at {source}:{r.line}", r.line)
                elif implied[0] != _FEED_WORDS[tok] and stated is None and not _states_units(records):
                    raise InputError(f"{source}:{r.line}", Shown(r.text), f"FEDRAT/{tok} contradicts the unit "
                                     f"implied by {implied[1]}, and no UNITS record says which is the length unit")
    decided = stated or implied
    given = _normalise_units(units, source) if units is not None else None
    if decided is None:
        if given is None:
            raise InputError(source, InputError.NO_VALUE, "the file states no length unit (no UNITS record, no "
                             f"FEDRAT/IPM or FEDRAT/MMPM): state it in the file or with {units_from} (mm or inch)")
        return given, f"units: {given} (from {units_from}; {source} states none)"
    if given is not None and given != decided[0]:
        raise InputError(f"{source}:{decided[2]}", Shown(decided[1].split(' at ')[0]),
                         f"the file is in {decided[0]}, but {units_from} gives {units!r}")
    return decided[0], f"units: {decided[0]} (from {decided[1]})"


def _bad_number(parts: list[str]) -> str:
    """"'3O.0' is not a number; " for the first of ``parts`` that is none."""
    for p in parts:
        try:
            float(p)
        except ValueError:
            return f"{p.strip()!r} is not a number; "
    return ""


def _states_units(records: list[_Record]) -> bool:
    return any(r.name == "UNITS" for r in records)


def _normalise_units(units: str, source: str) -> str:
    """'mm' or 'inch' from the ``units=`` argument (also 'in', 'inches')."""
    u = _UNIT_WORDS.get(str(units).strip().upper())
    if u is None:
        raise InputError(f"{source}: units", units, "must be 'mm' or 'inch'")
    return u


# -- records -> moves ----------------------------------------------------------------------------------------
class _AptReader:
    """The modal state of a CL file (frame, tool vector, feed, tool, operation) while records are read."""

    def __init__(self, source: str, unit: str, chord_tol_mm: float):
        if not chord_tol_mm > 0:
            raise InputError("chord_tol_mm", chord_tol_mm, "must be > 0")
        self.source = source
        self.f = LENGTH_UNITS[unit]  # m per file unit
        self.unit = unit
        self.tol = chord_tol_mm * 1e-3
        self.builder = SegmentBuilder(source, "a cutting move before any FEDRAT")
        self.origin = (0.0, 0.0, 0.0)
        self.rot: tuple | None = None  # MSYS rotation (3 columns) or None for identity
        self.tool_vec: tuple | None = None  # APT tool vector (absolute frame, unit), None: the default
        self.dir = (0.0, 0.0, -1.0)  # the tool direction (spindle to tip) that goes with it
        self.feed: float | None = None  # m/s
        self.rapid = False
        self.circle = None  # pending CIRCLE: (record, centre_m, axis_abs, r_m, times)
        self.operation = ""
        self.tool_name, self.tool_number = "", None
        self.tool_dims: tuple = (None, None, None)
        self.spindle_rpm: float | None = None
        self.spindle_dir: str | None = None
        self.spindle_on = True
        self.unknown: dict[str, list] = {}
        self.notes: list[str] = []
        self.mixed_feed_noted = False

    # -- frame -------------------------------------------------------------------------------------------
    def _point(self, x: float, y: float, z: float) -> tuple[float, float, float]:
        """A point in the current MSYS, in the absolute frame, in m: ``origin + [x y z] p`` scaled."""
        if self.rot is not None:
            (a, b, c), (d, e, g), (h, i, j) = self.rot  # columns x, y, z
            x, y, z = (a * x + d * y + h * z + self.origin[0], b * x + e * y + i * z + self.origin[1],
                       c * x + g * y + j * z + self.origin[2])
        f = self.f
        return (x * f, y * f, z * f)

    def _vector(self, i: float, j: float, k: float) -> tuple[float, float, float]:
        """A direction in the current MSYS, in the absolute frame (not normalised)."""
        if self.rot is None:
            return (i, j, k)
        (a, b, c), (d, e, g), (h, m, n) = self.rot
        return (a * i + d * j + h * k, b * i + e * j + m * k, c * i + g * j + n * k)

    def _tool_dir(self) -> tuple[float, float, float]:
        """The direction the tool points (spindle to tip): the APT tool vector negated."""
        v = self.tool_vec if self.tool_vec is not None else self._vector(0.0, 0.0, 1.0)
        return (-v[0], -v[1], -v[2])

    # -- main loop ---------------------------------------------------------------------------------------
    def run(self, records: list) -> None:
        """Read all records in order."""
        handlers = {"GOTO": self._goto, "GOTO*": self._gotos, "CIRCLE": self._circle, "FROM": self._from,
                    "GODLTA": self._godlta, "RAPID": self._rapid, "FEDRAT": self._fedrat, "MSYS": self._msys,
                    "TOOL PATH": self._tool_path, "END-OF-PATH": self._end_of_path, "TLDATA": self._tldata,
                    "CUTTER": self._cutter, "LOADTL": self._loadtl, "LOAD": self._load, "SPINDL": self._spindl,
                    "UNITS": _skip}
        _read_gotos([r for r in records if type(r) is _Gotos and len(r.lines) >= _MIN_RUN])
        for rec in records:
            if self.circle is not None and rec.name != "GOTO" and (rec.name in _MOTION or rec.name in _BREAKS):
                self._dangling_circle(f"the next motion record is {rec.name} at line {rec.line}")
            h = handlers.get(rec.name)
            if h is not None:
                h(rec)
            elif rec.name in ("FINI", "STOP"):
                self.builder.break_()
            elif rec.name not in IGNORED_RECORDS:
                entry = self.unknown.setdefault(rec.name, [0, rec.line])
                entry[0] += 1
        if self.circle is not None:
            self._dangling_circle("the file ends")

    def warnings(self) -> list[str]:
        """The reader's own warnings (unknown records, notes)."""
        out = list(self.notes)
        if self.unknown:
            items = sorted(self.unknown.items(), key=lambda kv: kv[1][1])
            listed = ", ".join(f"{name} x{cnt} (first at line {first})" for name, (cnt, first) in items)
            out.append(f"{self.source}:{items[0][1][1]}: {sum(c for c, _ in self.unknown.values())} record(s) "
                       f"not understood, ignored: {listed}")
        return out

    def _error(self, rec: _Record, problem: str) -> InputError:
        return InputError(f"{self.source}:{rec.line}", Shown(rec.text), problem)

    def _numbers(self, rec: _Record, counts: tuple[int, ...], problem: str) -> list[float]:
        """The record's arguments as numbers; their count must be one of ``counts``."""
        parts = rec.args.split(",")
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise self._error(rec, _bad_number(parts) + problem) from None
        if len(nums) not in counts or not math.isfinite(sum(nums)):
            raise self._error(rec, problem)
        return nums

    def _context(self) -> None:
        d, r, length = self.tool_dims
        f = self.f
        has_tool = self.tool_name or self.tool_number is not None or d is not None
        tool = Tool(name=self.tool_name, number=self.tool_number, diameter_m=None if d is None else d * f,
                    corner_radius_m=None if r is None else r * f,
                    length_m=None if length is None else length * f) if has_tool else None
        on = self.spindle_on
        self.builder.set_context(Context(self.operation, tool, self.spindle_rpm if on else None,
                                         self.spindle_dir if on else None))

    # -- motion ------------------------------------------------------------------------------------------
    def _goto(self, rec: _Record) -> None:
        parts = rec.args.split(",")
        try:
            nums = [float(p) for p in parts]
        except ValueError:
            raise self._error(rec, _bad_number(parts) + "GOTO needs 3 or 6 numbers (x,y,z or x,y,z,i,j,k)") from None
        if len(nums) not in (3, 6) or not math.isfinite(sum(nums)):
            raise self._error(rec, "GOTO needs 3 or 6 numbers (x,y,z or x,y,z,i,j,k)")
        if self.rot is None:
            f = self.f
            p = (nums[0] * f, nums[1] * f, nums[2] * f)
        else:
            p = self._point(nums[0], nums[1], nums[2])
        if len(nums) == 6:
            self._set_tool_vec(rec, nums[3], nums[4], nums[5])
        d = self.dir
        if self.circle is not None:
            self._arc_to(rec, p, d)
        elif self.rapid:
            self.builder.rapid_to(p, d, rec.line)
        else:
            self.builder.feed_to(p, d, self.feed, rec.line, rec.text)
        self.rapid = False

    def _gotos(self, block: _Gotos) -> None:
        """The GOTOs of a block: the first alone when it ends a CIRCLE or follows RAPID; the rest at once when
        there are enough and all are well formed, else one by one (which raises the first bad one's error).
        """
        first = self.circle is not None or self.rapid
        if first:
            self._goto(block.record(0))
        if len(block.lines) - first < _MIN_RUN or not self._gotos_at_once(block, first):
            for k in range(first, len(block.lines)):
                self._goto(block.record(k))

    def _gotos_at_once(self, block: _Gotos, skip_first: bool) -> bool:
        """``_goto`` for the GOTOs of ``block`` (no CIRCLE pending, no RAPID), vectorised with the same
        arithmetic. False, with nothing changed, unless all are clean.
        """
        if block.nums is None:
            return False
        xyz, six, ijk, lines = block.nums
        if skip_first:
            xyz, six, ijk, lines = xyz[1:], six[1:], ijk[int(six[0]):], lines[1:]
        v = ijk if self.rot is None else np.column_stack(self._vector(ijk[:, 0], ijk[:, 1], ijk[:, 2]))
        sq = v * v
        norm = np.sqrt(sq[:, 0] + sq[:, 1] + sq[:, 2])
        if not (norm >= 1e-9).all():
            return False  # a zero tool vector: _set_tool_vec raises its error
        tv = v / norm[:, None]
        # each GOTO's tool direction: the current one until a 6-number GOTO, then the latest such
        table = np.concatenate((np.array([self.dir]), -tv))
        dirs = table[six.cumsum()]
        if self.rot is None:
            pts = xyz * self.f
        else:
            pts = np.column_stack(self._point(xyz[:, 0], xyz[:, 1], xyz[:, 2]))
        if len(tv):
            self.tool_vec, self.dir = tuple(tv[-1].tolist()), tuple(table[-1].tolist())
        self.builder.feed_many(pts, dirs, self.feed, lines, lambda k: block.text(k + skip_first))
        return True

    def _set_tool_vec(self, rec: _Record, i: float, j: float, k: float) -> None:
        v = self._vector(i, j, k)
        n = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
        if n < 1e-9:
            raise self._error(rec, "the tool vector i,j,k is a zero vector")
        self.tool_vec = (v[0] / n, v[1] / n, v[2] / n)
        self.dir = self._tool_dir()

    def _from(self, rec: _Record) -> None:
        nums = self._numbers(rec, (3, 6), "FROM needs 3 or 6 numbers (x,y,z or x,y,z,i,j,k)")
        if len(nums) == 6:
            self._set_tool_vec(rec, nums[3], nums[4], nums[5])
        self.builder.rapid_to(self._point(*nums[:3]), self.dir, rec.line)
        self.rapid = False

    def _godlta(self, rec: _Record) -> None:
        nums = self._numbers(rec, (1, 3), "GODLTA needs 1 number (along the tool vector) or 3 (dx,dy,dz)")
        cur = self.builder.position
        if cur is None:
            raise self._error(rec, "GODLTA needs a current position: no GOTO or FROM before it")
        if len(nums) == 1:
            v = self.tool_vec if self.tool_vec is not None else self._vector(0.0, 0.0, 1.0)
            delta = tuple(nums[0] * self.f * c for c in v)
        else:
            delta = tuple(c * self.f for c in self._vector(*nums))
        p = (cur[0] + delta[0], cur[1] + delta[1], cur[2] + delta[2])
        if self.rapid:
            self.builder.rapid_to(p, self.dir, rec.line)
        else:
            self.builder.feed_to(p, self.dir, self.feed, rec.line, rec.text)
        self.rapid = False

    def _rapid(self, rec: _Record) -> None:
        self.rapid = True

    def _circle(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",")]
        bad = "CIRCLE needs 7 numbers xc,yc,zc,i,j,k,r (then optional numbers and TIMES,n)"
        try:
            nums = [float(p) for p in parts[:7]]
        except ValueError:
            raise self._error(rec, bad) from None
        if len(nums) < 7 or not all(math.isfinite(x) for x in nums):
            raise self._error(rec, bad)
        times = 0
        rest = parts[7:]
        for k, p in enumerate(rest):
            if p.upper() == "TIMES":
                try:
                    times = int(float(rest[k + 1]))
                except (IndexError, ValueError):
                    raise self._error(rec, "TIMES needs a whole number of turns after it") from None
                if times < 0:
                    raise self._error(rec, "TIMES must not be negative")
                break
            try:
                float(p)
            except ValueError:
                raise self._error(rec, f"unexpected word {p!r} in CIRCLE") from None
        if nums[6] <= 0:
            raise self._error(rec, "the CIRCLE radius must be > 0")
        if self.builder.position is None:
            raise self._error(rec, "a CIRCLE needs a start point: no GOTO before it")
        axis = self._vector(*nums[3:6])
        if math.sqrt(sum(c * c for c in axis)) < 1e-9:
            raise self._error(rec, "the CIRCLE axis i,j,k is a zero vector")
        self.circle = (rec, self._point(*nums[:3]), axis, nums[6], times, self.rapid)
        self.rapid = False

    def _dangling_circle(self, why: str) -> None:
        rec = self.circle[0]
        raise self._error(rec, f"a CIRCLE must be followed by the GOTO of the arc's end point, but {why}")

    def _arc_to(self, goto: _Record, end: tuple, end_dir: tuple) -> None:
        """Interpolate the pending CIRCLE from the current point to ``end`` (the GOTO just read)."""
        rec, centre, axis, r, times, rapid = self.circle
        self.circle = None
        start = self.builder.position
        if rapid:
            self.builder.rapid_to(end, end_dir, goto.line)
            return
        try:
            frame = arc_frame(start, end, centre, (CIRCLE_AXIS_SENSE * axis[0], CIRCLE_AXIS_SENSE * axis[1],
                                                   CIRCLE_AXIS_SENSE * axis[2]))
        except ArcError as exc:
            raise self._error(rec, str(exc)) from None
        r_m = r * self.f
        slack = max(1e-3, 0.01 * r) * self.f
        for name, ri, line in (("start", frame.r0, None), ("end", frame.r1, goto.line)):
            if abs(ri - r_m) > slack:
                where = "the current point" if line is None else f"the GOTO at line {line}"
                raise self._error(rec, f"the radius {r:g} disagrees with the arc's {name} point ({where} is "
                                       f"{ri / self.f:.6g} {self.unit} from the axis; allowed "
                                       f"{slack / self.f:.3g})")
        if frame.closed:
            sweep = 2 * math.pi * max(times, 1)
        else:
            sweep = frame.partial + 2 * math.pi * times
        t, pts = interpolate_arc(frame, end, sweep, self.tol)
        dirs = _blend_dirs(self.builder.tool_dir, end_dir, t)
        lines = np.full(len(t), rec.line, dtype=np.int64)
        lines[-1] = goto.line
        self.builder.feed_arc(pts, dirs, self.feed, lines, rec.line, rec.text)

    # -- modal records -----------------------------------------------------------------------------------
    def _fedrat(self, rec: _Record) -> None:
        parts = [p.strip().upper() for p in rec.args.split(",") if p.strip()]
        words = [p for p in parts if not _is_number(p)]
        nums = [float(p) for p in parts if _is_number(p)]
        if any(w in _PER_REV for w in words):
            raise self._error(rec, "feed per revolution (IPR/MMPR) is not supported: give the feed per minute")
        if len(nums) != 1 or len(words) > 1 or (words and words[0] not in _FEED_WORDS):
            odd = next((f"{w!r} is neither a number nor a unit word; " for w in words if w not in _FEED_WORDS), "")
            raise self._error(rec, odd + "FEDRAT needs one number and at most one unit word (IPM or MMPM)")
        if not nums[0] > 0 or not math.isfinite(nums[0]):
            raise self._error(rec, "the feed rate must be > 0")
        unit = _FEED_WORDS[words[0]] if words else self.unit
        if unit != self.unit and not self.mixed_feed_noted:
            self.mixed_feed_noted = True
            self.notes.append(f"{self.source}:{rec.line}: FEDRAT in {unit} per minute in a file whose lengths are "
                              f"in {self.unit} (feeds converted as stated)")
        self.feed = nums[0] * LENGTH_UNITS[unit] / 60.0

    def _msys(self, rec: _Record) -> None:
        n = self._numbers(rec, (9,), "MSYS needs 9 numbers: origin x,y,z, x axis xi,xj,xk, y axis yi,yj,yk")
        x, y = np.array(n[3:6]), np.array(n[6:9])
        nx, ny = float(np.linalg.norm(x)), float(np.linalg.norm(y))
        if abs(nx - 1) > 1e-3 or abs(ny - 1) > 1e-3 or abs(float(x @ y)) > 1e-3:
            raise self._error(rec, "the MSYS x and y axes must be orthogonal unit vectors (direction cosines)")
        x = x / nx
        y = y - (y @ x) * x
        y = y / np.linalg.norm(y)
        z = np.cross(x, y)
        # the origin is in the absolute frame; a new MSYS replaces the previous one
        self.origin = (n[0], n[1], n[2])
        identity = np.allclose(np.column_stack([x, y, z]), np.eye(3), atol=1e-12, rtol=0)
        # None: the absolute frame itself (no work per point)
        self.rot = None if identity and not any(self.origin) else (tuple(x), tuple(y), tuple(z))
        self.dir = self._tool_dir()

    def _tool_path(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",")]
        if not parts or not parts[0]:
            raise self._error(rec, "TOOL PATH needs the operation name")
        self.builder.break_()
        self.operation = parts[0]
        upper = [p.upper() for p in parts]
        if "TOOL" in upper[1:]:
            k = upper.index("TOOL", 1)
            name = parts[k + 1] if k + 1 < len(parts) else ""
            if name != self.tool_name:
                self.tool_dims = (None, None, None)  # another tool: its TLDATA follows, else unknown
            self.tool_name = name
        self._context()

    def _end_of_path(self, rec: _Record) -> None:
        self.builder.break_()
        self.operation = ""
        self._context()

    def _tldata(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",") if p.strip()]
        if parts and not _is_number(parts[0]):
            parts = parts[1:]  # MILL, DRILL, ...
        self.tool_dims = self._dims(rec, parts, "TLDATA needs numbers: diameter, corner radius, length, ...")
        self._context()

    def _cutter(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",") if p.strip()]
        d, r, _ = self._dims(rec, parts[:2], "CUTTER needs the diameter (and corner radius) as numbers")
        if d is None:
            raise self._error(rec, "CUTTER needs the diameter")
        self.tool_dims = (d, r, self.tool_dims[2])
        self._context()

    def _dims(self, rec: _Record, parts: list[str], problem: str) -> tuple:
        vals = []
        for p in parts[:3]:
            if not _is_number(p):
                raise self._error(rec, problem)
            vals.append(float(p))
        if any(v < 0 for v in vals):
            raise self._error(rec, "tool dimensions must not be negative")
        return tuple(vals + [None] * (3 - len(vals)))

    def _loadtl(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",")]
        if not parts or not _is_int(parts[0]):
            raise self._error(rec, "LOADTL needs the tool number")
        self._tool_change(int(float(parts[0])))

    def _load(self, rec: _Record) -> None:
        parts = [p.strip() for p in rec.args.split(",")]
        if parts and parts[0].upper() == "TOOL":
            if len(parts) < 2 or not _is_int(parts[1]):
                raise self._error(rec, "LOAD/TOOL needs the tool number")
            self._tool_change(int(float(parts[1])))
        else:
            entry = self.unknown.setdefault("LOAD", [0, rec.line])
            entry[0] += 1

    def _tool_change(self, number: int) -> None:
        self.builder.break_()
        self.tool_number = number
        self._context()

    def _spindl(self, rec: _Record) -> None:
        parts = [p.strip().upper() for p in rec.args.split(",") if p.strip()]
        if not parts:
            raise self._error(rec, "SPINDL needs a speed, ON or OFF")
        rpm, surface = None, False
        for k, p in enumerate(parts):
            if p == "OFF":
                self.spindle_on = False
            elif p == "ON":
                self.spindle_on = True
            elif p == "CLW":
                self.spindle_dir = "cw"
            elif p == "CCLW":
                self.spindle_dir = "ccw"
            elif p in ("SFM", "SMM"):
                surface = True
            elif _is_number(p):
                if rpm is None and not (k and parts[k - 1] == "MAXRPM"):
                    rpm = float(p)
            elif p not in ("RPM", "MAXRPM", "RANGE"):
                raise self._error(rec, f"unexpected word {p!r} in SPINDL")
        if rpm is not None:
            self.spindle_on = True
            if surface:
                self.spindle_rpm = None
                self.notes.append(f"{self.source}:{rec.line}: spindle speed given as surface speed; rpm unknown")
            else:
                self.spindle_rpm = rpm
        self._context()


_BREAKS = frozenset({"TOOL PATH", "END-OF-PATH", "LOADTL", "LOAD", "MSYS", "FINI"})
_NO_OPS = IGNORED_RECORDS - {"FINI", "STOP"}  # records that change nothing: _records drops them
_NO_OP_HEADS = tuple(f"{w}/" for w in sorted(_NO_OPS))
_MIN_RUN = 24  # shorter runs of GOTOs are quicker record by record (measured)
_BIG = 1e100  # numbers beyond this go record by record (whose sum and overflow checks then apply)


_XYZ, _IJK = np.arange(3), np.arange(3, 6)
_PLAIN = b"0123456789+-.eE,"  # what plain decimal numbers are written with


def _read_gotos(blocks: list[_Gotos]) -> None:
    """Set each block's ``nums``, reading the numbers of all GOTOs in one go (block by block if that fails)."""
    if not blocks:
        return
    whole = _goto_numbers(list(itertools.chain.from_iterable(b.args for b in blocks)))
    if whole is None:  # somewhere a string that is not numbers: block by block, to keep the others quick
        for b in blocks:
            part = _goto_numbers(b.args)
            if part is not None and part[3].all():
                b.nums = (*part[:3], np.array(b.lines, dtype=np.int64))
        return
    xyz, six, ijk, ok = whole
    c6 = np.concatenate(([0], six.cumsum())).tolist()  # 6-number GOTOs before each GOTO
    g0 = 0
    for b in blocks:
        g1 = g0 + len(b.lines)
        if ok[g0:g1].all():
            b.nums = (xyz[g0:g1], six[g0:g1], ijk[c6[g0]:c6[g1]], np.array(b.lines, dtype=np.int64))
        g0 = g1


def _goto_numbers(args: list[str]) -> tuple | None:
    """The numbers of GOTO argument strings: x,y,z (k, 3), the mask of 6-number GOTOs, their i,j,k (m, 3), and
    which GOTOs are clean (3 or 6 numbers, all below :data:`_BIG` in magnitude). None when a string is not
    numbers as ``float`` reads them.
    """
    joined = "\n".join(args).encode(errors="surrogatepass")  # no argument holds a line break
    raw = np.frombuffer(joined, dtype=np.uint8)
    breaks, commas = (raw == 10).nonzero()[0], (raw == 44).nonzero()[0]  # single bytes in UTF-8
    data = joined.replace(b"\n", b",")
    flat = _plain_numbers(data, len(breaks) + len(commas) + 1)
    if flat is None:
        tokens = data.decode(errors="surrogatepass").split(",")
        try:
            flat = np.fromiter(map(float, tokens), dtype=float, count=len(tokens))
        except ValueError:
            return None
    # each GOTO's first number: after the commas and line breaks before it
    start = np.concatenate(([0], np.searchsorted(commas, breaks) + np.arange(1, len(breaks) + 1)))
    counts = np.diff(start, append=len(flat))
    ok = (counts == 3) | (counts == 6)
    small = np.abs(flat) < _BIG
    if not small.all():
        ok &= np.add.reduceat(small, start, dtype=np.intp) == counts
    idx = start[:, None] + _XYZ
    if not ok.all():
        idx = np.minimum(idx, len(flat) - 1)  # GOTOs of 1 or 2 numbers (not ok) would reach past the end
    six = counts == 6
    return flat[idx], six, flat[start[six][:, None] + _IJK], ok


def _plain_numbers(data: bytes, count: int) -> np.ndarray | None:
    """``count`` numbers separated by commas, parsed in C; None unless ``data`` holds nothing but digits,
    signs, points and exponents and every number in it parses, so that ``float`` gives the same values: numpy
    and ``float`` both call CPython's ``PyOS_string_to_double``.
    """
    if data.translate(None, _PLAIN):
        return None  # spaces, inf, nan, underscores, other digits...: float() decides
    try:
        flat = np.fromstring(data, dtype=float, sep=",")
    except (ValueError, DeprecationWarning):  # a token that is not a number (older numpy: warns)
        return None
    return flat if len(flat) == count else None  # numpy tolerates a trailing ','


def _blend_dirs(d0: tuple, d1: tuple, t: np.ndarray) -> np.ndarray:
    """(n, 3) unit directions from ``d0`` to ``d1`` at the arc parameters ``t`` (normalised linear blend)."""
    if d0 == d1:
        dirs = np.empty((len(t), 3))
        dirs[:] = d0
        return dirs
    a, b = np.asarray(d0, dtype=float), np.asarray(d1, dtype=float)
    dirs = a + (b - a) * t[:, None]
    norm = np.linalg.norm(dirs, axis=1)
    if np.any(norm < 1e-9):
        raise ArcError("the tool vector turns by 180 degrees over the arc")
    return dirs / norm[:, None]


def _skip(rec: _Record) -> None:
    """A record read before (UNITS, in the unit pre-scan)."""


def _is_number(s: str) -> bool:
    try:
        float(s)
    except ValueError:
        return False
    return True


def _is_int(s: str) -> bool:
    return _is_number(s) and float(s) == int(float(s))


def _ranges(lines: list[int]) -> str:
    """``[1,2,3,7]`` -> ``"1-3, 7"`` (the first eight runs)."""
    runs: list[list[int]] = []
    for n in lines:
        if runs and n == runs[-1][1] + 1:
            runs[-1][1] = n
        else:
            runs.append([n, n])
    text = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:8])
    return text + (", ..." if len(runs) > 8 else "")
