"""The agent's video link: a second authenticated connection, ``/ws/agent/video``.

Pictures never share a socket (or a queue) with the control and sample messages of
``/ws/agent``: a 40 kB JPEG can never delay a ``run.assign`` or a live frame, and a stalled video
link loses its own oldest picture (a queue of ``QUEUE_FRAMES``, drop-oldest). Each picture is
stamped on the agent's monotonic clock and, during a run, with the run's id and the time since
its start on that clock (the samples' ``t_s``); see ``camera_frames``.

The server says when somebody watches, or the run is recorded (``{"type": "video", "on":
bool}``, protocol below); the camera is open only then, but for one picture at each run's start,
from which the server learns that a run is on (and whether its course records it). A camera
that fails sends one LOST frame with the reason, is closed, and is tried again every
``RETRY_S``: the run goes on regardless. Server → agent::

    {"type": "video", "on": true | false,     # somebody watches the station now (or nobody)
     "max_fps": float | null}                 # at most this many pictures a second (walls)
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import random
import time
from collections import deque
from collections.abc import Callable

from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus

from hardware.station import messages
from hardware.station.camera import Camera, CameraError, Picture
from hardware.station.camera_frames import encode_video_frame, lost_frame

logger = logging.getLogger(__name__)
QUEUE_FRAMES = 2
RETRY_S = 2.0
BACKOFF_MAX_S = 30.0
PROBE_S = 0.2
"""How often a paused link looks for a new run (its first picture lets the server record it)."""
RunClock = Callable[[], tuple[int | None, float | None]]
"""The run the station executes now and its start on the monotonic clock (None, None: idle)."""


class CameraLink:
    """Captures from ``camera`` while the server wants pictures and sends them (see module)."""

    def __init__(
        self, server_url: str, token: str, camera: Camera, run_clock: RunClock, name: str = "sim"
    ) -> None:
        self.url = server_url.rstrip("/") + "/ws/agent/video"
        self.token = token
        self.camera = camera
        self.run_clock = run_clock
        self.name = name
        self.wanted = asyncio.Event()
        self.max_fps: float | None = None
        """The rate the server asked for (only walls watch), or None: the camera's own."""
        self._last_sent = 0.0
        self._probed: int | None = None
        self.sent = 0
        self.lost_reason: str | None = None
        self._queue: deque[bytes] = deque(maxlen=QUEUE_FRAMES)
        self._ready = asyncio.Event()
        self._seq = 0
        self._jitter = random.Random()  # noqa: S311 (jitter, not cryptography)

    async def serve(self, stop: asyncio.Event) -> None:
        """Connect, reconnect with back-off, capture and send until ``stop`` is set."""
        attempt = 0
        try:
            while not stop.is_set():
                if await self._connect_once(stop):
                    attempt = 0
                delay = min(BACKOFF_MAX_S, 0.5 * 2.0 ** min(attempt, 16))
                attempt += 1
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(stop.wait(), delay * self._jitter.uniform(0.5, 1.0))
        finally:
            await self.camera.close()

    async def _connect_once(self, stop: asyncio.Event) -> bool:
        """One connection's life; True when it was established."""
        headers = {"Authorization": f"Bearer {self.token}"}
        try:
            async with connect(
                self.url, additional_headers=headers, compression=None, open_timeout=10
            ) as ws:
                await self._session(ws, stop)
                return True
        except (ConnectionClosed, InvalidStatus, InvalidHandshake, OSError, TimeoutError) as err:
            logger.warning("%s: video link: %s", self.name, err)
        return False

    async def _session(self, ws: ClientConnection, stop: asyncio.Event) -> None:
        self.wanted.set()  # until the server says otherwise: it answers the first picture
        tasks = [
            asyncio.create_task(self._reader(ws)),
            asyncio.create_task(self._writer(ws)),
            asyncio.create_task(self._capture()),
            asyncio.create_task(stop.wait()),
        ]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for task in tasks:
                task.cancel()
            await asyncio.gather(*tasks, return_exceptions=True)
            await self.camera.close()
            self._queue.clear()

    async def _reader(self, ws: ClientConnection) -> None:
        async for raw in ws:
            try:
                message = messages.decode(raw)
            except messages.MessageError as err:
                logger.warning("%s: video link: bad message (%s)", self.name, err)
                continue
            if message["type"] == "video":
                rate = message.get("max_fps")
                fine = isinstance(rate, int | float) and not isinstance(rate, bool) and rate > 0
                self.max_fps = float(rate) if fine and rate is not None else None
                if message.get("on") is True:
                    self.wanted.set()
                else:
                    self.wanted.clear()

    async def _writer(self, ws: ClientConnection) -> None:
        while True:
            await self._ready.wait()
            self._ready.clear()
            while self._queue:
                await ws.send(self._queue.popleft())
                self.sent += 1

    def _put(self, frame: bytes) -> None:
        self._queue.append(frame)  # full: the oldest picture goes
        self._ready.set()

    async def _capture(self) -> None:
        while True:
            if not self.wanted.is_set():
                await self.camera.close()
                await self._until_wanted_or_run()
            try:
                await self.camera.open()
                while self.wanted.is_set():
                    await self._pace()
                    picture = await self.camera.read()
                    if self._due(picture.captured_s):
                        self._picture(picture)
            except CameraError as err:
                await self.camera.close()
                self._lost(str(err), time.monotonic())
                await asyncio.sleep(RETRY_S)
                continue
            self.lost_reason = None

    async def _until_wanted_or_run(self) -> None:
        """Wait until the server wants pictures; meanwhile, a run that starts gets one picture
        (the server may record the run, and then asks for the rest)."""
        while not self.wanted.is_set():
            run_id, _ = self.run_clock()
            if run_id is not None and run_id != self._probed:
                self._probed = run_id
                try:
                    await self.camera.open()
                    self._picture(await self.camera.read())
                except CameraError as err:
                    self._lost(str(err), time.monotonic())
                finally:
                    await self.camera.close()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self.wanted.wait(), PROBE_S)

    async def _pace(self) -> None:
        """A camera that draws on demand draws no picture that would be dropped."""
        if self.max_fps is not None and self.camera.on_demand:
            await asyncio.sleep(max(0.0, self._last_sent + 1.0 / self.max_fps - time.monotonic()))

    def _due(self, captured_s: float) -> bool:
        """Whether a picture goes out at the rate asked (a streaming camera's others are
        dropped here)."""
        if self.max_fps is not None and captured_s - self._last_sent < 1.0 / self.max_fps:
            return False
        self._last_sent = captured_s
        return True

    def _picture(self, picture: Picture) -> None:
        if self.lost_reason is not None:
            logger.info("%s: camera back", self.name)
            self.lost_reason = None
        run_id, start = self.run_clock()
        run_t = picture.captured_s - start if start is not None else None
        self._put(
            encode_video_frame(
                picture=picture.jpeg,
                width=picture.width,
                height=picture.height,
                seq=self._next_seq(),
                captured_s=picture.captured_s,
                run_id=run_id,
                run_t_s=run_t,
            )
        )

    def _lost(self, reason: str, now: float) -> None:
        if self.lost_reason != reason:
            logger.warning("%s: camera lost (%s)", self.name, reason)
        self.lost_reason = reason
        self._put(lost_frame(reason, seq=self._next_seq(), captured_s=now))

    def _next_seq(self) -> int:
        seq, self._seq = self._seq, self._seq + 1
        return seq
