"""The stations' video, whichever process receives it or watches it (frames: ``camera_frames``).

The process holding a station's video link (``/ws/agent/video``, ``app.realtime.camera_ws``)
publishes every frame, stamped with the station's id, on the bus channel ``camera:{station}``,
and at most one frame per ``THUMB_S`` second per station on ``camera:thumbs`` (the lab wall's
thumbnails). A process subscribes to a station's channel only while one of its viewers watches
that station, so publishing counts who watches anywhere: when nobody does, the link tells its
agent to stop capturing (``{"type": "video", "on": false}``), when only walls do, to capture
``THUMB_FPS`` pictures a second (``"max_fps"``), and the first viewer to come asks every link
for pictures again on ``camera:want`` (the station's id, or ``*`` for the wall).

Each viewer has a bounded drop-oldest queue (``hub.Viewer``, ``VIEWER_FRAMES`` pictures): a slow
viewer gets fewer pictures and delays nobody. A viewer of a run gets only the pictures captured
during that run (and the camera's LOST notices), then, at the first picture of the station's next
state (idle, another run), ``ENDED`` and the end of its socket; staff watching a station get every
picture.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

from app.realtime.bus import EventBus, Unsubscribe
from app.realtime.camera_record import Recorder
from app.realtime.hub import PreparedWriter, Sender, Viewer
from app.realtime.wsproto import prepare
from hardware.station.camera_frames import FLAG_LOST, HEADER_SIZE, lost_frame, with_station

log = logging.getLogger(__name__)
VIEWER_FRAMES = 3
THUMB_S = 1.0
THUMB_FPS = 0.95
"""The rate asked of an agent only walls watch: a little under one a second, so that each of its
pictures is ≥ ``THUMB_S`` after the last thumbnail despite the network's jitter."""
Want = Literal["off", "thumbs", "all"]
RANK: dict[Want, int] = {"off": 0, "thumbs": 1, "all": 2}
WANT = "camera:want"
THUMBS = "camera:thumbs"
SNAPSHOT_TIMEOUT_S = 3.0
ENDED = json.dumps({"type": "camera", "state": "ended", "detail": "the run is over"})
_RUN = struct.Struct("<I")
_RUN_OFFSET = 14


def channel(station_id: int) -> str:
    """The bus channel of a station's video."""
    return f"camera:{station_id}"


def frame_run(frame: bytes) -> tuple[int, bool]:
    """(the run id a frame was captured in, 0 for none; whether it is a LOST notice)."""
    (run_id,) = _RUN.unpack_from(frame, _RUN_OFFSET)
    return run_id, bool(frame[4] & FLAG_LOST)


def server_lost_frame(station_id: int, reason: str) -> bytes:
    """A LOST notice the server writes itself (the station's video link went away)."""
    return with_station(lost_frame(reason, seq=0, captured_s=time.monotonic()), station_id)


@dataclass
class _Want:
    """What one viewer may see: one run's pictures (None: all), and whether it has had one."""

    run_id: int | None
    seen: bool = False


@dataclass
class _Station:
    """This process's viewers of one station and what each may see."""

    viewers: dict[Viewer, _Want] = field(default_factory=dict)
    unsubscribe: Unsubscribe | None = None
    latest: bytes | None = None


@dataclass
class Ingress:
    """A station's video link as the relay sees it: whether its agent should capture."""

    station_id: int
    on_want: Callable[[Want], None]
    last_thumb: float = 0.0
    thumb_watchers: int = 0


