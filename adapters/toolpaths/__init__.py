"""Readers of CAM toolpaths (APT CL data, G-code, CSV point lists) into a :class:`~stiffmill.core.toolpath.Toolpath`.

::

    tp = read_toolpath("part.cl")       # the format from the suffix: .cl/.apt/.cls, .nc/.ngc/.gcode/.tap, .csv
    tp = read_toolpath(text=cl_text, kind="apt", source="part.cl", units="mm")

All readers share the segment rule of :mod:`._segments` (feed moves between rapids, tool and operation
changes, plunges and retracts) and the arc interpolation of :mod:`.arcs`. ``Toolpath.warnings`` holds
one line per thing a reader did not use, and one ``"units: ..."`` line saying what decided the unit.
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

from stiffmill.core.errors import InputError
from stiffmill.core.toolpath import Toolpath

from ._segments import UNITS_FROM

__all__ = ["read_toolpath", "TOOLPATH_SUFFIXES", "TOOLPATH_MIME", "TOOLPATH_KINDS"]

log = logging.getLogger(__name__)

TOOLPATH_KINDS = ("apt", "gcode", "csv")
TOOLPATH_SUFFIXES = {".cl": "apt", ".apt": "apt", ".cls": "apt",
                     ".nc": "gcode", ".ngc": "gcode", ".gcode": "gcode", ".tap": "gcode",
                     ".csv": "csv"}
TOOLPATH_MIME = {"text/x-apt": "apt", "text/x-gcode": "gcode", "text/csv": "csv"}


def read_toolpath(path_or_text: str | Path | None = None, kind: str | None = None, *, text: str | None = None,
                  source: str | None = None, units: str | None = None, chord_tol_mm: float = 0.01,
                  feed_mm_min: float | None = None, units_from: str = UNITS_FROM) -> Toolpath:
    """Read a toolpath file, or toolpath text already in memory, into a :class:`Toolpath`.

    Parameters
    ----------
    path_or_text : str or Path, optional
        The file to read (UTF-8; latin-1 with a warning when it is not UTF-8). Text in memory goes in
        ``text=`` instead; a string with a line break here is refused rather than guessed at.
    kind : {"apt", "gcode", "csv"} or a MIME type of :data:`TOOLPATH_MIME`, optional
        The format; by default from the suffix of the file (or of ``source``), see :data:`TOOLPATH_SUFFIXES`.
    text : str, optional
        The toolpath itself, instead of a path.
    source : str, optional
        The name used in messages and ``Toolpath.source``; by default the file's name.
    units : {"mm", "inch"}, optional
        The length unit, for files that do not state one; contradicting the file is an error.
    units_from : str
        How the caller's user gives ``units``, for the messages: ``"--units"`` on the command line, the
        request's key in the service, the attribute in an AML project.
    chord_tol_mm : float
        The chord tolerance of arc interpolation (mm).
    feed_mm_min : float, optional
        The feed of CSV point lists without a feed column (mm/min); not used by the other formats.
    """
    if (path_or_text is None) == (text is None):
        raise InputError("read_toolpath", InputError.NO_VALUE, "give either a path or text=, not both or neither")
    notes: list[str] = []
    if text is None:
        if isinstance(path_or_text, str) and ("\n" in path_or_text or "\r" in path_or_text):
            raise InputError("read_toolpath: path", f"{path_or_text[:40]}...",
                             "looks like toolpath text, not a file name: pass it as text=...")
        path = Path(path_or_text)
        source = source or path.name
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise InputError(str(path), InputError.NO_VALUE,
                             f"cannot read the toolpath file ({exc.strerror})") from None
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            text = data.decode("latin-1")
            notes.append(f"{source}: not UTF-8 (byte {exc.start}); read as latin-1")
        suffix_of = path.name
    else:
        source = source or "<toolpath>"
        suffix_of = source
    kind = _kind(kind, suffix_of, source)
    if kind == "apt":
        from .apt import read_apt
        tp = read_apt(text, source=source, units=units, chord_tol_mm=chord_tol_mm, units_from=units_from)
    elif kind == "gcode":
        from .gcode import read_gcode
        tp = read_gcode(text, source=source, units=units, chord_tol_mm=chord_tol_mm, units_from=units_from)
    else:
        from .points_csv import read_points_csv
        tp = read_points_csv(text, source=source, units=units, feed_mm_min=feed_mm_min, units_from=units_from)
    if notes:
        tp = dataclasses.replace(tp, warnings=tuple(notes) + tp.warnings)
    log.info("%s: %d segment(s), %d point(s), %d warning(s)", source, len(tp.segments), tp.points, len(tp.warnings))
    return tp


def _kind(kind: str | None, name: str, source: str) -> str:
    """The reader for ``kind`` (a kind or MIME type), else for the suffix of ``name``."""
    if kind is not None:
        k = TOOLPATH_MIME.get(str(kind).strip().lower(), str(kind).strip().lower())
        if k not in TOOLPATH_KINDS:
            raise InputError(f"{source}: kind", kind, f"must be one of {', '.join(TOOLPATH_KINDS)} "
                             f"or a MIME type {', '.join(TOOLPATH_MIME)}")
        return k
    suffix = Path(name).suffix.lower()
    if suffix not in TOOLPATH_SUFFIXES:
        raise InputError(f"{source}: kind", InputError.NO_VALUE, f"cannot tell the format from the suffix "
                         f"{suffix or '(none)'!r}: pass kind= ({', '.join(TOOLPATH_KINDS)}); known suffixes "
                         f"{', '.join(TOOLPATH_SUFFIXES)}")
    return TOOLPATH_SUFFIXES[suffix]
