"""Every check of a launch refuses its forgery or replay with a page an LMS administrator can
act on, and leaves nothing behind: no user, course, enrolment or session."""

from __future__ import annotations

import time
from typing import Any

import httpx2
import jwt
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from tests.app.lti.conftest import authorize, counts, launch, post_launch
from tests.support.lti_platform import LTI, Forgery, SigningKey, TestPlatform


def _refused(reply: httpx2.Response, status: int, words: str) -> None:
    assert reply.status_code == status, reply.text
    assert "nxtlab could not open this link" in reply.text
    assert words in reply.text, reply.text
    assert "sid" not in reply.headers.get("set-cookie", "")


@pytest.fixture
def before(client: TestClient, platform: TestPlatform, db: Session) -> dict[str, int]:
    """The row counts before the refused launch (the fixtures' rows only)."""
    return counts(db)


def _nothing_made(db: Session, before: dict[str, int]) -> None:
    assert counts(db) == before


FORGERIES: dict[str, tuple[Forgery, int, str]] = {
    "wrong signature": (
        Forgery(key=SigningKey(kid="platform-key-1")),
        400,
        "signature does not match the LMS&#39;s public key",
    ),
    "unknown key id": (
        Forgery(key=SigningKey(kid="someone-elses-key")),
        400,
        "a key nxtlab does not find among its public keys",
    ),
    "wrong issuer": (
        Forgery(claims={"iss": "https://evil.example"}),
        400,
        "comes from another issuer",
    ),
    "wrong audience": (
        Forgery(claims={"aud": "another-tool"}),
        400,
        "addressed to another client id",
    ),
    "wrong azp": (
        Forgery(claims={"azp": "another-tool"}),
        400,
        "not authorised for client id",
    ),
    "expired": (
        Forgery(claims={"exp": int(time.time()) - 3600, "iat": int(time.time()) - 7200}),
        400,
        "The launch has expired.",
    ),
    "issued in the future": (
        Forgery(claims={"iat": int(time.time()) + 3600, "exp": int(time.time()) + 7200}),
        400,
        "issued in the future",
    ),
    "unknown deployment": (
        Forgery(claims={LTI + "deployment_id": "deployment-99"}),
        403,
        "Add the deployment id &#39;deployment-99&#39;",
    ),
    "wrong message type": (
        Forgery(claims={LTI + "message_type": "LtiSubmissionReviewRequest"}),
        400,
        "a message nxtlab does not handle",
    ),
    "wrong version": (
        Forgery(claims={LTI + "version": "1.1"}),
        400,
        "nxtlab speaks LTI 1.3.0",
    ),
    "another nonce": (
        Forgery(claims={"nonce": "a-nonce-of-another-login"}),
        400,
        "does not carry the nonce nxtlab gave it",
    ),
    "no role of a course": (
        Forgery(
            claims={LTI + "roles": ["http://purl.imsglobal.org/vocab/lis/v2/system/person#User"]}
        ),
        403,
        "whether this user teaches or takes the course",
    ),
}


@pytest.mark.parametrize("name", list(FORGERIES), ids=list(FORGERIES))
def test_a_forged_launch_is_refused_and_leaves_nothing(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int], name: str
) -> None:
    forgery, status, words = FORGERIES[name]
    _refused(launch(client, platform, "lena", forge=forgery), status, words)
    _nothing_made(db, before)
    assert client.get("/api/v1/me").status_code == 401


