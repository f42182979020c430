"""User-facing errors."""

from __future__ import annotations


class CaseError(ValueError):
    """A case file (or a command-line value) is invalid.

    ``problems`` lists one line per problem, each naming the field path, the value and what is
    allowed, e.g. ``gears[1].blank.inner_radius = 95 mm must be smaller than outer_radius =
    89.4 mm``.
    """

    def __init__(self, problems: list[str] | str, source: str | None = None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        if len(self.problems) == 1:
            msg = head + self.problems[0]
        else:
            msg = head + f"{len(self.problems)} problems:\n" + "\n".join(
                "  " + p for p in self.problems)
        super().__init__(msg)


class GearsimWarning(UserWarning):
    """A value that is possible but unusual (a very large tooth count, a pitch-line velocity
    above what gears run at, a free-floating gear, an incomplete plate basis ...). The CLI
    prints each as one line ``gearsim COMMAND: warning: ...``."""


class OutputError(CaseError, OSError):
    """A result, checkpoint or figure file cannot be written (no permission, no space, file-size
    limit ...): one line naming the file and the reason; nothing half-written is left."""
