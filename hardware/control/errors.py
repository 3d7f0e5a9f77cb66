"""Errors of the controller runtime."""

from __future__ import annotations


class SpecError(ValueError):
    """An invalid run specification; ``field`` names the offending field (dotted path)."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason
