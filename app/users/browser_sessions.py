"""Browser sessions kept server-side: the signed cookie carries only a random session id."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import delete, select, update
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.security import hash_token, new_token
from app.users.models import BrowserSession, User

SESSION_PREFIX = "bs"
LAST_SEEN_RESOLUTION = timedelta(minutes=1)


def start(db: Session, *, user: User, max_age_s: float) -> str:
    """A new session for ``user``, valid for ``max_age_s`` [s]; returns its id for the cookie
    (only its SHA-256 is stored). The user's expired and ended sessions are cleared away."""
    now = utcnow()
    db.execute(
        delete(BrowserSession).where(
            BrowserSession.user_id == user.id,
            (BrowserSession.expires_at < now) | BrowserSession.revoked_at.is_not(None),
        )
    )
    session_id, digest = new_token(SESSION_PREFIX)
    expires_at = now + timedelta(seconds=max_age_s)
    db.add(BrowserSession(token_hash=digest, user_id=user.id, expires_at=expires_at))
    db.flush()
    return session_id


def user_for(db: Session, *, session_id: str) -> User | None:
    """The active user of a live session (not ended, not expired), or None.

    ``last_seen_at`` is refreshed at most once a minute (written when the caller commits).
    """
    row = _live(db, session_id)
    user = db.get(User, row.user_id) if row is not None else None
    if row is None or user is None or not user.is_active:
        return None
    now = utcnow()
    if now - row.last_seen_at > LAST_SEEN_RESOLUTION:
        row.last_seen_at = now
    return user


def end(db: Session, *, session_id: str) -> None:
    """End one session (logging out); unknown or ended ids are ignored."""
    row = _live(db, session_id)
    if row is not None:
        row.revoked_at = utcnow()


def end_all(db: Session, *, user: User) -> int:
    """End every live session of ``user`` (a password change or reset); returns how many."""
    query = (
        update(BrowserSession)
        .where(BrowserSession.user_id == user.id, BrowserSession.revoked_at.is_(None))
        .values(revoked_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    return int(db.execute(query).rowcount)  # type: ignore[attr-defined]


def _live(db: Session, session_id: str) -> BrowserSession | None:
    query = select(BrowserSession).where(BrowserSession.token_hash == hash_token(session_id))
    row = db.scalars(query).first()
    if row is None or row.revoked_at is not None or row.expires_at <= utcnow():
        return None
    return row
