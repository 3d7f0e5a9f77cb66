"""A pytest plugin that fails the test which leaves something running.

After each test's teardown it looks for what the test started and did not stop: threads, asyncio
tasks still pending (in any event loop, also one running in another thread), event loops left
open, child processes and listening sockets. What a broader-scoped fixture (a session's live
server, a module's app) starts while it is set up belongs to that fixture and is allowed for as
long as it lives. Things that are merely slow to stop get a generous grace period, so a loaded
machine does not turn clean tests into failures; what is still there after it fails the test's
teardown with a list naming each leftover.

Registered by ``tests/conftest.py``; ``tests/test_leak_check.py`` runs it against leaky tests.
"""

from __future__ import annotations

import asyncio
import asyncio.base_events
import os
import threading
import time
import weakref
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

import psutil
import pytest

GRACE_ENV = "NXTLAB_LEAK_GRACE_S"
GRACE_S = float(os.environ.get(GRACE_ENV, "15"))
_POLL_S = 0.02

_loops: weakref.WeakSet[asyncio.AbstractEventLoop] = weakref.WeakSet()
_original_init = asyncio.base_events.BaseEventLoop.__init__


def _tracking_init(self: asyncio.base_events.BaseEventLoop) -> None:
    _original_init(self)
    _loops.add(self)


asyncio.base_events.BaseEventLoop.__init__ = _tracking_init  # type: ignore[method-assign,assignment]


def _pending_tasks(loop: asyncio.AbstractEventLoop) -> set[asyncio.Task[Any]]:
    for _ in range(100):  # the loop's thread may add a task while we copy its set
        try:
            return set(asyncio.all_tasks(loop))
        except RuntimeError:
            continue
    return set()


@dataclass
class Snapshot:
    """What is running at one moment, by identity (threads, loops, tasks) or by number."""

    threads: set[threading.Thread] = field(default_factory=set)
    loops: set[asyncio.AbstractEventLoop] = field(default_factory=set)
    tasks: set[asyncio.Task[Any]] = field(default_factory=set)
    children: set[int] = field(default_factory=set)
    listening: set[tuple[str, int]] = field(default_factory=set)

    @classmethod
    def take(cls) -> Snapshot:
        """The threads, open loops, pending tasks, live children and listening sockets now."""
        loops = {loop for loop in list(_loops) if not loop.is_closed()}
        tasks: set[asyncio.Task[Any]] = set()
        for loop in list(_loops):
            tasks |= _pending_tasks(loop)
        me = psutil.Process()
        children = {c.pid for c in me.children() if _alive(c)}
        listening = {
            (c.laddr.ip, c.laddr.port)
            for c in me.net_connections(kind="inet")
            if c.status == psutil.CONN_LISTEN
        }
        alive = {t for t in threading.enumerate() if t.is_alive()}
        return cls(alive, loops, tasks, children, listening)

    def __or__(self, other: Snapshot) -> Snapshot:
        return Snapshot(
            self.threads | other.threads,
            self.loops | other.loops,
            self.tasks | other.tasks,
            self.children | other.children,
            self.listening | other.listening,
        )

    def minus(self, other: Snapshot) -> Snapshot:
        """What is in this snapshot and not in ``other``."""
        return Snapshot(
            self.threads - other.threads,
            self.loops - other.loops,
            self.tasks - other.tasks,
            self.children - other.children,
            self.listening - other.listening,
        )

    def describe(self) -> list[str]:
        """One line per leftover, naming it as a reader can find it in the code."""
        lines = [f"thread {t.name!r} ({_target(t)})" for t in self.threads]
        lines += [f"event loop {loop!r} left open" for loop in self.loops]
        lines += [f"asyncio task {_coro_name(t)} still pending" for t in self.tasks]
        lines += [f"child process {pid} ({_cmdline(pid)})" for pid in sorted(self.children)]
        lines += [f"listening socket {ip}:{port}" for ip, port in sorted(self.listening)]
        return lines