class CameraRelay:
    """Every station's video as this process serves it (see the module)."""

    def __init__(
        self, bus: EventBus, *, max_frames: int = VIEWER_FRAMES, recorder: Recorder | None = None
    ) -> None:
        self.bus = bus
        self.recorder = recorder
        """Keeps the video of the runs whose course records (``camera_record``), or None."""
        self.max_frames = max_frames
        self._stations: dict[int, _Station] = {}
        self._wall: set[Viewer] = set()
        self._wall_unsubscribe: Unsubscribe | None = None
        self._links: dict[int, Ingress] = {}
        self._want_unsubscribe: Unsubscribe | None = None
        self.published = 0

    async def stop(self) -> None:
        """Stop listening (viewers are ended by their sockets), close the recordings."""
        if self.recorder is not None:
            await self.recorder.stop()
        for station in self._stations.values():
            if station.unsubscribe is not None:
                await station.unsubscribe()
        self._stations.clear()
        for unsubscribe in (self._wall_unsubscribe, self._want_unsubscribe):
            if unsubscribe is not None:
                await unsubscribe()
        self._wall_unsubscribe = self._want_unsubscribe = None

    # -- the stations' video links --------------------------------------------------------------

    async def attach(self, station_id: int, on_want: Callable[[Want], None]) -> Ingress:
        """A station's video link opened here; ``on_want`` is called when a viewer asks."""
        if self._want_unsubscribe is None:
            self._want_unsubscribe = await self.bus.subscribe(WANT, self._on_want)
        link = Ingress(station_id, on_want)
        self._links[station_id] = link
        return link

    async def detach(self, link: Ingress, reason: str) -> None:
        """The link closed: viewers are told the camera is lost (``reason``)."""
        if self._links.get(link.station_id) is link:
            del self._links[link.station_id]
        if self.recorder is not None:
            await self.recorder.finish(link.station_id)
        lost = server_lost_frame(link.station_id, reason)
        await self.bus.publish(channel(link.station_id), lost)
        await self.bus.publish(THUMBS, lost)

    async def ingest(self, link: Ingress, frame: bytes) -> Want:
        """Publish one frame of the link's station (stamped with it); who watches: somebody the
        station (``"all"`` its pictures), only walls (``"thumbs"``), or nobody (``"off"``)."""
        frame = with_station(frame, link.station_id)
        watchers = await self.bus.publish(channel(link.station_id), frame)
        self.published += 1
        now = time.monotonic()
        lost = frame_run(frame)[1]
        if lost or now - link.last_thumb >= THUMB_S:
            link.last_thumb = now
            link.thumb_watchers = await self.bus.publish(THUMBS, frame)
        recorded = self.recorder is not None and await self.recorder.on_frame(
            link.station_id, frame
        )
        if watchers > 0 or recorded:
            return "all"
        return "thumbs" if link.thumb_watchers > 0 else "off"

    def _on_want(self, body: bytes) -> None:
        who = body.decode(errors="replace")
        for station_id, link in list(self._links.items()):
            if who in ("*", str(station_id)):
                if who == "*":
                    link.last_thumb = 0.0  # the next picture is a thumbnail: the wall counts
                link.on_want("thumbs" if who == "*" else "all")

    # -- viewers --------------------------------------------------------------------------------

    async def watch(
        self,
        station_id: int,
        send: Sender,
        *,
        run_id: int | None,
        writer: PreparedWriter | None = None,
    ) -> Viewer:
        """A viewer of the station's video: of one run's pictures, or (``run_id`` None) all."""
        station = self._stations.setdefault(station_id, _Station())
        backlog: list[bytes | str] = []
        if station.latest is not None and _visible(station.latest, run_id):
            backlog.append(station.latest)
        viewer = Viewer(send, max_frames=self.max_frames, backlog=backlog, writer=writer)
        station.viewers[viewer] = _Want(run_id)
        if station.unsubscribe is None:
            station.unsubscribe = await self.bus.subscribe(
                channel(station_id), lambda frame: self._deliver(station_id, frame)
            )
        await self.bus.publish(WANT, str(station_id).encode())
        return viewer

    async def unwatch(self, station_id: int, viewer: Viewer) -> None:
        """The viewer has gone; the station's last viewer here stops the subscription."""
        viewer.cancel()
        station = self._stations.get(station_id)
        if station is None:
            return
        station.viewers.pop(viewer, None)
        if not station.viewers:
            del self._stations[station_id]
            if station.unsubscribe is not None:
                await station.unsubscribe()

    def _deliver(self, station_id: int, frame: bytes) -> None:
        station = self._stations.get(station_id)
        if station is None or len(frame) < HEADER_SIZE:
            return
        station.latest = frame
        run_id, lost = frame_run(frame)
        wanted: list[Viewer] = []
        for viewer, want in station.viewers.items():
            if lost or want.run_id in (None, run_id):
                want.seen = want.seen or not lost
                wanted.append(viewer)
            elif want.seen:  # the station has moved on: the run is over, and so is its video
                viewer.push(ENDED)
                viewer.close_after_flush()
        wire = prepare(frame) if any(v.writer for v in wanted) else None
        for viewer in wanted:
            viewer.push(frame, wire)

    async def watch_wall(self, send: Sender, *, writer: PreparedWriter | None = None) -> Viewer:
        """A lab wall: every station's thumbnails (≤ 1 picture/s each)."""
        viewer = Viewer(send, max_frames=2 * self.max_frames * 16, writer=writer)
        self._wall.add(viewer)
        if self._wall_unsubscribe is None:
            self._wall_unsubscribe = await self.bus.subscribe(THUMBS, self._deliver_thumb)
        await self.bus.publish(WANT, b"*")
        return viewer

    async def unwatch_wall(self, viewer: Viewer) -> None:
        """The wall has gone."""
        viewer.cancel()
        self._wall.discard(viewer)
        if not self._wall and self._wall_unsubscribe is not None:
            unsubscribe, self._wall_unsubscribe = self._wall_unsubscribe, None
            await unsubscribe()

    def _deliver_thumb(self, frame: bytes) -> None:
        wire = prepare(frame) if any(v.writer for v in self._wall) else None
        for viewer in self._wall:
            viewer.push(frame, wire)

    async def snapshot(self, station_id: int, run_id: int | None) -> bytes | None:
        """The station's next picture (of ``run_id`` when given), or None within a few seconds."""
        got: asyncio.Future[bytes] = asyncio.get_running_loop().create_future()

        async def take(payload: bytes | str) -> None:
            if isinstance(payload, bytes) and not frame_run(payload)[1] and not got.done():
                got.set_result(payload)

        viewer = await self.watch(station_id, take, run_id=run_id)
        try:
            with contextlib.suppress(TimeoutError):
                return await asyncio.wait_for(asyncio.shield(got), SNAPSHOT_TIMEOUT_S)
            return None
        finally:
            await self.unwatch(station_id, viewer)


def _visible(frame: bytes, run_id: int | None) -> bool:
    captured_in, lost = frame_run(frame)
    return lost or run_id is None or captured_in == run_id
