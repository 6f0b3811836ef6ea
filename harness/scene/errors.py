"""The scene errors: one :class:`FieldError` per problem (file, field, what was expected), all problems of one
file raised together as one :class:`SceneError` (every reader and the validator raise only this)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class FieldError:
    """One problem in one field of one scene file (``file: field: message``, or ``file:line: field: message``)."""

    file: str
    field: str
    message: str
    #: the 1-based line of a line-oriented format (NFF): then it reads ``file:line: field: message``
    line: int | None = None

    def __str__(self) -> str:
        file = self.file if self.line is None else f"{self.file}:{self.line}"
        where = f"{file}: {self.field}" if self.field else file
        return f"{where}: {self.message}"


class SceneError(Exception):
    """All validation errors of one scene file."""

    def __init__(self, errors: list[FieldError]):
        self.errors = errors
        super().__init__("\n".join(str(e) for e in errors))

    @property
    def file(self) -> str:
        return self.errors[0].file if self.errors else ""
