"""The station agent against a small real websocket server speaking the server side of v1."""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import random
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose
from websockets.asyncio.server import Server, ServerConnection, serve

from hardware.control.spec import spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.station import messages
from hardware.station.agent import StationConfig, backoff_delay, run_agent, run_agents
from hardware.station.frames import Frame, decode_frame
from hardware.station.sim_device import SimDevice
from tests.support.devices import WithoutIdentify
from tests.support.live import free_port

TOKEN = "station-secret"
PULSE = {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0}
Item = messages.Message | Frame


class FakeServer:
    """The server side of /ws/agent: checks the token, welcomes, records what arrives."""

    def __init__(self, *, tokens: tuple[str, ...] = (TOKEN,), heartbeat_s: float = 30.0):
        self.tokens = tokens
        self.heartbeat_s = heartbeat_s
        self.hellos: list[messages.Message] = []
        self.paths: list[str] = []
        self.attempts = 0
        self.inbox: asyncio.Queue[Item] = asyncio.Queue()
        self.connected = asyncio.Event()
        self.ws: ServerConnection | None = None
        self.changed = asyncio.Condition()

    async def handler(self, ws: ServerConnection) -> None:
        """Serve one agent connection."""
        self.attempts += 1
        self.paths.append(ws.request.path if ws.request else "")
        auth = ws.request.headers.get("Authorization") if ws.request else None
        if auth not in {f"Bearer {t}" for t in self.tokens}:
            await ws.close(messages.CLOSE_UNAUTHORIZED, "unauthorized")
            return
        self.hellos.append(messages.decode(await ws.recv()))
        async with self.changed:
            self.changed.notify_all()
        welcome = dict(type="welcome", station_id=7, name="s7", heartbeat_s=self.heartbeat_s)
        await ws.send(messages.encode(welcome))
        self.ws = ws
        self.connected.set()
        async for raw in ws:
            item = decode_frame(raw) if isinstance(raw, bytes) else messages.decode(raw)
            await self.inbox.put(item)

    async def send(self, kind: str, **fields: Any) -> None:
        """Send one message to the connected agent."""
        assert self.ws is not None
        await self.ws.send(messages.encode({"type": kind, **fields}))

    async def next(self, kind: str | None = None, wait_s: float = 10.0) -> Item:
        """The next item, skipping heartbeats; with ``kind`` skip all but that message type."""
        while True:
            item = await asyncio.wait_for(self.inbox.get(), wait_s)
            if isinstance(item, dict) and item["type"] == "heartbeat" and kind != "heartbeat":
                continue
            if kind is None or (isinstance(item, dict) and item["type"] == kind):
                return item

    async def until_log(self) -> tuple[list[Frame], messages.Message, Frame]:
        """Live frames, then run.result, then the LOG frame."""
        live: list[Frame] = []
        while isinstance(item := await self.next(), Frame) or item["type"] != "run.result":
            if isinstance(item, Frame):
                live.append(item)
        log = await self.next()
        assert isinstance(log, Frame)
        assert log.is_log
        return live, item, log

    async def wait_hellos(self, count: int) -> None:
        """Wait until ``count`` hellos have arrived in all."""
        async with self.changed:
            await asyncio.wait_for(self.changed.wait_for(lambda: len(self.hellos) >= count), 10)

    async def reconnection(self) -> None:
        """Wait until the agent connects again."""
        self.connected.clear()
        await asyncio.wait_for(self.connected.wait(), 10)


@contextlib.asynccontextmanager
async def fake_server(server: FakeServer, port: int = 0) -> AsyncIterator[tuple[Server, str]]:
    """A running FakeServer on 127.0.0.1 and its ws:// URL."""
    async with serve(server.handler, "127.0.0.1", port) as ws_server:
        bound = ws_server.sockets[0].getsockname()[1]
        yield ws_server, f"ws://127.0.0.1:{bound}"


BASE = StationConfig(TOKEN, "sim-1", realtime=False, backoff_initial_s=0.05, backoff_max_s=0.2)


def _station(**overrides: Any) -> StationConfig:
    return dataclasses.replace(BASE, **overrides)


def _pick(message: Item, *names: str) -> tuple[Any, ...]:
    assert isinstance(message, dict)
    return tuple(message[name] for name in names)


