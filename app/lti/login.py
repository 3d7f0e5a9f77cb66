"""OIDC third-party login initiation: the platform names a user, the tool answers with an
authentication request carrying a one-time ``state`` and ``nonce``."""

from __future__ import annotations

import secrets
from collections.abc import Mapping
from datetime import timedelta
from urllib.parse import urlencode

from sqlalchemy import delete
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.security import hash_token
from app.lti import platforms
from app.lti.models import LtiLogin, LtiPlatform
from app.lti.refusal import LaunchRefused

LOGIN_TTL = timedelta(minutes=10)
"""How long a login may take between the initiation and its launch."""
STATE_COOKIE = "nxtlab_lti_state"


def state_cookie_name(state: str) -> str:
    """The cookie of one login's state: one per login, so two of the LMS's frames logging in at
    once in one browser do not overwrite each other's."""
    return f"{STATE_COOKIE}_{hash_token(state)[:16]}"


def _required(params: Mapping[str, str], name: str) -> str:
    value = params.get(name, "").strip()
    if not value:
        raise LaunchRefused(
            f"The LMS started a login without its {name!r} parameter.",
            "Check that the tool's Initiate login URL (OpenID Connect Initiation URL) is "
            "nxtlab's login URL, as shown on nxtlab's LTI page, and that the LMS speaks LTI 1.3.",
            detail=f"login initiation parameters: {sorted(params)}",
        )
    return value


def start(db: Session, *, params: Mapping[str, str], redirect_url: str) -> tuple[str, str]:
    """Record a login for the initiation ``params`` (``iss``, ``login_hint``,
    ``target_link_uri``, and ``client_id`` when the issuer registered the tool more than once);
    returns the URL of the platform's authentication request and the state (for the browser's
    cookie). ``LaunchRefused`` for an unregistered platform or missing parameters."""
    issuer = _required(params, "iss")
    login_hint = _required(params, "login_hint")
    _required(params, "target_link_uri")  # the id token's own claim decides where it lands
    platform = _platform(db, issuer=issuer, client_id=params.get("client_id", "").strip())
    state, nonce = secrets.token_urlsafe(32), secrets.token_urlsafe(32)
    db.execute(delete(LtiLogin).where(LtiLogin.created_at < utcnow() - LOGIN_TTL))
    db.add(
        LtiLogin(
            state_hash=hash_token(state),
            nonce=nonce,
            platform_id=platform.id,
            initiation=urlencode(sorted(params.items())),
        )
    )
    query = {
        "scope": "openid",
        "response_type": "id_token",
        "response_mode": "form_post",
        "prompt": "none",
        "client_id": platform.client_id,
        "redirect_uri": redirect_url,
        "login_hint": login_hint,
        "state": state,
        "nonce": nonce,
    }
    if "lti_message_hint" in params:
        query["lti_message_hint"] = params["lti_message_hint"]
    separator = "&" if "?" in platform.auth_login_url else "?"
    return f"{platform.auth_login_url}{separator}{urlencode(query)}", state


def _platform(db: Session, *, issuer: str, client_id: str) -> LtiPlatform:
    matches = [p for p in platforms.list_platforms(db) if p.issuer == issuer]
    if client_id:
        matches = [p for p in matches if p.client_id == client_id]
    if len(matches) == 1:
        return matches[0]
    if not matches:
        raise LaunchRefused(
            "This LMS is not registered in nxtlab.",
            "Lab staff register it on nxtlab's LTI page with exactly the issuer and client id "
            "the LMS shows for the tool (Moodle: Platform ID and Client ID).",
            detail=f"no platform with issuer {issuer!r} and client id {client_id or '(none)'!r}",
            status=403,
        )
    raise LaunchRefused(
        "This LMS is registered in nxtlab more than once and did not say which registration "
        "this login is for.",
        "Make the LMS send its client_id in the login initiation, or remove the extra "
        "registrations on nxtlab's LTI page.",
        detail=f"{len(matches)} platforms with issuer {issuer!r}, no client_id sent",
    )
