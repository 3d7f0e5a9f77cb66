"""Calling a platform's LTI Advantage services: an OAuth 2 access token by the client-
credentials grant with a JWT signed by the tool (RFC 7523, as the 1EdTech Security Framework
requires), then the service itself with it."""

from __future__ import annotations

import secrets
import time
from typing import Any

import httpx
import jwt
from sqlalchemy.orm import Session

from app.core.errors import DomainError
from app.lti import keys
from app.lti.models import LtiPlatform

TIMEOUT_S = 10.0
ASSERTION_TTL_S = 300
ASSERTION_TYPE = "urn:ietf:params:oauth:client-assertion-type:jwt-bearer"


class PlatformUnreachable(DomainError):
    """The LMS's service did not answer, or answered with an error: retry later."""

    status_code = 502
    code = "lms_unreachable"


def client_assertion(db: Session, *, platform: LtiPlatform) -> str:
    """The tool's signed JWT that authenticates it at the platform's token endpoint."""
    key = keys.current_key(db)
    now = int(time.time())
    values = {
        "iss": platform.client_id,
        "sub": platform.client_id,
        "aud": platform.auth_token_url,
        "iat": now,
        "exp": now + ASSERTION_TTL_S,
        "jti": secrets.token_urlsafe(16),
    }
    return jwt.encode(values, key.private_pem, algorithm="RS256", headers={"kid": key.kid})


def access_token(db: Session, *, platform: LtiPlatform, scopes: list[str]) -> str:
    """An access token for ``scopes`` from the platform's token endpoint;
    ``PlatformUnreachable`` when it cannot be had."""
    form = {
        "grant_type": "client_credentials",
        "client_assertion_type": ASSERTION_TYPE,
        "client_assertion": client_assertion(db, platform=platform),
        "scope": " ".join(scopes),
    }
    reply = _call("POST", platform.auth_token_url, platform=platform, data=form)
    token = reply.get("access_token")
    if not isinstance(token, str) or not token:
        raise PlatformUnreachable(
            f"{platform.name} gave no access token: check the platform's access token URL and "
            "that the tool may use the LMS's names and roles service"
        )
    return token


def get_json(
    url: str, *, platform: LtiPlatform, token: str, accept: str
) -> tuple[dict[str, Any], httpx.Headers]:
    """GET a service's JSON with the access token; its body and headers (for paging)."""
    headers = {"Authorization": f"Bearer {token}", "Accept": accept}
    try:
        reply = httpx.get(url, headers=headers, timeout=TIMEOUT_S)
    except httpx.HTTPError as err:
        raise PlatformUnreachable(f"{platform.name} did not answer ({url}): {err}") from err
    return _json(reply, platform=platform), reply.headers


def _call(method: str, url: str, *, platform: LtiPlatform, data: dict[str, str]) -> dict[str, Any]:
    try:
        reply = httpx.request(method, url, data=data, timeout=TIMEOUT_S)
    except httpx.HTTPError as err:
        raise PlatformUnreachable(f"{platform.name} did not answer ({url}): {err}") from err
    return _json(reply, platform=platform)


def _json(reply: httpx.Response, *, platform: LtiPlatform) -> dict[str, Any]:
    if reply.status_code >= 400:
        raise PlatformUnreachable(
            f"{platform.name} refused ({reply.request.url}): {reply.status_code} {reply.text[:200]}"
        )
    try:
        body = reply.json()
    except ValueError as err:
        raise PlatformUnreachable(f"{platform.name} answered something not JSON") from err
    if not isinstance(body, dict):
        raise PlatformUnreachable(f"{platform.name} answered JSON that is not an object")
    return body


def post_json(
    url: str, body: dict[str, Any], *, platform: LtiPlatform, token: str, content_type: str
) -> dict[str, Any]:
    """POST ``body`` as ``content_type`` to a service with the access token; the reply's JSON
    object (empty when the service answers without a body)."""
    headers = {"Authorization": f"Bearer {token}", "Content-Type": content_type}
    try:
        reply = httpx.post(url, json=body, headers=headers, timeout=TIMEOUT_S)
    except httpx.HTTPError as err:
        raise PlatformUnreachable(f"{platform.name} did not answer ({url}): {err}") from err
    if reply.status_code < 400 and not reply.content:
        return {}
    return _json(reply, platform=platform)


def get_list(url: str, *, platform: LtiPlatform, token: str, accept: str) -> list[dict[str, Any]]:
    """GET a service's JSON array (e.g. line items) with the access token."""
    headers = {"Authorization": f"Bearer {token}", "Accept": accept}
    try:
        reply = httpx.get(url, headers=headers, timeout=TIMEOUT_S)
    except httpx.HTTPError as err:
        raise PlatformUnreachable(f"{platform.name} did not answer ({url}): {err}") from err
    if reply.status_code >= 400:
        raise PlatformUnreachable(f"{platform.name} refused ({url}): {reply.status_code}")
    try:
        body = reply.json()
    except ValueError as err:
        raise PlatformUnreachable(f"{platform.name} answered something not JSON") from err
    return [item for item in body if isinstance(item, dict)] if isinstance(body, list) else []
