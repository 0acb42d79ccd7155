"""CSV point lists -> :class:`Toolpath`.

A header row names the columns, with the unit in the coordinate names: ``x_mm,y_mm,z_mm`` or
``x_in,y_in,z_in`` (``x,y,z`` only together with ``units=``); optional ``i,j,k`` (the tool vector from
the tip to the spindle, as in APT: negated into the tool direction; default (0,0,1)); optional feed
``feed_mm_min``, ``feed_in_min`` or ``feed_mm_s`` (of the move that ends at the row); optional ``segment``
(a name or number: where it changes, a new segment starts at that row, named after it) and ``rapid``
(0/1: a rapid move to the row). Without a feed column, ``feed_mm_min=`` gives one feed for all moves.
Column names are case-insensitive; ``#`` lines and blank lines are skipped; other columns are listed in
one warning. Each row is a move from the previous one, so plunges and retracts along the tool axis end
segments as in the other formats.
"""
from __future__ import annotations

import csv
import math

from stiffmill.core._checks import Shown
from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import LENGTH_UNITS, Toolpath

from ._segments import UNITS_FROM, Context, SegmentBuilder

__all__ = ["read_points_csv", "FEED_COLUMNS", "NoFeedColumn"]

FEED_COLUMNS = {"feed_mm_min": 1e-3 / 60.0, "feed_in_min": 0.0254 / 60.0, "feed_mm_s": 1e-3}  # -> m/s
_XYZ = {"mm": ("x_mm", "y_mm", "z_mm"), "inch": ("x_in", "y_in", "z_in"), None: ("x", "y", "z")}
_KNOWN = {"x_mm", "y_mm", "z_mm", "x_in", "y_in", "z_in", "x", "y", "z", "i", "j", "k", "segment", "rapid",
          *FEED_COLUMNS}


class NoFeedColumn(InputError):
    """A point list without a feed column, read without ``feed_mm_min``: a caller that has a feed of its own
    (an AML process's FeedRate) gives it and reads again; ``field`` is ``"<source>:<header line>"``."""


