"""The term planner's answers: sessions, the plan, and the rows of a window comparison."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime

from app.scheduling.planner_model import PlanRequest, Window


@dataclass(frozen=True)
class Session:
    """One supervised lab session: some teams of one group at the stations, one instructor.

    A group with more teams than stations is split into ``parts`` sub-groups that keep the same
    teams all term; ``part`` (1-based) says which one this is. ``teams`` are team numbers within
    the group (1-based); ``teams[i]`` works at station ``stations[i]`` (1-based), the same station
    in every lab. ``week`` is the 1-based term week, ``window`` an index into the request's windows.
    """

    lab: int
    group: str
    part: int
    parts: int
    week: int
    window: int
    start: datetime
    end: datetime
    teams: tuple[int, ...]
    stations: tuple[int, ...]

    @property
    def duration_min(self) -> int:
        """The session's length in minutes."""
        return int((self.end - self.start).total_seconds()) // 60

    @property
    def who(self) -> str:
        """The group, with the part when the group is split: ``A`` or ``D 2/2``."""
        return self.group if self.parts == 1 else f"{self.group} {self.part}/{self.parts}"


@dataclass(frozen=True)
class TermPlan:
    """The planner's answer: the timetable and what it costs.

    ``instructor_h`` is the supervised time (one instructor per session, sessions never run in
    parallel); ``team_h`` the lab time of one team. ``station_utilisation`` (0…1) is the share of
    stations busy during sessions; ``window_utilisation`` (0…1) the share of the weekly windows of
    the weeks used that holds sessions. ``lower_bound_weeks``: no plan under these rules is shorter.
    """

    request: PlanRequest
    sessions: tuple[Session, ...]
    weeks: int
    lower_bound_weeks: int
    instructor_h: float
    team_h: float
    station_utilisation: float
    window_utilisation: float
    explanation: tuple[str, ...]


@dataclass(frozen=True)
class WindowOption:
    """One row of ``compare_windows``: the plan with the first ``len(windows)`` candidate windows.

    ``weeks`` and ``instructor_h`` are ``None`` when no plan exists (``note`` says why);
    ``fits_term`` says whether the plan fits in the request's ``max_weeks``.
    """

    windows: tuple[Window, ...]
    weeks: int | None
    instructor_h: float | None
    fits_term: bool
    note: str
