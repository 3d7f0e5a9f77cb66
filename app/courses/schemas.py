"""Course, group, team, staff and class-list API shapes."""

from __future__ import annotations

import re
from datetime import datetime
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, Field
from pydantic_core import PydanticCustomError

from app.core.inputs import Id, Text
from app.courses.models import StaffRole

GROUP_NAME = r"^[A-Za-z0-9][A-Za-z0-9 _.-]{0,31}$"
"""A group name: 1–32 letters, digits, spaces, ``_ . -``, starting with a letter or digit."""
USERNAME = r"^[A-Za-z0-9][A-Za-z0-9._@-]{0,63}$"
"""A username: 1–64 letters, digits and ``. _ @ -``, starting with a letter or digit."""


class CourseCreate(BaseModel):
    """A new course (lab staff only)."""

    code: Text = Field(min_length=1, max_length=32, pattern=r"^\S+$", examples=["CTRL3"])
    title: Text = Field(min_length=1, max_length=200, examples=["Control Engineering 3"])


class CourseRead(BaseModel):
    """A course and the caller's part in it."""

    id: int
    code: str
    title: str
    created_at: datetime
    my_role: Literal["instructor", "assistant", "student"] = Field(
        description="instructor (lab staff count as instructors), assistant or student"
    )


def _group_name(value: str) -> str:
    if not re.fullmatch(GROUP_NAME, value):
        raise PydanticCustomError(
            "group_name",
            "a group name is 1 to 32 letters, digits, spaces, _ . or -, and starts with a letter "
            "or digit",
        )
    return value


GroupName = Annotated[str, AfterValidator(_group_name)]
"""A group name matching ``GROUP_NAME``, refused in words (not as a regular expression)."""


class GroupWrite(BaseModel):
    """A lab group's name (``A``–``D`` in the paper)."""

    name: GroupName = Field(examples=["A"], json_schema_extra={"pattern": GROUP_NAME})


class GroupRead(BaseModel):
    """A lab group."""

    id: int
    course_id: int
    name: str


class MemberRead(BaseModel):
    """A team member."""

    id: int
    username: str
    display_name: str


class TeamCreate(BaseModel):
    """A new team: a name, its group, and its members' usernames (students)."""

    name: Text = Field(min_length=1, max_length=64, examples=["Team 1"])
    group_id: Id | None = None
    members: list[str] = Field(default_factory=list, max_length=10, examples=[["ann", "ben"]])


class TeamUpdate(BaseModel):
    """Rename a team or move it to another group (``group_id: null`` for none)."""

    name: Text | None = Field(default=None, min_length=1, max_length=64)
    group_id: Id | None = None


class TeamRead(BaseModel):
    """A team with its group and members."""

    id: int
    course_id: int
    name: str
    group_id: int | None
    group: str | None
    members: list[MemberRead]
    max_members: int = Field(description="the most members it may have (NXTLAB_MAX_TEAM_SIZE)")


class TeamMove(BaseModel):
    """The team a student moves to (``null``: out of any team, staying on the class list)."""

    team_id: Id | None


class MemberAdd(BaseModel):
    """A student to add to a team."""

    username: str = Field(min_length=1, max_length=64)


class StaffWrite(BaseModel):
    """Make a user an instructor or assistant of the course."""

    username: str = Field(min_length=1, max_length=64)
    role: StaffRole = StaffRole.ASSISTANT


class StaffRead(BaseModel):
    """A member of a course's staff."""

    user_id: int
    username: str
    display_name: str
    role: StaffRole


class StudentRead(BaseModel):
    """A student on a class list."""

    id: int
    username: str
    display_name: str
    email: str | None
    group_id: int | None
    group: str | None
    team_id: int | None
    team: str | None