def _alive(child: psutil.Process) -> bool:
    try:
        return child.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


def _target(thread: threading.Thread) -> str:
    target: Callable[..., Any] | None = getattr(thread, "_target", None)
    if target is None:
        return type(thread).__qualname__
    return getattr(target, "__qualname__", repr(target))


def _coro_name(task: asyncio.Task[Any]) -> str:
    coro = task.get_coro()
    return getattr(coro, "__qualname__", repr(coro))


def _cmdline(pid: int) -> str:
    try:
        return " ".join(psutil.Process(pid).cmdline())[:160]
    except psutil.Error:
        return "gone"


class LeakCheck:
    """The plugin's state: what broader fixtures own, and what was there before each test."""

    def __init__(self) -> None:
        self.owned = Snapshot()  # started by non-function-scoped fixtures
        self.before: dict[str, Snapshot] = {}

    @pytest.hookimpl(wrapper=True)
    def pytest_fixture_setup(
        self, fixturedef: pytest.FixtureDef[Any], request: pytest.FixtureRequest
    ) -> Generator[None, Any, Any]:
        """Resources a session, package, module or class fixture starts belong to it."""
        if fixturedef.scope == "function":
            return (yield)
        before = Snapshot.take()
        try:
            return (yield)
        finally:
            self.owned = self.owned | Snapshot.take().minus(before)

    @pytest.hookimpl(tryfirst=True)
    def pytest_runtest_setup(self, item: pytest.Item) -> None:
        """Remember what was running before the test's own fixtures started."""
        self.before[item.nodeid] = Snapshot.take()

    @pytest.hookimpl(wrapper=True)
    def pytest_runtest_teardown(
        self, item: pytest.Item, nextitem: pytest.Item | None
    ) -> Generator[None, None, None]:
        """After teardown: fail the test if anything it started is still running."""
        result = yield
        before = self.before.pop(item.nodeid, Snapshot())
        if item.get_closest_marker("leaks_allowed") is None:
            leftovers = self._wait_for_leftovers(before)
            if leftovers:
                listed = "\n  ".join(leftovers)
                pytest.fail(
                    f"the test left {len(leftovers)} thing(s) running:\n  {listed}",
                    pytrace=False,
                )
        return result

    def _wait_for_leftovers(self, before: Snapshot) -> list[str]:
        deadline = time.monotonic() + GRACE_S
        while True:
            leftovers = self._not_owned(Snapshot.take().minus(before | self.owned))
            if not leftovers.describe() or time.monotonic() > deadline:
                return leftovers.describe()
            time.sleep(_POLL_S)

    def _not_owned(self, leftovers: Snapshot) -> Snapshot:
        """Drop what runs on behalf of an event loop a broader fixture owns: its tasks come and
        go with its services (a dispatcher's timed waits), its thread pools keep idle workers."""
        loops = self.owned.loops
        pools = set().union(*(_pool_threads(loop) for loop in loops)) if loops else set()
        leftovers.tasks = {t for t in leftovers.tasks if t.get_loop() not in loops}
        leftovers.threads = {
            t for t in leftovers.threads if t not in pools and getattr(t, "loop", None) not in loops
        }  # AnyIO's worker threads carry their loop as ``loop``
        return leftovers


def _pool_threads(loop: asyncio.AbstractEventLoop) -> set[threading.Thread]:
    """The idle-or-busy workers of ``loop``'s default executor (``asyncio.to_thread``)."""
    executor = getattr(loop, "_default_executor", None)
    return set(getattr(executor, "_threads", ()))


def pytest_configure(config: pytest.Config) -> None:
    """Register the check and its opt-out marker."""
    config.addinivalue_line(
        "markers", "leaks_allowed: skip the leak check (only for the leak check's own tests)"
    )
    config.pluginmanager.register(LeakCheck(), "nxtlab-leak-check")
