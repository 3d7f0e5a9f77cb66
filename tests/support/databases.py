"""Test databases: a migrated SQLite file always, PostgreSQL when NXTLAB_TEST_POSTGRES_URL is set.

Each test that asks for ``db_url`` gets its own freshly migrated database, so tests that commit
(the API, the dispatcher, agents) never see each other's rows.
"""

from __future__ import annotations

import os
import queue
import shutil
import threading
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.exc import DBAPIError
from sqlalchemy.pool import NullPool

from app.core.migrate import upgrade

POSTGRES_ENV = "NXTLAB_TEST_POSTGRES_URL"


def postgres_admin_url() -> str | None:
    """The PostgreSQL URL given to the suite, or None; in CI its absence is a failure."""
    url = os.environ.get(POSTGRES_ENV)
    if not url and os.environ.get("CI"):
        pytest.fail(f"CI is set but {POSTGRES_ENV} is not: PostgreSQL tests cannot run")
    return url


class PostgresFactory:
    """Creates databases from a migrated template (``CREATE DATABASE … TEMPLATE``).

    Names carry a random part, so pytest-xdist workers (each with its own factory) never meet.
    ``DROP DATABASE`` waits for the disk (0.1–0.5 s, more on a busy machine): a test hands its
    database back with :meth:`release` and one background thread drops it while the suite goes
    on; :meth:`drop_all` waits for what is left."""

    def __init__(self, admin_url: str) -> None:
        self.admin_url = admin_url
        self.template = f"nxtlab_tpl_{uuid.uuid4().hex[:8]}"
        self._engine = create_engine(admin_url, isolation_level="AUTOCOMMIT", poolclass=NullPool)
        self._admin = self._engine.connect()
        self._admin.execute(text(f'CREATE DATABASE "{self.template}"'))
        upgrade(self._url_for(self.template))
        self._to_drop: queue.Queue[str | None] = queue.Queue()
        self._failed: list[str] = []
        self._dropper = threading.Thread(target=self._drop_forever, name="pg-dropper", daemon=True)
        self._dropper.start()

    def _url_for(self, name: str) -> str:
        return make_url(self.admin_url).set(database=name).render_as_string(hide_password=False)

    def new(self) -> str:
        """A fresh migrated database's URL."""
        name = f"nxtlab_t_{uuid.uuid4().hex[:10]}"
        self._admin.execute(text(f'CREATE DATABASE "{name}" TEMPLATE "{self.template}"'))
        return self._url_for(name)

    def drop_now(self, url: str) -> None:
        """Drop ``url``'s database at once, under whoever uses it (a server losing its
        database)."""
        name = make_url(url).database
        self._admin.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))

    def release(self, url: str) -> None:
        """The test that had ``url`` is over: drop its database in the background."""
        self._to_drop.put(make_url(url).database)

    def _drop_forever(self) -> None:
        with self._engine.connect() as conn:
            while (name := self._to_drop.get()) is not None:
                try:
                    conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
                except DBAPIError:
                    self._failed.append(name)  # retried by drop_all, on the admin connection

    def drop_all(self) -> None:
        """Drop what is still queued and the template; close the admin connections."""
        self._to_drop.put(None)
        self._dropper.join()
        try:
            for name in [*self._failed, self.template]:
                self._admin.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        finally:
            self._admin.close()
            self._engine.dispose()


class SqliteFactory:
    """Copies a migrated SQLite file for each test."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.template = folder / "template.db"
        upgrade(f"sqlite:///{self.template}")

    def new(self) -> str:
        """A fresh migrated database's URL."""
        path = self.folder / f"{uuid.uuid4().hex[:10]}.db"
        shutil.copyfile(self.template, path)
        return f"sqlite:///{path}"


def postgres_factory() -> Iterator[PostgresFactory | None]:
    """Session-scoped generator behind the ``postgres_factory`` fixture."""
    admin = postgres_admin_url()
    if admin is None:
        yield None
        return
    factory = PostgresFactory(admin)
    try:
        yield factory
    finally:
        factory.drop_all()
