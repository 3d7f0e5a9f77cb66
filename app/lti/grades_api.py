"""A worksheet's grades in the LMS, for the review page: their state, and posting them again."""

from __future__ import annotations

from fastapi import APIRouter

from app.core.deps import CurrentUser, SessionDep
from app.core.inputs import Id
from app.lti import grades
from app.lti.models import ScoreState
from app.lti.schemas import ScoreRead
from app.worksheets.grading import require_grader

router = APIRouter(prefix="/api/v1/lti", tags=["lti"])


def _read(db: SessionDep, worksheet_id: int) -> list[ScoreRead]:
    return [
        ScoreRead(
            username=user.username,
            display_name=user.display_name,
            score=score.score,
            maximum=score.maximum,
            state=ScoreState(score.state).value,
            attempts=score.attempts,
            next_attempt_at=score.next_attempt_at if score.state == ScoreState.PENDING else None,
            last_error=score.last_error,
            returned_at=score.returned_at,
            posted_at=score.posted_at,
        )
        for score, user in grades.for_worksheet(db, worksheet_id=worksheet_id)
    ]


@router.get("/worksheets/{worksheet_id}/scores", response_model=list[ScoreRead])
def read_scores(worksheet_id: Id, db: SessionDep, user: CurrentUser) -> list[ScoreRead]:
    """The worksheet's grades for its members' LMS gradebook (the course's staff): pending,
    posted or failed, with the attempts and the last error (empty outside LMS courses)."""
    require_grader(db, user=user, worksheet_id=worksheet_id)
    return _read(db, worksheet_id)


@router.post("/worksheets/{worksheet_id}/scores/retry", response_model=list[ScoreRead])
def retry_scores(worksheet_id: Id, db: SessionDep, user: CurrentUser) -> list[ScoreRead]:
    """Post the worksheet's grades that are not in the LMS yet again, at the next tick."""
    require_grader(db, user=user, worksheet_id=worksheet_id)
    grades.retry(db, worksheet_id=worksheet_id)
    db.commit()
    return _read(db, worksheet_id)
