"""Fixtures of the cluster tests: fresh PostgreSQL databases for several processes, and the
three-process cluster the ``test_three_processes*`` modules share."""

from __future__ import annotations

from collections.abc import Generator, Iterator
from pathlib import Path

import pytest

from tests.support import databases, redis_keys
from tests.support.cluster import Cluster, LabApi, running_cluster, seed_lab
from tests.support.redis_keys import redis_url


def _fresh(factory: databases.PostgresFactory | None) -> Iterator[str]:
    if factory is None:
        pytest.skip(f"PostgreSQL not configured ({databases.POSTGRES_ENV})")
    url = factory.new()
    yield url
    factory.release(url)


@pytest.fixture(scope="package")
def package_postgres_url(postgres_factory: databases.PostgresFactory | None) -> Iterator[str]:
    """A fresh migrated PostgreSQL database for the three-process modules."""
    yield from _fresh(postgres_factory)


@pytest.fixture(scope="package")
def package_redis_prefix() -> Iterator[str]:
    """A Redis key prefix of the three-process modules' own (deleted afterwards)."""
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


@pytest.fixture(scope="package")
def lab_cluster(
    package_postgres_url: str, package_redis_prefix: str, tmp_path_factory: pytest.TempPathFactory
) -> Iterator[Cluster]:
    """Processes a, b and c (one twin at a time in the whole lab), stations S01…S11, shared by
    the three-process modules (each test has stations of its own)."""
    lab = seed_lab(package_postgres_url, n_stations=11)
    folder: Path = tmp_path_factory.mktemp("cluster")
    with running_cluster(
        package_postgres_url,
        lab,
        folder,
        redis_url=redis_url(),
        redis_prefix=package_redis_prefix,
        env={"NXTLAB_TWIN_MAX_CONCURRENT": "1"},
    ) as cluster:
        yield cluster


@pytest.fixture(scope="package")
def api(lab_cluster: Cluster) -> LabApi:
    """alice's and the instructor's REST calls on any process."""
    return LabApi(lab_cluster)
