"""Security headers on every response, and API docs served from the vendored copies."""

from __future__ import annotations

import hashlib
import re
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from tests.support.live import settings_for

VENDOR = Path(__file__).resolve().parents[2] / "frontend" / "static" / "vendor"
ASSET = re.compile(r'(?:src|href|spec-url)="([^"]*)"')


def _policy(reply_headers: dict[str, str] | object) -> dict[str, str]:
    text = reply_headers["content-security-policy"]  # type: ignore[index]
    return dict(d.strip().split(" ", 1) for d in text.split(";"))


@pytest.mark.parametrize(
    "path", ["/login", "/api/v1/me", "/static/js/api.js", "/static/css/app.css", "/nowhere"]
)
def test_pages_api_and_static_files_carry_the_security_headers(
    client: TestClient, path: str
) -> None:
    """A page, an API refusal, static files and a 404: CSP, no framing, no sniffing."""
    reply = client.get(path)
    policy = _policy(reply.headers)
    assert policy["default-src"] == "'self'"
    assert policy["frame-ancestors"] == "'none'"
    assert policy["object-src"] == "'none'"
    assert "'unsafe-inline'" not in policy["script-src"]
    assert "'unsafe-inline'" not in policy["style-src"]
    assert policy["connect-src"] == "'self' ws://testserver wss://testserver"
    assert reply.headers["x-frame-options"] == "DENY"
    assert reply.headers["x-content-type-options"] == "nosniff"
    assert reply.headers["referrer-policy"] == "same-origin"


def test_a_refused_body_carries_them_too(client: TestClient) -> None:
    """The size limit's 413 is answered with the same headers."""
    reply = client.post("/api/v1/runs", content=b"x" * (2 * 1024 * 1024))
    assert reply.status_code == 413
    assert _policy(reply.headers)["frame-ancestors"] == "'none'"
    assert reply.headers["x-content-type-options"] == "nosniff"


def test_behind_https_browsers_are_told_to_stay_on_https(sqlite_url: str) -> None:
    """With secure cookies (an HTTPS deployment) every reply carries Strict-Transport-Security,
    so a later plain-HTTP visit cannot leak the session cookie; without them none does (HSTS
    over plain HTTP would lock a lab out of its own demo)."""
    for secure, expected in ((True, "max-age=31536000"), (False, None)):
        app = create_app(settings_for(sqlite_url, secure_cookies=secure))
        with TestClient(app, base_url="https://testserver") as client:
            for path in ("/login", "/api/v1/me", "/static/js/api.js"):
                assert client.get(path).headers.get("strict-transport-security") == expected


def test_the_import_map_carries_its_responses_nonce(client: TestClient) -> None:
    """The page's one inline script is allowed by a nonce that is new on every response."""
    nonces = []
    for _ in range(2):
        reply = client.get("/login")
        found = re.search(r'<script type="importmap" nonce="([^"]+)">', reply.text)
        assert found is not None
        assert f"'nonce-{found.group(1)}'" in _policy(reply.headers)["script-src"]
        nonces.append(found.group(1))
    assert nonces[0] != nonces[1]
    assert "<script>" not in reply.text and "<style" not in reply.text


def _sha256sums() -> dict[str, str]:
    """``/static/vendor/<dir>/<file>`` → the digest its SHA256SUMS records."""
    sums = {}
    for listing in VENDOR.glob("*/SHA256SUMS"):
        for line in listing.read_text().split("\n"):
            if line.strip():
                digest, name = line.split(maxsplit=1)
                sums[f"/static/vendor/{listing.parent.name}/{name.lstrip('*')}"] = digest
    return sums


@pytest.mark.parametrize("path", ["/docs", "/redoc"])
def test_the_api_docs_load_only_vendored_same_origin_assets(client: TestClient, path: str) -> None:
    """/docs and /redoc name no other host; each script, style and icon is a vendored file,
    served byte for byte as its SHA256SUMS says."""
    reply = client.get(path)
    assert reply.status_code == 200
    assert "http://" not in reply.text and "https://" not in reply.text
    urls = ASSET.findall(reply.text)
    assets = [u for u in urls if u != "/openapi.json"]
    assert assets and all(u.startswith("/static/vendor/") for u in assets), urls
    sums = _sha256sums()
    for url in assets:
        served = client.get(url)
        assert served.status_code == 200
        assert hashlib.sha256(served.content).hexdigest() == sums[url], url
    policy = _policy(reply.headers)
    assert "'unsafe-inline'" not in policy["script-src"]
    assert policy["frame-ancestors"] == "'none'"
    nonce = re.search(r"'nonce-([^']+)'", policy["script-src"])
    assert nonce is not None
    assert all(
        f'nonce="{nonce.group(1)}"' in tag
        for tag in re.findall(r"<script[^>]*>", reply.text)
        if "src=" not in tag
    )
