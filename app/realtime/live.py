"""The lab's live runs, whichever process produces or watches them.

Producers (an agent's connection, the twin runner, the dispatcher, a cancel) call
:meth:`LiveRuns.publish`, :meth:`~LiveRuns.notify` and :meth:`~LiveRuns.end`; viewers
:meth:`~LiveRuns.watch`. Both may be in any process:

- **one process** (the in-process bus): straight into this process's :class:`~app.realtime.hub.Hub`,
  exactly as before there was a bus (the agents' hot path pays nothing for it);
- **several processes** (Redis): every message of a run goes, in order, to the run's stream
  ``run:{id}`` through one outbox task per process; every process with a viewer of the run
  (or a lab wall showing it) follows that stream from its first entry into its own hub, so a
  viewer joining late on any process gets the samples so far, and each process fans out to its
  own viewers with the hub's bounded drop-oldest queues. The stream expires ``RUN_TTL_S`` after
  the run's end. When Redis is lost, the viewers are told ``{"type": "live", "state":
  "interrupted"}`` (and ``"resumed"`` when it is back) rather than left to wonder.

The stations' changes (``stations`` channel) and the queue's forecast (``queue`` channel, one
message per dispatcher pass with every queued run's position) reach every process the same way.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

from app.realtime.bus import EventBus, LocalBus, Unsubscribe
from app.realtime.hub import Hub, Payload, PreparedWriter, Sender, Viewer
from app.scheduling.forecast_feed import Forecast
from hardware.station import messages

log = logging.getLogger(__name__)
RUN_TTL_S = 120.0
"""How long an ended run's stream stays readable (a viewer whose page loads just after the end
reads the stored run instead)."""
INTERRUPTED = messages.encode({"type": "live", "state": "interrupted"})
RESUMED = messages.encode({"type": "live", "state": "resumed"})
FRAME, TEXT, END = b"F", b"T", b"E"  # the first byte of a run stream's entry
QueueListener = Callable[[Forecast], None]


OUTBOX_BATCH = 500
"""The most messages one round trip to Redis carries."""


def _stream(run_id: int) -> str:
    return f"run:{run_id}"


@dataclass(frozen=True, slots=True)
class _Append:
    """One entry for a run's stream, waiting in the outbox."""

    stream: str
    message: bytes


Job = _Append | Callable[[], Awaitable[object]]


def _batches(jobs: list[Job]) -> list[list[_Append] | Callable[[], Awaitable[object]]]:
    """``jobs`` in order, consecutive appends grouped."""
    out: list[list[_Append] | Callable[[], Awaitable[object]]] = []
    for job in jobs:
        if isinstance(job, _Append):
            if out and isinstance(out[-1], list):
                out[-1].append(job)
            else:
                out.append([job])
        else:
            out.append(job)
    return out


@dataclass
class _Held:
    """A run this process follows: how many viewers or walls need it, and how to stop."""

    count: int = 0
    unfollow: Unsubscribe | None = None
    ready: asyncio.Event = field(default_factory=asyncio.Event)


