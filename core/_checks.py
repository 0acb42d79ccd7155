"""Small input checks shared by the core models (finite numbers, vectors, shapes, plausible ranges).

Messages never show numpy reprs (``array([...])``, ``np.float64(...)``): values are turned into plain
Python numbers and lists first (:func:`plain`), vectors are written ``(x, y, z)`` (:func:`fmt_vector`).
"""
from __future__ import annotations

import numpy as np

from .errors import InputError, RangeError, ShapeError

__all__ = ["finite_array", "finite_scalar", "unit_vector", "in_range", "Shown", "plain",
           "fmt_number", "fmt_vector"]


class Shown:
    """A value for an error message that is shown as the given text (``repr`` returns it unquoted)."""

    __slots__ = ("text",)

    def __init__(self, text: str):
        self.text = text

    def __repr__(self) -> str:
        return self.text

    __str__ = __repr__

    def __eq__(self, other) -> bool:
        return isinstance(other, Shown) and other.text == self.text

    def __hash__(self) -> int:
        return hash(self.text)


def plain(value):
    """``value`` with numpy arrays and scalars turned into Python lists and numbers (for messages)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, tuple):
        return tuple(plain(v) for v in value)
    if isinstance(value, list):
        return [plain(v) for v in value]
    return value


def fmt_number(x: float) -> str:
    """A number as a user writes it: ``1000``, ``0.005``, ``1e+300``, ``100,000`` for large round ones."""
    x = float(x)
    if np.isfinite(x) and x == int(x) and 1e4 <= abs(x) < 1e15:
        return f"{int(x):,}"
    if 1e-7 <= abs(x) < 1e-4:
        return np.format_float_positional(x, precision=6, unique=False, fractional=False, trim="-")
    return f"{x:.10g}"


def fmt_vector(v, unit: str = "") -> str:
    """``(x, y, z)`` with numbers as :func:`fmt_number` writes them, and the unit after it."""
    arr = np.asarray(v, dtype=float).ravel()
    return "(" + ", ".join(fmt_number(x) for x in arr) + ")" + (f" {unit}" if unit else "")


def finite_array(field: str, value, shape_tail: tuple[int, ...] = (), expected: str = "") -> np.ndarray:
    """Return ``value`` as a float array whose trailing dimensions are ``shape_tail``; reject NaN/inf."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(field, plain(value), f"not a number or array of numbers ({exc})") from None
    if shape_tail and arr.shape[arr.ndim - len(shape_tail):] != shape_tail:
        raise ShapeError(field, expected or f"(..., {', '.join(map(str, shape_tail))})", arr.shape)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        shown = (Shown(fmt_vector(arr)) if arr.ndim == 1 and arr.size <= 16 else
                 plain(value) if arr.size <= 16 else Shown(f"<array containing {bad}>"))
        raise InputError(field, shown, "must be finite (no NaN or inf)")
    return arr


def finite_scalar(field: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, optionally > 0 or >= 0."""
    if isinstance(value, bool):
        raise InputError(field, value, "must be a number, not a boolean")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(field, plain(value), "must be a number") from None
    if not np.isfinite(x):
        raise InputError(field, plain(value), "must be finite (no NaN or inf)")
    if positive and not x > 0:
        raise InputError(field, plain(value), "must be greater than zero")
    if nonnegative and not x >= 0:
        raise InputError(field, plain(value), "must not be negative")
    return x


def unit_vector(field: str, value) -> np.ndarray:
    """Return ``value`` (3,) normalised; reject zero length and non-finite entries."""
    v = finite_array(field, value, (3,), "(3,)")
    if v.shape != (3,):
        raise ShapeError(field, "(3,)", v.shape)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise InputError(field, plain(value), "has zero length; a direction is needed")
    return v / n


def in_range(field: str, value, lo: float, hi: float, what: str, *, unit: str = "", scale: float = 1.0,
             hint: str = "") -> float:
    """Return ``value`` as a finite float within [lo, hi] of its display unit, else :class:`RangeError`.

    ``value`` is in the field's unit (SI); ``scale`` converts it to ``unit``, the unit in which ``lo`` and
    ``hi`` are given and the message is written (e.g. ``scale=1e3, unit="mm"`` for a length in m).
    """
    x = finite_scalar(field, value)
    shown = x * scale
    if not lo <= shown <= hi:
        limits = f"{fmt_number(lo)}..{fmt_number(hi)}" + (f" {unit}" if unit else "")
        display = f"{fmt_number(shown)} {unit}".strip()
        raise RangeError(field, plain(value), what, limits, display if scale != 1.0 else None, hint,
                         in_unit=display)
    return x
