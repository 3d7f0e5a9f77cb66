"""Attacks on logins and sessions: forged cookies, replayed cookies, guessing, timing."""

from __future__ import annotations

import base64
import json
import stat
import time
from collections import Counter
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import argon2
import httpx
import pytest
from fastapi.testclient import TestClient
from itsdangerous import TimestampSigner

from app.core import security
from app.core.security import LOGIN_COST, HashCost, configure_password_hashing
from app.core.settings import Settings
from app.main import create_app
from app.services import services_of
from app.users import service as users
from app.users.models import Role, User
from tests.support.factories import make_lab
from tests.support.forms import form_csrf, log_in
from tests.support.live import serve, settings_for
from tests.support.patience import patient
from tests.support.people import make_people

COOKIE = "nxtlab_session"
PUBLISHED_SECRET = "change-me-development-only"  # the constant the old code signed with
WRITE = ("/api/v1/auth/tokens", {"name": "replayed"})  # a CSRF-protected write for any user

MakeClient = Callable[..., TestClient]


@pytest.fixture
def make_client(db_url: str) -> Iterator[MakeClient]:
    """``make_client(address, **settings)``: a client of an app on a fresh lab with the people
    of courses T and U; one app per test (the first call's settings), clients from any
    address."""
    stack = ExitStack()
    apps: list[Any] = []

    def make(address: str = "10.0.0.1", **overrides: object) -> TestClient:
        if apps:  # another browser: the app's lifespan runs once, in the first client
            client = TestClient(apps[0], client=(address, 50000))
            stack.callback(client.close)
            return client
        apps.append(create_app(settings_for(db_url, **overrides)))
        with services_of(apps[0]).sessions() as db:
            make_lab(db)
            make_people(db)
        return stack.enter_context(TestClient(apps[0], client=(address, 50000)))

    with stack:
        yield make


def _replay(client: TestClient, cookie: str, csrf: str) -> tuple[int, int, str]:
    """A read, a CSRF-protected write and a page with a copied cookie: statuses, page target."""
    client.cookies.clear()
    client.cookies.set(COOKIE, cookie)
    read = client.get("/api/v1/me").status_code
    client.cookies.set(COOKIE, cookie)
    write = client.post(WRITE[0], json=WRITE[1], headers={"X-CSRF-Token": csrf}).status_code
    client.cookies.set(COOKIE, cookie)
    page = client.get("/labs/1", follow_redirects=False)
    return read, write, page.headers.get("location", str(page.status_code))


def _token(client: TestClient, username: str, password: str) -> Any:
    return client.post("/api/v1/auth/token", json={"username": username, "password": password})


# Finding 1: the development secret


def test_fresh_var_dirs_get_different_secrets_which_survive_a_restart(tmp_path: Path) -> None:
    """Two first starts make two random secrets (owner-only files); a restart reads its own."""
    first, second = tmp_path / "one", tmp_path / "two"
    secret = security.load_or_create_secret(first / "secret_key")
    assert secret != security.load_or_create_secret(second / "secret_key") and len(secret) >= 32
    assert security.load_or_create_secret(first / "secret_key") == secret
    assert stat.S_IMODE((first / "secret_key").stat().st_mode) == 0o600
    settings = Settings(_env_file=None, environment="development", var_dir=first)
    assert settings.session_secret() == secret
    (tmp_path / "blank").write_text("\n")  # a truncated file must not mean an empty key
    with pytest.raises(ValueError, match="no usable secret"):
        security.load_or_create_secret(tmp_path / "blank")


