"""The benchmarks' REST calls: a token, runs submitted concurrently, waiting for their states."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import httpx

SUBMIT_CONCURRENCY = 32  # requests in flight at once: a class pressing "run" together
PAGE = 500  # the API's largest page


def log_in(base_url: str, username: str, password: str, name: str) -> str:
    """An API token for ``username`` (one password login: argon2 costs ~64 MB while it hashes)."""
    got = httpx.post(
        f"{base_url}/api/v1/auth/token",
        json={"username": username, "password": password, "name": name},
        timeout=60,
    )
    got.raise_for_status()
    return str(got.json()["token"])


async def _submit_all(base_url: str, token: str, specs: list[dict[str, Any]]) -> list[int]:
    gate = asyncio.Semaphore(SUBMIT_CONCURRENCY)
    headers = {"Authorization": f"Bearer {token}"}
    limits = httpx.Limits(max_connections=SUBMIT_CONCURRENCY)

    async def one(http: httpx.AsyncClient, spec: dict[str, Any]) -> int:
        async with gate:
            made = await http.post("/api/v1/runs", json=spec)
        if made.status_code != 201:
            raise RuntimeError(f"POST /api/v1/runs: {made.status_code} {made.text[:300]}")
        return int(made.json()["id"])

    async with httpx.AsyncClient(
        base_url=base_url, headers=headers, timeout=60, limits=limits
    ) as http:
        return list(await asyncio.gather(*(one(http, spec) for spec in specs)))


def submit_runs(base_url: str, token: str, specs: list[dict[str, Any]]) -> list[int]:
    """Submit every run of ``specs`` at once (up to ``SUBMIT_CONCURRENCY`` requests in flight),
    as a class does; returns the run ids in the order of ``specs``. Raises on any refusal."""
    return asyncio.run(_submit_all(base_url, token, specs))


def run_states(base_url: str, token: str, run_ids: list[int]) -> dict[int, str]:
    """Each run's status as the API reports it (``GET /api/v1/runs``, pages of 500)."""
    headers = {"Authorization": f"Bearer {token}"}
    wanted, found = set(run_ids), {}
    with httpx.Client(base_url=base_url, timeout=60, headers=headers) as http:
        for offset in range(0, 1_000_000, PAGE):
            page = http.get("/api/v1/runs", params={"limit": PAGE, "offset": offset})
            page.raise_for_status()
            rows = page.json()
            found |= {int(r["id"]): str(r["status"]) for r in rows if int(r["id"]) in wanted}
            if len(rows) < PAGE or len(found) == len(wanted):
                break
    return {rid: found.get(rid, "missing") for rid in run_ids}


def wait_states(
    base_url: str, token: str, run_ids: list[int], wanted: set[str], timeout_s: float
) -> dict[int, str]:
    """Poll until every run's status is in ``wanted`` or ``timeout_s`` passes; returns the
    states last seen (the caller decides whether those not in ``wanted`` are fatal)."""
    deadline = time.monotonic() + timeout_s
    states = run_states(base_url, token, run_ids)
    while time.monotonic() < deadline and not all(s in wanted for s in states.values()):
        time.sleep(0.3)
        states = run_states(base_url, token, run_ids)
    return states


def wait_running(base_url: str, token: str, run_ids: list[int], timeout_s: float) -> None:
    """Until every run reports ``running`` through the API; raises after ``timeout_s``."""
    states = wait_states(base_url, token, run_ids, {"running"}, timeout_s)
    late = {rid: s for rid, s in states.items() if s != "running"}
    if late:
        raise TimeoutError(f"runs not all running after {timeout_s:g} s: {late}")
