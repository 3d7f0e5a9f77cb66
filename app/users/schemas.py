"""User and token API shapes."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel, Field

from app.core.inputs import Text


class TokenRequest(BaseModel):
    """Exchange a username and password for an API token."""

    username: str = Field(min_length=1, max_length=64)
    password: str = Field(min_length=1, max_length=256)
    name: Text = Field(default="script", max_length=64, description="a label for the token")


class TokenCreated(BaseModel):
    """A new API token; ``token`` is shown only in this response."""

    id: int
    token: str
    token_type: str = "bearer"  # noqa: S105 - the OAuth2 token type name
    prefix: str
    name: str


class TokenRead(BaseModel):
    """A token as listed (never the secret)."""

    id: int
    name: str
    prefix: str
    created_at: datetime
    last_used_at: datetime | None
    revoked_at: datetime | None


class UserRead(BaseModel):
    """The caller."""

    id: int
    username: str
    display_name: str
    role: str
    team_ids: list[int]


class TokenNew(BaseModel):
    """A new API token for the logged-in caller."""

    name: Text = Field(min_length=1, max_length=64, description="a label, e.g. the script's name")


class PasswordChange(BaseModel):
    """Change your own password: the current one, and a new one of 8 characters or more."""

    current_password: str = Field(min_length=1, max_length=256)
    new_password: str = Field(min_length=1, max_length=256)


class PasswordChanged(BaseModel):
    """The password was changed; your other browser sessions have ended."""

    ok: bool = True
