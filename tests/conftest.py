"""Fixtures: migrated databases (SQLite always, PostgreSQL when configured), apps, live servers."""

from __future__ import annotations

import asyncio
import random
from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy.orm import Session

from app.core.db import make_engine, make_sessionmaker, transaction
from app.core.security import LOGIN_COST, HashCost, configure_password_hashing
from app.core.settings import Settings
from app.demo import rotate_station_tokens, seed
from app.main import create_app
from app.services import services_of
from hardware.station.agent import StationConfig
from tests.support import databases, redis_keys
from tests.support.factories import Lab, make_lab
from tests.support.live import Agents, LiveServer, serve, settings_for, wait_online

pytest_plugins = ["tests.support.leaks", "pytester"]


@pytest.fixture(scope="session")
def sqlite_factory(tmp_path_factory: pytest.TempPathFactory) -> databases.SqliteFactory:
    """Migrates one SQLite template for the session."""
    return databases.SqliteFactory(tmp_path_factory.mktemp("db"))


@pytest.fixture(scope="session")
def postgres_factory() -> Iterator[databases.PostgresFactory | None]:
    """Migrates one PostgreSQL template for the session, when configured."""
    yield from databases.postgres_factory()


@pytest.fixture(params=["sqlite", "postgres"])
def db_url(
    request: pytest.FixtureRequest,
    sqlite_factory: databases.SqliteFactory,
    postgres_factory: databases.PostgresFactory | None,
) -> Iterator[str]:
    """A fresh migrated database, on SQLite and (when configured) on PostgreSQL."""
    if request.param == "sqlite":
        yield sqlite_factory.new()
        return
    if postgres_factory is None:
        pytest.skip(f"PostgreSQL not configured ({databases.POSTGRES_ENV})")
    url = postgres_factory.new()
    yield url
    postgres_factory.release(url)


@pytest.fixture
def postgres_url(postgres_factory: databases.PostgresFactory | None) -> Iterator[str]:
    """A fresh migrated PostgreSQL database (several processes need one)."""
    if postgres_factory is None:
        pytest.skip(f"PostgreSQL not configured ({databases.POSTGRES_ENV})")
    url = postgres_factory.new()
    yield url
    postgres_factory.release(url)


@pytest.fixture
def lab_db(db_url: str) -> tuple[str, Lab]:
    """A fresh database with a small lab, for tests that serve it themselves (``serve``)."""
    engine = make_engine(db_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    return db_url, lab


@pytest.fixture
def sqlite_url(sqlite_factory: databases.SqliteFactory) -> str:
    """A fresh migrated SQLite database (for tests whose subject is not the database)."""
    return sqlite_factory.new()


@pytest.fixture
def settings(db_url: str, request: pytest.FixtureRequest) -> Settings:
    """Test settings on the parametrized database (argon2 at its minimum cost unless the test is
    marked ``real_password_hashing``)."""
    if request.node.get_closest_marker("real_password_hashing") is not None:
        cost = LOGIN_COST
        return settings_for(
            db_url, password_hash_time_cost=cost.time_cost, password_hash_memory_kib=cost.memory_kib
        )
    return settings_for(db_url)


@pytest.fixture
def app(settings: Settings) -> FastAPI:
    """An application for ``settings``."""
    return create_app(settings)


@pytest.fixture
def lab(app: FastAPI) -> Lab:
    """A small lab in the app's database."""
    with services_of(app).sessions() as db:
        return make_lab(db)


@pytest.fixture
def db(app: FastAPI) -> Iterator[Session]:
    """A session on the app's database."""
    with services_of(app).sessions() as session:
        yield session


@pytest.fixture
def client(app: FastAPI, lab: Lab) -> Iterator[TestClient]:
    """An HTTP client for the app (lifespan running: dispatcher on)."""
    with TestClient(app) as test_client:
        yield test_client


def api_token(client: TestClient, username: str, password: str) -> dict[str, str]:
    """Authorization headers with a fresh API token for ``username``."""
    reply = client.post("/api/v1/auth/token", json={"username": username, "password": password})
    assert reply.status_code == 201, reply.text
    return {"Authorization": f"Bearer {reply.json()['token']}"}


@pytest.fixture
def redis_prefix() -> Iterator[str]:
    """A Redis key prefix of this test's own (its keys are deleted afterwards)."""
    yield from redis_keys.key_prefix()


@pytest.fixture(scope="session")
def live_server_fixture_db(sqlite_factory: databases.SqliteFactory) -> str:
    """The demo's database for the session's live server."""
    return sqlite_factory.new()


@pytest.fixture(scope="session")
def live_server(live_server_fixture_db: str) -> Iterator[LiveServer]:
    """The demo, as ``make run`` serves it: seeded, 15 real-time simulated agents connected."""
    engine = make_engine(live_server_fixture_db)
    with transaction(make_sessionmaker(engine)) as session:
        seed(session)
        tokens = rotate_station_tokens(session)
    engine.dispose()
    with serve(settings_for(live_server_fixture_db)) as server:
        agents = Agents(server.ws_url, [StationConfig(token=t, name=n) for n, t in tokens.items()])
        wait_online(server, len(tokens))
        try:
            yield server
        finally:
            agents.stop()


def _ping_payloads_off_the_global_random() -> None:
    """uvicorn and websockets draw keepalive ping payloads from the global ``random``
    (``random.getrandbits``) in the threads of live servers and agents; such a ping while
    Hypothesis draws an example in the main thread changes the state Hypothesis watches, and it
    fails that test ("Do not use the `random` module inside strategies"). They get a generator
    of their own; nothing of ours draws from the global one (tests/hardware/test_agent.py)."""
    random.getrandbits = random.Random().getrandbits


def pytest_configure(config: pytest.Config) -> None:
    """Hash passwords at argon2's minimum cost from the start, as ``settings_for`` configures
    every test app: factories that write users before an app exists need not pay the login cost
    (tests marked ``real_password_hashing`` get the real one)."""
    _ping_payloads_off_the_global_random()
    configure_password_hashing(HashCost(time_cost=1, memory_kib=8))


def pytest_addoption(parser: pytest.Parser) -> None:
    """``--run-hardware=LINK`` (repeatable) opts in to the tests on a real brick."""
    parser.addoption(
        "--run-hardware",
        action="append",
        default=[],
        metavar="LINK",
        help="run tests/hil/ (real-brick tests) on a brick at LINK: serial:/dev/rfcomm0, "
        "serial:COM5, usb, or tcp://HOST:PORT (a virtual brick, to try the tests)",
    )


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    """Parametrize ``hardware_link`` with every ``--run-hardware`` link (None: skip)."""
    if "hardware_link" in metafunc.fixturenames:
        links = metafunc.config.getoption("--run-hardware") or [None]
        metafunc.parametrize("hardware_link", links, ids=[str(link) for link in links])


@pytest.fixture(autouse=True)
def _no_borrowed_event_loop(request: pytest.FixtureRequest) -> Iterator[None]:
    """Hide Playwright's event loop from the tests that are not browser tests.

    Playwright's sync API keeps its loop marked as running in the main thread from the first
    browser test to the end of the session, so a later ``asyncio.run`` in that worker would
    refuse to start. pytest-xdist may hand a worker other tests after a browser test."""
    if request.node.get_closest_marker("browser") is not None:
        yield
        return
    borrowed = asyncio._get_running_loop()
    asyncio._set_running_loop(None)
    try:
        yield
    finally:
        asyncio._set_running_loop(borrowed)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Run the browser tests last (each worker's share of them after its other tests)."""
    items.sort(key=lambda item: item.get_closest_marker("browser") is not None)
