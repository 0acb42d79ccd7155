"""The exception hierarchy of stiffmill.

Every error a user can provoke derives from :class:`StiffmillError`. Bad input raises
:class:`InputError` (a ``ValueError``), which names the field, the offending value and, where known,
where it came from.
"""
from __future__ import annotations

__all__ = ["StiffmillError", "InputError", "RangeError", "ShapeError", "PlanningError", "FmuBuildError"]


class StiffmillError(Exception):
    """Root of all stiffmill errors."""


class InputError(StiffmillError, ValueError):
    """A value given to stiffmill is wrong.

    Parameters
    ----------
    field : str
        Dotted name of the field, e.g. ``"product.edges[2].tool_dir"``.
    value : object
        The offending value (shown with ``repr``).
    problem : str
        What is wrong with it, phrased so that the message reads "field = value: problem" (or
        "field: problem" when ``value`` is :attr:`NO_VALUE`, for a field that is not there at all).
    """

    NO_VALUE: object = type("NoValue", (), {"__repr__": lambda self: "<no value>"})()

    def __init__(self, field: str, value: object, problem: str):
        self.field = field
        self.value = value
        self.problem = problem
        super().__init__(f"{field}: {problem}" if value is InputError.NO_VALUE else f"{field} = {value!r}: {problem}")


class RangeError(InputError):
    """A value outside its plausible range.

    Besides ``field``, ``value`` and ``problem``, it carries ``what`` (the quantity, e.g.
    ``"depth of cut a_p"``), ``limits`` (e.g. ``"0.001..100 mm"``) and ``detail``: the problem without
    the value in the field's own unit, for importers that show the value as the user wrote it
    (``DepthOfCut = 2000 mm: outside the plausible range 0.001..100 mm of the depth of cut a_p``).
    ``shown`` is the value in the unit of the range, where that differs from the field's (SI) unit;
    ``context`` says how the value was derived, for ranges of derived quantities; ``in_unit`` is the
    value in the unit of the range (always set by :func:`~stiffmill.core._checks.in_range`).
    """

    def __init__(self, field: str, value: object, what: str, limits: str, shown: str | None = None,
                 hint: str = "", context: str | None = None, in_unit: str | None = None):
        self.what, self.limits = what, limits
        self.in_unit = in_unit or shown  # the value in the unit of the range, e.g. "2000 mm"
        self.detail = ((f"{context}, " if context else "") + f"outside the plausible range {limits} of the {what}"
                       + (f"; {hint}" if hint else ""))
        super().__init__(field, value, (f"is {shown}, " if shown else "") + self.detail)


class ShapeError(InputError):
    """An array argument has the wrong shape (expected, got, hint)."""

    def __init__(self, field: str, expected: str, got: tuple, hint: str = ""):
        problem = f"expected shape {expected}, got {tuple(got)}" + (f" ({hint})" if hint else "")
        super().__init__(field, f"<array {tuple(got)}>", problem)


class PlanningError(StiffmillError):
    """No valid plan can be made for a task.

    ``k_ranges`` lists the stretches ``(k_from, k_to, reason)`` of the path where no valid state exists,
    when that is why.
    """

    def __init__(self, message: str, k_ranges: list | tuple = ()):
        self.k_ranges = [tuple(r) for r in k_ranges]
        super().__init__(message)


class FmuBuildError(StiffmillError):
    """An FMU cannot be built (no C compiler, a compiler error, ...)."""
