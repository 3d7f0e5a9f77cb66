"""Logging in through the login form, as a browser does, CSRF tokens included."""

from __future__ import annotations

import re

import httpx
from fastapi.testclient import TestClient

from tests.support.patience import patient

FORM_CSRF = re.compile(r'name="csrf_token" value="([^"]+)"')
PAGE_CSRF = re.compile(r'<meta name="csrf-token" content="([^"]+)"')


def form_csrf(html: str) -> str:
    """The ``csrf_token`` of the login form in ``html``."""
    found = FORM_CSRF.search(html)
    assert found is not None, "no login form"
    return found.group(1)


def log_in(client: httpx.Client | TestClient, username: str, password: str) -> str:
    """Log ``client`` in through the form; the pages' CSRF token."""
    data = {"username": username, "password": password}
    data["csrf_token"] = form_csrf(client.get("/login").text)
    reply = client.post("/login", data=data, follow_redirects=False)
    assert reply.status_code == 303, reply.text
    page = PAGE_CSRF.search(client.get("/settings").text)
    assert page is not None
    return page.group(1)


def session_cookie(base_url: str, username: str, password: str) -> dict[str, str]:
    """The session cookie of a real login through the form, as a request header."""
    with httpx.Client(base_url=base_url, timeout=patient(30)) as client:
        log_in(client, username, password)
        return {"Cookie": f"nxtlab_session={client.cookies['nxtlab_session']}"}