def _spec(duration_s: float = 1.0, ts_ms: int = 10) -> dict[str, Any]:
    return {"ts_ms": ts_ms, "duration_s": duration_s, "reference": PULSE}


def _with_agent(
    body: Callable[[FakeServer, str], Awaitable[None]],
    station: StationConfig | None = None,
    server: FakeServer | None = None,
) -> None:
    """Run ``body`` against a server with one agent connected; then stop the agent."""
    server = server or FakeServer()

    async def main() -> None:
        async with fake_server(server) as (_, url):
            stop = asyncio.Event()
            agent = asyncio.create_task(run_agent(url, station or _station(), stop=stop))
            await asyncio.wait_for(server.connected.wait(), 10)
            try:
                await body(server, url)
            finally:
                stop.set()
                await asyncio.wait_for(agent, 10)

    asyncio.run(asyncio.wait_for(main(), 60))


def test_hello_describes_the_device_then_heartbeats_follow() -> None:
    """Token, then a v1 hello (device, capabilities, no pending results), then heartbeats."""

    async def body(server: FakeServer, url: str) -> None:
        hello = server.hellos[0]
        assert server.paths == ["/ws/agent"]
        assert hello["type"] == "hello"
        assert hello["protocol"] == messages.PROTOCOL_VERSION
        assert hello["agent"].startswith("nxtlab-agent/")
        device = dict(kind="sim", simulated=True, name="sim-1", firmware=None, battery_mv=None)
        assert hello["device"] == device
        assert hello["capabilities"]["max_order"] == 8
        assert set(hello["capabilities"]["references"]) == {
            "step",
            "pulse",
            "ramp",
            "sine",
            "chirp",
        }
        assert hello["pending_results"] == []
        beat = await server.next("heartbeat", wait_s=2)  # every heartbeat_s of the welcome
        assert beat == {"type": "heartbeat", "run_id": None, "battery_mv": None}

    _with_agent(body, server=FakeServer(heartbeat_s=0.05))


def test_run_streams_frames_then_result_and_log() -> None:
    """run.assign → run.started → live float32 frames → run.result → LOG with every sample."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("run.assign", run_id=11, spec=_spec(10.0))
        assert await server.next() == {"type": "run.started", "run_id": 11}
        live, result, log = await server.until_log()
        expected = (11, "completed", None, 1000)
        assert _pick(result, "run_id", "outcome", "reason", "n_samples") == expected
        assert result["columns"] == list(messages.LOG_COLUMNS)
        assert [f.seq for f in live] == list(range(len(live)))
        assert [f.first_index for f in live] == list(range(0, 1000, 2))
        assert {f.run_id for f in live} == {11}
        assert log.run_id == 11
        assert log.columns.shape == (4, 1000)
        assert log.first_index == 0
        assert_allclose(np.hstack([f.columns for f in live]), log.columns, rtol=1e-6)
        simulated = simulate(spec_from_dict(_spec(10.0)), NxtPlant()).columns
        np.testing.assert_array_equal(log.columns, simulated)  # the nominal simulated motor
        await server.send("run.ack", run_id=11)

    _with_agent(body)


def test_invalid_spec_fails_without_samples() -> None:
    """A spec that does not parse yields run.result failed with the reason and an empty LOG."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("run.assign", run_id=3, spec={**_spec(), "ts_ms": 0})
        result = await server.next()
        assert _pick(result, "type", "outcome", "n_samples") == ("run.result", "failed", 0)
        assert "ts_ms" in _pick(result, "reason")[0]
        log = await server.next()
        assert isinstance(log, Frame)
        assert log.is_log
        assert log.n_samples == 0

    _with_agent(body)


def test_cancel_and_busy() -> None:
    """A second assign while busy gets an error; run.cancel stops the run, motor at 0."""
    device = SimDevice(name="sim-1", realtime=True)

    async def body(server: FakeServer, url: str) -> None:
        await server.send("run.assign", run_id=1, spec=_spec(30.0))
        assert await server.next("run.started") == {"type": "run.started", "run_id": 1}
        await server.send("run.assign", run_id=2, spec=_spec())
        assert _pick(await server.next("error"), "code") == ("busy",)
        while not isinstance(await server.next(), Frame):
            pass  # wait for the run to produce samples
        await server.send("run.cancel", run_id=1)
        _, result, log = await server.until_log()
        assert _pick(result, "run_id", "outcome", "reason") == (1, "stopped", "cancelled")
        assert 0 < log.n_samples < 3000
        assert device.plant.power == 0

    _with_agent(body, station=_station(device_factory=lambda: device))


