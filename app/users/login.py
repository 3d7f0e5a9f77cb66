"""Logging in with a password, throttled per username and per client address.

Failed logins are rows in the database (``login_failures``), so every server process sharing
the database counts them together. Each attempt is charged first: its rows are written and
committed before the count and the password check, so attempts sent in parallel see each
other and at most the limit of them reach the password check per window (a check-then-record
would let 100 simultaneous guesses through a limit of 10). A login that succeeds takes its rows
back; one refused for the limit takes them back too, so hammering a locked account does not
keep it locked. Once a username or an address is over its limit, even the right password is
refused until enough of its failures are older than the window.
"""

from __future__ import annotations

import math
from datetime import datetime, timedelta

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import DomainError
from app.core.security import hash_token
from app.core.settings import Settings
from app.users.models import LoginFailure, User
from app.users.service import authenticate


class TooManyFailedLogins(DomainError):
    """Too many failed logins for this username or from this address; retry later."""

    status_code = 429
    code = "too_many_failed_logins"

    def __init__(self, retry_after_s: int) -> None:
        wait = (
            f"{retry_after_s} s" if retry_after_s < 120 else f"{math.ceil(retry_after_s / 60)} min"
        )
        super().__init__(f"Too many failed logins: try again in {wait}.")
        self.retry_after_s = retry_after_s


def log_in(
    db: Session, *, username: str, password: str, client: str | None, settings: Settings
) -> User | None:
    """The user with these credentials, or None (the failure is recorded and committed).

    Raises ``TooManyFailedLogins`` when ``username`` has ``login_max_failures`` or ``client``
    (an IP address) ``login_max_failures_per_ip`` failures within ``login_window_s``. Commits
    the session's work (the charge must be visible to every other attempt before the check).
    """
    now = utcnow()
    since = now - timedelta(seconds=settings.login_window_s)
    limits = {
        _key("user", username.strip().casefold()): settings.login_max_failures,
        _key("ip", client or "unknown"): settings.login_max_failures_per_ip,
    }
    db.execute(delete(LoginFailure).where(LoginFailure.failed_at <= since))
    charge = [LoginFailure(key_hash=key, failed_at=now) for key in limits]
    db.add_all(charge)
    db.commit()
    try:
        for key, limit in limits.items():
            _refuse_over_limit(db, key=key, limit=limit, since=since, now=now, charge=charge)
    except TooManyFailedLogins:
        _take_back(db, charge)
        raise
    user = authenticate(db, username=username, password=password)
    if user is not None:
        _take_back(db, charge)
    db.commit()
    return user


def _take_back(db: Session, charge: list[LoginFailure]) -> None:
    db.execute(delete(LoginFailure).where(LoginFailure.id.in_([row.id for row in charge])))
    db.commit()


def _refuse_over_limit(
    db: Session,
    *,
    key: str,
    limit: int,
    since: datetime,
    now: datetime,
    charge: list[LoginFailure],
) -> None:
    """Raise unless fewer than ``limit`` other failures of ``key`` are in the window: the ones
    before, and the charges of attempts still in flight (of a burst, at most ``limit`` pass)."""
    own = next(row for row in charge if row.key_hash == key)
    query = (
        select(LoginFailure.failed_at)
        .where(
            LoginFailure.key_hash == key,
            LoginFailure.failed_at > since,
            LoginFailure.id != own.id,
        )
        .order_by(LoginFailure.failed_at)
    )
    failures = list(db.scalars(query))
    if len(failures) < limit:
        return
    # Allowed again once all but limit - 1 of these have left the window.
    frees_at = failures[len(failures) - limit] + (now - since)
    raise TooManyFailedLogins(max(1, math.ceil((frees_at - now).total_seconds())))


def _key(kind: str, value: str) -> str:
    return hash_token(f"{kind}:{value}")
