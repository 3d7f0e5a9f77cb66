"""The figures the paper reports (Section IV), per course group.

- finished in time: teams whose worksheet was first handed in by its first deadline, out of
  the group's teams (the paper: about 96 % of the class finished the form in the session);
- expected observations: submitted worksheets whose every observation and conclusion with a
  known truth matches it (the paper: about 85 %). Numbers and choices match automatically; a
  grader's "matched" mark decides free text (and overrides the automatic check). A worksheet
  with free text not yet marked is "awaiting review" and counts as not matched yet;
- time on task: from the first to the last save, in minutes.
"""

from __future__ import annotations

import statistics
from collections import defaultdict

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import CourseGroup, Team
from app.worksheets import truth
from app.worksheets.models import Worksheet, WorksheetAnswer
from app.worksheets.questions import SectionKind, parse_sections
from app.worksheets.schemas import Analytics, GroupAnalytics
from app.worksheets.selection import Selection, teams, worksheets
from app.worksheets.service import answer_rows

OBSERVED = (SectionKind.OBSERVATION, SectionKind.CONCLUSION)


def match_state(db: Session, *, ws: Worksheet, rows: dict[str, WorksheetAnswer]) -> bool | None:
    """True when every expected observation matches, False when one does not, None while a
    free-text one awaits the grader's mark."""
    pending = False
    for section in parse_sections(ws.sections):
        if section.kind not in OBSERVED:
            continue
        for question in section.questions:
            if not truth.has_truth(question):
                continue
            row = rows.get(question.key)
            value = row.value if row is not None else None
            marked = row.matched if row is not None else None
            auto = truth.check(db, worksheet=ws, question=question, value=value)
            if value is None and marked is not True:
                return False
            verdict = marked if marked is not None else auto
            if verdict is False:
                return False
            pending = pending or verdict is None
    return None if pending else True


def _share(part: int, whole: int) -> float | None:
    return round(part / whole, 4) if whole else None


def _row(
    group_id: int | None, name: str, n_teams: int, items: list[Worksheet], db: Session
) -> GroupAnalytics:
    submitted = [w for w in items if w.first_submitted_at is not None]
    in_time = [w for w in submitted if w.first_submitted_at <= w.initial_due_at]  # type: ignore[operator]
    states = [match_state(db, ws=w, rows=answer_rows(db, worksheet_id=w.id)) for w in submitted]
    minutes = [
        (w.last_saved_at - w.first_saved_at).total_seconds() / 60
        for w in items
        if w.first_saved_at is not None and w.last_saved_at is not None
    ]
    matched = sum(1 for s in states if s is True)
    return GroupAnalytics(
        group_id=group_id,
        group_name=name,
        teams=n_teams,
        opened=len(items),
        submitted=len(submitted),
        finished_in_time=len(in_time),
        finished_in_time_share=_share(len(in_time), n_teams),
        observations_matched=matched,
        observations_match_share=_share(matched, len(submitted)),
        awaiting_review=sum(1 for s in states if s is None),
        time_on_task_median_min=round(statistics.median(minutes), 2) if minutes else None,
        time_on_task_mean_min=round(statistics.fmean(minutes), 2) if minutes else None,
    )


def report(db: Session, *, sel: Selection, lab: int) -> Analytics:
    """The figures for ``lab`` per group of the selected course (and for the whole course)."""
    sel = Selection(**{**sel.__dict__, "lab": lab})
    groups = dict(
        db.execute(
            select(CourseGroup.id, CourseGroup.name)
            .where(CourseGroup.course_id == sel.course_id)
            .order_by(CourseGroup.name)
        ).all()
    )
    team_groups: dict[int | None, list[Team]] = defaultdict(list)
    for team in teams(db, sel):
        team_groups[team.group_id].append(team)
    by_group: dict[int | None, list[Worksheet]] = defaultdict(list)
    for ws, team in worksheets(db, sel):
        by_group[team.group_id].append(ws)
    keys = [g for g in groups if g in team_groups] + ([None] if None in team_groups else [])
    rows = [
        _row(
            g,
            groups.get(g, "(no group)") if g else "(no group)",
            len(team_groups[g]),
            by_group[g],
            db,
        )
        for g in keys
    ]
    everything = [ws for items in by_group.values() for ws in items]
    n_teams = sum(len(t) for t in team_groups.values())
    total = _row(None, "all groups", n_teams, everything, db)
    return Analytics(course_id=sel.course_id, lab=lab, groups=rows, total=total)
