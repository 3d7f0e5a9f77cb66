"""Request dependencies as ``Annotated`` aliases, so route signatures read like sentences."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session, sessionmaker

from app.core.errors import Forbidden, Unauthorized
from app.core.security import csrf_matches
from app.core.settings import Settings
from app.users import service as users
from app.users.models import User

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
CSRF_HEADER = "X-CSRF-Token"
_bearer = HTTPBearer(auto_error=False, description="An API token from POST /api/v1/auth/token")


def get_settings_dep(request: Request) -> Settings:
    """The settings the application was created with."""
    settings: Settings = request.app.state.services.settings
    return settings


def get_sessionmaker(request: Request) -> sessionmaker[Session]:
    """The application's session factory."""
    factory: sessionmaker[Session] = request.app.state.services.sessions
    return factory


FactoryDep = Annotated[sessionmaker[Session], Depends(get_sessionmaker)]


def get_db(factory: FactoryDep) -> Iterator[Session]:
    """One session per request; the route commits what it changes."""
    with factory() as session:
        yield session


SettingsDep = Annotated[Settings, Depends(get_settings_dep)]
SessionDep = Annotated[Session, Depends(get_db)]


def _user_from_cookie(request: Request, db: Session) -> User | None:
    if "sid" not in request.session:
        return None
    user = users.session_user(db, session=request.session)
    if user is None:
        request.session.clear()
        return None
    db.commit()  # last_seen_at
    if request.method not in SAFE_METHODS:
        given = request.headers.get(CSRF_HEADER)
        if not csrf_matches(request.session.get("csrf"), given):
            raise Forbidden(f"missing or wrong {CSRF_HEADER} header for a cookie session")
    return user


def get_current_user(
    request: Request,
    db: SessionDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> User:
    """The caller, from a bearer API token or the browser session; 401 otherwise."""
    if credentials is not None:
        user = users.user_for_api_token(db, token=credentials.credentials)
        if user is None:
            raise Unauthorized("unknown or revoked API token")
        db.commit()
        return user
    user = _user_from_cookie(request, db)
    if user is None:
        raise Unauthorized("log in or send an API token (Authorization: Bearer …)")
    return user


CurrentUser = Annotated[User, Depends(get_current_user)]


def get_staff_user(user: CurrentUser) -> User:
    """The caller, who must be an instructor or an admin; 403 otherwise."""
    if not user.is_staff:
        raise Forbidden("only instructors may do this")
    return user


StaffUser = Annotated[User, Depends(get_staff_user)]
