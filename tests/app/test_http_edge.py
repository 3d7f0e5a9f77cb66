"""Request bodies at the edge: refused with 413 before parsing or authentication (attack tests)."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable, Iterator

import httpx
import psutil
import pytest
from fastapi.testclient import TestClient

from app.core.limits import DEFAULT_MAX_BODY_BYTES
from tests.support.live import LiveServer, serve, settings_for

MB = 1024 * 1024
ATTACK_BYTES = 50 * MB
# Parsed, 50 MB of JSON numbers is hundreds of MB; refused, it is a few 64 kB reads at a time.
RSS_BOUND = 25 * MB


@pytest.fixture
def server(sqlite_url: str) -> Iterator[LiveServer]:
    """A live server on a fresh database."""
    with serve(settings_for(sqlite_url)) as live:
        yield live


class PeakRss:
    """The largest resident set size of this process (the server's too) while the block runs."""

    def __init__(self) -> None:
        self._process = psutil.Process()
        self.before = self._process.memory_info().rss
        self.peak = self.before
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, name="peak-rss")

    def _sample(self) -> None:
        while not self._stop.wait(0.005):
            self.peak = max(self.peak, self._process.memory_info().rss)

    def __enter__(self) -> PeakRss:
        self._thread.start()
        return self

    def __exit__(self, *_exc: object) -> None:
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self._process.memory_info().rss)


def _json_numbers(total_bytes: int, meanwhile: Callable[[], None]) -> Iterator[bytes]:
    """A JSON array of zeros, streamed (chunked, no Content-Length); ``meanwhile`` runs once
    when 8 MB are sent, while the upload is still going on."""
    chunk = b"0," * 32 * 1024
    yield b"["
    for sent in range(0, total_bytes, len(chunk)):
        if sent == 8 * MB:
            meanwhile()
        yield chunk
    yield b"0]"


def test_a_streamed_50_mb_body_without_credentials_is_refused_unread(server: LiveServer) -> None:
    """50 MB of JSON streamed to an API route with no credentials: 413 naming the limit, the
    server's memory stays put, and another client is served while the upload goes on."""
    others: list[int] = []

    def another_client() -> None:
        others.append(httpx.get(f"{server.base_url}/login", timeout=30).status_code)

    with PeakRss() as rss, httpx.Client(timeout=60) as client:
        body = _json_numbers(ATTACK_BYTES, another_client)
        reply = client.post(
            f"{server.base_url}/api/v1/runs",
            content=body,
            headers={"Content-Type": "application/json"},
        )
    assert reply.status_code == 413, reply.text[:200]
    assert reply.json()["max_bytes"] == DEFAULT_MAX_BODY_BYTES
    assert str(DEFAULT_MAX_BODY_BYTES) in reply.json()["detail"]
    assert others == [200]
    grown = rss.peak - rss.before
    assert grown < RSS_BOUND, f"the server grew by {grown / MB:.0f} MB"


def _raw_exchange(server: LiveServer, head: bytes) -> bytes:
    """Send only ``head`` (request line and headers, no body); the reply's bytes so far."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=10) as sock:
        sock.sendall(head)
        reply = b""
        while b"\r\n\r\n" not in reply:
            data = sock.recv(65536)
            if not data:
                break
            reply += data
        return reply


def test_an_oversized_content_length_is_refused_before_the_body_is_sent(
    server: LiveServer,
) -> None:
    """A declared 50 MB body is refused at once: the 413 comes back before any body byte."""
    head = (
        b"POST /api/v1/auth/token HTTP/1.1\r\nHost: 127.0.0.1\r\n"
        b"Content-Type: application/json\r\nContent-Length: %d\r\n\r\n" % ATTACK_BYTES
    )
    reply = _raw_exchange(server, head)
    assert reply.startswith(b"HTTP/1.1 413 "), reply[:100]


def test_the_class_list_import_and_fits_take_more_than_a_form(client: TestClient) -> None:
    """Per-route caps: a 1.5 MB class list or a 12 MB fit upload reach the route (401 here,
    no credentials); a 1.5 MB JSON form elsewhere, or a 3 MB class list, do not."""
    large_form = b"x" * (3 * MB // 2)
    assert client.post("/api/v1/courses/1/import", content=large_form).status_code == 401
    assert client.post("/api/v1/fits", content=b"x" * (12 * MB)).status_code == 401
    refused = client.post("/api/v1/runs", content=large_form)
    assert refused.status_code == 413
    assert refused.json()["code"] == "body_too_large"
    too_large = client.post("/api/v1/courses/1/import", content=b"x" * (3 * MB))
    assert too_large.status_code == 413 and too_large.json()["max_bytes"] == 2 * MB
