"""``/healthz`` as a load balancer and an operator read it; the settings that pick the bus."""

from __future__ import annotations

import os
from typing import Any

import pytest
from fastapi.testclient import TestClient

from app.core.settings import Settings
from app.main import create_app
from app.services import services_of
from tests.conftest import api_token
from tests.support import databases
from tests.support.factories import make_lab
from tests.support.live import settings_for
from tests.support.redis_keys import redis_url


def _health(settings: Settings) -> tuple[int, dict[str, Any], int]:
    """``/healthz``'s status and body, and what ``/api/v1/me`` answers a logged-in script."""
    app = create_app(settings)
    with services_of(app).sessions() as db:
        make_lab(db)
    with TestClient(app) as client:
        reply = client.get("/healthz")
        me = client.get("/api/v1/me", headers=api_token(client, "alice", "pw-alice"))
        return reply.status_code, reply.json(), me.status_code


def test_one_process_is_healthy_on_its_own_bus(sqlite_url: str) -> None:
    """The demo's process: database answering, the in-process bus, the dispatcher running."""
    status, body, _me = _health(settings_for(sqlite_url))
    assert status == 200
    assert body == {
        "status": "ok",
        "database": True,
        "bus": {"kind": "in-process", "ok": True},
        "dispatcher": True,
        "server_id": body["server_id"],
    }
    assert body["server_id"].endswith(f"-{os.getpid()}")


def test_a_process_on_redis_reports_it(postgres_url: str, redis_prefix: str) -> None:
    """PostgreSQL and Redis: the bus is Redis's, and it answers."""
    settings = settings_for(postgres_url, redis_url=redis_url(), redis_prefix=redis_prefix)
    status, body, _me = _health(settings)
    assert (status, body["status"], body["bus"]) == (200, "ok", {"kind": "redis", "ok": True})


def test_without_redis_a_process_keeps_serving_and_says_so(postgres_url: str) -> None:
    """Redis unreachable: the API still answers; /healthz says "degraded" (200, so a load
    balancer keeps sending pages here) and names the bus as the problem."""
    settings = settings_for(postgres_url, redis_url="redis://127.0.0.1:1/0")
    status, body, me = _health(settings)
    assert me == 200
    assert (status, body["status"], body["database"]) == (200, "degraded", True)
    assert body["bus"] == {"kind": "redis", "ok": False}


def test_without_its_database_a_process_is_down(
    postgres_url: str, postgres_factory: databases.PostgresFactory
) -> None:
    """The database gone (dropped under the running server): 503 "down"."""
    app = create_app(settings_for(postgres_url))
    with TestClient(app) as client:
        assert client.get("/healthz").status_code == 200
        postgres_factory.drop_now(postgres_url)
        reply = client.get("/healthz")
    assert reply.status_code == 503
    assert reply.json()["status"] == "down" and reply.json()["database"] is False


def test_redis_with_sqlite_is_refused_naming_both_settings(sqlite_url: str) -> None:
    """Several processes cannot share an SQLite file: the settings say what to change."""
    with pytest.raises(ValueError, match=r"NXTLAB_REDIS_URL.*PostgreSQL") as refused:
        settings_for(sqlite_url, redis_url="redis://127.0.0.1:6379/0")
    assert "NXTLAB_DATABASE_URL" in str(refused.value)