def test_a_cookie_signed_with_the_published_secret_is_refused(
    sqlite_url: str, tmp_path: Path
) -> None:
    """A development server configured with nothing refuses a cookie forged with the constant
    the old code signed with, for reads and writes."""
    settings = Settings(
        _env_file=None,
        environment="development",
        database_url=sqlite_url,
        var_dir=tmp_path,
        password_hash_time_cost=2,
        password_hash_memory_kib=19 * 1024,
    )
    app = create_app(settings)
    try:
        with services_of(app).sessions() as db:
            victim = User(username="victim", password_hash="unused", role=Role.INSTRUCTOR)
            db.add(victim)
            db.commit()
            payload = {"uid": victim.id, "epoch": 0, "csrf": "c", "sid": "guess"}
        data = base64.b64encode(json.dumps(payload).encode())
        forged = TimestampSigner(PUBLISHED_SECRET).sign(data).decode()
        with TestClient(app) as client:
            assert _replay(client, forged, "c")[:2] == (401, 401)
    finally:
        configure_password_hashing(HashCost(time_cost=1, memory_kib=8))


# Finding 3: copied cookies after logout, a password change and a reset


def test_a_cookie_copied_before_logout_is_dead_after_it(make_client: MakeClient) -> None:
    """Copy the cookie, log out, replay the copy: the read, the write and the page refuse."""
    client = make_client()
    csrf = log_in(client, "bob", "pw-bob")
    copied = client.cookies[COOKIE]
    assert client.post("/logout", data={"csrf_token": csrf}, follow_redirects=False).is_redirect
    assert _replay(make_client(), copied, csrf) == (401, 401, "/login?next=/labs/1")


def test_a_password_change_ends_the_other_copies(make_client: MakeClient) -> None:
    """A cookie copied from another browser dies when the password changes; the changing
    browser carries on."""
    other, browser = make_client(), make_client()
    other_csrf = log_in(other, "alice", "pw-alice")
    copied = other.cookies[COOKIE]
    csrf = log_in(browser, "alice", "pw-alice")
    body = {"current_password": "pw-alice", "new_password": "a better secret"}
    changed = browser.post("/api/v1/auth/password", json=body, headers={"X-CSRF-Token": csrf})
    assert changed.status_code == 200
    assert browser.get("/api/v1/me").status_code == 200
    assert _replay(make_client(), copied, other_csrf) == (401, 401, "/login?next=/labs/1")


def test_a_reset_ends_every_copy(make_client: MakeClient) -> None:
    """An instructor's reset of erin's password ends all her sessions, copies included."""
    client = make_client()
    csrf = log_in(client, "erin", "pw-erin")
    copied, erin = client.cookies[COOKIE], client.get("/api/v1/me").json()["id"]
    ivan = {"Authorization": f"Bearer {_token(client, 'ivan', 'pw-ivan').json()['token']}"}
    client.cookies.clear()
    assert client.post(f"/api/v1/users/{erin}/password-reset", headers=ivan).status_code == 200
    assert _replay(make_client(), copied, csrf) == (401, 401, "/login?next=/labs/1")


# Finding 4: guessing passwords, and telling accounts apart by timing


def _retry_after(reply: Any) -> int:
    assert reply.status_code == 429, reply.text
    seconds = int(reply.headers["retry-after"])
    assert seconds >= 1
    return seconds


def test_the_31st_guess_is_refused_even_when_right(make_client: MakeClient) -> None:
    """30 wrong passwords for alice, then the right one: 429 with Retry-After, on the API and
    the form; bob, and alice from another address, are not affected by the per-account count
    unless it is theirs."""
    client = make_client(login_max_failures=30, login_max_failures_per_ip=1000)
    for _ in range(30):
        assert _token(client, "alice", "guess").status_code == 401
    _retry_after(_token(client, "alice", "pw-alice"))
    data = {"username": "alice", "password": "pw-alice"}
    data["csrf_token"] = form_csrf(client.get("/login").text)
    page = client.post("/login", data=data, follow_redirects=False)
    assert _retry_after(page) and "Too many failed logins" in page.text
    assert _token(client, "bob", "pw-bob").status_code == 201
    assert _token(make_client("10.0.0.2"), "alice", "pw-alice").status_code == 429


def test_one_address_guessing_many_accounts_is_throttled(make_client: MakeClient) -> None:
    """Failures spread over accounts count per address; another address is unaffected."""
    client = make_client(login_max_failures=1000, login_max_failures_per_ip=30)
    for i in range(30):
        assert _token(client, f"user{i}", "guess").status_code == 401
    _retry_after(_token(client, "alice", "pw-alice"))
    assert _token(make_client("10.0.0.2"), "alice", "pw-alice").status_code == 201


