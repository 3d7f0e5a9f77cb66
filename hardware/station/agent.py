"""The station agent: connects a device to the server over ``/ws/agent`` (protocol v1).

The protocol is documented in :mod:`hardware.station.messages`. The agent reconnects with
exponential back-off and jitter, executes one run at a time, streams live frames best-effort and
keeps each finished result until the server acknowledges it: a run goes on when the connection
drops, and its result is delivered after the reconnect.

Run it with ``asyncio.run(run_agent("ws://127.0.0.1:8000", StationConfig(token="…")))``, or
many simulated stations in one process with :func:`run_agents`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus

from hardware.control.errors import SpecError
from hardware.control.spec import RunSpec, spec_from_dict
from hardware.station import messages
from hardware.station.camera import Camera, CameraSettings, open_camera
from hardware.station.camera_link import CameraLink
from hardware.station.device import Device, DeviceKind, Identifiable, RunResult, SampleBatch
from hardware.station.frames import encode_frame
from hardware.station.sim_device import SimDevice

logger = logging.getLogger(__name__)

AGENT_NAME = "nxtlab-agent/0.1"
MAX_MESSAGE_BYTES = 32 * 2**20
LIVE_QUEUE_MAX = 256  # live frames waiting for a slow link; beyond this they are dropped
WELCOME_TIMEOUT_S = 10.0
STOP_TIMEOUT_S = 5.0
FLUSH_TIMEOUT_S = 2.0
_REJECTED = {messages.CLOSE_UNAUTHORIZED, messages.CLOSE_BAD_REQUEST, 401, 403}
_COLUMNS = list(messages.LOG_COLUMNS)
_Outbox = asyncio.Queue[str | bytes | None]
_CONNECT: dict[str, Any] = {"compression": None, "max_size": MAX_MESSAGE_BYTES, "open_timeout": 10}


@dataclass(frozen=True)
class StationConfig:
    """One station of an agent: its token, its name, and how to build its device.

    ``device_factory`` wins when given; otherwise ``kind="sim"`` builds a :class:`SimDevice` with
    parameter spread from ``seed``, paced in real time unless ``realtime`` is False. The delay
    between connection attempts grows from ``backoff_initial_s`` to ``backoff_max_s`` [s]."""

    token: str
    name: str = "sim"
    kind: DeviceKind = "sim"
    seed: int | None = None
    realtime: bool = True
    device_factory: Callable[[], Device] | None = None
    backoff_initial_s: float = 0.5
    backoff_max_s: float = 10.0
    camera: CameraSettings | None = None
    """The station's camera (``hardware.station.camera``), or None: no video."""
    true_angle: Callable[[], float] | None = None
    """The true angle [deg] of the simulated motor this station drives, for a virtual camera
    beside a virtual brick in this process (``hardware.sim.vbrick_stations``); None: the
    device's own simulated plant, if it has one."""

    def make_device(self) -> Device:
        """Build the station's device; raises ``ValueError`` for ``nxt`` without a factory."""
        if self.device_factory is not None:
            return self.device_factory()
        if self.kind != "sim":
            raise ValueError(f"station {self.name!r}: kind {self.kind!r} needs a device_factory")
        return SimDevice(name=self.name, seed=self.seed, realtime=self.realtime)


def backoff_delay(attempt: int, initial_s: float, max_s: float, rng: random.Random) -> float:
    """Delay [s] before retry ``attempt`` (0, 1, …): ``initial_s·2^attempt`` capped at ``max_s``,
    times a jitter factor in [0.5, 1) drawn from ``rng`` so that many stations do not retry in
    step. Each agent owns its generator: the process-wide one belongs to whoever seeded it."""
    base = min(max_s, initial_s * 2.0 ** min(attempt, 64))
    return base * rng.uniform(0.5, 1.0)


@dataclass
class _ActiveRun:
    run_id: int
    cancel: asyncio.Event = field(default_factory=asyncio.Event)
    task: asyncio.Task[None] | None = None
    seq: int = 0
    started_s: float | None = None
    """When the device was handed the run, on the monotonic clock (the video's run time)."""


