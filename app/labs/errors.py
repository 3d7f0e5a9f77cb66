"""The error and advice types of the labs' computations."""

from __future__ import annotations

from dataclasses import dataclass

from app.core.errors import InvalidInput


class LabInputError(InvalidInput):
    """Input a lab computation cannot use: ``field`` names it, ``reason`` says why (HTTP 422)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(reason, field=field)
        self.reason = reason

    def __str__(self) -> str:
        return f"{self.field}: {self.reason}"


@dataclass(frozen=True)
class LabWarning:
    """Advice for the student attached to a result: a machine ``code`` and a sentence."""

    code: str
    message: str
