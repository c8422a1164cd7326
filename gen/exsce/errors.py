"""The one exception family of exsce and the problem records it carries."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum


class Severity(StrEnum):
    """How bad a problem is: errors stop the pipeline, warnings are reported."""

    ERROR = "error"
    WARNING = "warning"


@dataclass(frozen=True, order=True)
class Problem:
    """One finding about user input: where it is (file, node) and what is wrong."""

    file: str
    node: str
    message: str
    severity: Severity = Severity.ERROR

    def render(self) -> str:
        """A one-line, human-readable form: ``file: node: message``.

        A problem about a node of a model with no named source (the embedded model, one
        built in code) is placed at ``<model>``; one with neither file nor node (a bad
        option, an output path that cannot be written) is just its message.
        """
        tag = "" if self.severity is Severity.ERROR else "warning: "
        if not self.file and not self.node:
            return f"{tag}{self.message}"
        where = self.file or "<model>"
        if self.node:
            where = f"{where}: {self.node}"
        return f"{where}: {tag}{self.message}"


class ExsceError(Exception):
    """Base class of every error exsce raises for bad user input.

    The command line catches it, prints :meth:`render` and exits with status 2.
    """

    def __init__(self, problems: list[Problem] | str) -> None:
        if isinstance(problems, str):
            problems = [Problem("", "", problems)]
        self.problems = list(problems)
        super().__init__(self.render())

    def render(self, limit: int = 25) -> str:
        """The problems, one per line (at most ``limit``, then a count of the rest)."""
        lines = [p.render() for p in self.problems[:limit]]
        if len(self.problems) > limit:
            lines.append(f"... and {len(self.problems) - limit} more problems")
        return "\n".join(lines)


class ModelError(ExsceError):
    """The robot model cannot be loaded, is invalid or is ambiguous."""


class UsageError(ExsceError):
    """The command line or a configuration value is wrong."""
