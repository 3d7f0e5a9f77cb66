"""Passwords, API tokens, browser sessions and CSRF."""

from __future__ import annotations

import re

from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.users.models import User
from tests.conftest import api_token


def test_token_exchange_and_me(client: TestClient) -> None:
    """A script trades a username and password for a bearer token and is known by it."""
    headers = api_token(client, "alice", "pw-alice")
    me = client.get("/api/v1/me", headers=headers)
    assert me.status_code == 200
    assert me.json()["username"] == "alice" and len(me.json()["team_ids"]) == 1


def test_wrong_password_unknown_and_revoked_tokens_get_401(client: TestClient) -> None:
    """Bad credentials are refused with 401 and a Bearer challenge."""
    wrong = client.post("/api/v1/auth/token", json={"username": "alice", "password": "nope"})
    assert wrong.status_code == 401
    unknown = client.get("/api/v1/me", headers={"Authorization": "Bearer nxt_forged"})
    assert unknown.status_code == 401 and unknown.headers["www-authenticate"] == "Bearer"
    headers = api_token(client, "alice", "pw-alice")
    token_id = client.get("/api/v1/auth/tokens", headers=headers).json()[0]["id"]
    assert client.post(f"/api/v1/auth/tokens/{token_id}/revoke", headers=headers).status_code == 200
    assert client.get("/api/v1/me", headers=headers).status_code == 401
    assert client.get("/api/v1/stations").status_code == 401


def test_passwords_are_stored_as_argon2id(client: TestClient, db: Session) -> None:
    """No password is stored in the clear."""
    hashes = db.scalars(select(User.password_hash)).all()
    assert hashes and all(h.startswith("$argon2id$") for h in hashes)


def _login(client: TestClient, username: str, password: str) -> str:
    form = client.get("/login").text
    csrf = re.search(r'name="csrf_token" value="([^"]+)"', form)
    assert csrf is not None
    reply = client.post(
        "/login",
        data={"username": username, "password": password, "csrf_token": csrf.group(1)},
        follow_redirects=False,
    )
    assert reply.status_code == 303, reply.text
    page = client.get(reply.headers["location"]).text
    token = re.search(r'<meta name="csrf-token" content="([^"]+)"', page)
    assert token is not None
    return token.group(1)


def test_browser_session_needs_csrf_for_changes(client: TestClient) -> None:
    """A cookie session reads freely but a state change without the CSRF header is refused."""
    csrf = _login(client, "alice", "pw-alice")
    assert client.get("/api/v1/me").json()["username"] == "alice"
    body = {
        "ts_ms": 10,
        "duration_s": 1,
        "reference": {"kind": "step", "amplitude": 20},
        "controller": {"kind": "open_loop"},
    }
    refused = client.post("/api/v1/runs", json=body)
    assert refused.status_code == 403 and "CSRF" in refused.json()["detail"]
    accepted = client.post("/api/v1/runs", json=body, headers={"X-CSRF-Token": csrf})
    assert accepted.status_code == 201


def test_login_form_with_a_forged_csrf_token_starts_no_session(client: TestClient) -> None:
    """A login posted from another site (no valid CSRF token) does not log anybody in."""
    client.get("/login")
    reply = client.post(
        "/login",
        data={"username": "alice", "password": "pw-alice", "csrf_token": "forged"},
        follow_redirects=False,
    )
    assert reply.status_code == 200 and "expired" in reply.text
    assert client.get("/api/v1/me").status_code == 401


def test_wrong_password_in_the_browser_says_so(client: TestClient) -> None:
    """The login page tells the user their credentials were wrong."""
    form = client.get("/login").text
    csrf = re.search(r'name="csrf_token" value="([^"]+)"', form)
    assert csrf is not None
    reply = client.post(
        "/login", data={"username": "alice", "password": "bad", "csrf_token": csrf.group(1)}
    )
    assert reply.status_code == 401 and "Wrong username or password" in reply.text


def test_logout_ends_the_session(client: TestClient) -> None:
    """After logging out the cookie no longer authenticates."""
    csrf = _login(client, "bob", "pw-bob")
    client.post("/logout", data={"csrf_token": csrf}, follow_redirects=False)
    assert client.get("/api/v1/me").status_code == 401
