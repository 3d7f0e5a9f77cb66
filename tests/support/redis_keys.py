"""Redis for the tests: the server at ``NXTLAB_TEST_REDIS_URL`` (``.ci/run`` sets it), and a key
prefix of each test's own, so tests in parallel workers never see each other's keys."""

from __future__ import annotations

import os
import uuid
from collections.abc import Iterator

import pytest
import redis

ENV = "NXTLAB_TEST_REDIS_URL"


def redis_url() -> str:
    """The test Redis's URL; skips the test without one (fails it in CI)."""
    url = os.environ.get(ENV)
    if not url:
        message = f"{ENV} is not set (e.g. redis://127.0.0.1:6379/0)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return url


def key_prefix() -> Iterator[str]:
    """Generator behind the ``redis_prefix`` fixture: a fresh prefix, its keys deleted after."""
    prefix = f"nxtlab-test:{uuid.uuid4().hex[:12]}:"
    yield prefix
    client = redis.Redis.from_url(redis_url())
    try:
        keys = list(client.scan_iter(match=f"{prefix}*", count=1000))
        if keys:
            client.delete(*keys)
    finally:
        client.close()