def test_unacknowledged_result_is_resent_after_reconnect() -> None:
    """Without run.ack the result comes again after each reconnect; after the ack it does not."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("run.assign", run_id=5, spec=_spec())
        _, first, first_log = await server.until_log()
        for _ in range(2):
            assert server.ws is not None
            await server.ws.close()
            await server.reconnection()
            assert server.hellos[-1]["pending_results"] == [5]
            _, again, log = await server.until_log()
            assert again == first
            assert_allclose(log.columns, first_log.columns)
        await server.send("run.ack", run_id=5)
        await asyncio.sleep(0.05)
        assert server.ws is not None
        await server.ws.close()
        await server.reconnection()
        assert server.hellos[-1]["pending_results"] == []

    _with_agent(body)


def test_run_survives_the_server_going_away_and_backoff_reconnects() -> None:
    """The server vanishes mid-run; the run finishes; the agent reconnects and delivers it."""
    server = FakeServer()

    async def main() -> None:
        stop = asyncio.Event()
        async with fake_server(server) as (ws_server, url):
            agent = asyncio.create_task(run_agent(url, _station(realtime=True), stop=stop))
            await asyncio.wait_for(server.connected.wait(), 10)
            await server.send("run.assign", run_id=9, spec=_spec(0.5))
            await server.next("run.started")
            port = ws_server.sockets[0].getsockname()[1]
        await asyncio.sleep(1.0)  # the run ends while nobody listens; the agent keeps retrying
        server.connected.clear()
        async with fake_server(server, port):
            await asyncio.wait_for(server.connected.wait(), 10)
            assert server.hellos[-1]["pending_results"] == [9]
            _, result, log = await server.until_log()
            assert (result["outcome"], log.n_samples) == ("completed", 50)
            stop.set()
            await asyncio.wait_for(agent, 10)

    asyncio.run(asyncio.wait_for(main(), 60))


def test_rejected_token_is_logged_and_retried_at_max_backoff(
    caplog: pytest.LogCaptureFixture,
) -> None:
    """Close code 4401 logs an error and retries every 0.5–1 × backoff_max_s, not faster."""
    server = FakeServer(tokens=("other",))

    async def main() -> None:
        async with fake_server(server) as (_, url):
            stop = asyncio.Event()
            station = _station(backoff_initial_s=0.001, backoff_max_s=0.2)
            agent = asyncio.create_task(run_agent(url, station, stop=stop))
            await asyncio.sleep(1.0)
            stop.set()
            await asyncio.wait_for(agent, 10)

    with caplog.at_level(logging.ERROR, logger="hardware.station.agent"):
        asyncio.run(main())
    assert 2 <= server.attempts <= 11
    assert server.hellos == []
    assert any("4401" in r.getMessage() for r in caplog.records)


def test_backoff_doubles_with_jitter_up_to_the_max() -> None:
    """Delays lie in [½, 1] × min(max, initial·2^attempt)."""
    rng = random.Random(7)
    for attempt in range(12):
        base = min(10.0, 0.5 * 2**attempt)
        delays = [backoff_delay(attempt, 0.5, 10.0, rng) for _ in range(50)]
        assert all(base / 2 <= d <= base for d in delays)
    assert backoff_delay(10_000, 0.5, 10.0, rng) <= 10.0


def test_reconnecting_agent_leaves_the_global_random_alone() -> None:
    """An agent retrying an absent server draws its jitter from its own generator: the
    process-wide ``random`` state (Hypothesis's, a seeded simulation's) is untouched."""
    port = free_port()
    random.seed(1234)
    before = random.getstate()

    async def main() -> None:
        stop = asyncio.Event()
        station = StationConfig(token="t", backoff_initial_s=0.01, backoff_max_s=0.02)
        task = asyncio.create_task(run_agent(f"ws://127.0.0.1:{port}", station, stop=stop))
        await asyncio.sleep(0.3)
        stop.set()
        await asyncio.wait_for(task, 10)

    asyncio.run(main())
    assert random.getstate() == before


def test_many_stations_in_one_process() -> None:
    """run_agents connects every station with its own token; stop ends them all."""
    tokens = ("t1", "t2", "t3")
    server = FakeServer(tokens=tokens)

    async def main() -> None:
        async with fake_server(server) as (_, url):
            stop = asyncio.Event()
            stations = [_station(token=t, name=f"sim-{i}", seed=i) for i, t in enumerate(tokens)]
            agents = asyncio.create_task(run_agents(url, stations, stop=stop))
            await server.wait_hellos(3)
            stop.set()
            await asyncio.wait_for(agents, 10)

    asyncio.run(asyncio.wait_for(main(), 60))
    assert sorted(h["device"]["name"] for h in server.hellos) == ["sim-0", "sim-1", "sim-2"]


def test_stop_cancels_the_run_and_reports_it() -> None:
    """Setting stop mid-run cancels it, sends its result and leaves the motor at power 0."""
    device = SimDevice(name="sim-1", realtime=True)

    async def body(server: FakeServer, url: str) -> None:
        await server.send("run.assign", run_id=4, spec=_spec(30.0))
        await server.next("run.started")
        await server.next()  # a first live frame: the run is going

    server = FakeServer()
    _with_agent(body, station=_station(device_factory=lambda: device), server=server)
    items = [server.inbox.get_nowait() for _ in range(server.inbox.qsize())]
    results = [
        _pick(i, "run_id", "outcome", "reason")
        for i in items
        if isinstance(i, dict) and i["type"] == "run.result"
    ]
    assert results == [(4, "stopped", "cancelled")]
    assert device.plant.power == 0


def test_identify_asks_the_device_and_replies_also_during_a_run() -> None:
    """station.identify → the device's identify() → station.identified ok with its detail;
    during a run as well, and the run goes on."""
    device = SimDevice(name="sim-1", realtime=True)
    detail = "simulated station: nothing to hear (identify request recorded)"

    async def body(server: FakeServer, url: str) -> None:
        await server.send("station.identify")
        reply = {"type": "station.identified", "ok": True, "detail": detail}
        assert await server.next("station.identified") == reply
        await server.send("run.assign", run_id=1, spec=_spec(0.5))
        await server.next("run.started")
        await server.send("station.identify")
        assert await server.next("station.identified") == reply
        _, result, _ = await server.until_log()
        assert _pick(result, "run_id", "outcome") == (1, "completed")

    _with_agent(body, station=_station(device_factory=lambda: device))
    assert device.identify_requests == 2


def test_identify_on_a_device_without_it_says_so() -> None:
    """No identify() on the device: station.identified ok false with the reason."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("station.identify")
        reply = await server.next("station.identified")
        assert _pick(reply, "ok", "detail") == (
            False,
            "this station's device cannot identify itself",
        )

    _with_agent(body, station=_station(device_factory=WithoutIdentify))


