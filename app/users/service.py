"""Users, password checks and API tokens."""

from __future__ import annotations

from collections.abc import Mapping
from datetime import timedelta
from typing import Any

from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, InvalidInput, NotFound
from app.core.security import (
    hash_generated_password,
    hash_password,
    hash_token,
    needs_rehash,
    new_password,
    new_token,
    verify_password,
)
from app.users import browser_sessions
from app.users.models import ApiToken, Role, User

TOKEN_USE_RESOLUTION = timedelta(minutes=1)
TOKEN_PREFIX = "nxt"  # noqa: S105 - a public prefix, not a secret
MIN_PASSWORD_LENGTH = 8


def get_by_username(db: Session, *, username: str) -> User | None:
    """The user called ``username``, or None."""
    return db.scalars(select(User).where(User.username == username)).first()


def create(
    db: Session,
    *,
    username: str,
    password: str,
    role: Role = Role.STUDENT,
    display_name: str = "",
    email: str | None = None,
) -> User:
    """Add a user (argon2-hashed password); raises ``Conflict`` if the name is taken."""
    if get_by_username(db, username=username) is not None:
        raise Conflict(f"username {username!r} is taken", field="username")
    user = User(
        username=username,
        password_hash=hash_password(password),
        role=role,
        display_name=display_name or username,
        email=email,
    )
    db.add(user)
    db.flush()
    return user


def authenticate(db: Session, *, username: str, password: str) -> User | None:
    """The active user with these credentials, or None (same cost for unknown names).

    A password hashed with a lighter profile than the current one (an initial password) is
    rehashed; the caller commits.
    """
    user = get_by_username(db, username=username)
    ok = verify_password(user.password_hash if user else None, password)
    if not ok or user is None or not user.is_active:
        return None
    if needs_rehash(user.password_hash):  # a generated password's lighter hash, first login
        user.password_hash = hash_password(password)
    return user


def session_user(db: Session, *, session: Mapping[str, Any]) -> User | None:
    """The active user of the browser session a signed cookie names (its ``sid``), or None when
    the cookie is anonymous, the session ended or expired, or the user is gone or disabled."""
    session_id = session.get("sid")
    if not isinstance(session_id, str):
        return None
    return browser_sessions.user_for(db, session_id=session_id)


class PasswordRefused(InvalidInput):
    """A password change refused for one or more reasons; ``problems`` holds every
    ``(field, reason)`` at once (the first is also the error's own field and message)."""

    def __init__(self, problems: list[tuple[str, str]]) -> None:
        field, reason = problems[0]
        super().__init__(reason, field=field)
        self.problems = problems


def password_problems(*, user: User, current: str, new: str) -> list[tuple[str, str]]:
    """Every reason to refuse changing ``user``'s password from ``current`` to ``new``, as
    ``(field, reason)``: a wrong current password, a new one under 8 characters or unchanged."""
    problems = []
    known = verify_password(user.password_hash, current)
    if not known:
        problems.append(("current_password", "is not your current password"))
    if len(new) < MIN_PASSWORD_LENGTH:
        problems.append(("new_password", f"needs at least {MIN_PASSWORD_LENGTH} characters"))
    if known and new == current:
        problems.append(("new_password", "is the same as the current password"))
    return problems


def change_password(db: Session, *, user: User, current: str, new: str) -> None:
    """Set the caller's own password; ``PasswordRefused`` naming every problem at once (see
    :func:`password_problems`). Every browser session of the user ends (the caller starts a
    fresh one for the browser that asked); API tokens stay."""
    problems = password_problems(user=user, current=current, new=new)
    if problems:
        raise PasswordRefused(problems)
    user.password_hash = hash_password(new)
    browser_sessions.end_all(db, user=user)


def reset_password(db: Session, *, user: User) -> tuple[str, int]:
    """Give ``user`` a new random password, end their browser sessions and revoke their API
    tokens; returns the password (to hand out once) and how many tokens were revoked."""
    password = new_password()
    user.password_hash = hash_generated_password(password)
    browser_sessions.end_all(db, user=user)
    return password, revoke_all_api_tokens(db, user=user)


def revoke_all_api_tokens(db: Session, *, user: User) -> int:
    """Revoke every unrevoked token of ``user``; returns how many."""
    query = (
        update(ApiToken)
        .where(ApiToken.user_id == user.id, ApiToken.revoked_at.is_(None))
        .values(revoked_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    return int(db.execute(query).rowcount)  # type: ignore[attr-defined]


def create_api_token(db: Session, *, user: User, name: str = "") -> tuple[ApiToken, str]:
    """A new API token for ``user``; returns the row and the secret (shown once)."""
    secret, digest = new_token(TOKEN_PREFIX)
    token = ApiToken(user_id=user.id, name=name, token_hash=digest, prefix=secret[:10])
    db.add(token)
    db.flush()
    return token, secret


def user_for_api_token(db: Session, *, token: str) -> User | None:
    """The active owner of a valid, unrevoked token, or None.

    ``last_used_at`` is refreshed at most once a minute, so a script polling the API does not
    turn every read into a database write.
    """
    row = db.scalars(select(ApiToken).where(ApiToken.token_hash == hash_token(token))).first()
    if row is None or row.revoked_at is not None:
        return None
    user = db.get(User, row.user_id)
    if user is None or not user.is_active:
        return None
    now = utcnow()
    if row.last_used_at is None or now - row.last_used_at > TOKEN_USE_RESOLUTION:
        row.last_used_at = now
    return user


def list_api_tokens(db: Session, *, user: User) -> list[ApiToken]:
    """The user's tokens, newest first."""
    query = select(ApiToken).where(ApiToken.user_id == user.id).order_by(ApiToken.id.desc())
    return list(db.scalars(query))


def revoke_api_token(db: Session, *, user: User, token_id: int) -> ApiToken:
    """Revoke one of the user's tokens; ``NotFound`` if it is not theirs."""
    row = db.get(ApiToken, token_id)
    if row is None or row.user_id != user.id:
        raise NotFound("no such token")
    if row.revoked_at is None:
        row.revoked_at = utcnow()
    return row
