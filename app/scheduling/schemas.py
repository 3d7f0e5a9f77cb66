"""Lab session API shapes: the calendar entries and who works at which station."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Annotated

from pydantic import AfterValidator, AwareDatetime, BaseModel, ConfigDict, Field

from app.core.inputs import Id, Text

UtcTime = Annotated[AwareDatetime, AfterValidator(lambda at: at.astimezone(UTC))]
"""A timezone-aware time, given with any offset, kept in UTC."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class SessionCreate(_Strict):
    """A session of one course group; times are timezone-aware (stored as UTC)."""

    course_id: Id
    group_id: Id
    lab: int = Field(ge=1, le=3, description="which of the three labs: 1, 2 or 3")
    starts_at: UtcTime
    ends_at: UtcTime = Field(description="after starts_at")
    title: Text | None = Field(default=None, max_length=200)


class SessionUpdate(_Strict):
    """Fields to change; the group stays (a new group means a new session)."""

    lab: int | None = Field(default=None, ge=1, le=3)
    starts_at: UtcTime | None = None
    ends_at: UtcTime | None = None
    title: Text | None = Field(default=None, max_length=200)


class AssignmentIn(_Strict):
    """A team of the session's group at a station."""

    team_id: Id
    station_id: Id


class AssignmentRead(BaseModel):
    """A team at its station for the session."""

    team_id: int
    team_name: str
    station_id: int
    station_name: str


class SessionRead(BaseModel):
    """A session; a student sees only their own team's assignment."""

    id: int
    course_id: int
    group_id: int
    group_name: str
    lab: int
    starts_at: datetime
    ends_at: datetime
    title: str | None
    active: bool = Field(description="the session is on now: its teams' runs go first")
    assignments: list[AssignmentRead]
