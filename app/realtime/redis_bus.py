"""The event bus over Redis, for several server processes (``NXTLAB_REDIS_URL``).

Channels are Redis pub/sub channels; streams are Redis streams (``XADD``), one entry per
message under the field ``m``, followed by one blocking ``XREAD`` loop per process over every
stream some handler of the process follows. Every key starts with ``prefix`` (``nxtlab:`` by
default), so one Redis may serve several labs, or every test its own.

When Redis goes away the processes keep serving: publishing and appending log a warning and
drop the message (``publish`` answers 0 receivers), the readers retry with a growing pause,
subscribe again and continue every stream after the last entry they delivered; ``connected``
says which state the bus is in (shown by ``/healthz``).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import os
import socket
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from redis.asyncio import Redis
from redis.asyncio.client import PubSub
from redis.asyncio.retry import Retry
from redis.backoff import ExponentialBackoff
from redis.exceptions import ConnectionError as RedisConnectionError
from redis.exceptions import RedisError
from redis.exceptions import TimeoutError as RedisTimeoutError

from app.realtime.bus import EventBus, Handler, Unsubscribe, _call

log = logging.getLogger(__name__)
FIELD = b"m"
MAX_STREAM_ENTRIES = 200_000  # a 120 s run at 1 ms in 10 ms frames is 12,000
RETRY_S = (0.1, 0.2, 0.5, 1.0, 2.0)


def _entry_id(raw: bytes | str) -> tuple[int, int]:
    text = raw.decode() if isinstance(raw, bytes) else raw
    ms, _, seq = text.partition("-")
    return int(ms), int(seq or 0)


@dataclass
class _Follow:
    """One followed stream in this process: the last entry delivered and its handlers."""

    last_id: bytes = b"0-0"
    handlers: list[Handler] = field(default_factory=list)
    ready: bool = False
    """The first follower has read the stream so far; the XREAD loop takes it from here."""


class RedisBus(EventBus):
    """:class:`~app.realtime.bus.EventBus` over the Redis at ``url``."""

    def __init__(
        self, url: str, *, prefix: str = "nxtlab:", name: str | None = None, block_ms: int = 100
    ) -> None:
        self.url = url
        self.prefix = prefix
        self.name = name or f"nxtlab-{socket.gethostname()}-{os.getpid()}"
        """The connections' ``CLIENT SETNAME`` (``redis-cli client list`` shows who is who)."""
        self.block_ms = block_ms
        self.connected = False
        self._redis: Redis | None = None
        self._reader: Redis | None = None
        self._pubsub: PubSub | None = None
        self._handlers: dict[bytes, list[Handler]] = {}
        self._follows: dict[bytes, _Follow] = {}
        self._follows_changed = asyncio.Event()
        self._tasks: list[asyncio.Task[None]] = []
        self._stopping = False
        self._listeners: list[Callable[[bool], None]] = []

    def _key(self, name: str) -> bytes:
        return (self.prefix + name).encode()

    @property
    def _db(self) -> Redis:
        assert self._redis is not None, "RedisBus.start() was not awaited"
        return self._redis

    async def start(self) -> None:
        # A command that meets a dropped connection is retried on a new one (a Redis restart).
        retry: dict[str, Any] = {
            "retry": Retry(ExponentialBackoff(cap=1.0, base=0.05), retries=3),
            "retry_on_error": [RedisConnectionError, RedisTimeoutError],
        }
        self._redis = Redis.from_url(self.url, client_name=self.name, **retry)
        self._reader = Redis.from_url(self.url, client_name=self.name, **retry)
        try:
            await self._db.ping()
            self.connected = True
        except RedisError as err:
            log.warning("event bus: Redis at %s unreachable (%s); retrying", self.url, err)
        self._pubsub = self._db.pubsub()
        self._tasks = [
            asyncio.create_task(self._listen(), name="redis-bus-listen"),
            asyncio.create_task(self._read_streams(), name="redis-bus-streams"),
        ]

    async def stop(self) -> None:
        self._stopping = True
        for task in self._tasks:
            # redis-py may turn a cancellation that meets its own read timeout into a plain
            # timeout (asyncio.timeout in Python 3.11): cancel until the task has really ended.
            while not task.done():
                task.cancel()
                await asyncio.wait([task], timeout=0.1)
        self._tasks = []
        if self._pubsub is not None:
            with contextlib.suppress(RedisError, OSError):
                await self._pubsub.aclose()  # type: ignore[no-untyped-call]
        for client in (self._reader, self._redis):
            if client is not None:
                with contextlib.suppress(RedisError, OSError):
                    await client.aclose()

    def on_connection(self, listener: Callable[[bool], None]) -> None:
        self._listeners.append(listener)

    def _lost(self, what: str, err: BaseException) -> None:
        if self.connected:
            log.warning("event bus: lost Redis during %s (%s); retrying", what, err)
            self.connected = False
            self._tell(False)

    def _back(self) -> None:
        if not self.connected:
            log.info("event bus: Redis is back")
            self.connected = True
            self._tell(True)

    def _tell(self, connected: bool) -> None:
        for listener in list(self._listeners):
            try:
                listener(connected)
            except Exception:
                log.exception("event bus: connection listener %r failed", listener)

    async def publish(self, channel: str, message: bytes) -> int:
        try:
            receivers = int(await self._db.publish(self._key(channel), message))
        except RedisError as err:
            self._lost(f"publish to {channel}", err)
            return 0
        self._back()
        return receivers

    async def subscribe(self, channel: str, handler: Handler) -> Unsubscribe:
        key = self._key(channel)
        handlers = self._handlers.setdefault(key, [])
        handlers.append(handler)
        if len(handlers) == 1:
            await self._pubsub_call("subscribe", key)

        async def unsubscribe() -> None:
            current = self._handlers.get(key, [])
            if handler in current:
                current.remove(handler)
            if not current and key in self._handlers:
                del self._handlers[key]
                await self._pubsub_call("unsubscribe", key)

        return unsubscribe

    async def _pubsub_call(self, command: str, key: bytes) -> None:
        assert self._pubsub is not None, "RedisBus.start() was not awaited"
        try:
            await getattr(self._pubsub, command)(key)
        except RedisError as err:  # the listener subscribes again when Redis is back
            self._lost(command, err)

    async def _listen(self) -> None:
        """Deliver pub/sub messages; after a lost connection, subscribe everything again."""
        attempt = 0
        while not self._stopping:
            assert self._pubsub is not None
            try:
                if not self._handlers:
                    await asyncio.sleep(0.05)
                    continue
                if not self._pubsub.subscribed:
                    await self._pubsub.subscribe(*self._handlers)
                message = await self._pubsub.get_message(
                    ignore_subscribe_messages=True, timeout=1.0
                )
                attempt = 0
                self._back()
            except (RedisError, OSError) as err:
                self._lost("listening", err)
                await asyncio.sleep(RETRY_S[min(attempt, len(RETRY_S) - 1)])
                attempt += 1
                await self._renew_pubsub()
                continue
            if message is not None and message.get("type") == "message":
                self._deliver(message)

    def _deliver(self, message: dict[str, Any]) -> None:
        for handler in list(self._handlers.get(message["channel"], ())):
            _call(handler, message["data"])

    async def _renew_pubsub(self) -> None:
        if self._pubsub is not None:
            with contextlib.suppress(RedisError, OSError):
                await self._pubsub.aclose()  # type: ignore[no-untyped-call]
        self._pubsub = self._db.pubsub()

    async def append(self, stream: str, message: bytes) -> None:
        try:
            await self._db.xadd(
                self._key(stream), {FIELD: message}, maxlen=MAX_STREAM_ENTRIES, approximate=True
            )
        except RedisError as err:
            self._lost(f"append to {stream}", err)
            return
        self._back()

    async def append_many(self, entries: list[tuple[str, bytes]]) -> None:
        try:
            async with self._db.pipeline(transaction=False) as pipe:
                for stream, message in entries:
                    pipe.xadd(
                        self._key(stream),
                        {FIELD: message},
                        maxlen=MAX_STREAM_ENTRIES,
                        approximate=True,
                    )
                await pipe.execute()
        except RedisError as err:
            self._lost(f"appending {len(entries)} entries", err)
            return
        self._back()

    async def follow(self, stream: str, handler: Handler) -> Unsubscribe:
        key = self._key(stream)
        follow = self._follows.get(key)
        if follow is None:  # the process's first follower reads the stream so far
            follow = self._follows[key] = _Follow(handlers=[handler])
            entries = await self._range(key, b"-")
            for entry_id, fields in entries:  # no await in here: nobody joins mid-delivery
                follow.last_id = entry_id
                for each in list(follow.handlers):
                    _call(each, fields[FIELD])
            follow.ready = True
            self._follows_changed.set()
        elif not follow.ready:  # the first follower is still reading: it delivers to us too
            follow.handlers.append(handler)
        else:
            await self._catch_up(key, follow, handler)
            follow.handlers.append(handler)

        async def unfollow() -> None:
            current = self._follows.get(key)
            if current is not None and handler in current.handlers:
                current.handlers.remove(handler)
                if not current.handlers:
                    del self._follows[key]

        return unfollow

    async def _catch_up(self, key: bytes, follow: _Follow, handler: Handler) -> None:
        """Give a second follower in this process what the first already got: every entry up
        to ``follow.last_id``, which may move on while we read."""
        start: bytes = b"-"
        while True:
            wanted = follow.last_id
            if wanted == b"0-0":
                return
            for entry_id, fields in await self._range(key, start, wanted):
                _call(handler, fields[FIELD])
                start = b"(" + entry_id
            if follow.last_id == wanted:
                return

    async def _range(self, key: bytes, start: bytes, end: bytes = b"+") -> list[Any]:
        try:
            entries: Any = await self._db.xrange(key, start, end)
        except RedisError as err:
            self._lost("reading a stream", err)
            return []
        return list(entries or [])

    async def _read_streams(self) -> None:
        """One blocking XREAD over every followed stream, from each one's last entry."""
        attempt = 0
        assert self._reader is not None
        while not self._stopping:
            if not self._follows:
                self._follows_changed.clear()
                await self._follows_changed.wait()
                continue
            wanted = {key: f.last_id for key, f in self._follows.items() if f.ready}
            if not wanted:
                self._follows_changed.clear()
                await self._follows_changed.wait()
                continue
            try:
                streams: dict[Any, Any] = dict(wanted)
                reply: Any = await self._reader.xread(streams, count=1000, block=self.block_ms)
                attempt = 0
            except (RedisError, OSError) as err:
                self._lost("reading streams", err)
                await asyncio.sleep(RETRY_S[min(attempt, len(RETRY_S) - 1)])
                attempt += 1
                continue
            for key, entries in reply or ():
                follow = self._follows.get(key)
                if follow is None:
                    continue
                for entry_id, fields in entries:
                    if _entry_id(entry_id) <= _entry_id(follow.last_id):
                        continue  # a second follower's catch-up already moved past it
                    follow.last_id = entry_id
                    for handler in list(follow.handlers):
                        _call(handler, fields[FIELD])

    async def retire(self, stream: str, ttl_s: float) -> None:
        try:
            await self._db.expire(self._key(stream), max(1, round(ttl_s)))
        except RedisError as err:
            self._lost(f"retiring {stream}", err)

    async def discard(self, stream: str) -> None:
        try:
            await self._db.delete(self._key(stream))
        except RedisError as err:
            self._lost(f"discarding {stream}", err)

    async def read(self, stream: str) -> list[bytes]:
        return [fields[FIELD] for _, fields in await self._range(self._key(stream), b"-")]

    async def ping(self) -> bool:
        try:
            await self._db.ping()
        except RedisError as err:
            self._lost("ping", err)
            return False
        self._back()
        return True
