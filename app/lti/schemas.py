"""LTI API shapes: a platform's registration and the tool's configuration values."""

from __future__ import annotations

import ipaddress
from datetime import datetime
from typing import Annotated, Literal
from urllib.parse import urlsplit

from pydantic import AfterValidator, BaseModel, Field
from pydantic_core import PydanticCustomError

from app.core.inputs import Id, Text
from app.courses.import_schemas import ImportRowRead

LOOPBACK_NAMES = frozenset({"localhost"})


def _is_loopback(host: str) -> bool:
    if host in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _platform_url(value: str) -> str:
    parts = urlsplit(value)
    if parts.scheme not in ("https", "http") or not parts.hostname:
        raise PydanticCustomError("url", "must be a full URL such as https://lms.example.edu/…")
    if parts.scheme == "http" and not _is_loopback(parts.hostname):
        raise PydanticCustomError(
            "url", "must be an https:// URL (plain http only for a platform on this machine)"
        )
    return value


PlatformUrl = Annotated[Text, Field(min_length=1, max_length=500), AfterValidator(_platform_url)]
"""A URL of the platform's: https (http only on the loopback interface, for a test LMS)."""
DeploymentId = Annotated[Text, Field(min_length=1, max_length=255)]


class PlatformWrite(BaseModel):
    """A platform (LMS) as its administrator's tool registration describes it."""

    name: Text = Field(min_length=1, max_length=100, examples=["University Moodle"])
    issuer: PlatformUrl = Field(
        description="The platform's issuer (Moodle: its site URL; Canvas: https://canvas.instructure.com)",
        examples=["https://moodle.example.edu"],
    )
    client_id: Text = Field(
        min_length=1, max_length=255, description="The client id the LMS gave the tool"
    )
    auth_login_url: PlatformUrl = Field(
        description="The LMS's OIDC authorization endpoint (Moodle: …/mod/lti/auth.php)"
    )
    auth_token_url: PlatformUrl = Field(
        description="The LMS's OAuth 2 token endpoint (Moodle: …/mod/lti/token.php)"
    )
    jwks_url: PlatformUrl = Field(
        description="Where the LMS publishes its public keys (Moodle: …/mod/lti/certs.php)"
    )
    deployment_ids: list[DeploymentId] = Field(
        min_length=1, max_length=50, description="The deployment ids the LMS shows for the tool"
    )


class PlatformRead(PlatformWrite):
    """A registered platform."""

    id: int
    created_at: datetime


class ToolConfig(BaseModel):
    """What an LMS administrator pastes into the LMS's tool form (every URL absolute)."""

    tool_url: str = Field(description="Tool URL / Target Link URI (the launch lands on it)")
    login_url: str = Field(description="Initiate login URL / OpenID Connect Initiation URL")
    redirect_url: str = Field(description="Redirection URI(s) / Redirect URIs")
    jwks_url: str = Field(description="Public keyset URL / Public JWK URL")
    deep_linking_url: str = Field(description="Content selection URL / Deep Linking target")
    key_id: str = Field(description="The id (kid) of the key the tool signs with now")


class KeyRotated(BaseModel):
    """The tool's new signing key."""

    key_id: str
    published_kids: list[str] = Field(description="Every key id the JWKS endpoint now serves")


class StaffSynced(BaseModel):
    """A teacher of the LMS course, on the nxtlab course's staff."""

    username: str
    role: Literal["instructor", "assistant"]


class RosterSynced(BaseModel):
    """A class list synchronised from the LMS: the CSV import's report, plus the staff set
    and the LMS members left out (inactive, or without a course role)."""

    created: int = Field(description="new accounts (they sign in through the LMS)")
    updated: int = Field(description="students whose name, e-mail or place changed")
    unchanged: int = Field(description="students already as the LMS lists them")
    rows: list[ImportRowRead] = Field(description="one per LMS learner, as an import's rows")
    staff: list[StaffSynced]
    skipped: list[str] = Field(description="members left out, by name")


class ScoreRead(BaseModel):
    """A member's grade of one return of a worksheet, on its way to (or in) the LMS."""

    username: str
    display_name: str
    score: float
    maximum: float
    state: Literal["pending", "posted", "failed"]
    attempts: int
    next_attempt_at: datetime | None = Field(description="when a pending grade is tried next")
    last_error: str = Field(description="why the last attempt failed ('' once posted)")
    returned_at: datetime
    posted_at: datetime | None


class ContextRead(BaseModel):
    """An LMS course (a platform's context) linked to an nxtlab course."""

    id: int
    platform: str = Field(description="the platform's name")
    context_id: str
    title: str
    course_id: int
    memberships: bool = Field(description="the LMS offers its class list (names and roles)")
    grades: bool = Field(description="the LMS takes grades (assignment and grades)")


class ContextMove(BaseModel):
    """Where an LMS course's launches, class list and grades go from now on."""

    course_id: Id = Field(description="an existing nxtlab course the caller teaches")
