"""The event bus's contract, for the in-process bus and the Redis bus alike; and, for Redis,
what two server processes see of each other's messages, also across a lost connection."""

from __future__ import annotations

import asyncio
import time
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager

import pytest
import redis

from app.realtime.bus import EventBus, LocalBus
from app.realtime.redis_bus import RedisBus
from tests.support.patience import patient
from tests.support.redis_keys import redis_url

MakeBus = Callable[[], EventBus]


@pytest.fixture(params=["local", "redis"])
def kind(request: pytest.FixtureRequest) -> str:
    """Which bus the test runs on."""
    kind: str = request.param
    return kind


@pytest.fixture
def make_bus(kind: str, request: pytest.FixtureRequest) -> MakeBus:
    """New buses of ``kind``; the Redis ones share this test's own key prefix, as the server
    processes of one lab do; the local ones share one instance (one process)."""
    if kind == "local":
        shared = LocalBus()
        return lambda: shared
    url, prefix = redis_url(), request.getfixturevalue("redis_prefix")
    return lambda: RedisBus(url, prefix=prefix)


@asynccontextmanager
async def running(bus: EventBus) -> AsyncIterator[EventBus]:
    await bus.start()
    try:
        yield bus
    finally:
        await bus.stop()


async def eventually(condition: Callable[[], bool], what: str, timeout_s: float = 10) -> None:
    """Wait until ``condition()``; fail naming ``what`` after ``timeout_s`` (stretched)."""
    deadline = time.monotonic() + patient(timeout_s)
    while not condition():
        assert time.monotonic() < deadline, f"never: {what}"
        await asyncio.sleep(0.01)


async def published_until_heard(
    bus: EventBus, channel: str, heard: list[bytes], message: bytes
) -> None:
    """Publish ``message`` until a subscriber has it (a Redis subscription takes effect a
    moment after ``subscribe`` returns)."""
    deadline = time.monotonic() + patient(10)
    while message not in heard:
        assert time.monotonic() < deadline, f"{message!r} never arrived"
        await bus.publish(channel, message)
        await asyncio.sleep(0.02)


def run(test: Callable[[], Awaitable[None]]) -> None:
    asyncio.run(test())  # type: ignore[arg-type]


def test_a_published_message_reaches_every_subscriber_once_and_in_order(
    make_bus: MakeBus,
) -> None:
    """Two subscribers of one channel get 50 messages each, in order; another channel's
    subscriber gets none; ``publish`` counts the receivers."""

    async def test() -> None:
        async with running(make_bus()) as a, running(make_bus()) as b:
            first: list[bytes] = []
            second: list[bytes] = []
            other: list[bytes] = []
            await a.subscribe("station:1", first.append)
            await b.subscribe("station:1", second.append)
            await b.subscribe("station:2", other.append)
            await published_until_heard(a, "station:1", first, b"hello")
            await published_until_heard(a, "station:1", second, b"hello")
            first.clear()
            second.clear()
            counts = [await a.publish("station:1", f"{i}".encode()) for i in range(50)]
            expected = [f"{i}".encode() for i in range(50)]
            await eventually(lambda: first == expected and second == expected, "both had all 50")
            assert counts == [2] * 50
            assert other == []

    run(test)


def test_nobody_listening_is_zero_receivers_and_unsubscribe_stops_delivery(
    make_bus: MakeBus,
) -> None:
    """A station whose agent no process holds: 0 receivers. After unsubscribing, nothing."""

    async def test() -> None:
        async with running(make_bus()) as bus:
            assert await bus.publish("station:9", b"cancel") == 0
            heard: list[bytes] = []
            unsubscribe = await bus.subscribe("station:9", heard.append)
            await published_until_heard(bus, "station:9", heard, b"cancel")
            await unsubscribe()
            heard.clear()
            assert await bus.publish("station:9", b"again") == 0
            await asyncio.sleep(0.1)
            assert heard == []

    run(test)