def test_several_audiences_without_azp_are_refused(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    forgery = Forgery(claims={"aud": [platform.client_id, "another-tool"]}, drop=("azp",))
    _refused(launch(client, platform, "lena", forge=forgery), 400, "not authorised for client id")
    _nothing_made(db, before)


def test_an_hmac_signed_launch_is_refused(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    """HS256 with a secret instead of the platform's RSA key (the RS/HS confusion)."""
    form = authorize(client, platform, "lena")
    claims: dict[str, Any] = form.claims()
    forged = jwt.encode(
        claims,
        "a-shared-secret-of-thirty-two-bytes!",
        algorithm="HS256",
        headers={"kid": platform.key.kid},
    )
    form.id_token = forged
    _refused(post_launch(client, form), 400, "an algorithm LTI 1.3 does not allow")
    _nothing_made(db, before)


MISSING = {
    "iss": "lacks the &#39;iss&#39; claim",
    "aud": "lacks the &#39;aud&#39; claim",
    "exp": "lacks the &#39;exp&#39; claim",
    "iat": "lacks the &#39;iat&#39; claim",
    "sub": "lacks the &#39;sub&#39; claim",
    "nonce": "lacks the &#39;nonce&#39; claim",
    LTI + "version": "LTI version None",
    LTI + "message_type": "a message nxtlab does not handle (None)",
    LTI + "deployment_id": "lacks its deployment id",
    LTI + "target_link_uri": "lacks the page to open",
    LTI + "resource_link": "lacks the link it was launched from",
    LTI + "roles": "lacks the user&#39;s roles",
    LTI + "context": "lacks the course it was launched from",
}


@pytest.mark.parametrize("claim", list(MISSING), ids=[c.removeprefix(LTI) for c in MISSING])
def test_a_launch_missing_a_required_claim_is_refused(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int], claim: str
) -> None:
    reply = launch(client, platform, "lena", forge=Forgery(drop=(claim,)))
    _refused(reply, 400, MISSING[claim])
    _nothing_made(db, before)


def test_a_replayed_launch_is_refused(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    form = authorize(client, platform, "lena")
    assert post_launch(client, form).status_code == 303
    after_first = counts(db)
    _refused(post_launch(client, form), 400, "already used once")
    assert counts(db) == after_first


def test_an_id_token_replayed_with_a_fresh_state_is_refused_by_its_nonce(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    """A captured id token posted with the state of a new login: the nonce is the old one."""
    captured = authorize(client, platform, "lena")
    fresh = authorize(client, platform, "lena")
    fresh.id_token = captured.id_token
    _refused(post_launch(client, fresh), 400, "does not carry the nonce nxtlab gave it")
    _nothing_made(db, before)


def test_a_state_the_tool_never_issued_is_refused(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    form = authorize(client, platform, "lena")
    form.state = "a-state-nobody-issued"
    _refused(post_launch(client, form), 400, "nxtlab did not start this launch")
    _nothing_made(db, before)


def test_a_launch_started_in_another_browser_is_refused(
    app: FastAPI, client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    """The attacker's login, posted by the victim's browser (login CSRF): the victim's browser
    has its own login's state cookie, not the attacker's."""
    attackers = authorize(TestClient(app), platform, "lena")  # another browser (cookie jar)
    authorize(client, platform, "lena")  # the victim's browser: a state cookie of its own
    _refused(post_launch(client, attackers), 400, "started in another browser window")
    _nothing_made(db, before)


def test_a_browser_without_the_state_cookie_is_offered_a_new_window(
    client: TestClient, platform: TestPlatform, db: Session, before: dict[str, int]
) -> None:
    form = authorize(client, platform, "lena")
    client.cookies.clear()  # what a browser blocking the tool's cookie in a frame does
    reply = post_launch(client, form)
    _refused(reply, 400, "did not send nxtlab&#39;s cookie back")
    assert 'id="lti-new-window"' in reply.text
    assert "/lti/login?client_id=" in reply.text
    _nothing_made(db, before)


def test_an_unregistered_lms_is_refused_at_the_login(
    client: TestClient, platform: TestPlatform
) -> None:
    params = {**platform.initiation("lena"), "iss": "https://unknown-lms.example"}
    reply = client.get("/lti/login", params=params, follow_redirects=False)
    _refused(reply, 403, "This LMS is not registered in nxtlab.")


def test_a_login_without_its_parameters_is_refused(
    client: TestClient, platform: TestPlatform
) -> None:
    reply = client.post("/lti/login", data={"iss": platform.issuer}, follow_redirects=False)
    _refused(reply, 400, "without its &#39;login_hint&#39; parameter")


def test_an_lms_whose_keys_cannot_be_fetched_is_named(
    client: TestClient, platform: TestPlatform, staff: dict[str, str], db: Session
) -> None:
    [registered] = client.get("/api/v1/lti/platforms", headers=staff).json()
    moved = platform.registration(jwks_url=f"{platform.base_url}/no-keys-here")
    reply = client.put(f"/api/v1/lti/platforms/{registered['id']}", json=moved, headers=staff)
    assert reply.status_code == 200
    before = counts(db)
    _refused(launch(client, platform, "lena"), 502, "could not fetch the LMS&#39;s public keys")
    assert counts(db) == before


def test_a_refusal_logs_the_values_compared(
    client: TestClient, platform: TestPlatform, caplog: pytest.LogCaptureFixture
) -> None:
    """The page speaks to the LMS administrator; the log names what was compared."""
    forgery = Forgery(claims={LTI + "deployment_id": "deployment-99"})
    with caplog.at_level("WARNING", logger="app.lti.router"):
        launch(client, platform, "lena", forge=forgery)
    [record] = [r for r in caplog.records if "LTI launch refused" in r.getMessage()]
    assert "deployment 'deployment-99' not among platform" in record.getMessage()
