"""The term planner: a timetable of lab sessions from the course, the stations and the calendar.

Pure computation: no database, no HTTP. It reproduces the plan of the paper (Section II): 120
students in four groups of 30 share 15 stations, two students per station; each group needs one
1.5-h session per lab, so three labs take 4 × 3 × 1.5 h = 18 instructor hours, and one 3-h window
a week (two sessions) stretches them over six weeks. A second weekly window halves that to three.

The algorithm, in three steps:

1. **Split.** A group with more teams than stations is split into ``ceil(teams / stations)``
   sub-groups of near-equal size (20 teams on 15 stations: 10 + 10), fixed for the term. Each
   sub-group needs one session per lab, so the instructor hours are fixed here:
   Σ over sub-groups and labs of the lab's session length. Groups are never merged.
2. **Place, greedily and in time order.** Walk the window occurrences week by week, earliest
   first; fill each occurrence from its start with back-to-back sessions. Each time, take the
   first session in priority order (lab number, then group order, then part) that fits in the
   time left and that the rules allow: the sub-group's previous lab is done (labs in order) and
   it has had no lab this week (one lab a week). Lab-first priority lets every group do lab 1
   before anyone does lab 2, which spaces a group's labs evenly (two weeks apart in the paper).
3. **Check.** Every week places at least one session (at a week's start each sub-group's next
   lab is allowed, and every lab fits some window), so the loop ends. The plan's length is
   compared with a lower bound (sessions ÷ sessions a week fit, minutes ÷ window minutes, one lab
   a week ⇒ at least as many weeks as labs); when they are equal the plan is shortest possible.

The result is deterministic: the same request always gives the same timetable.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from datetime import date, datetime, time, timedelta

from app.core.errors import InvalidInput
from app.scheduling.planner_model import (
    DEFAULT_LABS,
    Group,
    Lab,
    PlanRequest,
    Rules,
    Window,
)
from app.scheduling.planner_report import (
    Bounds,
    explain,
    format_comparison,
    format_plan,
    weeks_note,
)
from app.scheduling.planner_result import Session, TermPlan, WindowOption

__all__ = [
    "DEFAULT_LABS",
    "Bounds",
    "Group",
    "Lab",
    "PlanRequest",
    "Rules",
    "Session",
    "TermPlan",
    "Window",
    "WindowOption",
    "compare_windows",
    "format_comparison",
    "format_plan",
    "paper_request",
    "plan_term",
]


@dataclass
class _Cohort:
    """A group, or one part of a split group: the teams that attend a session together."""

    group: str
    part: int
    parts: int
    teams: tuple[int, ...]
    labs_done: int = 0
    last_week: int = 0


@dataclass
class _Occurrence:
    """One window on one date of the term, being filled from its start."""

    week: int
    window: int
    cursor: datetime
    end: datetime


@dataclass
class _Placer:
    """The greedy's state: what is still to place and what has been placed."""

    request: PlanRequest
    labs: tuple[Lab, ...]
    pending: list[tuple[int, _Cohort]]
    sessions: list[Session] = field(default_factory=list)

    def allowed(self, lab_index: int, cohort: _Cohort, week: int) -> bool:
        rules = self.request.rules
        if not rules.allow_two_labs_per_week and cohort.last_week == week:
            return False
        return not rules.labs_in_order or cohort.labs_done == lab_index

    def pick(self, slot: _Occurrence) -> int | None:
        """The index in ``pending`` of the first session that fits ``slot`` now, if any."""
        for index, (lab_index, cohort) in enumerate(self.pending):
            fits = slot.cursor + timedelta(minutes=self.labs[lab_index].duration_min) <= slot.end
            if fits and self.allowed(lab_index, cohort, slot.week):
                return index
        return None

    def fill(self, slot: _Occurrence) -> None:
        while (index := self.pick(slot)) is not None:
            lab_index, cohort = self.pending.pop(index)
            end = slot.cursor + timedelta(minutes=self.labs[lab_index].duration_min)
            self.sessions.append(_session(self.labs[lab_index], cohort, slot, end))
            cohort.labs_done += 1
            cohort.last_week = slot.week
            slot.cursor = end


def _session(lab: Lab, cohort: _Cohort, slot: _Occurrence, end: datetime) -> Session:
    return Session(
        lab=lab.number,
        group=cohort.group,
        part=cohort.part,
        parts=cohort.parts,
        week=slot.week,
        window=slot.window,
        start=slot.cursor,
        end=end,
        teams=cohort.teams,
        stations=tuple(range(1, len(cohort.teams) + 1)),
    )


def _split(group: Group, stations: int) -> list[_Cohort]:
    """Near-equal parts of at most ``stations`` teams, numbered 1…n in team order."""
    parts = math.ceil(group.n_teams / stations)
    base, extra = divmod(group.n_teams, parts)
    cohorts, first = [], 1
    for part in range(1, parts + 1):
        size = base + (1 if part <= extra else 0)
        cohorts.append(_Cohort(group.name, part, parts, tuple(range(first, first + size))))
        first += size
    return cohorts


