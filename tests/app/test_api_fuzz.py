"""The whole REST API under a fuzzer (schemathesis), as an instructor and as a student of
another course: no 5xx, only the status codes each operation documents, and bodies and content
types as the OpenAPI document describes them.

The server is ``nxtlab serve`` in its own process (the production warning filters, not
pytest's); a fixed seed and a few examples per operation keep the run the same and short. An
example that revokes the caller's tokens makes the next one mint a fresh token, so it does not
blind the rest.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis import Case
from schemathesis.checks import not_a_server_error
from schemathesis.specs.openapi.checks import (
    content_type_conformance,
    response_schema_conformance,
    status_code_conformance,
)
from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.core.db import make_engine, make_sessionmaker
from app.main import create_app
from app.users import service as users
from app.users.models import User
from tests.support import databases
from tests.support.factories import make_lab
from tests.support.live import settings_for
from tests.support.people import make_people
from tests.support.server_process import ServerProcess, serve_process, server_env

SEED = 20261220
# The suite's run: random examples only. NXTLAB_FUZZ_DEEP=1 adds schemathesis's coverage phase
# (every boundary and every kind of wrong value of every parameter: ~13,000 requests, minutes).
DEEP = os.environ.get("NXTLAB_FUZZ_DEEP") == "1"
EXAMPLES_PER_OPERATION = int(os.environ.get("NXTLAB_FUZZ_EXAMPLES", "20"))
SCHEMA = schemathesis.openapi.from_dict(
    create_app(settings_for("sqlite://")).openapi(),
    config=schemathesis.config.SchemathesisConfig.from_dict(
        {"seed": SEED, "phases": {"coverage": {"enabled": DEEP}}}
    ),
)
CHECKS = [
    not_a_server_error,
    status_code_conformance,
    content_type_conformance,
    response_schema_conformance,
]
FUZZ = settings(
    max_examples=EXAMPLES_PER_OPERATION,
    derandomize=True,
    deadline=None,
    suppress_health_check=list(HealthCheck),
)


class FuzzedLab:
    """The server under the fuzzer and the fuzzing users' API tokens."""

    def __init__(self, server: ServerProcess, sessions: sessionmaker[Session]) -> None:
        self.server = server
        self.sessions = sessions
        self._tokens: dict[str, str] = {}

    def bearer(self, username: str) -> dict[str, str]:
        """``Authorization`` with a token of ``username``'s, minted in the database (so a fuzzed
        password change cannot lock the fuzzer out) and kept until it stops working."""
        if username not in self._tokens:
            with self.sessions() as db:
                user = db.scalars(select(User).where(User.username == username)).one()
                _row, self._tokens[username] = users.create_api_token(db, user=user, name="fuzz")
                db.commit()
        return {"Authorization": f"Bearer {self._tokens[username]}"}

    def forget(self, username: str) -> None:
        """The token was revoked (by a fuzzed call): mint another for the next example."""
        self._tokens.pop(username, None)


@pytest.fixture(scope="module")
def fuzzed_lab(
    sqlite_factory: databases.SqliteFactory, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[FuzzedLab]:
    """Course T (make_lab's) and course U (erin's, see tests/support/people.py) on a server."""
    url = sqlite_factory.new()
    engine = make_engine(url)
    sessions = make_sessionmaker(engine)
    with sessions() as db:
        make_lab(db)
        make_people(db)
    folder = tmp_path_factory.mktemp("fuzzed-server")
    try:
        with serve_process(server_env(url, folder), folder / "server.log") as server:
            yield FuzzedLab(server, sessions)
    finally:
        engine.dispose()


def _fuzz(case: Case[Any], lab: FuzzedLab, username: str) -> None:
    case.headers.update(lab.bearer(username))
    response = case.call(base_url=lab.server.base_url, timeout=60)
    if response.status_code == 401:
        lab.forget(username)
    case.validate_response(response, checks=CHECKS)


# Hypothesis notes any change of the global ``random`` state while it draws a case; another
# thread of this test process may make one (uvicorn and websockets draw their keepalive ping
# payloads from it, e.g. a session-scoped live server's): not this module's strategies.
OTHER_THREADS_RANDOM = pytest.mark.filterwarnings(
    "ignore:Do not use the `random` module inside strategies"
)


@SCHEMA.parametrize()
@OTHER_THREADS_RANDOM
@FUZZ
def test_as_an_instructor(case: Case[Any], fuzzed_lab: FuzzedLab) -> None:
    _fuzz(case, fuzzed_lab, "instructor")


@SCHEMA.parametrize()
@OTHER_THREADS_RANDOM
@FUZZ
def test_as_a_student_of_another_course(case: Case[Any], fuzzed_lab: FuzzedLab) -> None:
    _fuzz(case, fuzzed_lab, "erin")
