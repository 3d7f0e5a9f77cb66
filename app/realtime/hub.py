"""Fan-out of live frames to viewers: bounded queues, drop-oldest, one sender task each.

The producer (an agent connection) never awaits a viewer's socket. ``publish`` frames the
message once; a viewer with a ``PreparedWriter`` (see ``wsproto``) whose transport accepts data
gets those bytes written at once. Otherwise the payload goes to the viewer's bounded deque and
its sender task drains it with ordinary sends, which wait while the socket is backed up. A
stalled viewer only loses its own oldest frames; nobody else waits for it.

A viewer who joins late gets the run so far first: more than ``MERGE_AFTER`` live frames are sent
as a few frames of the same samples, at most ``MERGED_BYTES`` each (merged once per channel,
shared by the joiners), since thousands of small sends per joiner starved a busy process. They
are bounded because each joiner's sender waits for its socket between two messages but not
within one: a whole run as one message sat in the transport's buffer of every joiner whose
socket was not draining yet (≈ 0.7 MB each for a 45 s run at 1 kHz, growing with the run).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections import deque
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from app.realtime.partial import body_of
from app.realtime.wsproto import prepare
from hardware.station.frames import (
    HEADER_SIZE,
    FrameError,
    FrameHeader,
    encode_frame,
    peek_header,
)

log = logging.getLogger(__name__)
MERGE_AFTER = 64
MERGED_BYTES = 64 * 1024
"""The most sample bytes of one merged frame for late joiners (a frame is never split)."""

Payload = bytes | str
Sender = Callable[[Payload], Awaitable[None]]


class PreparedWriter(Protocol):
    """Writes an already framed message straight to a connection (see ``wsproto``)."""

    def ready(self) -> bool:
        """True when a write would go out now."""

    def write(self, wire: bytes) -> bool:
        """Write ``wire`` if ready; False otherwise."""


class Viewer:
    """One websocket subscriber with its own bounded queue and sender task."""

    def __init__(
        self,
        send: Sender,
        *,
        max_frames: int,
        backlog: list[Payload] | None = None,
        writer: PreparedWriter | None = None,
    ):
        self._send = send
        self.writer = writer
        self._backlog: deque[Payload] = deque(backlog or [])
        self._queue: deque[Payload] = deque(maxlen=max_frames)
        self._wake = asyncio.Event()
        self._closed = False
        self.dropped = 0
        self._task = asyncio.create_task(self._run())
        if self._backlog:
            self._wake.set()

    def push(self, payload: Payload, wire: bytes | None = None) -> None:
        """Send ``payload`` now if the socket takes it (``wire``: its prepared bytes), else
        queue it; when the queue is full the oldest frame is dropped."""
        idle = not self._queue and not self._backlog and not self._closed
        if wire is not None and idle and self.writer is not None and self.writer.write(wire):
            return
        if len(self._queue) == self._queue.maxlen:
            self.dropped += 1
        self._queue.append(payload)
        self._wake.set()

    def close_after_flush(self) -> None:
        """Let the sender finish what is queued, then stop."""
        self._closed = True
        self._wake.set()

    async def wait(self) -> None:
        """Wait until the sender task ends (queue flushed after close, or the socket failed)."""
        with contextlib.suppress(asyncio.CancelledError):
            await self._task

    def cancel(self) -> None:
        """Stop sending at once."""
        self._task.cancel()

    async def _run(self) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            while self._backlog or self._queue:
                item = self._backlog.popleft() if self._backlog else self._queue.popleft()
                try:
                    await self._send(item)
                except Exception as err:  # the viewer went away mid-send: nothing to deliver to
                    log.debug("viewer gone (%s): its sender stops", err)
                    return
            if self._closed:
                return


def fan_out(viewers: set[Viewer], payload: Payload) -> None:
    """Hand ``payload`` to every viewer, framed once (on the first viewer with a prepared
    writer) for all those that have one."""
    wire: bytes | None = None
    for viewer in viewers:
        if wire is None and viewer.writer is not None:
            wire = prepare(payload)
        viewer.push(payload, wire)


def merge_frames(frames: list[bytes]) -> tuple[int, list[bytes]] | None:
    """(how many leading frames, a few frames of their samples) for the longest run of
    ``frames`` from the first on that follow each other without a gap (same run and columns,
    each starting where the previous ended); None when fewer than two do.

    Consecutive frames are merged up to ``MERGED_BYTES`` of samples each. Every merged frame
    carries the last merged frame's ``seq``, so that the next live frame follows them and a
    viewer that checks ``seq`` sees no gap. The bodies are read in place, not decoded."""
    kept: list[tuple[bytes, FrameHeader]] = []
    for payload in frames:
        try:
            header = peek_header(payload)
        except FrameError:
            break
        if kept:
            last = kept[-1][1]
            follows = header.first_index == last.first_index + last.n_samples
            if not follows or header.run_id != last.run_id or header.is_log:
                break
            if header.n_columns != last.n_columns:
                break
        kept.append((payload, header))
    if len(kept) < 2:
        return None
    seq = kept[-1][1].seq
    groups: list[list[tuple[bytes, FrameHeader]]] = [[]]
    size = 0
    for payload, header in kept:
        body = len(payload) - HEADER_SIZE
        if groups[-1] and size + body > MERGED_BYTES:
            groups.append([])
            size = 0
        groups[-1].append((payload, header))
        size += body
    merged = [
        encode_frame(
            run_id=group[0][1].run_id,
            seq=seq,
            first_index=group[0][1].first_index,
            columns=np.concatenate([body_of(p, h) for p, h in group], axis=1),
        )
        for group in groups
    ]
    return len(kept), merged


@dataclass
class RunChannel:
    """A run's live stream: frames so far (for late joiners) and its viewers."""

    frames: list[bytes] = field(default_factory=list)
    viewers: set[Viewer] = field(default_factory=set)
    merged: tuple[int, list[bytes]] | None = None
    """The first frames merged into a few, for late joiners (see ``merge_frames``)."""
    merged_at: int = 0
    """How many frames there were when they were last merged."""

    def so_far(self) -> list[bytes]:
        """What a viewer joining now is sent first: the frames so far, many merged into one."""
        if len(self.frames) - self.merged_at > MERGE_AFTER:
            self.merged, self.merged_at = merge_frames(self.frames), len(self.frames)
        if self.merged is None:
            return list(self.frames)
        count, merged = self.merged
        return [*merged, *self.frames[count:]]