def _occurrences(request: PlanRequest, week: int) -> list[_Occurrence]:
    """The windows of term week ``week`` (1-based, 7 days from ``term_start``) in time order."""
    week_start = request.term_start + timedelta(weeks=week - 1)
    slots = []
    for index, window in enumerate(request.windows):
        day = week_start + timedelta(days=(window.weekday - week_start.weekday()) % 7)
        start = datetime.combine(day, window.start)
        slots.append(_Occurrence(week, index, start, start + timedelta(minutes=window.length_min)))
    return sorted(slots, key=lambda slot: slot.cursor)


def _schedule(request: PlanRequest) -> list[Session]:
    labs = request.sorted_labs
    cohorts = [c for group in request.groups for c in _split(group, request.stations)]
    pending = [(lab_index, c) for lab_index in range(len(labs)) for c in cohorts]
    placer = _Placer(request, labs, pending)
    most_weeks = len(pending)  # every week places at least one session (module docstring)
    for week in range(1, most_weeks + 1):
        for slot in _occurrences(request, week):
            placer.fill(slot)
        if not placer.pending:
            return placer.sessions
    raise AssertionError("the greedy made no progress in a week")  # pragma: no cover


def _bounds(request: PlanRequest, sessions: Sequence[Session]) -> Bounds:
    shortest = min(lab.duration_min for lab in request.labs)
    per_week = sum(window.length_min // shortest for window in request.windows)
    window_min = sum(window.length_min for window in request.windows)
    session_min = sum(s.duration_min for s in sessions)
    one_a_week = 1 if request.rules.allow_two_labs_per_week else len(request.labs)
    return Bounds(
        sessions_a_week=per_week,
        by_sessions=math.ceil(len(sessions) / per_week),
        by_minutes=math.ceil(session_min / window_min),
        by_one_lab_a_week=one_a_week,
    )


def _build(request: PlanRequest) -> TermPlan:
    sessions = _schedule(request)
    weeks = max(s.week for s in sessions)
    bounds = _bounds(request, sessions)
    session_min = sum(s.duration_min for s in sessions)
    seat_min = sum(len(s.teams) * s.duration_min for s in sessions)
    window_min = weeks * sum(window.length_min for window in request.windows)
    plan = TermPlan(
        request=request,
        sessions=tuple(sessions),
        weeks=weeks,
        lower_bound_weeks=bounds.best,
        instructor_h=session_min / 60,
        team_h=sum(lab.duration_min for lab in request.labs) / 60,
        station_utilisation=seat_min / (request.stations * session_min),
        window_utilisation=session_min / window_min,
        explanation=(),
    )
    return replace(plan, explanation=explain(plan, bounds))


def plan_term(request: PlanRequest) -> TermPlan:
    """Build the term's timetable (see the module docstring for the algorithm).

    Returns:
        The plan: sessions in time order, instructor hours, weeks, utilisation, explanation.

    Raises:
        InvalidInput: ``max_weeks`` when the plan needs more weeks than the term has (the reason
            says how many it needs); construction of the request already rejects other bad input.
    """
    plan = _build(request)
    if plan.weeks > request.max_weeks:
        reason = (
            f"the plan needs {plan.weeks} weeks, more than the {request.max_weeks} allowed: "
            "add a weekly window, lengthen one, or add stations"
        )
        raise InvalidInput(reason, field="max_weeks")
    return plan


def compare_windows(
    request: PlanRequest, candidates: Sequence[Window] | None = None
) -> tuple[WindowOption, ...]:
    """What more weekly windows buy: the plan with the first 1, 2, … ``candidates``.

    ``candidates`` defaults to the request's own windows; the k-th option uses the first k.
    Each option is planned regardless of ``max_weeks`` and says whether it fits the term.
    An option whose windows cannot hold the labs carries ``weeks=None`` and the reason.
    """
    pool = tuple(request.windows if candidates is None else candidates)
    if not pool:
        raise InvalidInput("no candidate window to compare: add at least one", field="windows")
    return tuple(_option(request, pool[:count]) for count in range(1, len(pool) + 1))


def _option(request: PlanRequest, windows: tuple[Window, ...]) -> WindowOption:
    try:
        plan = _build(replace(request, windows=windows))
    except InvalidInput as err:
        return WindowOption(windows, None, None, False, f"{err.field}: {err.message}")
    note = weeks_note(plan.weeks, _bounds(plan.request, plan.sessions))
    fits = plan.weeks <= request.max_weeks
    return WindowOption(windows, plan.weeks, plan.instructor_h, fits, note)


def paper_request(
    *,
    term_start: date = date(2025, 7, 21),
    windows: Sequence[Window] = (Window(1, time(14, 0), 180),),
    max_weeks: int = 14,
) -> PlanRequest:
    """The course of the paper (Section II): 4 groups of 30 students, 15 stations, 3 labs of 1.5 h.

    The paper allows one 3-h lab window a week; its weekday and time are not given, so the
    default is Tuesday 14:00–17:00 of a term starting on Monday 21 July 2025.
    """
    groups = tuple(Group(name, students=30) for name in "ABCD")
    return PlanRequest(
        groups=groups,
        stations=15,
        windows=tuple(windows),
        term_start=term_start,
        max_weeks=max_weeks,
    )
