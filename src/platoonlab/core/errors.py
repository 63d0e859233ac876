"""Errors a user can cause (exit code 2) versus internal faults (exit code 1)."""

from __future__ import annotations


class PlatoonlabError(Exception):
    """Base class of every error platoonlab raises on purpose."""


class InputError(PlatoonlabError):
    """Bad user input: one line naming the file and the field.

    The CLI prints ``str(error)`` and exits with code 2.
    """

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        self.message = message
        super().__init__(self._format())

    def _format(self) -> str:
        where = []
        if self.source:
            where.append(str(self.source))
        if self.field:
            where.append(self.field)
        prefix = ": ".join(where)
        return f"{prefix}: {self.message}" if prefix else self.message

    def located(self, source: str | None = None, field: str | None = None) -> "InputError":
        """Return a copy with the file and/or field filled in where missing."""
        return InputError(self.message, source=self.source or source, field=self.field or field)
