"""The REST calls the live-server tests make, as a script would make them."""

from __future__ import annotations

import time
from typing import Any

import httpx

from tests.support.patience import patient


def bearer(base_url: str, username: str, password: str) -> dict[str, str]:
    """Authorization headers with a fresh API token for ``username``."""
    body = {"username": username, "password": password}
    reply = httpx.post(f"{base_url}/api/v1/auth/token", json=body)
    assert reply.status_code == 201, reply.text
    return {"Authorization": f"Bearer {reply.json()['token']}"}


def read_run(base_url: str, headers: dict[str, str], run_id: int) -> dict[str, Any]:
    """``GET /api/v1/runs/{run_id}``."""
    run: dict[str, Any] = httpx.get(f"{base_url}/api/v1/runs/{run_id}", headers=headers).json()
    return run


def wait_for_run(
    base_url: str, headers: dict[str, str], run_id: int, wanted: set[str], timeout_s: float
) -> dict[str, Any]:
    """Poll the run until its status is one of ``wanted``; fails the test after ``timeout_s``."""
    deadline = time.monotonic() + patient(timeout_s)
    run = read_run(base_url, headers, run_id)
    while run["status"] not in wanted and time.monotonic() < deadline:
        time.sleep(0.05)
        run = read_run(base_url, headers, run_id)
    assert run["status"] in wanted, f"run {run_id} never reached {wanted}: {run}"
    return run
