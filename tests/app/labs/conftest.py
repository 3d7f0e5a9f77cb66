"""A shared labs API client for tests that only compute (no rows written but the login)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.services import services_of
from tests.conftest import api_token
from tests.support import databases
from tests.support.factories import make_lab
from tests.support.live import settings_for


@dataclass(frozen=True)
class LabsApi:
    """A client on one SQLite lab for the module, and Alice's (team A) bearer headers."""

    client: TestClient
    alice: dict[str, str]


@pytest.fixture(scope="module")
def labs_api(sqlite_factory: databases.SqliteFactory) -> Iterator[LabsApi]:
    """One app per module: pure computations need no fresh database per test."""
    app = create_app(settings_for(sqlite_factory.new()))
    with services_of(app).sessions() as db:
        make_lab(db)
    with TestClient(app) as client:
        yield LabsApi(client, api_token(client, "alice", "pw-alice"))
