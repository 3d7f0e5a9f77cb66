"""Worksheets as each reader may see them: the team (expected values hidden until returned,
checks shown when the instructor allows it), and the course's staff (everything)."""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses import access
from app.courses.models import Team
from app.labs.models import TeamModel
from app.runs.models import Run, RunData
from app.users.models import User
from app.worksheets import answers, run_labels, truth
from app.worksheets.models import Worksheet, WorksheetAnswer, WorksheetStatus
from app.worksheets.questions import (
    ChoiceQuestion,
    NumberQuestion,
    Question,
    parse_sections,
    questions_of,
)
from app.worksheets.schemas import (
    AnswerRead,
    Evidence,
    GradeRead,
    ModelEvidence,
    RunEvidence,
    WorksheetRead,
    WorksheetSummary,
)
from app.worksheets.service import answer_rows

HIDDEN = ("expected", "tolerance", "relative", "truth", "model_answer")


def _public(sections: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Sections without what would give the answers away."""
    return [
        {
            **section,
            "questions": [
                {k: v for k, v in q.items() if k not in HIDDEN} for q in section["questions"]
            ],
        }
        for section in sections
    ]


def run_evidence(run: Run, *, station: str | None = None) -> RunEvidence:
    """A run as evidence lists show it (``station``: where it ran, see run_labels)."""
    return RunEvidence(
        id=run.id,
        label=run.label,
        status=run.status,
        created_at=run.created_at,
        n_samples=run.n_samples,
        reference=str(run.spec.get("reference", {}).get("kind", "")),
        controller=str(run.request.get("controller", {}).get("kind", "")),
        station=station,
        summary=run_labels.summary(run),
    )


def runs_evidence(db: Session, runs: list[Run]) -> list[RunEvidence]:
    """Runs as evidence lists show them, with their stations' names."""
    stations = run_labels.station_names(db, runs)
    return [run_evidence(r, station=stations.get(r.id)) for r in runs]


def model_evidence(row: TeamModel) -> ModelEvidence:
    """A saved team model as evidence lists show it."""
    return ModelEvidence(
        id=row.id,
        k=row.k,
        zeta=row.zeta,
        wn_rad_s=row.wn_rad_s,
        deadzone=row.deadzone,
        source=row.source,
        created_at=row.created_at,
    )


def choices(db: Session, *, team_id: int, limit: int = 100) -> Evidence:
    """What the team may attach: its runs with stored data and its saved models, newest first."""
    runs = db.scalars(
        select(Run)
        .join(RunData, RunData.run_id == Run.id)
        .where(Run.team_id == team_id)
        .order_by(Run.id.desc())
        .limit(limit)
    ).all()
    models = db.scalars(
        select(TeamModel).where(TeamModel.team_id == team_id).order_by(TeamModel.id.desc())
    )
    return Evidence(runs=runs_evidence(db, list(runs)), models=[model_evidence(m) for m in models])


def _evidence(db: Session, *, run_ids: set[int], model_ids: set[int]) -> Evidence:
    runs = list(db.scalars(select(Run).where(Run.id.in_(run_ids)).order_by(Run.id)))
    query = select(TeamModel).where(TeamModel.id.in_(model_ids)).order_by(TeamModel.id)
    models = list(db.scalars(query))
    return Evidence(runs=runs_evidence(db, list(runs)), models=[model_evidence(m) for m in models])


def _names(db: Session, rows: dict[str, WorksheetAnswer]) -> dict[int, str]:
    ids = {r.updated_by_id for r in rows.values() if r.updated_by_id is not None}
    if not ids:
        return {}
    return dict(db.execute(select(User.id, User.username).where(User.id.in_(ids))).all())


def total_points(rows: dict[str, WorksheetAnswer]) -> float | None:
    """The sum of the graded points, or None before any grade."""
    graded = [r.points for r in rows.values() if r.points is not None]
    return sum(graded) if graded else None


def suggested_points(
    questions: dict[str, Question], given: dict[str, AnswerRead]
) -> dict[str, float]:
    """What the automatic checks suggest a grader give, by question key: full points for a
    number or choice that passes its check, none for one that fails or for any unanswered
    question; free text and evidence (and numbers without a truth) are left to the grader."""
    out = {}
    for key, question in questions.items():
        answer = given.get(key)
        if answer is None or answer.value is None:
            out[key] = 0.0
        elif isinstance(question, NumberQuestion | ChoiceQuestion) and answer.correct is not None:
            out[key] = question.points if answer.correct else 0.0
    return out


def to_read(db: Session, *, ws: Worksheet, user: User) -> WorksheetRead:
    """The worksheet as ``user`` may see it (call only after the access check)."""
    grader = access.staff_role(db, user=user, course_id=ws.course_id) is not None
    returned = ws.status == WorksheetStatus.RETURNED
    show_check, show_grade = grader or returned or ws.immediate_feedback, grader or returned
    sections = parse_sections(ws.sections)
    questions = questions_of(sections)
    rows = answer_rows(db, worksheet_id=ws.id)
    names = _names(db, rows)
    out: dict[str, AnswerRead] = {}
    for key, row in rows.items():
        question = questions.get(key)
        correct = (
            truth.check(db, worksheet=ws, question=question, value=row.value)
            if show_check and question is not None
            else None
        )
        out[key] = AnswerRead(
            value=row.value,
            revision=row.revision,
            updated_by=names.get(row.updated_by_id) if row.updated_by_id else None,
            updated_at=row.updated_at,
            correct=correct,
            grade=GradeRead(
                points=row.points,
                comment=row.comment,
                matched=row.matched,
                graded_at=row.graded_at,
            )
            if show_grade
            else None,
        )
    run_ids, model_ids = answers.cited(questions, {k: r.value for k, r in rows.items()})
    team = db.get(Team, ws.team_id)
    assert team is not None
    return WorksheetRead(
        id=ws.id,
        course_id=ws.course_id,
        team_id=ws.team_id,
        team_name=team.name,
        group_id=team.group_id,
        lab=ws.lab,
        title=ws.title,
        status=ws.status,
        revision=ws.revision,
        session_id=ws.session_id,
        due_at=ws.due_at,
        initial_due_at=ws.initial_due_at,
        opened_at=ws.opened_at,
        first_saved_at=ws.first_saved_at,
        last_saved_at=ws.last_saved_at,
        submitted_at=ws.submitted_at,
        returned_at=ws.returned_at,
        immediate_feedback=ws.immediate_feedback,
        can_edit=ws.status == WorksheetStatus.OPEN
        and access.is_member(db, user=user, team_id=ws.team_id),
        can_grade=grader,
        sections=ws.sections if grader or returned else _public(ws.sections),
        answers=out,
        total_points=total_points(rows) if show_grade else None,
        max_points=sum(q.points for q in questions.values()),
        suggested_points=suggested_points(questions, out) if grader else {},
        evidence=_evidence(db, run_ids=run_ids, model_ids=model_ids),
    )


def to_summary(db: Session, *, ws: Worksheet, user: User) -> WorksheetSummary:
    """A worksheet in a list (points only for staff, or once returned)."""
    team = db.get(Team, ws.team_id)
    assert team is not None
    grader = access.staff_role(db, user=user, course_id=ws.course_id) is not None
    shown = grader or ws.status == WorksheetStatus.RETURNED
    return WorksheetSummary(
        id=ws.id,
        course_id=ws.course_id,
        team_id=ws.team_id,
        team_name=team.name,
        group_id=team.group_id,
        lab=ws.lab,
        status=ws.status,
        due_at=ws.due_at,
        submitted_at=ws.submitted_at,
        total_points=total_points(answer_rows(db, worksheet_id=ws.id)) if shown else None,
    )
