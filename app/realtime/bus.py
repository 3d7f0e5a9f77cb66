"""The event bus between the server's parts and, with Redis, between its processes.

Two kinds of subject, both addressed by a string name:

- a **channel** (``publish`` / ``subscribe``): fire-and-forget messages to whoever listens now
  (a station's control requests, the stations' and the wall's changes, the dispatcher's
  wake-up). ``publish`` returns how many subscribers received the message, so a station's
  channel with no listener means no process holds that station's agent.
- a **stream** (``append`` / ``follow`` / ``retire``): an ordered log a follower reads from its
  first entry, then live (a run's frames, status messages and end, so a viewer who joins late on
  any process gets the samples so far). A retired stream disappears ``ttl_s`` after its end.

Handlers are plain callables run in the bus owner's event loop, in publication order per
subject; they must not block (hand the work to a queue, as the hub's viewers do).

``LocalBus`` (this module) serves one process and needs nothing; ``app.realtime.redis_bus``
serves several through Redis. Both pass ``tests/app/test_bus.py``.
"""

from __future__ import annotations

import asyncio
import logging
from abc import ABC, abstractmethod
from collections import defaultdict
from collections.abc import Awaitable, Callable

log = logging.getLogger(__name__)

Handler = Callable[[bytes], None]
Unsubscribe = Callable[[], Awaitable[None]]


class EventBus(ABC):
    """What every bus offers (see the module's docstring)."""

    @abstractmethod
    async def start(self) -> None:
        """Connect (a no-op in one process)."""

    @abstractmethod
    async def stop(self) -> None:
        """Stop delivering and disconnect."""

    @abstractmethod
    async def publish(self, channel: str, message: bytes) -> int:
        """Send ``message`` to the channel's current subscribers; how many received it (0 when
        the bus cannot be reached: the failure is logged, never raised)."""

    @abstractmethod
    async def subscribe(self, channel: str, handler: Handler) -> Unsubscribe:
        """Call ``handler`` with every message published on ``channel`` from now on."""

    @abstractmethod
    async def append(self, stream: str, message: bytes) -> None:
        """Add ``message`` at the end of ``stream`` (created on first use)."""

    async def append_many(self, entries: list[tuple[str, bytes]]) -> None:
        """:meth:`append` each ``(stream, message)`` in order (Redis: in one round trip)."""
        for stream, message in entries:
            await self.append(stream, message)

    @abstractmethod
    async def follow(self, stream: str, handler: Handler) -> Unsubscribe:
        """Call ``handler`` with each entry of ``stream``: those so far, then every later one,
        each once and in order."""

    @abstractmethod
    async def retire(self, stream: str, ttl_s: float) -> None:
        """The stream is complete: forget it ``ttl_s`` [s] from now (followers keep reading
        until then)."""

    @abstractmethod
    async def discard(self, stream: str) -> None:
        """Forget ``stream`` now (a run that starts over: its old entries must not be read)."""

    @abstractmethod
    async def read(self, stream: str) -> list[bytes]:
        """The entries of ``stream`` so far ([] when it does not exist or cannot be read)."""

    @abstractmethod
    async def ping(self) -> bool:
        """Whether the bus can be reached now."""

    def on_connection(self, listener: Callable[[bool], None]) -> None:  # noqa: B027
        """Call ``listener(connected)`` whenever the bus loses or regains its connection (an
        in-process bus never does)."""


def _call(handler: Handler, message: bytes) -> None:
    try:
        handler(message)
    except Exception:
        log.exception("bus handler %r failed", handler)


class LocalBus(EventBus):
    """The bus of a single process: dictionaries of handlers and lists of entries."""

    def __init__(self) -> None:
        self._channels: defaultdict[str, list[Handler]] = defaultdict(list)
        self._streams: dict[str, list[bytes]] = {}
        self._followers: defaultdict[str, list[Handler]] = defaultdict(list)
        self._expiries: dict[str, asyncio.TimerHandle] = {}

    async def start(self) -> None:
        return

    async def stop(self) -> None:
        for timer in self._expiries.values():
            timer.cancel()
        self._expiries.clear()

    async def publish(self, channel: str, message: bytes) -> int:
        handlers = list(self._channels.get(channel, ()))
        for handler in handlers:
            _call(handler, message)
        return len(handlers)

    async def subscribe(self, channel: str, handler: Handler) -> Unsubscribe:
        self._channels[channel].append(handler)

        async def unsubscribe() -> None:
            _discard(self._channels, channel, handler)

        return unsubscribe

    async def append(self, stream: str, message: bytes) -> None:
        self._streams.setdefault(stream, []).append(message)
        for handler in list(self._followers.get(stream, ())):
            _call(handler, message)

    async def follow(self, stream: str, handler: Handler) -> Unsubscribe:
        for message in list(self._streams.get(stream, ())):
            _call(handler, message)
        self._followers[stream].append(handler)

        async def unfollow() -> None:
            _discard(self._followers, stream, handler)

        return unfollow

    async def retire(self, stream: str, ttl_s: float) -> None:
        old = self._expiries.pop(stream, None)
        if old is not None:
            old.cancel()
        loop = asyncio.get_running_loop()
        self._expiries[stream] = loop.call_later(ttl_s, self._forget, stream)

    def _forget(self, stream: str) -> None:
        self._expiries.pop(stream, None)
        self._streams.pop(stream, None)

    async def discard(self, stream: str) -> None:
        timer = self._expiries.pop(stream, None)
        if timer is not None:
            timer.cancel()
        self._streams.pop(stream, None)

    async def read(self, stream: str) -> list[bytes]:
        return list(self._streams.get(stream, ()))

    async def ping(self) -> bool:
        return True


def _discard(table: defaultdict[str, list[Handler]], name: str, handler: Handler) -> None:
    handlers = table.get(name)
    if handlers is not None and handler in handlers:
        handlers.remove(handler)
        if not handlers:
            del table[name]