class _Unreachable(WithoutIdentify):
    """A device whose identify() fails the way a brick out of range does."""

    async def identify(self) -> str:
        raise RuntimeError("the brick at tcp://lab-3 did not beep: reply timeout")


def test_identify_that_fails_reports_why() -> None:
    """identify() raising: station.identified ok false with the device's message."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("station.identify")
        reply = await server.next("station.identified")
        assert _pick(reply, "ok", "detail") == (
            False,
            "the brick at tcp://lab-3 did not beep: reply timeout",
        )

    _with_agent(body, station=_station(device_factory=_Unreachable))


def test_a_message_the_agent_does_not_know_is_ignored(caplog: pytest.LogCaptureFixture) -> None:
    """A message type from a newer server is logged and ignored; the agent keeps working."""

    async def body(server: FakeServer, url: str) -> None:
        await server.send("station.calibrate", level=3)
        await server.send("run.assign", run_id=2, spec=_spec(0.2))
        assert await server.next() == {"type": "run.started", "run_id": 2}
        _, result, _ = await server.until_log()
        assert _pick(result, "outcome") == ("completed",)

    with caplog.at_level(logging.WARNING, logger="hardware.station.agent"):
        _with_agent(body)
    assert any("station.calibrate" in r.getMessage() for r in caplog.records)
