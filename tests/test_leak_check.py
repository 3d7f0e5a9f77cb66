"""The suite's leak check (``tests/support/leaks.py``) against tests that leave things running.

Each leaky test runs in its own pytest process, so what it leaves behind dies with that process
and never reaches the rest of the suite.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

CONFTEST = """
import psutil
import pytest
import threading
import time

pytest_plugins = ["tests.support.leaks"]


@pytest.fixture(scope="session")
def session_thread():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, name="owned-by-the-session", daemon=True)
    thread.start()
    yield thread
    stop.set()


def pytest_unconfigure(config):
    for child in psutil.Process().children(recursive=True):
        child.kill()
"""

LEAKY = """
import asyncio
import socket
import subprocess
import sys
import threading
import time

from hardware.station.agent import StationConfig, run_agent

KEEP = []


def test_thread():
    threading.Thread(target=time.sleep, args=(60,), name="forgotten-worker", daemon=True).start()


def test_task_in_an_open_loop():
    loop = asyncio.new_event_loop()
    KEEP.append(loop.create_task(asyncio.sleep(60), name="forgotten-task"))


def test_child_process():
    KEEP.append(subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]))


def test_listening_socket():
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    KEEP.append(sock)


def test_agent_reconnecting_to_a_stopped_server():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    station = StationConfig(token="t", backoff_initial_s=0.05, backoff_max_s=0.1)
    loop = asyncio.new_event_loop()
    threading.Thread(target=loop.run_forever, name="agents", daemon=True).start()
    asyncio.run_coroutine_threadsafe(run_agent(f"ws://127.0.0.1:{port}", station), loop)
"""

CLEAN = """
import asyncio
import subprocess
import sys
import threading
import time

import pytest


@pytest.fixture
def worker():
    stop = threading.Event()
    thread = threading.Thread(target=stop.wait, daemon=True)
    thread.start()
    yield thread
    stop.set()


def test_uses_a_function_fixture_that_stops_its_thread(worker):
    assert worker.is_alive()


def test_uses_what_a_session_fixture_owns(session_thread):
    assert session_thread.is_alive()


def test_thread_that_stops_soon_after_the_test():
    threading.Thread(target=time.sleep, args=(0.3,), daemon=True).start()


def test_asyncio_run_and_a_waited_process():
    asyncio.run(asyncio.sleep(0.01))
    subprocess.run([sys.executable, "-c", "pass"], check=True)
"""


@pytest.fixture
def inner(pytester: pytest.Pytester, monkeypatch: pytest.MonkeyPatch) -> pytest.Pytester:
    """A pytest project that loads the leak check, with a short grace period."""
    monkeypatch.setenv("PYTHONPATH", str(REPO))
    monkeypatch.setenv("NXTLAB_LEAK_GRACE_S", "1.0")
    pytester.makeconftest(CONFTEST)
    return pytester


def test_each_kind_of_leftover_fails_its_test(inner: pytest.Pytester) -> None:
    """A thread, a task in an open loop, a child, a listening socket and a reconnecting agent
    each fail the teardown of the test that left them, named in the report."""
    inner.makepyfile(test_leaky=LEAKY)
    result = inner.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=5, errors=5)
    text = result.stdout.str()
    for expected in (
        "ERROR at teardown of test_thread",
        "thread 'forgotten-worker' (sleep)",
        "ERROR at teardown of test_task_in_an_open_loop",
        "asyncio task sleep still pending",
        "left open",
        "ERROR at teardown of test_child_process",
        "child process",
        "ERROR at teardown of test_listening_socket",
        "listening socket 127.0.0.1:",
        "ERROR at teardown of test_agent_reconnecting_to_a_stopped_server",
        "asyncio task run_agent still pending",
    ):
        assert expected in text, f"{expected!r} not in the report:\n{text}"


def test_clean_tests_pass(inner: pytest.Pytester) -> None:
    """What a test stops, what stops within the grace period and what a session fixture owns
    are not leaks."""
    inner.makepyfile(test_clean=CLEAN)
    result = inner.runpytest_subprocess("-p", "no:cacheprovider")
    result.assert_outcomes(passed=4)
