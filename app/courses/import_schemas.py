"""Class-list import replies: the plan row by row, counts, and the initial passwords once."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, Field


class ImportRowRead(BaseModel):
    """What the import does (or would do) with one row of the file."""

    line: int
    username: str
    action: Literal["create", "update", "unchanged"]
    changes: list[str] = Field(description="e.g. new account, group A, team Team 1")
    group: str | None
    team: str | None


class CredentialRead(BaseModel):
    """A new account's initial password: shown in this reply only, hand it to the student."""

    username: str
    display_name: str
    initial_password: str


class ImportResult(BaseModel):
    """The outcome of an import (or, with ``dry_run``, what it would do: nothing is saved)."""

    dry_run: bool
    created: int = Field(description="new student accounts")
    updated: int = Field(description="rows that change an existing student or their place")
    unchanged: int = Field(description="rows already true of the course")
    groups_created: list[str]
    teams_created: list[str]
    rows: list[ImportRowRead]
    credentials: list[CredentialRead] = Field(
        description="initial passwords of the new accounts (empty for a dry run): shown once"
    )
    credentials_csv: str = Field(
        description="the same as CSV: username,display_name,initial_password"
    )


class ImportProblem(BaseModel):
    """One reason a row cannot be imported."""

    loc: list[str | int] = Field(examples=[["body", "line", 3, "username"]])
    msg: str
    type: str = Field(
        description="malformed, missing, invalid, duplicate, conflict, team_size or unknown_group"
    )
    line: int | None = Field(
        default=None,
        description="the file's line, counting the header as line 1 (null: the request's "
        "parameters, not a row)",
    )
    field: str | None = Field(default=None, description="the column, or null for the whole row")


class ImportRejected(BaseModel):
    """The file was not imported (nothing changed): every bad row, by line."""

    detail: list[ImportProblem]
