"""Lab staff register platforms; the tool's key pair is made once, published and rotatable;
the tool's configuration values are ready to paste into Moodle and Canvas."""

from __future__ import annotations

import jwt
import pytest
from cryptography.hazmat.primitives import serialization
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from app.lti import keys
from tests.conftest import api_token
from tests.support.forms import log_in

MOODLE = {
    "name": "University Moodle",
    "issuer": "https://moodle.example.edu",
    "client_id": "abc123",
    "auth_login_url": "https://moodle.example.edu/mod/lti/auth.php",
    "auth_token_url": "https://moodle.example.edu/mod/lti/token.php",
    "jwks_url": "https://moodle.example.edu/mod/lti/certs.php",
    "deployment_ids": ["1", "2"],
}


def test_staff_register_list_change_and_remove_a_platform(
    client: TestClient, staff: dict[str, str]
) -> None:
    made = client.post("/api/v1/lti/platforms", json=MOODLE, headers=staff)
    assert made.status_code == 201, made.text
    platform = made.json()
    assert platform["deployment_ids"] == ["1", "2"]
    assert client.get("/api/v1/lti/platforms", headers=staff).json() == [platform]

    changed = client.put(
        f"/api/v1/lti/platforms/{platform['id']}",
        json={**MOODLE, "deployment_ids": ["2", "3", "3"]},
        headers=staff,
    )
    assert changed.status_code == 200, changed.text
    assert changed.json()["deployment_ids"] == ["2", "3"]

    gone = client.delete(f"/api/v1/lti/platforms/{platform['id']}", headers=staff)
    assert gone.status_code == 204
    assert client.get("/api/v1/lti/platforms", headers=staff).json() == []


def test_the_same_issuer_and_client_id_twice_is_a_conflict(
    client: TestClient, staff: dict[str, str]
) -> None:
    assert client.post("/api/v1/lti/platforms", json=MOODLE, headers=staff).status_code == 201
    again = client.post("/api/v1/lti/platforms", json=MOODLE, headers=staff)
    assert again.status_code == 409
    other_client = client.post(
        "/api/v1/lti/platforms", json={**MOODLE, "client_id": "other"}, headers=staff
    )
    assert other_client.status_code == 201  # Canvas: one issuer, a client id per school


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("jwks_url", "http://moodle.example.edu/mod/lti/certs.php"),
        ("auth_login_url", "moodle.example.edu/auth"),
        ("deployment_ids", []),
        ("name", ""),
    ],
)
def test_bad_registrations_name_their_field(
    client: TestClient, staff: dict[str, str], field: str, value: object
) -> None:
    reply = client.post("/api/v1/lti/platforms", json={**MOODLE, field: value}, headers=staff)
    assert reply.status_code == 422
    assert reply.json()["detail"][0]["loc"] == ["body", field]


def test_only_lab_staff_see_and_register_platforms(client: TestClient) -> None:
    student = api_token(client, "alice", "pw-alice")
    assert client.get("/api/v1/lti/platforms", headers=student).status_code == 403
    assert client.post("/api/v1/lti/platforms", json=MOODLE, headers=student).status_code == 403
    assert client.get("/api/v1/lti/tool", headers=student).status_code == 403


def test_the_key_pair_is_made_once_and_its_public_half_verifies_what_it_signs(
    client: TestClient, db: Session
) -> None:
    first = client.get("/lti/jwks").json()["keys"]
    assert client.get("/lti/jwks").json()["keys"] == first
    assert len(first) == 1 and first[0]["alg"] == "RS256" and "d" not in first[0]
    stored = keys.current_key(db)
    assert stored.kid == first[0]["kid"]
    private = serialization.load_pem_private_key(stored.private_pem.encode(), password=None)
    token = jwt.encode({"hello": "platform"}, private, algorithm="RS256")  # type: ignore[arg-type]
    public = jwt.PyJWK(first[0])
    assert jwt.decode(token, public, algorithms=["RS256"]) == {"hello": "platform"}


def test_a_rotated_key_signs_from_now_on_and_the_old_one_stays_published(
    client: TestClient, staff: dict[str, str]
) -> None:
    old = client.get("/api/v1/lti/tool", headers=staff).json()["key_id"]
    rotated = client.post("/api/v1/lti/keys/rotate", headers=staff)
    assert rotated.status_code == 200, rotated.text
    new = rotated.json()["key_id"]
    assert new != old
    assert rotated.json()["published_kids"] == [new, old]
    assert [k["kid"] for k in client.get("/lti/jwks").json()["keys"]] == [new, old]
    assert client.get("/api/v1/lti/tool", headers=staff).json()["key_id"] == new


def test_the_tool_config_is_ready_to_paste(client: TestClient, staff: dict[str, str]) -> None:
    config = client.get("/api/v1/lti/tool", headers=staff).json()
    assert config["login_url"] == "http://testserver/lti/login"
    assert config["redirect_url"] == "http://testserver/lti/launch"
    assert config["jwks_url"] == "http://testserver/lti/jwks"
    assert config["tool_url"] == "http://testserver/"
    log_in(client, "instructor", "instructor")
    page = client.get("/lti")
    assert page.status_code == 200
    for name in ("Initiate login URL", "OpenID Connect Initiation Url", "Public JWK URL"):
        assert name in page.text
    assert "http://testserver/lti/login" in page.text


def test_the_lti_page_is_for_lab_staff_only(client: TestClient) -> None:
    assert client.get("/lti", follow_redirects=False).status_code == 303  # to the login
    log_in(client, "alice", "pw-alice")
    assert client.get("/lti").status_code == 403
