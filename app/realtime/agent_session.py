"""One agent connection's life: hello, heartbeats, run events, frames, results, goodbye.

What the connection may touch: only its own station's runs. A hello naming a run the station
does not hold is refused (logged, and the agent told ``run.cancel``); frames, starts and
results for such a run are refused and logged. A text message that does not fit its model
(``app.realtime.agent_messages``) closes the connection with ``CLOSE_BAD_REQUEST`` and the
reason; a live frame that is malformed or holds a non-finite sample is answered ``error``
``bad_frame`` and dropped (the live stream is best-effort); a LOG frame that does not match its
``run.result``, holds a non-finite sample or more samples than the run can have is answered
``error`` ``bad_result``, never stored nor acknowledged, and the run it was for ends
interrupted with the reason and the live samples received.

The process serving the connection owns the station while it lasts: it records itself with the
station (``server_id``), serves the station's control channel (assign, cancel, forget,
identify from any process; ``app.realtime.control``), and closes its connection when a newer
one of the same station opens on any process. Run transitions go through ``Transitions``.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from typing import TYPE_CHECKING, Any

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from app.realtime import agent_db
from app.realtime import agent_messages as wire
from app.realtime.agents import AgentConnection
from app.realtime.bus import Unsubscribe
from app.realtime.control import Request
from app.runs import lifecycle, storage
from app.runs.models import Run, RunData
from app.stations import calibration
from app.stations.models import Station
from hardware.station import frames, messages

if TYPE_CHECKING:
    from app.services import Services

log = logging.getLogger(__name__)


def _capacity(run: Run) -> int:
    """The most samples a run's log can hold (one spare for rounding)."""
    return round(run.duration_s * 1000 / run.ts_ms) + 1