def read_points_csv(text: str, *, source: str = "<csv>", units: str | None = None,
                    feed_mm_min: float | None = None, units_from: str = UNITS_FROM) -> Toolpath:
    """Read a CSV point list into a :class:`Toolpath`; errors name ``"<source>:<line>"`` and the column."""
    rows = [(n, line) for n, line in enumerate(text.splitlines(), 1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise InputError(source, InputError.NO_VALUE, "the CSV file is empty (a header row and points are needed)")
    header_line, header_text = rows[0]
    header = [h.strip().lower() for h in next(csv.reader([header_text]))]
    col = _columns(header, header_line, header_text, source)
    unit, unit_note = _unit(col, header, units, source, header_line, units_from)
    notes = [unit_note]
    unknown = [h for h in header if h not in _KNOWN]
    if unknown:
        notes.append(f"{source}:{header_line}: column(s) not used: {', '.join(unknown)}")
    feed_col = next((c for c in FEED_COLUMNS if c in col), None)
    if feed_col is None and feed_mm_min is None:
        raise NoFeedColumn(f"{source}:{header_line}", Shown(header_text), "no feed column (feed_mm_min, feed_in_min "
                         "or feed_mm_s): add one, or give one feed for all moves (--feed-mm-min; feed_mm_min in a "
                         "process file or a request's options.process)")
    if feed_col is not None and feed_mm_min is not None:
        notes.append(f"{source}:{header_line}: the column {feed_col} gives the feed; feed_mm_min={feed_mm_min} "
                     "not used")
    fixed_feed = None
    if feed_col is None:
        if not (isinstance(feed_mm_min, (int, float)) and feed_mm_min > 0 and math.isfinite(feed_mm_min)):
            raise InputError("feed_mm_min", feed_mm_min, "must be a number > 0 (mm/min)")
        fixed_feed = feed_mm_min * FEED_COLUMNS["feed_mm_min"]
    xyz = [col[c] for c in _XYZ[_key(col)]]
    ijk = [col[c] for c in "ijk"] if "i" in col else None
    f = LENGTH_UNITS[unit]
    builder = SegmentBuilder(source)
    label = None
    for n, line in rows[1:]:
        fields = next(csv.reader([line]))
        if len(fields) != len(header):
            raise InputError(f"{source}:{n}", Shown(line.strip()), f"has {len(fields)} field(s), the header "
                             f"{len(header)}")
        p = tuple(_number(fields[k], header[k], n, line, source) * f for k in xyz)
        d = (0.0, 0.0, -1.0)
        if ijk is not None:
            v = [_number(fields[k], header[k], n, line, source) for k in ijk]
            norm = math.sqrt(sum(c * c for c in v))
            if norm < 1e-12:
                raise InputError(f"{source}:{n}", Shown(line.strip()), "columns i,j,k: the tool vector is zero")
            d = (-v[0] / norm, -v[1] / norm, -v[2] / norm)
        rapid = False
        if "rapid" in col:
            r = fields[col["rapid"]].strip()
            if r not in ("0", "1", ""):
                raise InputError(f"{source}:{n}", Shown(line.strip()), f"column rapid: {r!r} must be 0 or 1")
            rapid = r == "1"
        new_label = False
        if "segment" in col:
            value = fields[col["segment"]].strip()
            new_label = label is not None and value != label
            if value != label:
                label = value
                builder.set_context(Context(operation=value))
        if fixed_feed is not None:
            feed = fixed_feed
        else:
            feed = _number(fields[col[feed_col]], feed_col, n, line, source) * FEED_COLUMNS[feed_col]
            if not feed > 0:
                raise InputError(f"{source}:{n}", Shown(line.strip()), f"column {feed_col}: the feed must be > 0")
        if rapid or new_label or builder.position is None:
            builder.rapid_to(p, d, n)  # a rapid, a new segment's first point, or the first point
        else:
            builder.feed_to(p, d, feed, n, line.strip())
    segments, warnings = builder.finish()
    return Toolpath(segments=tuple(segments), source=source, length_unit=unit, warnings=tuple(notes + warnings))


def _columns(header: list[str], line: int, text: str, source: str) -> dict[str, int]:
    """Column name -> index; duplicates and a missing coordinate are errors."""
    col: dict[str, int] = {}
    for k, h in enumerate(header):
        if h in col:
            raise InputError(f"{source}:{line}", Shown(text), f"the column {h} appears twice")
        col[h] = k
    key = _key(col)
    if key == "mixed" or not all(c in col for c in _XYZ[key]):
        raise InputError(f"{source}:{line}", Shown(text), "the header needs x_mm,y_mm,z_mm or x_in,y_in,z_in "
                         "(the unit in the column names)")
    ijk = [c in col for c in "ijk"]
    if any(ijk) and not all(ijk):
        raise InputError(f"{source}:{line}", Shown(text), "the tool vector needs all three columns i,j,k")
    feeds = [c for c in FEED_COLUMNS if c in col]
    if len(feeds) > 1:
        raise InputError(f"{source}:{line}", Shown(text), f"more than one feed column: {', '.join(feeds)}")
    return col


def _key(col: dict[str, int]):
    """Which coordinate columns the header has: "mm", "inch", None (unit-less x,y,z) or "mixed"."""
    kinds = [u for u, names in _XYZ.items() if any(c in col for c in names)]
    return kinds[0] if len(kinds) == 1 else ("mixed" if kinds else "mm")


def _unit(col: dict[str, int], header: list[str], units: str | None, source: str, line: int,
          units_from: str) -> tuple[str, str]:
    key = _key(col)
    given = None
    if units is not None:
        given = {"mm": "mm", "inch": "inch", "in": "inch", "inches": "inch"}.get(str(units).strip().lower())
        if given is None:
            raise InputError(f"{source}: units", units, "must be 'mm' or 'inch'")
    if key is None:
        if given is None:
            raise InputError(f"{source}:{line}", Shown(",".join(header)), "the columns x,y,z state no unit: name "
                             f"them x_mm,y_mm,z_mm or x_in,y_in,z_in, or give the unit with {units_from} (mm or inch)")
        return given, f"units: {given} (from {units_from}; the columns x,y,z state none)"
    if given is not None and given != key:
        raise InputError(f"{source}:{line}", Shown(",".join(_XYZ[key])), f"the columns are in {key}, but "
                         f"{units_from} gives {units!r}")
    return key, f"units: {key} (from the columns {','.join(_XYZ[key])} at {source}:{line})"


def _number(text: str, column: str, n: int, line: str, source: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise InputError(f"{source}:{n}", Shown(line.strip()), f"column {column}: {text.strip()!r} is not a "
                         "number") from None
    if not math.isfinite(x):
        raise InputError(f"{source}:{n}", Shown(line.strip()), f"column {column}: {text.strip()!r} is not finite")
    return x
