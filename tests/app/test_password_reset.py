"""Instructors reset students' passwords and revoke their tokens; users change their own."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.services import services_of
from app.users.models import User
from tests.conftest import api_token
from tests.support.factories import Lab
from tests.support.forms import log_in
from tests.support.people import People, make_people

COOKIE = "nxtlab_session"


@pytest.fixture
def people(app: FastAPI, lab: Lab) -> People:
    """Courses T and U with their teams and staff."""
    with services_of(app).sessions() as db:
        return make_people(db)


def _user_id(client: TestClient, headers: dict[str, str]) -> int:
    user_id: int = client.get("/api/v1/me", headers=headers).json()["id"]
    return user_id


def test_a_reset_ends_the_students_sessions_and_tokens(client: TestClient, people: People) -> None:
    """After the reset the old token and the browser session are refused, the old password
    too; the temporary password works."""
    token = api_token(client, "erin", "pw-erin")
    erin = _user_id(client, token)
    log_in(client, "erin", "pw-erin")
    assert client.get("/api/v1/me").json()["username"] == "erin"
    ivan = api_token(client, "ivan", "pw-ivan")
    reply = client.post(f"/api/v1/users/{erin}/password-reset", headers=ivan)
    assert reply.status_code == 200 and reply.headers["cache-control"] == "no-store"
    body = reply.json()
    assert body["username"] == "erin" and body["tokens_revoked"] == 1
    assert client.get("/api/v1/me", headers=token).status_code == 401
    assert client.get("/api/v1/me").status_code == 401  # the cookie session has ended
    assert client.get("/labs/1", follow_redirects=False).status_code == 303  # pages too
    wrong = client.post("/api/v1/auth/token", json={"username": "erin", "password": "pw-erin"})
    assert wrong.status_code == 401
    fresh = api_token(client, "erin", body["temporary_password"])
    assert client.get("/api/v1/me", headers=fresh).json()["username"] == "erin"


def test_assistants_may_revoke_tokens_but_not_reset_passwords(
    client: TestClient, people: People
) -> None:
    """uma (assistant of U) gets 403 for a reset, but revokes erin's tokens."""
    token = api_token(client, "erin", "pw-erin")
    api_token(client, "erin", "pw-erin")
    erin, uma = _user_id(client, token), api_token(client, "uma", "pw-uma")
    assert client.post(f"/api/v1/users/{erin}/password-reset", headers=uma).status_code == 403
    revoked = client.post(f"/api/v1/users/{erin}/tokens/revoke", headers=uma)
    assert revoked.status_code == 200 and revoked.json()["tokens_revoked"] == 2
    assert client.get("/api/v1/me", headers=token).status_code == 401
    assert (
        client.post(
            "/api/v1/auth/token", json={"username": "erin", "password": "pw-erin"}
        ).status_code
        == 201
    )


def test_staff_of_other_courses_and_students_cannot_touch_an_account(
    client: TestClient, people: People
) -> None:
    """tina (assistant of T) and classmates get 404 for erin (course U)."""
    token = api_token(client, "erin", "pw-erin")
    erin = _user_id(client, token)
    for name in ("tina", "frank", "alice"):
        headers = api_token(client, name, "pw-" + name)
        assert (
            client.post(f"/api/v1/users/{erin}/password-reset", headers=headers).status_code == 404
        )
        assert (
            client.post(f"/api/v1/users/{erin}/tokens/revoke", headers=headers).status_code == 404
        )
    assert client.get("/api/v1/me", headers=token).status_code == 200


def test_changing_your_password_ends_your_other_sessions(
    client: TestClient, people: People
) -> None:
    """The current password is required; this browser stays logged in, an older session
    cookie does not; the new password logs in."""
    csrf = log_in(client, "alice", "pw-alice")
    old_cookie = client.cookies.get(COOKIE)
    url, headers = "/api/v1/auth/password", {"X-CSRF-Token": csrf}
    wrong = client.post(
        url, json={"current_password": "nope", "new_password": "long enough"}, headers=headers
    )
    assert wrong.status_code == 422 and wrong.json()["detail"][0]["loc"] == [
        "body",
        "current_password",
    ]
    short = client.post(
        url, json={"current_password": "pw-alice", "new_password": "short"}, headers=headers
    )
    assert short.status_code == 422 and short.json()["detail"][0]["loc"] == ["body", "new_password"]
    body = {"current_password": "pw-alice", "new_password": "a better secret"}
    assert client.post(url, json=body).status_code == 403  # a cookie session needs the CSRF header
    assert client.post(url, json=body, headers=headers).status_code == 200
    assert client.get("/api/v1/me").json()["username"] == "alice"
    client.cookies.clear()
    client.cookies.set(COOKIE, old_cookie or "")
    assert client.get("/api/v1/me").status_code == 401
    assert (
        client.post(
            "/api/v1/auth/token", json={"username": "alice", "password": "a better secret"}
        ).status_code
        == 201
    )


def test_a_logged_in_user_creates_and_revokes_their_own_tokens(
    client: TestClient, people: People
) -> None:
    """The settings page's calls: a named token (secret once), listed, used, revoked."""
    csrf = log_in(client, "bob", "pw-bob")
    made = client.post(
        "/api/v1/auth/tokens", json={"name": "my script"}, headers={"X-CSRF-Token": csrf}
    )
    assert made.status_code == 201 and made.headers["cache-control"] == "no-store"
    secret = made.json()["token"]
    bearer = {"Authorization": f"Bearer {secret}"}
    assert client.get("/api/v1/me", headers=bearer).json()["username"] == "bob"
    listed = client.get("/api/v1/auth/tokens").json()
    assert [(t["name"], t["prefix"]) for t in listed] == [("my script", secret[:10])]
    assert listed[0]["last_used_at"] is not None and "token" not in listed[0]
    revoke = client.post(
        f"/api/v1/auth/tokens/{listed[0]['id']}/revoke", headers={"X-CSRF-Token": csrf}
    )
    assert revoke.json()["revoked_at"] is not None
    assert client.get("/api/v1/me", headers=bearer).status_code == 401


@pytest.mark.real_password_hashing
def test_a_generated_password_is_rehashed_with_the_full_cost_on_firstlog_in(
    app: FastAPI, client: TestClient, people: People
) -> None:
    """The lighter hash of an initial password is replaced when its owner logs in."""
    ivan = api_token(client, "ivan", "pw-ivan")
    erin = _user_id(client, api_token(client, "erin", "pw-erin"))
    password = client.post(f"/api/v1/users/{erin}/password-reset", headers=ivan).json()[
        "temporary_password"
    ]
    with services_of(app).sessions() as db:
        assert "m=19456" in db.scalars(select(User.password_hash).where(User.id == erin)).one()
    api_token(client, "erin", password)
    with services_of(app).sessions() as db:
        assert "m=65536" in db.scalars(select(User.password_hash).where(User.id == erin)).one()
