"""Worksheet API shapes: templates, worksheets, saves, conflicts, grades, analytics."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from app.core.inputs import Id, MultilineText
from app.worksheets.questions import TemplateContent


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class TemplateRead(TemplateContent):
    """A course's form for one lab."""

    id: int
    course_id: int
    lab: int
    version: int = Field(description="increases with every edit")
    updated_at: datetime


class WorksheetOpen(_In):
    """Open (or fetch) the worksheet of ``lab`` for a team (the caller's by default)."""

    lab: int = Field(ge=1, le=3)
    team_id: Id | None = None
    due_at: datetime | None = Field(
        default=None, description="staff only; default: the session's end, else the template's"
    )
    session_id: Id | None = Field(
        default=None, description="staff only; default: the group's current or next session"
    )


class AnswersSave(_In):
    """A save of some answers: ``base_revision`` is the worksheet revision the page last saw;
    ``client_id`` names the page (a random id per page load)."""

    base_revision: int = Field(ge=0)
    bases: dict[str, Annotated[int, Field(ge=0)]] = Field(
        default_factory=dict,
        max_length=100,
        description="per question: the revision at which the page last saw its value (a page "
        "that refreshes some answers while others are being edited); default base_revision",
    )
    client_id: str = Field(default="", max_length=64)
    answers: dict[str, Any] = Field(max_length=100, description="question key → value or null")

    def base_of(self, key: str) -> int:
        """The revision the page based its value of ``key`` on."""
        return self.bases.get(key, self.base_revision)


class GradeIn(_In):
    """A grader's marks for one question; fields left out are unchanged."""

    points: float | None = Field(default=None, ge=0)
    comment: MultilineText | None = Field(default=None, max_length=4000)
    matched: bool | None = Field(default=None, description="the observation is the expected one")


class GradesSave(_In):
    """Grades by question key."""

    grades: dict[str, GradeIn] = Field(max_length=100)


class Reopen(_In):
    """Give the worksheet back to the team for editing, optionally with a new deadline."""

    due_at: datetime | None = None


class GradeRead(BaseModel):
    """A question's grade (teams see it once the worksheet is returned)."""

    points: float | None
    comment: str
    matched: bool | None
    graded_at: datetime | None


class AnswerRead(BaseModel):
    """One question's answer: ``correct`` is the automatic check (when shown)."""

    value: Any
    revision: int
    updated_by: str | None
    updated_at: datetime | None
    correct: bool | None = None
    grade: GradeRead | None = None


class RunEvidence(BaseModel):
    """A run cited by an answer."""

    id: int
    label: str
    status: str
    created_at: datetime
    n_samples: int
    reference: str
    controller: str
    station: str | None = Field(default=None, description='e.g. "S03" or "twin of S03"')
    summary: str = Field(default="", description="input, controller and length in words")


class ModelEvidence(BaseModel):
    """A saved team model cited by an answer."""

    id: int
    k: float
    zeta: float
    wn_rad_s: float
    deadzone: float
    source: str
    created_at: datetime


class Evidence(BaseModel):
    """Runs and models (by id) that answers cite, or that a team may attach."""

    runs: list[RunEvidence]
    models: list[ModelEvidence]


class WorksheetRead(BaseModel):
    """A team's worksheet. ``sections`` holds the questions (without their expected values
    until the worksheet is returned, for the team); ``answers`` is keyed by question."""

    id: int
    course_id: int
    team_id: int
    team_name: str
    group_id: int | None
    lab: int
    title: str
    status: str
    revision: int
    session_id: int | None
    due_at: datetime
    initial_due_at: datetime
    opened_at: datetime
    first_saved_at: datetime | None
    last_saved_at: datetime | None
    submitted_at: datetime | None
    returned_at: datetime | None
    immediate_feedback: bool
    can_edit: bool
    can_grade: bool
    sections: list[dict[str, Any]]
    answers: dict[str, AnswerRead]
    total_points: float | None
    max_points: float
    suggested_points: dict[str, float] = Field(
        default_factory=dict,
        description="graders only: the points the automatic checks suggest, by question "
        "(full for a right number or choice, none for a wrong or missing answer); free text "
        "and evidence are left to the grader",
    )
    evidence: Evidence


class WorksheetSummary(BaseModel):
    """A worksheet in a list."""

    id: int
    course_id: int
    team_id: int
    team_name: str
    group_id: int | None
    lab: int
    status: str
    due_at: datetime
    submitted_at: datetime | None
    total_points: float | None


class ConflictItem(BaseModel):
    """A question changed by another page since ``base_revision``: both versions."""

    key: str
    yours: Any
    theirs: Any
    theirs_revision: int
    theirs_by: str | None


class SaveConflict(BaseModel):
    """409 to a save: nothing was saved; ``revision`` is the worksheet's current revision."""

    detail: str
    code: str = "edit_conflict"
    revision: int
    conflicts: list[ConflictItem]


class GroupAnalytics(BaseModel):
    """The paper's figures for one course group (Section IV: 96 % finished, 85 % matched)."""

    group_id: int | None
    group_name: str
    teams: int
    opened: int
    submitted: int
    finished_in_time: int
    finished_in_time_share: float | None = Field(description="of the group's teams")
    observations_matched: int
    observations_match_share: float | None = Field(description="of the submitted worksheets")
    awaiting_review: int = Field(description="submitted, with free text not yet marked")
    time_on_task_median_min: float | None = Field(description="first to last save")
    time_on_task_mean_min: float | None


class Analytics(BaseModel):
    """Per group of a course, for one lab and optionally a due window or a session."""

    course_id: int
    lab: int
    groups: list[GroupAnalytics]
    total: GroupAnalytics


class SubmitIn(_In):
    """Hand in; with ``revision``, only if nobody saved since the page last saw it."""

    revision: int | None = Field(default=None, ge=0)


class RunSeries(BaseModel):
    """A cited run's samples for its evidence plot (every ``stride``-th sample)."""

    run_id: int
    columns: list[str]
    n_samples: int
    stride: int
    data: dict[str, list[float]]
