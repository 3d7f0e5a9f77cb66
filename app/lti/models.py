"""LTI 1.3 rows: registered platforms and their deployments, the tool's own signing keys, the
logins in flight (state and nonce), and the links of LMS users and contexts to nxtlab's."""

from __future__ import annotations

from datetime import datetime
from enum import StrEnum

from sqlalchemy import Float, ForeignKey, Integer, String, Text, UniqueConstraint
from sqlalchemy.orm import Mapped, mapped_column

from app.core.db import Base, UtcDateTime, utcnow


class LtiPlatform(Base):
    """An LMS registered by lab staff: where its logins go and where its keys are published.

    One LMS (one ``issuer``) may register the tool several times, each with its own client id
    (Canvas does: one issuer for every school)."""

    __tablename__ = "lti_platforms"
    __table_args__ = (UniqueConstraint("issuer", "client_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    name: Mapped[str] = mapped_column(String(100))
    issuer: Mapped[str] = mapped_column(String(255))
    client_id: Mapped[str] = mapped_column(String(255))
    auth_login_url: Mapped[str] = mapped_column(String(500))
    auth_token_url: Mapped[str] = mapped_column(String(500))
    jwks_url: Mapped[str] = mapped_column(String(500))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class LtiDeployment(Base):
    """A deployment of the tool on a platform (a whole site, or one course's)."""

    __tablename__ = "lti_deployments"
    __table_args__ = (UniqueConstraint("platform_id", "deployment_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    platform_id: Mapped[int] = mapped_column(
        ForeignKey("lti_platforms.id", ondelete="CASCADE"), index=True
    )
    deployment_id: Mapped[str] = mapped_column(String(255))


class LtiToolKey(Base):
    """One of the tool's RSA key pairs: the newest unretired one signs; retired ones stay
    published at the JWKS endpoint for a while, for platforms that cached them."""

    __tablename__ = "lti_tool_keys"

    id: Mapped[int] = mapped_column(primary_key=True)
    kid: Mapped[str] = mapped_column(String(64), unique=True)
    private_pem: Mapped[str] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    retired_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)


class LtiLogin(Base):
    """A login started by a platform (OIDC third-party initiation), until its launch arrives.

    ``state`` is kept as its SHA-256 and may be used once; ``nonce`` is the one the platform must
    put in the id token. ``initiation`` is the query of the initiation, to restart it in a new
    window when the browser blocked the tool's cookie in the LMS's frame."""

    __tablename__ = "lti_logins"

    id: Mapped[int] = mapped_column(primary_key=True)
    state_hash: Mapped[str] = mapped_column(String(64), unique=True)
    nonce: Mapped[str] = mapped_column(String(64))
    platform_id: Mapped[int] = mapped_column(
        ForeignKey("lti_platforms.id", ondelete="CASCADE"), index=True
    )
    initiation: Mapped[str] = mapped_column(Text, default="")
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow, index=True)
    used_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)


class LtiUser(Base):
    """An LMS user (issuer and subject) as an nxtlab user."""

    __tablename__ = "lti_users"
    __table_args__ = (UniqueConstraint("issuer", "subject"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    issuer: Mapped[str] = mapped_column(String(255))
    subject: Mapped[str] = mapped_column(String(255))
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"), index=True)


class LtiContext(Base):
    """An LMS course (a platform's context) as an nxtlab course."""

    __tablename__ = "lti_contexts"
    __table_args__ = (UniqueConstraint("platform_id", "context_id"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    platform_id: Mapped[int] = mapped_column(
        ForeignKey("lti_platforms.id", ondelete="CASCADE"), index=True
    )
    context_id: Mapped[str] = mapped_column(String(255))
    course_id: Mapped[int] = mapped_column(ForeignKey("courses.id", ondelete="CASCADE"), index=True)
    title: Mapped[str] = mapped_column(String(255), default="")
    memberships_url: Mapped[str | None] = mapped_column(String(500), nullable=True)
    """The LMS's names-and-roles (NRPS) service for this context, from its latest launch."""
    lineitems_url: Mapped[str | None] = mapped_column(String(500), nullable=True)
    """The LMS's assignment-and-grade (AGS) line items of this context, from its latest launch."""


class LtiLineItem(Base):
    """The LMS's gradebook column of one lab's worksheet in a context."""

    __tablename__ = "lti_line_items"
    __table_args__ = (UniqueConstraint("context_id", "lab"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    context_id: Mapped[int] = mapped_column(ForeignKey("lti_contexts.id", ondelete="CASCADE"))
    lab: Mapped[int] = mapped_column(Integer)
    url: Mapped[str] = mapped_column(String(500))


class ScoreState(StrEnum):
    """Where a grade on its way to the LMS is."""

    PENDING = "pending"
    """Not posted yet (never tried, or waiting for its next attempt)."""
    POSTED = "posted"
    """The LMS accepted it."""
    FAILED = "failed"
    """Given up after every attempt: lab staff post it again from the review page."""


class LtiScore(Base):
    """One member's grade of one return of a worksheet, for the LMS: posted once.

    ``returned_at`` is the return's: returning the worksheet again (regraded) makes a new row,
    the same return never does."""

    __tablename__ = "lti_scores"
    __table_args__ = (UniqueConstraint("worksheet_id", "user_id", "returned_at"),)

    id: Mapped[int] = mapped_column(primary_key=True)
    worksheet_id: Mapped[int] = mapped_column(
        ForeignKey("worksheets.id", ondelete="CASCADE"), index=True
    )
    user_id: Mapped[int] = mapped_column(ForeignKey("users.id", ondelete="CASCADE"))
    context_id: Mapped[int] = mapped_column(ForeignKey("lti_contexts.id", ondelete="CASCADE"))
    returned_at: Mapped[datetime] = mapped_column(UtcDateTime)
    score: Mapped[float] = mapped_column(Float)
    maximum: Mapped[float] = mapped_column(Float)
    comment: Mapped[str] = mapped_column(Text, default="")
    state: Mapped[str] = mapped_column(String(16), default=ScoreState.PENDING, index=True)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    next_attempt_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    last_error: Mapped[str] = mapped_column(String(500), default="")
    posted_at: Mapped[datetime | None] = mapped_column(UtcDateTime, nullable=True)
