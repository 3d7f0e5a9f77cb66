"""Fixtures of the cluster tests: fresh PostgreSQL databases for several processes."""

from __future__ import annotations

from collections.abc import Generator, Iterator

import pytest

from tests.support import databases, redis_keys
from tests.support.cluster import Cluster


def _fresh(factory: databases.PostgresFactory | None) -> Iterator[str]:
    if factory is None:
        pytest.skip(f"PostgreSQL not configured ({databases.POSTGRES_ENV})")
    url = factory.new()
    yield url
    factory.release(url)


@pytest.fixture(scope="module")
def module_postgres_url(postgres_factory: databases.PostgresFactory | None) -> Iterator[str]:
    """A fresh migrated PostgreSQL database for this module's tests."""
    yield from _fresh(postgres_factory)


@pytest.fixture(scope="module")
def module_redis_prefix() -> Iterator[str]:
    """A Redis key prefix of this module's own (its keys are deleted afterwards)."""
    yield from redis_keys.key_prefix()


LOG_SIZES = pytest.StashKey[dict[int, dict[str, int]]]()


def _clusters(item: pytest.Item) -> list[Cluster]:
    found = getattr(item, "funcargs", {}).values()
    return [value for value in found if isinstance(value, Cluster)]


@pytest.hookimpl(wrapper=True)
def pytest_runtest_call(item: pytest.Item) -> Generator[None, None, None]:
    """Remember how long the servers' logs were when the test began."""
    item.stash[LOG_SIZES] = {id(c): c.log_sizes() for c in _clusters(item)}
    return (yield)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    """A failed test's report shows what the servers logged during it."""
    report = yield
    if report.when == "call" and report.failed:
        sizes = item.stash.get(LOG_SIZES, {})
        for cluster in _clusters(item):
            text = cluster.logs_since(sizes.get(id(cluster), {}))
            if text:
                report.sections.append(("nxtlab serve logs", text))
    return report