def test_a_follower_gets_the_stream_so_far_then_live_entries_each_once(
    make_bus: MakeBus,
) -> None:
    """A viewer joining a run late: frames 0–99 first, then 100–199 as they come; a second
    follower in the same process joining in the middle also gets all 200, in order."""

    async def test() -> None:
        async with running(make_bus()) as writer, running(make_bus()) as reader:
            frames = [f"frame {i}".encode() for i in range(200)]
            for frame in frames[:100]:
                await writer.append("run:7", frame)
            early: list[bytes] = []
            late: list[bytes] = []
            await reader.follow("run:7", early.append)
            await eventually(lambda: early == frames[:100], "the first 100")
            for frame in frames[100:150]:
                await writer.append("run:7", frame)
            await reader.follow("run:7", late.append)
            for frame in frames[150:]:
                await writer.append("run:7", frame)
            await eventually(lambda: early == frames and late == frames, "all 200 for both")

    run(test)


def test_followers_of_different_streams_get_only_their_own(make_bus: MakeBus) -> None:
    """Two runs live at once: each viewer gets its run's frames only."""

    async def test() -> None:
        async with running(make_bus()) as writer, running(make_bus()) as reader:
            seven: list[bytes] = []
            eight: list[bytes] = []
            await reader.follow("run:7", seven.append)
            await reader.follow("run:8", eight.append)
            for i in range(30):
                await writer.append("run:7", b"7-%d" % i)
                await writer.append("run:8", b"8-%d" % i)
            await eventually(lambda: len(seven) == 30 and len(eight) == 30, "30 each")
            assert seven == [b"7-%d" % i for i in range(30)]
            assert eight == [b"8-%d" % i for i in range(30)]

    run(test)


def test_a_retired_stream_is_gone_after_its_time(make_bus: MakeBus, kind: str) -> None:
    """After the run ends its frames stay for late viewers for ``ttl_s``, then go."""

    async def test() -> None:
        async with running(make_bus()) as bus:
            await bus.append("run:3", b"frame")
            await bus.append("run:3", b"end")
            await bus.retire("run:3", ttl_s=1.0 if kind == "redis" else 0.05)
            still: list[bytes] = []
            unfollow = await bus.follow("run:3", still.append)
            await eventually(lambda: still == [b"frame", b"end"], "kept before its time")
            await unfollow()

            async def gone() -> bool:
                found: list[bytes] = []
                stop = await bus.follow("run:3", found.append)
                await asyncio.sleep(0.05)
                await stop()
                return not found

            deadline = time.monotonic() + patient(10)
            while not await gone():
                assert time.monotonic() < deadline, "the retired stream never went"
                await asyncio.sleep(0.1)

    run(test)


def test_redis_buses_survive_a_lost_connection(redis_prefix: str) -> None:
    """Redis drops a process's connections (a restart, a failover): the process subscribes
    again and its viewer continues the run's stream where it was, no entry twice or missing."""
    url = redis_url()

    async def test() -> None:
        writer = RedisBus(url, prefix=redis_prefix)
        reader = RedisBus(url, prefix=redis_prefix, name=f"{redis_prefix}reader")
        async with running(writer), running(reader):
            heard: list[bytes] = []
            frames: list[bytes] = []
            await reader.subscribe("stations", heard.append)
            await reader.follow("run:5", frames.append)
            await published_until_heard(writer, "stations", heard, b"before")
            for i in range(20):
                await writer.append("run:5", b"%d" % i)
            await eventually(lambda: len(frames) == 20, "the first 20 frames")
            _kill_connections_of(reader, url)
            for i in range(20, 40):
                await writer.append("run:5", b"%d" % i)
            await published_until_heard(writer, "stations", heard, b"after")
            await eventually(lambda: len(frames) >= 40, "the frames after the drop")
            assert frames == [b"%d" % i for i in range(40)]
            assert await reader.ping()

    run(test)


def _kill_connections_of(bus: RedisBus, url: str) -> None:
    """``CLIENT KILL`` every connection of ``bus`` (by its client name), as a restart would."""
    admin = redis.Redis.from_url(url)
    try:
        killed = 0
        for client in admin.client_list():
            if client.get("name") == bus.name:
                admin.client_kill_filter(_id=client["id"])
                killed += 1
        assert killed >= 2, "the bus's connections were not found"
    finally:
        admin.close()
