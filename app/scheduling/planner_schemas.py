"""Term planner API shapes: the course, stations, weekly windows and labs in; the plan out.

The bounds keep one request small (a real course plans in milliseconds): at most
``MAX_SESSIONS`` sessions in a plan, which the router checks from the split before planning.
Times are naive wall-clock times at the lab; the calendar import reads them in a time zone.
"""

from __future__ import annotations

from datetime import date, datetime, time
from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from app.core.inputs import Text
from app.scheduling.planner_model import MINUTES_PER_DAY

MAX_GROUPS = 40
MAX_TEAMS = 500
MAX_STATIONS = 500
MAX_WINDOWS = 14
MAX_WEEKS = 52
MAX_SESSIONS = 400
"""The most sessions one plan may hold (the paper's course has 12)."""
FIRST_TERM, LAST_TERM = date(2000, 1, 1), date(2199, 12, 31)


def _wall_clock(value: time) -> time:
    if value.tzinfo is not None:
        raise ValueError("must be a wall-clock time at the lab, without an offset")
    if value.second or value.microsecond:
        raise ValueError("must be whole minutes (HH:MM)")
    return value


def _in_range(value: date) -> date:
    if not FIRST_TERM <= value <= LAST_TERM:
        raise ValueError(f"must be between {FIRST_TERM} and {LAST_TERM}")
    return value


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class PlanGroupIn(_Strict):
    """A class group: give ``teams``, or ``students`` paired into teams of ``team_size``."""

    name: Text = Field(max_length=32, examples=["A"])
    teams: int | None = Field(default=None, ge=1, le=MAX_TEAMS)
    students: int | None = Field(default=None, ge=1, le=2 * MAX_TEAMS, examples=[30])
    team_size: int = Field(default=2, ge=1, le=10)


class PlanLabIn(_Strict):
    """One lab (1–3) and the length of its session in minutes."""

    number: int = Field(ge=1, le=3)
    duration_min: int = Field(default=90, ge=1, le=MINUTES_PER_DAY)
    title: Text = Field(default="", max_length=200)


class PlanWindowIn(_Strict):
    """A weekly slot of lab time that holds sessions back to back."""

    weekday: int = Field(ge=0, le=6, description="0 = Monday … 6 = Sunday", examples=[1])
    start: Annotated[time, AfterValidator(_wall_clock)] = Field(examples=["14:00"])
    length_min: int = Field(ge=1, le=MINUTES_PER_DAY, examples=[180])


class PlanRulesIn(_Strict):
    """Optional constraints (see ``planner_model.Rules``)."""

    allow_two_labs_per_week: bool = False
    labs_in_order: bool = True


def _paper_labs() -> list[PlanLabIn]:
    return [
        PlanLabIn(number=1, title="Modelling"),
        PlanLabIn(number=2, title="PID control"),
        PlanLabIn(number=3, title="State-space control with an estimator"),
    ]


class PlanIn(_Strict):
    """Everything the planner needs; week 1 is the seven days from ``term_start``."""

    groups: list[PlanGroupIn] = Field(max_length=MAX_GROUPS)
    stations: int = Field(ge=1, le=MAX_STATIONS, examples=[15])
    windows: list[PlanWindowIn] = Field(max_length=MAX_WINDOWS)
    term_start: Annotated[date, AfterValidator(_in_range)] = Field(examples=["2025-07-21"])
    labs: list[PlanLabIn] = Field(default_factory=_paper_labs, max_length=3)
    max_weeks: int = Field(default=14, ge=1, le=MAX_WEEKS)
    rules: PlanRulesIn = Field(default_factory=PlanRulesIn)


class PlannedSessionRead(BaseModel):
    """One session of the plan; ``lab, group, start, end, teams, stations`` are what
    ``POST /api/v1/sessions/import`` takes."""

    lab: int
    group: str
    part: int = Field(description="which part of a split group (1-based)")
    parts: int = Field(description="how many parts the group is split into")
    who: str = Field(description="the group, with the part when split: 'A' or 'D 2/2'")
    week: int = Field(description="term week, from 1")
    window: int = Field(description="index into the request's windows")
    start: datetime = Field(description="wall-clock time at the lab (no offset)")
    end: datetime
    teams: list[int] = Field(description="team numbers within the group, from 1")
    stations: list[int] = Field(description="station numbers, from 1; teams[i] at stations[i]")


class WindowOptionRead(BaseModel):
    """The plan with the request's first ``len(windows)`` windows: what each window buys."""

    windows: list[str] = Field(description="labels, e.g. 'Tue 14:00–17:00'")
    weeks: int | None = Field(description="None when these windows hold no plan")
    instructor_h: float | None
    fits_term: bool = Field(description="weeks ≤ max_weeks")
    note: str


class PlanRead(BaseModel):
    """The term plan: the timetable, what it costs and why it is as long as it is."""

    sessions: list[PlannedSessionRead]
    weeks: int
    lower_bound_weeks: int = Field(description="no plan under these rules is shorter")
    instructor_h: float = Field(description="supervised hours: one instructor per session")
    team_h: float = Field(description="lab hours of one team")
    station_utilisation: float = Field(description="0…1: stations busy during sessions")
    window_utilisation: float = Field(description="0…1: window time of the weeks used in sessions")
    windows: list[str] = Field(description="the request's windows as labels")
    explanation: list[str]
    options: list[WindowOptionRead] = Field(description="the plan with 1, 2, … of the windows")