class AgentSession:
    """Serves one authenticated agent connection (see ``hardware.station.messages``)."""

    def __init__(self, *, conn: AgentConnection, services: Services) -> None:
        self.conn = conn
        self.services = services
        self.sessions: sessionmaker[Session] = services.sessions
        self.registry = services.agents
        self.live = services.live
        self.transitions = services.transitions
        self.settings = services.settings
        self._detach: Unsubscribe | None = None
        self._replaced = False
        self._result: wire.RunResult | None = None
        self._stray_frames = 0
        self._last_seen_write = time.monotonic()
        self._battery_mv: int | None = None

    async def open(self, *, name: str, hello: wire.Hello) -> None:
        """Register the connection, record the device, send welcome.

        The connection takes no run until its welcome is sent (``welcomed``): a ``run.assign``
        must never overtake the welcome.
        """
        self.conn.capabilities = hello.capabilities
        control = self.services.control
        # An older connection of the station, on any process, closes (it is replaced).
        await control.send(self.station, Request("replaced", connection_id=self.conn.connection_id))
        old = self.registry.add(self.conn)
        if old is not None:
            await old.close(code=messages.CLOSE_REPLACED)
        # Listening before the station is online: a claim made for it must find us.
        self._detach = await control.attach(self.station, self.on_request)
        caps = hello.capabilities
        await run_in_threadpool(
            agent_db.mark_online,
            self.sessions,
            station_id=self.conn.station_id,
            connection_id=self.conn.connection_id,
            server_id=self.services.server_id,
            device=hello.device,
            max_log_samples=caps.max_log_samples if caps is not None else None,
        )
        refused = hello.current_run_id is not None and not await self._adopt(hello.current_run_id)
        await self._reconcile(pending=set(hello.pending_results))
        await self.conn.send(
            {
                "type": "welcome",
                "station_id": self.conn.station_id,
                "name": name,
                "heartbeat_s": self.settings.agent_heartbeat_s,
            }
        )
        if refused:  # the agent executes a run that is not its station's: stop it
            await self.conn.send({"type": "run.cancel", "run_id": hello.current_run_id})
        self.conn.welcomed.set()
        self.live.stations_changed()
        self.services.wake()

    async def _adopt(self, run_id: int) -> bool:
        """Take the run the agent says it still executes, if the station holds it (again)."""
        resumed, received = await run_in_threadpool(self._resume, run_id)
        if resumed or await run_in_threadpool(
            agent_db.holds_run, self.sessions, station_id=self.conn.station_id, run_id=run_id
        ):
            self.conn.run_id = run_id
            if resumed:  # its stream ended at the interruption: it starts over
                self.live.restart(run_id, received)
            return True
        log.warning("station %s claims run %s it does not hold (refused)", self.station, run_id)
        return False

    async def _reconcile(self, *, pending: set[int]) -> None:
        """After a hello: a run the station held that its agent neither runs nor has a result
        for was lost with it (the agent restarted): requeue it if it never started, else
        interrupt it."""
        held = await run_in_threadpool(self._held_run)
        if held is None or held == self.conn.run_id or held in pending:
            return
        reason = "the station restarted and lost the run"
        await self.transitions.lost(
            run_id=held, station_id=self.station, before=reason, during=reason
        )

    def _held_run(self) -> int | None:
        with self.sessions() as db:
            return db.scalar(select(Station.current_run_id).where(Station.id == self.station))

    async def on_request(self, request: Request) -> dict[str, Any] | None:
        """Serve a control request for this station, from any process (see ``control``)."""
        if request.op == "replaced":
            if request.connection_id != self.conn.connection_id:
                self._replaced = True
                self.registry.remove(self.conn)
                await self.conn.close(code=messages.CLOSE_REPLACED)
            return None
        if self._replaced:  # the newer connection, wherever it is, serves the station
            return None
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self.conn.welcomed.wait(), self.settings.agent_timeout_s)
        if request.op == "assign" and request.run_id is not None:
            await self._assign(request.run_id, request.spec or {})
        elif request.op in ("cancel", "forget") and request.run_id is not None:
            if request.run_id != self.conn.run_id:
                return None  # not (or no longer) what the agent executes
            if request.op == "forget":
                self.conn.run_id = None
            await self.conn.send({"type": "run.cancel", "run_id": request.run_id})
        elif request.op == "identify":
            return dict(await self.conn.identify(self.settings.identify_timeout_s) or {})
        return None

    async def _assign(self, run_id: int, spec: dict[str, Any]) -> None:
        if not self.conn.ready or self.conn.run_id not in (None, run_id):
            why = "station went away before the start" if not self.conn.ready else "station busy"
            await self.transitions.requeue(run_id=run_id, reason=why, station_id=self.station)
            return
        self.conn.run_id = run_id
        # A failed send closes the connection, and closing requeues the run it held (only
        # while the connection is still the station's: a newer one may execute it).
        await self.conn.send({"type": "run.assign", "run_id": run_id, "spec": spec})

    @property
    def station(self) -> int:
        """The connection's station id."""
        return self.conn.station_id

    async def serve(self) -> None:
        """Receive until the agent disconnects, falls silent for ``agent_timeout_s`` or sends
        an invalid message (then closed with ``CLOSE_BAD_REQUEST`` and the reason)."""
        try:
            await self._receive()
        except wire.BadMessage as err:
            log.warning("station %s: closing, %s", self.station, err.reason)
            reason = wire.close_reason(err.reason)
            await self.conn.close(code=messages.CLOSE_BAD_REQUEST, reason=reason)

    async def _receive(self) -> None:
        ws, timeout_s = self.conn.websocket, self.settings.agent_timeout_s
        loop = asyncio.get_running_loop()
        # One timeout, pushed back only once a tenth of it has passed (at most 1 s): a silent
        # agent is closed after timeout_s to timeout_s + slack. Re-arming it on every frame put
        # one cancelled timer per frame on the event loop's heap (750/s at full rate).
        slack = min(timeout_s / 10, 1.0)
        deadline = loop.time() + timeout_s
        with contextlib.suppress(TimeoutError, WebSocketDisconnect, RuntimeError):
            async with asyncio.timeout_at(deadline) as silence:
                while (event := await ws.receive())["type"] != "websocket.disconnect":
                    if (now := loop.time()) + timeout_s > deadline:
                        deadline = now + timeout_s + slack
                        silence.reschedule(deadline)
                    if event.get("bytes") is not None:
                        await self._on_bytes(event["bytes"])
                    elif event.get("text") is not None:
                        await self._on_text(event["text"])

    async def close(self) -> None:
        """Forget the connection; requeue or interrupt the run it held (unless a newer
        connection of the station took over, on any process: the run is that one's)."""
        removed = self.registry.remove(self.conn)
        # Offline first, so that the dispatcher stops choosing the station, then deaf.
        still_ours = (
            removed
            and not self._replaced
            and await run_in_threadpool(
                agent_db.mark_offline,
                self.sessions,
                station_id=self.conn.station_id,
                connection_id=self.conn.connection_id,
            )
        )
        if self._detach is not None:
            await self._detach()
            self._detach = None
        if not removed or self._replaced:
            return
        run_id, self.conn.run_id = self.conn.run_id, None
        if still_ours and run_id is not None:
            await self.transitions.lost(
                run_id=run_id,
                station_id=self.station,
                before="station disconnected before start",
                during="station disconnected during the run",
            )
        self.live.stations_changed()
        self.services.wake()

    async def _on_text(self, text: str) -> None:
        message = wire.parse(text)
        if isinstance(message, wire.Heartbeat):
            await self._on_heartbeat(message.battery_mv)
        elif isinstance(message, wire.RunStarted):
            await self._on_started(message.run_id)
        elif isinstance(message, wire.RunResult):
            self._result = message
        elif isinstance(message, wire.Identified):
            self.conn.identified(message.model_dump())
        elif isinstance(message, wire.AgentError):
            log.warning("station %s reports: %s", self.station, message)
        else:
            log.info("station %s: message of unknown type ignored: %.200s", self.station, text)

    async def _on_heartbeat(self, battery_mv: int | None) -> None:
        # last_seen only needs to be fresher than agent_timeout_s: skip most writes.
        now = time.monotonic()
        stale = now - self._last_seen_write >= self.settings.agent_timeout_s / 4
        if not stale and battery_mv == self._battery_mv:
            return
        self._last_seen_write, self._battery_mv = now, battery_mv
        await run_in_threadpool(
            agent_db.heartbeat,
            self.sessions,
            station_id=self.conn.station_id,
            connection_id=self.conn.connection_id,
            battery_mv=battery_mv,
        )

    async def _on_started(self, run_id: int) -> None:
        if run_id != self.conn.run_id:
            log.warning("station %s started run %r it was not given", self.station, run_id)
            return
        await self.transitions.started(run_id=run_id, station_id=self.station)

    def _resume(self, run_id: int) -> tuple[bool, bytes | None]:
        """The agent still executes a run that was interrupted when it lost us: running again.

        Returns whether it was resumed, and the samples stored at the interruption as one live
        frame, so that the resumed run's stream (late joiners, a second interruption) starts
        with them (None when it had none).
        """
        with self.sessions() as db:
            if not lifecycle.resume(db, run_id=run_id, station_id=self.conn.station_id):
                return False, None
            row = db.get(RunData, run_id)
            if row is None or row.complete or row.n_samples == 0:
                return True, None
            columns = storage.unpack(row)
        return True, frames.encode_frame(run_id=run_id, seq=0, first_index=0, columns=columns)

    async def _on_bytes(self, payload: bytes) -> None:
        try:
            header = frames.peek_header(payload)
        except frames.FrameError as err:
            await self._complain("bad_frame", str(err))
            return
        run_id = header.run_id
        if header.is_log:
            await self._on_log(run_id, payload)
        elif run_id != self.conn.run_id:
            self._stray(run_id)
        elif (why := wire.check_live(header, payload)) is not None:
            await self._complain("bad_frame", why)
        else:
            self.live.publish(run_id, payload)

    def _stray(self, run_id: int) -> None:
        self._stray_frames += 1
        if self._stray_frames in (1, 100, 10_000):
            log.warning(
                "station %s: frames for run %s it does not hold (rejected, %d so far)",
                self.station,
                run_id,
                self._stray_frames,
            )

    async def _complain(self, code: str, message: str) -> None:
        await self.conn.send({"type": "error", "code": code, "message": message})

    async def _on_log(self, run_id: int, payload: bytes) -> None:
        result, self._result = self._result, None
        if result is None or result.run_id != run_id:
            log.warning("station %s: log for run %s without its run.result", self.station, run_id)
            return
        try:
            frame = frames.decode_frame(payload)
        except frames.FrameError as err:
            await self._complain("bad_frame", str(err))
            return
        if (why := wire.check_log(frame, result)) is not None:
            await self._refuse_result(run_id, why)
            return
        why, stored, moved, run = await run_in_threadpool(self._finish, result, frame)
        if why is not None:
            await self._refuse_result(run_id, why)
            return
        if self.conn.run_id == run_id:
            self.conn.run_id = None
        if not stored:
            # Not this station's run (or no longer one it may finish): nothing is stored, the
            # run's live viewers go on, and without an ack the agent keeps the result.
            refused = f"result for run {run_id} refused: the station does not hold that run"
            await self._complain("result_refused", refused)
            return
        await self.conn.send({"type": "run.ack", "run_id": run_id})
        if run is not None and moved:
            self.transitions.emit_run(run)

    async def _refuse_result(self, run_id: int, why: str) -> None:
        """Refuse an invalid result; the run it was for (if this connection holds it) ends
        interrupted with the reason, so it is neither corrupted nor left running."""
        log.warning("station %s: result for run %s refused: %s", self.station, run_id, why)
        await self._complain("bad_result", f"result for run {run_id} refused: {why}")
        if self.conn.run_id != run_id:
            return
        self.conn.run_id = None
        reason = f"the station's result was refused: {why}"[:500]
        await self.transitions.interrupt(run_id=run_id, reason=reason, station_id=self.station)

    def _finish(
        self, result: wire.RunResult, frame: frames.Frame
    ) -> tuple[str | None, bool, bool, Run | None]:
        """(why the log is refused or None, whether it is stored, whether this stored it — a
        result delivered again is acknowledged, not stored twice —, the run): worker thread."""
        run_id = result.run_id
        with self.sessions() as db:
            run = db.get(Run, run_id)
            mine = run is not None and run.station_id == self.conn.station_id
            if mine and run is not None and frame.n_samples > (most := _capacity(run)):
                why = f"log with {frame.n_samples} samples, the run has at most {most}"
                return why, False, False, run
            row = db.get(RunData, run_id)
            again = row is not None and row.complete
            stored = lifecycle.finish(
                db,
                run_id=run_id,
                station_id=self.conn.station_id,
                outcome=result.outcome,
                reason=result.reason,
                names=list(result.columns),
                columns=frame.columns,
                then=calibration.on_finished,  # a calibration or health run's verdict
            )
            if not stored:
                log.warning("station %s: result for run %s not accepted", self.station, run_id)
            return None, stored, stored and not again, db.get(Run, run_id)
