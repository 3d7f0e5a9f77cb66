"""Fixtures of the worksheet tests."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from tests.app.worksheets.support import Cast, make_cast


@pytest.fixture
def cast(app: FastAPI, client: TestClient) -> Cast:
    """Course T's students and staff, with bearer headers."""
    return make_cast(app, client)