def test_a_burst_of_parallel_guesses_gets_no_more_than_the_limit(db_url: str) -> None:
    """20 wrong passwords sent at once against a limit of 5: at most 5 are checked (401), the
    rest refused (429); guessing on one at a time, exactly 5 checked guesses in all, then even
    the right password is refused. Checking the count before recording the failure let every
    one of the 20 through while the others were hashing."""
    settings = settings_for(
        db_url,
        login_max_failures=5,
        login_max_failures_per_ip=1000,
        password_hash_time_cost=LOGIN_COST.time_cost,
        password_hash_memory_kib=LOGIN_COST.memory_kib,
    )
    with serve(settings) as server:
        with services_of(
            server.app
        ).sessions() as db:  # hashed at the login cost: checks take a while
            users.create(db, username="victim", password="correct horse battery")
            db.commit()
        url = f"{server.base_url}/api/v1/auth/token"

        def guess(i: int) -> int:
            body = {"username": "victim", "password": f"guess-{i}"}
            return httpx.post(url, json=body, timeout=patient(60)).status_code

        with ThreadPoolExecutor(max_workers=20) as pool:
            codes = list(pool.map(guess, range(20)))
        assert set(codes) <= {401, 429}, codes
        assert codes.count(401) <= 5, codes
        one_by_one = [guess(100 + i) for i in range(6)]
        right = httpx.post(url, json={"username": "victim", "password": "correct horse battery"})
    assert codes.count(401) + one_by_one.count(401) == 5, (codes, one_by_one)
    assert one_by_one[-1] == 429 and right.status_code == 429


def test_the_throttle_lifts_after_the_window(make_client: MakeClient) -> None:
    """Once the failures are older than the window the right password works again."""
    # The window must outlast the four requests below even on a busy machine (0.5 s did not).
    client = make_client(login_max_failures=3, login_window_s=3.0)
    for _ in range(3):
        assert _token(client, "alice", "guess").status_code == 401
    _retry_after(_token(client, "alice", "pw-alice"))
    deadline = time.monotonic() + patient(20)
    while (reply := _token(client, "alice", "pw-alice")).status_code == 429:
        assert time.monotonic() < deadline, "the throttle never lifted"
        time.sleep(0.1)
    assert reply.status_code == 201


@pytest.fixture
def verified_costs(monkeypatch: pytest.MonkeyPatch) -> Counter[tuple[int, int]]:
    """The (passes, KiB) of every argon2 verification from now on."""
    seen: Counter[tuple[int, int]] = Counter()
    verify = argon2.PasswordHasher.verify

    def counting(self: argon2.PasswordHasher, hash: str | bytes, password: str | bytes) -> bool:
        params = argon2.extract_parameters(hash if isinstance(hash, str) else hash.decode())
        seen[(params.time_cost, params.memory_cost)] += 1
        return verify(self, hash, password)

    monkeypatch.setattr(argon2.PasswordHasher, "verify", counting)
    return seen


def test_a_failed_login_costs_the_same_hashing_for_every_kind_of_account(
    make_client: MakeClient, verified_costs: Counter[tuple[int, int]]
) -> None:
    """A chosen password, a printed initial one, an unknown name: each failure verifies one
    login-cost hash and one generated-cost hash, so timing cannot tell them apart."""
    client = make_client(password_hash_time_cost=3, login_max_failures_per_ip=1000)
    app: Any = client.app
    with services_of(app).sessions() as db:
        erin = users.get_by_username(db, username="erin")
        assert erin is not None
        users.reset_password(db, user=erin)
        db.commit()
    work = {}
    for name in ("alice", "erin", "nobody"):
        verified_costs.clear()
        assert _token(client, name, "wrong").status_code == 401
        work[name] = dict(verified_costs)
    assert work["alice"] == work["erin"] == work["nobody"] == {(3, 8): 1, (2, 8): 1}
