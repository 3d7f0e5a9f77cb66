"""Assignment and grades (AGS 2.0): a worksheet's grade, when it is returned to its team, posted
to the LMS for each member who came from it, once, retried with backoff while the LMS does not
answer.

Returning a worksheet queues one :class:`LtiScore` per LMS member (:func:`queue`, in the
return's transaction; the same return never queues twice). :func:`post_due` posts the due ones
(the leader's :class:`app.lti.grade_poster.GradePoster` calls it every few seconds): the lab's
line item is found or made in the LMS (one per lab worksheet, ``resourceId`` ``nxtlab-lab-N``),
then the score is posted. A failure waits ``30 s × 2ⁿ`` (at most an hour) before the next
attempt; after :data:`MAX_ATTEMPTS` the score is ``failed`` and waits for staff to retry it.
"""

from __future__ import annotations

import logging
from datetime import datetime, timedelta
from urllib.parse import urlsplit, urlunsplit

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.core.db import utcnow
from app.courses.models import TeamMember
from app.lti import claims, services
from app.lti.models import LtiContext, LtiLineItem, LtiPlatform, LtiScore, LtiUser, ScoreState
from app.users.models import User
from app.worksheets.models import Worksheet, WorksheetAnswer
from app.worksheets.questions import parse_sections, questions_of

log = logging.getLogger(__name__)
FIRST_RETRY = timedelta(seconds=30)
LAST_RETRY = timedelta(hours=1)
MAX_ATTEMPTS = 10
LAB_TITLES = {1: "Lab 1 · Modelling", 2: "Lab 2 · PID", 3: "Lab 3 · State space"}
SCOPES = [claims.AGS_LINEITEM_SCOPE, claims.AGS_SCORE_SCOPE]


def backoff(attempts: int) -> timedelta:
    """The wait after the ``attempts``-th failure: 30 s, 1 min, 2 min … at most an hour."""
    return min(FIRST_RETRY * 2 ** max(attempts - 1, 0), LAST_RETRY)


def _context(db: Session, *, course_id: int) -> LtiContext | None:
    query = select(LtiContext).where(
        LtiContext.course_id == course_id, LtiContext.lineitems_url.is_not(None)
    )
    return db.scalars(query.order_by(LtiContext.id)).first()


def queue(db: Session, *, worksheet: Worksheet) -> list[LtiScore]:
    """Queue the returned ``worksheet``'s grade for each member of its team who came from the
    course's LMS (none when the course has no LMS gradebook); flushed, never twice."""
    context = _context(db, course_id=worksheet.course_id)
    platform = db.get(LtiPlatform, context.platform_id) if context else None
    if context is None or platform is None or worksheet.returned_at is None:
        return []
    score, maximum = _points(db, worksheet)
    members = select(TeamMember.user_id).where(TeamMember.team_id == worksheet.team_id)
    linked = select(LtiUser.user_id).where(
        LtiUser.issuer == platform.issuer, LtiUser.user_id.in_(members)
    )
    queued = []
    for user_id in db.scalars(linked):
        key = (worksheet.id, user_id, worksheet.returned_at)
        existing = db.scalars(
            select(LtiScore).where(
                LtiScore.worksheet_id == key[0],
                LtiScore.user_id == key[1],
                LtiScore.returned_at == key[2],
            )
        ).first()
        if existing is not None:
            continue
        row = LtiScore(
            worksheet_id=worksheet.id,
            user_id=user_id,
            context_id=context.id,
            returned_at=worksheet.returned_at,
            score=score,
            maximum=maximum,
            comment=f"{worksheet.title}: {score:g} of {maximum:g} points",
        )
        db.add(row)
        queued.append(row)
    db.flush()
    return queued


def _points(db: Session, worksheet: Worksheet) -> tuple[float, float]:
    answers = db.scalars(
        select(WorksheetAnswer).where(WorksheetAnswer.worksheet_id == worksheet.id)
    )
    given = sum(a.points for a in answers if a.points is not None)
    maximum = sum(q.points for q in questions_of(parse_sections(worksheet.sections)).values())
    return float(given), float(maximum)


def post_due(factory: sessionmaker[Session], *, now: datetime | None = None) -> int:
    """Post every pending score whose attempt is due at ``now`` (default: now), each in its own
    transaction; returns how many the LMS accepted."""
    now = now or utcnow()
    with factory() as db:
        due = list(
            db.scalars(
                select(LtiScore.id)
                .where(LtiScore.state == ScoreState.PENDING, LtiScore.next_attempt_at <= now)
                .order_by(LtiScore.id)
            )
        )
    return sum(_post_one(factory, score_id, now) for score_id in due)