class LiveRuns:
    """Every live run of the lab, as one process sees and feeds it (see the module)."""

    def __init__(self, *, hub: Hub, bus: EventBus) -> None:
        self.hub, self.bus = hub, bus
        self.shared = not isinstance(bus, LocalBus)
        """Whether other processes share the lab (Redis): then everything goes through the bus."""
        self._held: dict[int, _Held] = {}
        self._outbox: asyncio.Queue[Job] = asyncio.Queue()
        self._task: asyncio.Task[None] | None = None
        self._unsubscribe: list[Unsubscribe] = []
        self.queue_listeners: list[QueueListener] = []
        """Called with each pass's queue forecast (``app.scheduling.forecast_feed``)."""

    async def start(self) -> None:
        """Listen to the stations' and the queue's channels; start the outbox (with Redis)."""
        if not self.shared:
            return
        self._task = asyncio.create_task(self._send_outbox(), name="live-outbox")
        self._unsubscribe = [
            await self.bus.subscribe("stations", lambda _m: self.hub.stations_changed()),
            await self.bus.subscribe("queue", self._on_queue),
        ]
        self.bus.on_connection(self._connection)

    async def stop(self) -> None:
        """Deliver what is in the outbox, then stop listening."""
        for unsubscribe in self._unsubscribe:
            await unsubscribe()
        self._unsubscribe = []
        for run_id in list(self._held):
            await self._unfollow(run_id)
        if self._task is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._outbox.join(), 5)
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
            self._task = None

    # -- producers ---------------------------------------------------------------------------

    def publish(self, run_id: int, frame: bytes) -> None:
        """A live frame of the run (binary, as an agent sends it)."""
        if self.shared:
            self._outbox.put_nowait(_Append(_stream(run_id), FRAME + frame))
        else:
            self.hub.publish(run_id, frame)

    def notify(self, run_id: int, text: str) -> None:
        """A text message (a status change) for the run's viewers."""
        if self.shared:
            self._outbox.put_nowait(_Append(_stream(run_id), TEXT + text.encode()))
        else:
            self.hub.notify(run_id, text)

    def end(self, run_id: int, text: str) -> None:
        """The run is over: its viewers get ``text`` and are closed once flushed."""
        if self.shared:
            self._outbox.put_nowait(_Append(_stream(run_id), END + text.encode()))
            self._send(self.bus.retire, _stream(run_id), RUN_TTL_S)
        else:
            self.hub.end(run_id, text)

    def restart(self, run_id: int, first: bytes | None) -> None:
        """The run goes on after an end (a resumed run): its stream starts over with ``first``
        (the samples stored so far as one frame, or nothing)."""
        if self.shared:
            self._send(self.bus.discard, _stream(run_id))
        if first is not None:
            self.publish(run_id, first)

    def stations_changed(self) -> None:
        """Some station's status changed: every process's station viewers and walls hear it."""
        if self.shared:
            self._send(self.bus.publish, "stations", b"")
        else:
            self.hub.stations_changed()

    def forecast(self, forecast: Forecast) -> None:
        """The leader's queue forecast of this pass, for every process."""
        if self.shared:
            self._send(self.bus.publish, "queue", forecast.encode())
        else:
            self._tell_queue(forecast)

    async def frames(self, run_id: int) -> list[bytes]:
        """The run's live frames so far, from whichever process received them."""
        if not self.shared:
            return self.hub.live_frames(run_id)
        await self.flush()
        entries = await self.bus.read(_stream(run_id))
        return [entry[1:] for entry in entries if entry[:1] == FRAME]

    async def flush(self) -> None:
        """Wait until what this process sent has reached the bus."""
        if self.shared:
            await self._outbox.join()

    def _send(self, call: Callable[..., Awaitable[object]], *args: object) -> None:
        self._outbox.put_nowait(lambda: call(*args))

    async def _send_outbox(self) -> None:
        """Send in order; the stream entries waiting one after another go in one round trip."""
        while True:
            jobs = [await self._outbox.get()]
            while not self._outbox.empty() and len(jobs) < OUTBOX_BATCH:
                jobs.append(self._outbox.get_nowait())
            try:
                for batch in _batches(jobs):
                    if isinstance(batch, list) and len(batch) == 1:
                        await self.bus.append(batch[0].stream, batch[0].message)
                    elif isinstance(batch, list):
                        await self.bus.append_many([(a.stream, a.message) for a in batch])
                    else:
                        await batch()
            except Exception:
                log.exception("live data: messages could not be sent")
            finally:
                for _ in jobs:
                    self._outbox.task_done()

    # -- viewers -----------------------------------------------------------------------------

    async def watch(
        self,
        run_id: int,
        send: Sender,
        *,
        prologue: list[Payload],
        writer: PreparedWriter | None = None,
    ) -> Viewer:
        """A viewer of the run: ``prologue``, the frames so far, then live ones and the end."""
        await self.hold(run_id)
        return self.hub.subscribe(run_id, send, prologue=prologue, writer=writer)

    async def unwatch(self, run_id: int, viewer: Viewer) -> None:
        """The viewer has gone."""
        self.hub.unsubscribe(run_id, viewer)
        await self.release(run_id)
        self.hub.discard_if_unused(run_id)

    async def hold(self, run_id: int) -> None:
        """Keep the run's frames coming into this process's hub (a viewer, a wall)."""
        if not self.shared:
            return
        held = self._held.setdefault(run_id, _Held())
        held.count += 1
        if held.count == 1:
            held.unfollow = await self.bus.follow(
                _stream(run_id), lambda entry: self._on_entry(run_id, entry)
            )
            held.ready.set()
        else:
            await held.ready.wait()

    async def release(self, run_id: int) -> None:
        """One holder of the run fewer; the last one stops following its stream."""
        held = self._held.get(run_id)
        if held is None:
            return
        held.count -= 1
        if held.count <= 0:
            await self._unfollow(run_id)

    async def _unfollow(self, run_id: int) -> None:
        held = self._held.pop(run_id, None)
        if held is not None and held.unfollow is not None:
            await held.unfollow()

    def _on_entry(self, run_id: int, entry: bytes) -> None:
        kind, body = entry[:1], entry[1:]
        if kind == FRAME:
            self.hub.publish(run_id, body)
        elif kind == TEXT:
            self.hub.notify(run_id, body.decode())
        elif kind == END:
            self.hub.end(run_id, body.decode())

    def _on_queue(self, body: bytes) -> None:
        try:
            forecast = Forecast.decode(body)
        except ValueError:
            log.warning("live data: unreadable queue forecast ignored")
            return
        self._tell_queue(forecast)

    def _tell_queue(self, forecast: Forecast) -> None:
        for listener in list(self.queue_listeners):
            try:
                listener(forecast)
            except Exception:
                log.exception("live data: queue listener %r failed", listener)

    def _connection(self, connected: bool) -> None:
        message = RESUMED if connected else INTERRUPTED
        for run_id in self.hub.watched_run_ids():
            self.hub.notify(run_id, message)
