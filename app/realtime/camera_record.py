"""Keeping a run's video with the run, for courses that switched recording on (off by default).

The process holding a station's video link records: at the first picture of a run it asks the
database whether the run's course records (``camera_policy``), and if so muxes each picture of
the run, unchanged, into ``VAR_DIR/video/course-{id}/run-{id}.avi`` (MJPEG in AVI, each picture
at its run time) with PyAV, in a worker thread; the file appears under its final name once the
run's pictures end (the station idle, another run, or the link gone). While a run is recorded
the agent is asked for every picture, watched or not. Recordings older than the course's
retention are deleted whenever one of the course's recordings ends, and before any download.

PyAV (``pip install 'nxtlab[video]'``) is needed only when a course records.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool

from app.courses.models import Team
from app.realtime.camera_models import CourseVideo
from app.runs.models import Run
from hardware.station.camera_frames import HEADER, HEADER_SIZE

log = logging.getLogger(__name__)
TICKS_PER_S = 100
TIME_BASE = Fraction(1, TICKS_PER_S)
"""An AVI's pictures sit on a grid of its frame rate: a 10 ms grid (empty chunks between the
pictures) keeps each within 5 ms of its run time."""
DAY_S = 86_400.0
MAX_DECIDED = 10_000


@dataclass
class _Recording:
    """One run being recorded: its file and the worker that muxes its pictures in order."""

    run_id: int
    course_id: int
    retention_days: int
    path: Path
    queue: asyncio.Queue[bytes | None] = field(default_factory=asyncio.Queue)
    task: asyncio.Task[None] | None = None
    last_pts: int = -1


class Recorder:
    """Records the runs of courses that ask for it (see the module)."""

    def __init__(self, sessions: sessionmaker[Session], folder: Path) -> None:
        self.sessions = sessions
        self.folder = folder
        self._by_station: dict[int, _Recording] = {}
        self._decided: dict[int, tuple[int, int] | None] = {}  # run → (course, days) or None

    def path_of(self, course_id: int, run_id: int) -> Path:
        """Where a run's recording is kept."""
        return self.folder / f"course-{course_id}" / f"run-{run_id}.avi"

    async def on_frame(self, station_id: int, frame: bytes) -> bool:
        """Record ``frame`` if its run is recorded; whether the station's run is recorded."""
        run_id = int(HEADER.unpack_from(frame)[6])
        lost = bool(frame[4] & 0x01)
        current = self._by_station.get(station_id)
        if current is not None and current.run_id != run_id and not lost:
            await self.finish(station_id)
            current = None
        if run_id == 0:
            return False
        if current is None:
            if run_id not in self._decided:
                if len(self._decided) >= MAX_DECIDED:
                    self._decided.clear()  # old runs' decisions: asked again if ever needed
                self._decided[run_id] = await run_in_threadpool(self._policy, run_id, station_id)
            decided = self._decided[run_id]
            if decided is None:
                return False
            course_id, days = decided
            current = _Recording(run_id, course_id, days, self.path_of(course_id, run_id))
            current.task = asyncio.create_task(self._write(current), name=f"record-{run_id}")
            self._by_station[station_id] = current
        if not lost:
            current.queue.put_nowait(frame)
        return True

    async def finish(self, station_id: int) -> None:
        """The station's recording (if any) is complete: close its file, apply the retention."""
        current = self._by_station.pop(station_id, None)
        if current is None or current.task is None:
            return
        current.queue.put_nowait(None)
        await current.task
        await run_in_threadpool(self.purge, current.course_id, current.retention_days)

    async def stop(self) -> None:
        """Close every recording (the server stops)."""
        for station_id in list(self._by_station):
            await self.finish(station_id)

    def _policy(self, run_id: int, station_id: int) -> tuple[int, int] | None:
        """(course, retention days) when the run is its station's and its course records."""
        with self.sessions() as db:
            run = db.get(Run, run_id)
            if run is None or run.station_id != station_id or run.team_id is None:
                return None
            team = db.get(Team, run.team_id)
            policy = db.get(CourseVideo, team.course_id) if team is not None else None
            if team is None or policy is None or not policy.recording:
                return None
            return team.course_id, policy.retention_days

    async def _write(self, rec: _Recording) -> None:
        """Mux the run's pictures in order in a worker thread; the file is renamed when done."""
        part = rec.path.with_suffix(".part")
        container: Any = None
        stream: Any = None
        try:
            while (frame := await rec.queue.get()) is not None:
                if container is None:
                    container, stream = await asyncio.to_thread(_open, part, frame)
                await asyncio.to_thread(_mux, container, stream, rec, frame)
        except Exception:
            log.exception("run %s: its video could not be recorded", rec.run_id)
        finally:
            if container is not None:
                with contextlib.suppress(Exception):
                    await asyncio.to_thread(container.close)
                    await asyncio.to_thread(part.replace, rec.path)

    def purge(self, course_id: int, retention_days: int) -> int:
        """Delete the course's recordings older than ``retention_days``; how many went."""
        cutoff = time.time() - retention_days * DAY_S
        gone = 0
        for path in (self.folder / f"course-{course_id}").glob("run-*.avi"):
            with contextlib.suppress(FileNotFoundError):
                if path.stat().st_mtime < cutoff:
                    path.unlink()
                    gone += 1
        return gone


def _open(part: Path, frame: bytes) -> tuple[Any, Any]:
    import av  # only a lab that records needs PyAV

    width, height = HEADER.unpack_from(frame)[3:5]
    part.parent.mkdir(parents=True, exist_ok=True)
    container = av.open(str(part), "w", format="avi")
    stream = container.add_stream("mjpeg", rate=TICKS_PER_S)
    stream.width, stream.height = width, height
    stream.pix_fmt = "yuvj420p"
    stream.time_base = TIME_BASE
    return container, stream


def _mux(container: Any, stream: Any, rec: _Recording, frame: bytes) -> None:
    run_t = HEADER.unpack_from(frame)[9]
    at = round(run_t * TICKS_PER_S) if run_t == run_t else rec.last_pts + TICKS_PER_S // 10
    pts = max(rec.last_pts + 1, at)
    if rec.last_pts < 0 < pts:
        # The AVI muxer fills gaps with empty chunks only after its first chunk: a first
        # picture taken after t = 0 (the probe, up to PROBE_S late) would be played at 0 s.
        _mux_packet(container, stream, b"", 0)
    rec.last_pts = pts
    _mux_packet(container, stream, frame[HEADER_SIZE:], pts)


def _mux_packet(container: Any, stream: Any, data: bytes, pts: int) -> None:
    import av

    packet = av.Packet(data)
    packet.stream = stream
    packet.pts = packet.dts = pts
    packet.time_base = TIME_BASE
    container.mux(packet)
