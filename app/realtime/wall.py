"""The lab wall's live stream: station status for every tile and a thinned sample stream.

One ``LabWall`` per server process serves every ``/ws/lab`` viewer. While at least one is
connected, a tick every ``TICK_S`` (100 ms) does the work once for all of them:

- **status**: the snapshot (``app.wall.service.snapshot``) is rebuilt after any station change
  (the hub's ``stations_changed``: agents coming and going, runs starting and ending,
  maintenance) and every ``REFRESH_S`` (queue length, battery, a station falling silent), and sent
  only when it differs from the last one;
- **samples**: the live frames of every running run (on any process: the wall follows their
  streams, ``LiveRuns.hold``) that arrived since the last tick are thinned
  by one ``Decimator`` per run (``app.realtime.decimate``: ≤ 20 samples/s per station) and sent
  as one message. The agents' hot path is not touched: frames are read from the hub's record.

Each viewer has a bounded drop-oldest queue (``hub.Viewer``), like the run viewers; a message is
framed once for every viewer (``hub.fan_out``). Messages, JSON text::

    {"type": "stations", "server_time": ISO, "stations": [WallStation, ...],
     "queue": {"total": int, "any_station": int}, "progress": SessionProgress}
        (shapes in app.wall.schemas; sent on connect and on every change)
    {"type": "samples", "runs": [{"run_id": int, "station_id": int,
     "t": [s since the run start, ...], "y": [angle deg, ...], "r": [reference, ...]}, ...]}
        (on connect: the last 20 s of each running run; then ≤ 10 messages/s)

Sample times are the run's own (the first sample at or after each 50 ms), so a point can be
compared with the stored run at the same time.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.core.settings import Settings
from app.realtime.decimate import Decimator, Point
from app.realtime.hub import Hub, Payload, PreparedWriter, Sender, Viewer, fan_out
from app.realtime.live import LiveRuns
from app.wall.schemas import WallSnapshot
from app.wall.service import snapshot

log = logging.getLogger(__name__)
TICK_S = 0.1
REFRESH_S = 1.0


class LabWall:
    """All ``/ws/lab`` viewers of this process, the snapshot they share and the decimators."""

    def __init__(
        self, *, hub: Hub, live: LiveRuns, sessions: sessionmaker[Session], settings: Settings
    ) -> None:
        self.hub, self.live, self.sessions, self.settings = hub, live, sessions, settings
        self._viewers: set[Viewer] = set()
        self._decimators: dict[int, tuple[int, Decimator]] = {}  # run id → (station id, …)
        self._status: str | None = None
        self._compare: str | None = None
        self._dirty = True
        self._refresh_at = 0.0
        self._task: asyncio.Task[None] | None = None
        self._stopping = False
        self._held: set[int] = set()
        hub.station_listeners.append(self.changed)

    def changed(self) -> None:
        """A station changed: rebuild the snapshot at the next tick."""
        self._dirty = True

    async def subscribe(self, send: Sender, *, writer: PreparedWriter | None = None) -> Viewer:
        """A new viewer: the current snapshot, the last 20 s of every running run, then live."""
        if self._task is None or self._task.done() or self._dirty:
            await self._refresh()
        # Bring every run up to date before taking its history; what that finds is new to the
        # viewers already watching too, so they get it now (else a wall loses the samples of
        # the tick in which another wall joins).
        self._publish_samples()
        backlog: list[Payload] = [self._status] if self._status else []
        history = self._samples_message(
            {run_id: list(d.history) for run_id, (_, d) in self._decimators.items()}
        )
        if history is not None:
            backlog.append(history)
        viewer = Viewer(send, max_frames=self.hub.max_frames, backlog=backlog, writer=writer)
        self._viewers.add(viewer)
        if self._task is None or self._task.done():
            self._task = asyncio.create_task(self._run(), name="lab-wall")
        return viewer

    def unsubscribe(self, viewer: Viewer) -> None:
        """Remove a viewer and stop its sender; the tick stops with the last viewer."""
        self._viewers.discard(viewer)
        viewer.cancel()

    async def stop(self) -> None:
        """End the tick after its current pass (never mid-way through a database read)."""
        self._stopping = True
        if self._task is not None:
            with contextlib.suppress(asyncio.CancelledError):
                await self._task

    async def _run(self) -> None:
        loop = asyncio.get_running_loop()
        while self._viewers and not self._stopping:
            try:
                if self._dirty or loop.time() >= self._refresh_at:
                    await self._refresh()
                self._publish_samples()
            except Exception:
                log.exception("lab wall tick failed; retrying on the next tick")
            await asyncio.sleep(TICK_S)
        await self._hold(set())

    async def _refresh(self) -> None:
        self._dirty = False
        snap = await run_in_threadpool(self._build)
        self._refresh_at = asyncio.get_running_loop().time() + REFRESH_S
        compare = snap.model_dump_json(exclude={"server_time"})
        running = {s.run.id: s.id for s in snap.stations if s.run and s.run.status == "running"}
        await self._hold(set(running))
        self._decimators = {
            run_id: self._decimators.get(run_id, (station_id, Decimator()))
            for run_id, station_id in running.items()
        }
        if compare == self._compare:
            return
        self._compare = compare
        self._status = json.dumps({"type": "stations", **snap.model_dump(mode="json")})
        fan_out(self._viewers, self._status)

    async def _hold(self, running: set[int]) -> None:
        """Follow the running runs' streams (from other processes too) while they run."""
        for run_id in running - self._held:
            await self.live.hold(run_id)
        for run_id in self._held - running:
            await self.live.release(run_id)
        self._held = running

    def _build(self) -> WallSnapshot:
        with self.sessions() as db:
            snap = snapshot(db, timeout_s=self.settings.agent_timeout_s)
            db.rollback()
            return snap

    def _decimate(self) -> dict[int, list[Point]]:
        fresh: dict[int, list[Point]] = {}
        for run_id, (_, decimator) in self._decimators.items():
            frames = self.hub.frames_since(run_id, decimator.position)
            if frames:
                fresh[run_id] = decimator.feed(frames)
        return fresh

    def _publish_samples(self) -> None:
        message = self._samples_message(self._decimate())
        if message is not None:
            fan_out(self._viewers, message)

    def _samples_message(self, points: dict[int, list[Point]]) -> str | None:
        runs = [
            {
                "run_id": run_id,
                "station_id": self._decimators[run_id][0],
                "t": [round(p.t_s, 4) for p in kept],
                "y": [round(p.y_deg, 3) for p in kept],
                "r": [round(p.r, 3) for p in kept],
            }
            for run_id, kept in points.items()
            if kept
        ]
        return json.dumps({"type": "samples", "runs": runs}) if runs else None