def _plant_angle(device: Device) -> Callable[[], float] | None:
    """The true angle of a simulated device's own plant, or None (a device that has none)."""
    plant = getattr(device, "plant", None)
    if plant is None:
        return None
    return lambda: float(plant.true_angle_deg)


def _msg(kind: str, **fields: Any) -> str:
    return messages.encode({"type": kind, **fields})


class StationAgent:
    """The agent of one station; :meth:`serve` runs it until ``stop`` is set."""

    def __init__(self, server_url: str, station: StationConfig, device: Device | None = None):
        """Prepare the agent for ``server_url`` (``ws://host:port``) and ``station``."""
        self.url = server_url.rstrip("/") + "/ws/agent"
        self.station = station
        self.device = device if device is not None else station.make_device()
        self.pending: dict[int, RunResult] = {}
        self.heartbeat_s = 5.0
        self.attempts = 0  # failed connection attempts since the last welcome
        self._jitter = random.Random()  # noqa: S311 (jitter, not cryptography)
        self._run: _ActiveRun | None = None
        self._out: _Outbox | None = None
        self._chores: set[asyncio.Task[None]] = set()  # identify requests being served
        self.camera: Camera | None = None
        self.video: CameraLink | None = None
        if station.camera is not None:
            self.camera = open_camera(station.camera, self._scene())
            self.video = CameraLink(
                server_url, station.token, self.camera, self._run_clock, station.name
            )

    async def serve(self, stop: asyncio.Event) -> None:
        """Connect, reconnect and serve runs until ``stop`` is set; then stop the motor and
        close the device's link (devices that hold one, like a brick, have ``close()``)."""
        video = asyncio.create_task(self.video.serve(stop)) if self.video else None
        try:
            while not stop.is_set():
                delay = await self._connect_once(stop)
                if not stop.is_set():
                    logger.info("%s: reconnecting in %.2f s", self.station.name, delay)
                    with contextlib.suppress(TimeoutError):
                        await asyncio.wait_for(stop.wait(), delay)
        finally:
            if video is not None:
                video.cancel()
                await asyncio.gather(video, return_exceptions=True)
            for chore in list(self._chores):
                chore.cancel()
            await asyncio.gather(*self._chores, return_exceptions=True)
            await self._stop_run()
            await self.device.safe_stop()
            close = getattr(self.device, "close", None)
            if close is not None:
                await close()

    def _run_clock(self) -> tuple[int | None, float | None]:
        """The run executing now and its start on the monotonic clock, for the video. A device
        that knows its own t = 0 (a brick's runner, ``run_started_s``) gives it: until then
        (uploading the run) the pictures are the station's, not yet the run's."""
        active = self._run
        if active is None or active.started_s is None:
            return None, None
        if hasattr(self.device, "run_started_s"):
            start = getattr(self.device, "run_started_s", None)
            return (active.run_id, float(start)) if start is not None else (None, None)
        return active.run_id, active.started_s

    def _scene(self) -> Callable[[], tuple[float, str]] | None:
        """What a virtual camera films: the simulated motor's true angle and the time (run
        time during a run); None for a device that is not simulated."""
        true_angle = self.station.true_angle or _plant_angle(self.device)
        if true_angle is None:
            return None

        def scene() -> tuple[float, str]:
            run_id, start = self._run_clock()
            if run_id is None or start is None:
                return true_angle(), f"{self.station.name}  idle"
            t = time.monotonic() - start
            return true_angle(), f"{self.station.name}  run {run_id}  t = {t:.2f} s"

        return scene

    async def _connect_once(self, stop: asyncio.Event) -> float:
        """One connection's life; returns the delay [s] before the next attempt."""
        code: int | None = None
        name = self.station.name
        await self._identify_device()
        try:
            headers = {"Authorization": f"Bearer {self.station.token}"}
            async with connect(self.url, additional_headers=headers, **_CONNECT) as ws:
                code = await self._session(ws, stop)
        except ConnectionClosed as err:
            code = err.rcvd.code if err.rcvd is not None else None
            logger.warning("%s: connection closed (%s)", name, err)
        except InvalidStatus as err:
            code = err.response.status_code
            logger.warning("%s: connection refused (%s)", name, err)
        except (OSError, TimeoutError, InvalidHandshake) as err:
            logger.warning("%s: cannot connect to %s (%s)", name, self.url, err)
        except (ValueError, TypeError) as err:  # a welcome that is not what protocol v1 says
            logger.error("%s: bad handshake from the server (%s)", name, err)
        attempt, self.attempts = self.attempts, self.attempts + 1
        if code in _REJECTED:
            logger.error("%s: rejected by the server (code %s): check the token", name, code)
            attempt = 64  # the operator may fix the token: keep trying, slowly
        return backoff_delay(
            attempt, self.station.backoff_initial_s, self.station.backoff_max_s, self._jitter
        )

    async def _identify_device(self) -> None:
        """Let a device that connects lazily (a real brick) identify itself before the hello,
        so the server learns its name, firmware and battery; a failure is logged, not fatal."""
        connect = getattr(self.device, "connect", None)
        if connect is None or self._run is not None:
            return
        try:
            await connect()
        except (RuntimeError, OSError) as err:  # the device's own failure; runs report it too
            logger.warning("%s: device not ready (%s)", self.station.name, err)

    async def _session(self, ws: ClientConnection, stop: asyncio.Event) -> int | None:
        """Handshake, then serve until the socket closes or ``stop``; returns the close code."""
        await ws.send(messages.encode(self._hello()))
        welcome = messages.decode(await asyncio.wait_for(ws.recv(), WELCOME_TIMEOUT_S))
        if welcome["type"] != "welcome":
            logger.error("%s: expected welcome, got %s", self.station.name, welcome)
            return None
        self.heartbeat_s = max(0.01, float(welcome.get("heartbeat_s", self.heartbeat_s)))
        logger.info("%s: connected as station %s", self.station.name, welcome.get("station_id"))
        self.attempts = 0
        out: _Outbox = asyncio.Queue()
        self._out = out
        for run_id in list(self.pending):
            self._queue_result(run_id)
        coros = (self._reader(ws), self._writer(ws, out), self._heartbeats(), stop.wait())
        tasks = [asyncio.create_task(c) for c in coros]
        try:
            done, _ = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            if tasks[3] in done:
                await self._stop_run()
                out.put_nowait(None)
                await asyncio.wait([tasks[1]], timeout=FLUSH_TIMEOUT_S)
        finally:
            self._out = None
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
        return ws.close_code

    def _hello(self) -> messages.Message:
        info = self.device.info()
        return {
            "type": "hello",
            "protocol": messages.PROTOCOL_VERSION,
            "agent": AGENT_NAME,
            "device": info.to_dict(),
            "capabilities": info.capabilities.to_dict(),
            "pending_results": sorted(self.pending),
            "current_run_id": self._run.run_id if self._run else None,
        }

    async def _reader(self, ws: ClientConnection) -> None:
        async for raw in ws:
            try:
                self._dispatch(messages.decode(raw))
            except messages.MessageError as err:
                logger.warning("%s: bad message from the server: %s", self.station.name, err)

    async def _writer(self, ws: ClientConnection, out: _Outbox) -> None:
        while (item := await out.get()) is not None:
            await ws.send(item)

    async def _heartbeats(self) -> None:
        while True:
            await asyncio.sleep(self.heartbeat_s)
            run_id = self._run.run_id if self._run else None
            self._send(_msg("heartbeat", run_id=run_id, battery_mv=self.device.info().battery_mv))

    def _send(self, text: str) -> None:
        if self._out is not None:
            self._out.put_nowait(text)

    def _dispatch(self, message: messages.Message) -> None:
        kind, run_id = message["type"], message.get("run_id")
        if not isinstance(run_id, int) or isinstance(run_id, bool):
            run_id = None
        if kind == "run.assign" and run_id is not None:
            self._on_assign(run_id, message.get("spec"))
        elif kind == "run.cancel" and run_id is not None:
            if self._run is not None and self._run.run_id == run_id:
                self._run.cancel.set()
        elif kind == "run.ack" and run_id is not None:
            self.pending.pop(run_id, None)
        elif kind == "station.identify":
            chore = asyncio.create_task(self._identify())
            self._chores.add(chore)
            chore.add_done_callback(self._chores.discard)
        else:  # "error", or something this agent does not know
            logger.warning("%s: server says %s", self.station.name, message)

    async def _identify(self) -> None:
        """Let the device make the station noticeable (also during a run); reply how it went."""
        if not isinstance(self.device, Identifiable):
            unable = "this station's device cannot identify itself"
            self._send(_msg("station.identified", ok=False, detail=unable))
            return
        try:
            detail = await self.device.identify()
        except (RuntimeError, OSError) as err:  # the device's own failure: report it
            logger.warning("%s: identify failed (%s)", self.station.name, err)
            self._send(_msg("station.identified", ok=False, detail=str(err)))
            return
        self._send(_msg("station.identified", ok=True, detail=detail))

    def _on_assign(self, run_id: int, spec_data: Any) -> None:
        if self._run is not None:
            if self._run.run_id != run_id:
                busy = f"station is busy with run {self._run.run_id}"
                self._send(_msg("error", code="busy", message=busy, run_id=run_id))
            return
        if run_id in self.pending:
            self._queue_result(run_id)  # a duplicate assignment: the run is already over
            return
        try:
            if not isinstance(spec_data, dict):
                raise SpecError("spec", "must be an object")
            spec = spec_from_dict(spec_data)
        except (SpecError, TypeError, ValueError) as err:
            self._finish(run_id, RunResult.failed(f"invalid spec: {err}"))
            return
        active = _ActiveRun(run_id)
        active.task = asyncio.create_task(self._execute(active, spec))
        self._run = active

    async def _execute(self, active: _ActiveRun, spec: RunSpec) -> None:
        self._send(_msg("run.started", run_id=active.run_id))
        active.started_s = time.monotonic()
        try:
            result = await self.device.run(
                spec, active.run_id, lambda batch: self._on_batch(active, batch), active.cancel
            )
        except Exception as err:  # a device fault must become a result, never a stuck run
            logger.exception("%s: run %s failed", self.station.name, active.run_id)
            await self.device.safe_stop()
            result = RunResult.failed(f"device error: {err}")
        finally:
            self._run = None
        self._finish(active.run_id, result)

    def _on_batch(self, active: _ActiveRun, batch: SampleBatch) -> None:
        if self._out is None or self._out.qsize() >= LIVE_QUEUE_MAX:
            return  # live frames are best-effort; the LOG frame is authoritative
        first, seq = batch.first_index, active.seq
        active.seq += 1
        self._out.put_nowait(
            encode_frame(run_id=active.run_id, seq=seq, first_index=first, columns=batch.columns)
        )

    def _finish(self, run_id: int, result: RunResult) -> None:
        logger.info("%s: run %s %s (%s)", self.station.name, run_id, result.outcome, result.reason)
        self.pending[run_id] = result
        self._queue_result(run_id)

    def _queue_result(self, run_id: int) -> None:
        result = self.pending[run_id]
        if self._out is None:
            return
        self._send(_msg("run.result", run_id=run_id, columns=_COLUMNS, **result.summary()))
        log = encode_frame(run_id=run_id, seq=0, first_index=0, columns=result.columns, is_log=True)
        self._out.put_nowait(log)

    async def _stop_run(self) -> None:
        active = self._run
        if active is not None and active.task is not None:
            active.cancel.set()
            with contextlib.suppress(TimeoutError):  # wait_for cancels the task on timeout
                await asyncio.wait_for(active.task, STOP_TIMEOUT_S)


async def run_agent(
    server_url: str, station: StationConfig, *, stop: asyncio.Event | None = None
) -> None:
    """Run one station's agent against ``server_url`` (``ws://host:port``) until ``stop``.

    Without ``stop`` it runs until cancelled. Any run in progress is cancelled on the way out
    and the motor left at power 0.
    """
    await StationAgent(server_url, station).serve(stop or asyncio.Event())


async def run_agents(
    server_url: str, stations: list[StationConfig], *, stop: asyncio.Event | None = None
) -> None:
    """Run the agents of many stations (e.g. simulated ones) in this process until ``stop``."""
    stop = stop or asyncio.Event()
    async with asyncio.TaskGroup() as group:
        for station in stations:
            group.create_task(run_agent(server_url, station, stop=stop))
