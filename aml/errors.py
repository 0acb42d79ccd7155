"""Errors of the AML importer: every problem names the file, the line and the element path."""
from __future__ import annotations

from dataclasses import dataclass

from stiffmill.core.errors import InputError

__all__ = ["Problem", "AmlError"]


@dataclass(frozen=True)
class Problem:
    """One thing wrong in an AML file."""

    file: str
    line: int | None
    path: str
    message: str

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line else self.file
        return f"{where}: {self.path}: {self.message}" if self.path else f"{where}: {self.message}"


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