class Hub:
    """All live channels of this server process: one per run, plus the stations channel."""

    def __init__(self, *, max_frames: int = 256) -> None:
        self.max_frames = max_frames
        self._runs: dict[int, RunChannel] = {}
        self.station_listeners: list[Callable[[], None]] = []
        """Called on every ``stations_changed`` (the lab wall refreshes its snapshot)."""

    def channel(self, run_id: int) -> RunChannel:
        """The run's channel, created on first use."""
        chan = self._runs.get(run_id)
        if chan is None:
            chan = self._runs[run_id] = RunChannel()
        return chan

    def publish(self, run_id: int, frame: bytes) -> None:
        """Record a live frame and hand the same bytes to every viewer of the run."""
        chan = self.channel(run_id)
        chan.frames.append(frame)
        if chan.viewers:
            self._fan_out(chan.viewers, frame)

    @staticmethod
    def _fan_out(viewers: set[Viewer], payload: Payload) -> None:
        fan_out(viewers, payload)

    def notify(self, run_id: int, message: str) -> None:
        """Send a text message (status change) to the run's viewers."""
        self._fan_out(self.channel(run_id).viewers, message)

    def watched_run_ids(self) -> set[int]:
        """Runs that have at least one viewer in this process."""
        return {run_id for run_id, chan in self._runs.items() if chan.viewers}

    def subscribe(
        self,
        run_id: int,
        send: Sender,
        *,
        prologue: list[Payload],
        writer: PreparedWriter | None = None,
    ) -> Viewer:
        """A new viewer that first receives ``prologue`` and every frame so far, then live ones."""
        chan = self.channel(run_id)
        backlog = [*prologue, *chan.so_far()]
        viewer = Viewer(send, max_frames=self.max_frames, backlog=backlog, writer=writer)
        chan.viewers.add(viewer)
        return viewer

    def unsubscribe(self, run_id: int, viewer: Viewer) -> None:
        """Remove a viewer and stop its sender."""
        chan = self._runs.get(run_id)
        if chan is not None:
            chan.viewers.discard(viewer)
        viewer.cancel()

    def discard_if_unused(self, run_id: int) -> None:
        """Forget a channel that has neither frames nor viewers."""
        chan = self._runs.get(run_id)
        if chan is not None and not chan.viewers and not chan.frames:
            del self._runs[run_id]

    def end(self, run_id: int, message: str) -> None:
        """Send the end message, close the run's viewers after they flush, forget the channel."""
        chan = self._runs.pop(run_id, None)
        if chan is None:
            return
        for viewer in chan.viewers:
            viewer.push(message)
            viewer.close_after_flush()

    def frames_since(self, run_id: int, start: int) -> list[bytes]:
        """A live run's frames from the ``start``-th on (none once the run has ended)."""
        chan = self._runs.get(run_id)
        return chan.frames[start:] if chan else []

    def live_frames(self, run_id: int) -> list[bytes]:
        """Frames received so far for a run that is still live."""
        chan = self._runs.get(run_id)
        return list(chan.frames) if chan else []

    def stations_changed(self) -> None:
        """Some station changed: tell the listeners (the ``/ws/stations`` feed, the wall)."""
        for listener in self.station_listeners:
            listener()
