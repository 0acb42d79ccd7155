"""Small input checks shared by the core models (finite numbers, vectors, shapes)."""
from __future__ import annotations

import numpy as np

from .errors import InputError, ShapeError


def finite_array(field: str, value, shape_tail: tuple[int, ...] = (), expected: str = "") -> np.ndarray:
    """Return ``value`` as a float array whose trailing dimensions are ``shape_tail``; reject NaN/inf."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(field, value, f"not a number or array of numbers ({exc})") from None
    if shape_tail and arr.shape[arr.ndim - len(shape_tail):] != shape_tail:
        raise ShapeError(field, expected or f"(..., {', '.join(map(str, shape_tail))})", arr.shape)
    if not np.all(np.isfinite(arr)):
        bad = arr[~np.isfinite(arr)].ravel()[0]
        raise InputError(field, value if arr.size <= 16 else f"<array containing {bad}>",
                         "must be finite (no NaN or inf)")
    return arr


def finite_scalar(field: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a finite float, optionally > 0 or >= 0."""
    if isinstance(value, bool):
        raise InputError(field, value, "must be a number, not a boolean")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(field, value, "must be a number") from None
    if not np.isfinite(x):
        raise InputError(field, value, "must be finite (no NaN or inf)")
    if positive and not x > 0:
        raise InputError(field, value, "must be greater than zero")
    if nonnegative and not x >= 0:
        raise InputError(field, value, "must not be negative")
    return x


def unit_vector(field: str, value) -> np.ndarray:
    """Return ``value`` (3,) normalised; reject zero length and non-finite entries."""
    v = finite_array(field, value, (3,), "(3,)")
    if v.shape != (3,):
        raise ShapeError(field, "(3,)", v.shape)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise InputError(field, value, "has zero length; a direction is needed")
    return v / n