def _post_one(factory: sessionmaker[Session], score_id: int, now: datetime) -> bool:
    with factory() as db:
        row = db.get(LtiScore, score_id)
        if row is None or row.state != ScoreState.PENDING:
            return False
        try:
            _send(db, row)
        except services.PlatformUnreachable as err:
            row.attempts += 1
            row.last_error = err.message[:500]
            if row.attempts >= MAX_ATTEMPTS:
                row.state = ScoreState.FAILED
            row.next_attempt_at = now + backoff(row.attempts)
            log.warning("LTI grade %s not posted (attempt %s): %s", row.id, row.attempts, err)
            db.commit()
            return False
        row.state, row.posted_at, row.attempts = ScoreState.POSTED, utcnow(), row.attempts + 1
        row.last_error = ""
        db.commit()
        return True


def _send(db: Session, row: LtiScore) -> None:
    context = db.get(LtiContext, row.context_id)
    platform = db.get(LtiPlatform, context.platform_id) if context else None
    worksheet = db.get(Worksheet, row.worksheet_id)
    link = (
        db.scalars(
            select(LtiUser).where(LtiUser.user_id == row.user_id, LtiUser.issuer == platform.issuer)
        ).first()
        if platform is not None
        else None
    )
    if context is None or platform is None or worksheet is None or link is None:
        raise services.PlatformUnreachable("the LMS course or user of this grade is gone")
    token = services.access_token(db, platform=platform, scopes=SCOPES)
    line_item = _line_item(
        db,
        context=context,
        platform=platform,
        worksheet=worksheet,
        maximum=row.maximum,
        token=token,
    )
    body = {
        "userId": link.subject,
        "scoreGiven": row.score,
        "scoreMaximum": row.maximum,
        "comment": row.comment,
        "timestamp": row.returned_at.isoformat(),
        "activityProgress": "Completed",
        "gradingProgress": "FullyGraded",
    }
    services.post_json(
        _scores_url(line_item),
        body,
        platform=platform,
        token=token,
        content_type=claims.SCORE_MEDIA_TYPE,
    )


def _line_item(
    db: Session,
    *,
    context: LtiContext,
    platform: LtiPlatform,
    worksheet: Worksheet,
    maximum: float,
    token: str,
) -> str:
    """The URL of the lab's line item in the LMS: known, found by its resourceId, or made."""
    known = db.scalars(
        select(LtiLineItem).where(
            LtiLineItem.context_id == context.id, LtiLineItem.lab == worksheet.lab
        )
    ).first()
    if known is not None:
        return known.url
    assert context.lineitems_url is not None
    resource = f"nxtlab-lab-{worksheet.lab}"
    found = services.get_list(
        _with_query(context.lineitems_url, f"resource_id={resource}"),
        platform=platform,
        token=token,
        accept=claims.LINEITEMS_MEDIA_TYPE,
    )
    url = next((str(i["id"]) for i in found if i.get("resourceId") == resource), None)
    if url is None:
        made = services.post_json(
            context.lineitems_url,
            {
                "scoreMaximum": maximum,
                "label": LAB_TITLES.get(worksheet.lab, worksheet.title),
                "resourceId": resource,
                "tag": "worksheet",
            },
            platform=platform,
            token=token,
            content_type=claims.LINEITEM_MEDIA_TYPE,
        )
        url = str(made.get("id") or "")
        if not url:
            raise services.PlatformUnreachable(f"{platform.name} made a line item without an id")
    db.add(LtiLineItem(context_id=context.id, lab=worksheet.lab, url=url))
    db.flush()
    return url


def _with_query(url: str, query: str) -> str:
    parts = urlsplit(url)
    joined = f"{parts.query}&{query}" if parts.query else query
    return urlunsplit(parts._replace(query=joined))


def _scores_url(line_item: str) -> str:
    parts = urlsplit(line_item)
    return urlunsplit(parts._replace(path=parts.path.rstrip("/") + "/scores"))


def for_worksheet(db: Session, *, worksheet_id: int) -> list[tuple[LtiScore, User]]:
    """The grades of a worksheet on their way to (or in) the LMS, newest return first."""
    query = (
        select(LtiScore, User)
        .join(User, User.id == LtiScore.user_id)
        .where(LtiScore.worksheet_id == worksheet_id)
        .order_by(LtiScore.returned_at.desc(), User.username)
    )
    return [(score, user) for score, user in db.execute(query)]


def retry(db: Session, *, worksheet_id: int) -> int:
    """Make the worksheet's failed and waiting grades due now (staff's "post again")."""
    rows = db.scalars(
        select(LtiScore).where(
            LtiScore.worksheet_id == worksheet_id, LtiScore.state != ScoreState.POSTED
        )
    )
    count = 0
    for row in rows:
        row.state, row.next_attempt_at = ScoreState.PENDING, utcnow()
        count += 1
    db.flush()
    return count
