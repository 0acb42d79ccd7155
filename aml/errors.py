"""Errors of the AML importer: every problem names the file, the line and the element path."""
from __future__ import annotations

from dataclasses import dataclass

from stiffmill.core.errors import InputError

__all__ = ["Problem", "AmlError", "Source", "did_you_mean"]


@dataclass(frozen=True)
class Problem:
    """One thing wrong in an AML file (or a file it references)."""

    file: str
    line: int | None
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line else self.file
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


@dataclass(frozen=True)
class Source:
    """Where a value was written, and how: the file, line and element path, the attribute (or Listing-1
    parameter) name, the value as the user wrote it and its unit. Errors about the value are put there,
    in the user's terms (``DepthOfCut = 2000 mm: ...``)."""

    file: str
    line: int | None
    path: str
    name: str
    text: str
    unit: str | None = None

    @property
    def shown(self) -> str:
        return f"{self.text} {self.unit}" if self.unit else self.text

    def problem(self, message: str) -> Problem:
        return Problem(self.file, self.line, self.path, f"{self.name} = {self.shown}: {message}")


def did_you_mean(name: str, known, cutoff: float = 0.7) -> str | None:
    """The known name closest to ``name`` (difflib), if one is close enough."""
    import difflib

    close = difflib.get_close_matches(name, list(known), n=1, cutoff=cutoff)
    if not close:  # a wrong case or a missing letter at the end is still worth a hint
        lower = {k.lower(): k for k in known}
        close = difflib.get_close_matches(name.lower(), list(lower), n=1, cutoff=cutoff)
        close = [lower[c] for c in close]
    return close[0] if close else None


class AmlError(InputError):
    """An AML project cannot be imported; ``problems`` lists everything found wrong."""

    def __init__(self, problems: list[Problem] | Problem):
        self.problems = [problems] if isinstance(problems, Problem) else list(problems)
        first = self.problems[0]
        more = f" (and {len(self.problems) - 1} more: " + "; ".join(str(p) for p in self.problems[1:4]) + \
            (" ..." if len(self.problems) > 4 else "") + ")" if len(self.problems) > 1 else ""
        super().__init__(f"{first.file}" + (f":{first.line}" if first.line else ""), first.path, first.message + more)

    def __str__(self) -> str:
        return str(self.problems[0]) + (f" (and {len(self.problems) - 1} more)" if len(self.problems) > 1 else "")
