"""The term planner over HTTP (authenticated): ``POST /api/v1/planner``.

A thin edge over :mod:`app.scheduling.planner`: the body becomes a ``PlanRequest`` (each part's
refusal named by its path in the body, ``groups.2.students``), the plan comes back with what it
costs, why it takes as many weeks as it does, and what each weekly window buys. Nothing is
stored; ``POST /api/v1/sessions/import`` puts a plan in a course's calendar. Lab staff and the
instructors of a course may plan.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import TypeVar

from fastapi import APIRouter
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.deps import CurrentUser, SessionDep
from app.core.errors import Forbidden, InvalidInput
from app.courses.models import CourseStaff, StaffRole
from app.scheduling import planner
from app.scheduling.planner import Group, Lab, PlanRequest, Rules, TermPlan, Window
from app.scheduling.planner_schemas import (
    MAX_SESSIONS,
    PlanIn,
    PlannedSessionRead,
    PlanRead,
    WindowOptionRead,
)
from app.users.models import User

router = APIRouter(prefix="/api/v1/planner", tags=["planner"])
In = TypeVar("In")
Out = TypeVar("Out")


def _may_plan(db: Session, user: User) -> bool:
    if user.is_staff:
        return True
    query = select(CourseStaff.course_id).where(
        CourseStaff.user_id == user.id, CourseStaff.role == StaffRole.INSTRUCTOR
    )
    return db.scalars(query.limit(1)).first() is not None


def _each(name: str, items: Sequence[In], build: Callable[[In], Out]) -> tuple[Out, ...]:
    """``build`` every item; a refusal names the item's path (``groups.2.students``)."""
    built = []
    for index, item in enumerate(items):
        try:
            built.append(build(item))
        except InvalidInput as err:
            raise InvalidInput(err.message, field=f"{name}.{index}.{err.field}") from err
    return tuple(built)


def _request(body: PlanIn) -> PlanRequest:
    return PlanRequest(
        groups=_each("groups", body.groups, lambda g: Group(**g.model_dump())),
        stations=body.stations,
        windows=_each("windows", body.windows, lambda w: Window(**w.model_dump())),
        term_start=body.term_start,
        labs=_each("labs", body.labs, lambda lab: Lab(**lab.model_dump())),
        max_weeks=body.max_weeks,
        rules=Rules(**body.rules.model_dump()),
    )


def _check_size(request: PlanRequest) -> None:
    """Refuse a plan of more than ``MAX_SESSIONS`` sessions before computing it."""
    parts = sum(math.ceil(g.n_teams / request.stations) for g in request.groups)
    sessions = parts * len(request.labs)
    if sessions > MAX_SESSIONS:
        reason = (
            f"the plan would have {sessions} sessions, more than the {MAX_SESSIONS} one plan "
            "may hold: plan fewer groups at a time, or add stations"
        )
        raise InvalidInput(reason, field="groups")


def _read(plan: TermPlan) -> PlanRead:
    sessions = [
        PlannedSessionRead(
            lab=s.lab,
            group=s.group,
            part=s.part,
            parts=s.parts,
            who=s.who,
            week=s.week,
            window=s.window,
            start=s.start,
            end=s.end,
            teams=list(s.teams),
            stations=list(s.stations),
        )
        for s in plan.sessions
    ]
    options = [
        WindowOptionRead(
            windows=[w.label() for w in o.windows],
            weeks=o.weeks,
            instructor_h=o.instructor_h,
            fits_term=o.fits_term,
            note=o.note,
        )
        for o in planner.compare_windows(plan.request)
    ]
    return PlanRead(
        sessions=sessions,
        weeks=plan.weeks,
        lower_bound_weeks=plan.lower_bound_weeks,
        instructor_h=plan.instructor_h,
        team_h=plan.team_h,
        station_utilisation=plan.station_utilisation,
        window_utilisation=plan.window_utilisation,
        windows=[w.label() for w in plan.request.windows],
        explanation=list(plan.explanation),
        options=options,
    )


@router.post("", response_model=PlanRead)
def plan_a_term(body: PlanIn, db: SessionDep, user: CurrentUser) -> PlanRead:
    """Plan a term: the sessions of every group and lab in the weekly windows, the instructor
    hours, the weeks and the lower bound on them (the paper's course, 4 groups of 30 students on
    15 stations with one 3-h window a week: 18 h over 6 weeks). Lab staff and course
    instructors; a 422 names the field (``max_weeks`` when the plan does not fit the term)."""
    if not _may_plan(db, user):
        raise Forbidden("only instructors plan a term")
    request = _request(body)
    _check_size(request)
    return _read(planner.plan_term(request))
