"""Auth routes: API tokens for scripts, and who am I."""

from __future__ import annotations

from fastapi import APIRouter, Request, status
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from app.core.deps import CurrentUser, SessionDep, SettingsDep
from app.core.errors import Unauthorized
from app.core.inputs import Id
from app.core.openapi_errors import ErrorReply, errors
from app.courses.service import team_ids_for
from app.users import browser_sessions, service
from app.users.login import TooManyFailedLogins, log_in
from app.users.schemas import (
    PasswordChange,
    PasswordChanged,
    TokenCreated,
    TokenNew,
    TokenRead,
    TokenRequest,
    UserRead,
)

public_router = APIRouter(prefix="/api/v1/auth", tags=["auth"])
router = APIRouter(prefix="/api/v1", tags=["auth"])


def too_many_failed_logins(err: TooManyFailedLogins) -> JSONResponse:
    """The 429 reply, with ``Retry-After`` [s]."""
    return JSONResponse(
        {"detail": err.message, "code": err.code},
        status_code=err.status_code,
        headers={"Retry-After": str(err.retry_after_s)},
    )


@public_router.post(
    "/token",
    response_model=TokenCreated,
    status_code=status.HTTP_201_CREATED,
    responses={
        **errors(401),
        429: {"model": ErrorReply, "description": "Too many failed logins; see Retry-After."},
    },
)
def create_token(
    body: TokenRequest, request: Request, db: SessionDep, settings: SettingsDep
) -> TokenCreated | JSONResponse:
    """A new bearer token for ``Authorization: Bearer …``; 401 for wrong credentials, 429 (with
    ``Retry-After``) after too many failures for the username or from the address."""
    client = request.client.host if request.client else None
    try:
        user = log_in(
            db, username=body.username, password=body.password, client=client, settings=settings
        )
    except TooManyFailedLogins as err:
        return too_many_failed_logins(err)
    if user is None:
        db.commit()  # the failure counts
        raise Unauthorized("wrong username or password")
    token, secret = service.create_api_token(db, user=user, name=body.name)
    db.commit()
    return TokenCreated(id=token.id, token=secret, prefix=token.prefix, name=token.name)


@router.get("/me", response_model=UserRead)
def read_me(db: SessionDep, user: CurrentUser) -> UserRead:
    """The authenticated user and their teams."""
    return UserRead(
        id=user.id,
        username=user.username,
        display_name=user.display_name,
        role=user.role,
        team_ids=team_ids_for(db, user=user),
    )


@router.get("/auth/tokens", response_model=list[TokenRead])
def read_tokens(db: SessionDep, user: CurrentUser) -> list[TokenRead]:
    """The caller's API tokens."""
    return [
        TokenRead.model_validate(t, from_attributes=True)
        for t in service.list_api_tokens(db, user=user)
    ]


@router.post("/auth/tokens/{token_id}/revoke", response_model=TokenRead)
def revoke_token(token_id: Id, db: SessionDep, user: CurrentUser) -> TokenRead:
    """Revoke one of the caller's tokens; it stops working at once."""
    token = service.revoke_api_token(db, user=user, token_id=token_id)
    db.commit()
    return TokenRead.model_validate(token, from_attributes=True)


@router.post("/auth/tokens", response_model=TokenCreated, status_code=status.HTTP_201_CREATED)
def create_own_token(body: TokenNew, db: SessionDep, user: CurrentUser) -> JSONResponse:
    """A new API token for the caller (the settings page); the secret is in this reply only."""
    token, secret = service.create_api_token(db, user=user, name=body.name)
    db.commit()
    reply = TokenCreated(id=token.id, token=secret, prefix=token.prefix, name=token.name)
    return JSONResponse(
        reply.model_dump(),
        status_code=status.HTTP_201_CREATED,
        headers={"Cache-Control": "no-store"},
    )


@router.post("/auth/password", response_model=PasswordChanged)
def change_password(
    body: PasswordChange, request: Request, db: SessionDep, user: CurrentUser, settings: SettingsDep
) -> PasswordChanged:
    """Change the caller's password (the current one is required). Their other browser
    sessions end; this browser continues in a fresh session; API tokens keep working (revoke
    them on /settings)."""
    by_cookie = service.session_user(db, session=request.session) is user
    try:
        service.change_password(db, user=user, current=body.current_password, new=body.new_password)
    except service.PasswordRefused as err:
        raise RequestValidationError(
            [{"loc": ("body", f), "msg": m, "type": err.code} for f, m in err.problems]
        ) from err
    if by_cookie:
        max_age_s = settings.session_max_age_s
        request.session["sid"] = browser_sessions.start(db, user=user, max_age_s=max_age_s)
    db.commit()
    return PasswordChanged()
