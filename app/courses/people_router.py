"""Instructor actions on a student's account: reset the password, revoke the API tokens.

Only staff of a course the student is in (or lab staff) may act; resetting a password needs an
instructor (an assistant gets 403). A student the caller does not teach is a 404.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field

from app.core.deps import CurrentUser, SessionDep
from app.core.inputs import Id
from app.courses import access
from app.users import service as users

router = APIRouter(prefix="/api/v1/users", tags=["people"])


class PasswordReset(BaseModel):
    """A student's new temporary password: shown in this reply only."""

    user_id: int
    username: str
    temporary_password: str = Field(description="hand it to the student; it is not stored")
    tokens_revoked: int


class TokensRevoked(BaseModel):
    """How many of the student's API tokens were revoked."""

    user_id: int
    username: str
    tokens_revoked: int


@router.post("/{user_id}/password-reset", response_model=PasswordReset)
def reset_password(user_id: Id, db: SessionDep, user: CurrentUser) -> JSONResponse:
    """Give a student a new random password; their browser sessions end at once and their API
    tokens are revoked (the course's instructors and lab staff)."""
    student = access.require_student(db, user=user, student_id=user_id, manage=True)
    password, tokens = users.reset_password(db, user=student)
    db.commit()
    body = PasswordReset(
        user_id=student.id,
        username=student.username,
        temporary_password=password,
        tokens_revoked=tokens,
    )
    return JSONResponse(body.model_dump(), headers={"Cache-Control": "no-store"})


@router.post("/{user_id}/tokens/revoke", response_model=TokensRevoked)
def revoke_tokens(user_id: Id, db: SessionDep, user: CurrentUser) -> TokensRevoked:
    """Revoke every API token of a student (staff of a course they are in, assistants too)."""
    student = access.require_student(db, user=user, student_id=user_id)
    revoked = users.revoke_all_api_tokens(db, user=student)
    db.commit()
    return TokensRevoked(user_id=student.id, username=student.username, tokens_revoked=revoked)
