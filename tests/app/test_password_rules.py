"""Changing your own password: every reason for a refusal comes in one answer, each at its
field, not one per attempt."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.conftest import api_token

URL = "/api/v1/auth/password"


def _problems(client: TestClient, current: str, new: str) -> dict[str, list[str]]:
    headers = api_token(client, "alice", "pw-alice")
    body = {"current_password": current, "new_password": new}
    reply = client.post(URL, json=body, headers=headers)
    assert reply.status_code == 422, reply.text
    found: dict[str, list[str]] = {}
    for problem in reply.json()["detail"]:
        found.setdefault(".".join(problem["loc"][1:]), []).append(problem["msg"])
    return found


def test_a_wrong_current_and_a_short_new_password_are_both_named(client: TestClient) -> None:
    """Both fields are refused in the same reply, each with its reason."""
    problems = _problems(client, "not my password", "short")
    assert problems == {
        "current_password": ["is not your current password"],
        "new_password": ["needs at least 8 characters"],
    }


def test_an_unchanged_password_is_refused_at_the_new_field(client: TestClient) -> None:
    """The current password again is not a change."""
    problems = _problems(client, "pw-alice", "pw-alice")
    assert problems == {"new_password": ["is the same as the current password"]}


def test_a_wrong_current_password_is_not_compared_with_the_new_one(client: TestClient) -> None:
    """With a wrong current password, a new one equal to what was typed is not "the same as
    the current password": only the wrong current password is named."""
    problems = _problems(client, "wrong but long", "wrong but long")
    assert problems == {"current_password": ["is not your current password"]}


def test_a_good_change_still_works(client: TestClient) -> None:
    """With no problem the password changes, and the new one logs in."""
    headers = api_token(client, "alice", "pw-alice")
    body = {"current_password": "pw-alice", "new_password": "a long new secret"}
    assert client.post(URL, json=body, headers=headers).status_code == 200
    api_token(client, "alice", "a long new secret")
