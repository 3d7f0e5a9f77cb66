"""Users, password checks and API tokens."""

from __future__ import annotations

from datetime import timedelta

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict, NotFound
from app.core.security import hash_password, hash_token, new_token, verify_password
from app.users.models import ApiToken, Role, User

TOKEN_USE_RESOLUTION = timedelta(minutes=1)
TOKEN_PREFIX = "nxt"  # noqa: S105 - a public prefix, not a secret


def get_by_username(db: Session, *, username: str) -> User | None:
    """The user called ``username``, or None."""
    return db.scalars(select(User).where(User.username == username)).first()


def create(
    db: Session, *, username: str, password: str, role: Role = Role.STUDENT, display_name: str = ""
) -> User:
    """Add a user (argon2-hashed password); raises ``Conflict`` if the name is taken."""
    if get_by_username(db, username=username) is not None:
        raise Conflict(f"username {username!r} is taken", field="username")
    user = User(
        username=username,
        password_hash=hash_password(password),
        role=role,
        display_name=display_name or username,
    )
    db.add(user)
    db.flush()
    return user


def authenticate(db: Session, *, username: str, password: str) -> User | None:
    """The active user with these credentials, or None (same cost for unknown names)."""
    user = get_by_username(db, username=username)
    ok = verify_password(user.password_hash if user else None, password)
    return user if ok and user is not None and user.is_active else None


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
