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
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from typing import Any

from sqlalchemy.orm import Session, sessionmaker
from starlette.concurrency import run_in_threadpool
from starlette.websockets import WebSocketDisconnect

from app.realtime import agent_db
from app.realtime import agent_messages as wire
from app.realtime.agents import AgentConnection
from app.runs import lifecycle, storage
from app.runs.models import Run, RunData, RunStatus
from app.scheduling.dispatcher import end_message
from app.stations import calibration
from hardware.station import frames, messages

log = logging.getLogger(__name__)
STATIONS_CHANGED = messages.encode({"type": "stations.changed"})


def _capacity(run: Run) -> int:
    """The most samples a run's log can hold (one spare for rounding)."""
    return round(run.duration_s * 1000 / run.ts_ms) + 1


class AgentSession:
    """Serves one authenticated agent connection (see ``hardware.station.messages``)."""

    def __init__(self, *, conn: AgentConnection, state: Any) -> None:
        self.conn = conn
        self.sessions: sessionmaker[Session] = state.sessions
        self.registry = state.agents
        self.hub = state.hub
        self.dispatcher = state.dispatcher
        self.settings = state.settings
        self._result: wire.RunResult | None = None
        self._stray_frames = 0
        self._last_seen_write = time.monotonic()
        self._battery_mv: int | None = None

    async def open(self, *, name: str, hello: wire.Hello) -> None:
        """Register the connection, record the device, send welcome.

        The connection takes no run until its welcome is sent (``ready``): a ``run.assign``
        must never overtake the welcome.
        """
        self.conn.capabilities = hello.capabilities
        old = self.registry.add(self.conn)
        if old is not None:
            await old.close(code=messages.CLOSE_REPLACED)
        await run_in_threadpool(
            agent_db.mark_online,
            self.sessions,
            station_id=self.conn.station_id,
            connection_id=self.conn.connection_id,
            device=hello.device,
        )
        refused = hello.current_run_id is not None and not await self._adopt(hello.current_run_id)
        await self.dispatcher.reconcile(self.conn, pending=set(hello.pending_results))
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
        self.conn.ready = True
        self.hub.stations_changed(STATIONS_CHANGED)
        self.dispatcher.wake()

    async def _adopt(self, run_id: int) -> bool:
        """Take the run the agent says it still executes, if the station holds it (again)."""
        resumed, received = await run_in_threadpool(self._resume, run_id)
        if resumed or await run_in_threadpool(
            agent_db.holds_run, self.sessions, station_id=self.conn.station_id, run_id=run_id
        ):
            self.conn.run_id = run_id
            if received is not None:
                self.hub.publish(run_id, received)
            return True
        log.warning("station %s claims run %s it does not hold (refused)", self.station, run_id)
        return False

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
        # One timeout re-armed per message: cheaper than a wait_for task per frame.
        with contextlib.suppress(TimeoutError, WebSocketDisconnect, RuntimeError):
            async with asyncio.timeout(timeout_s) as silence:
                while (event := await ws.receive())["type"] != "websocket.disconnect":
                    silence.reschedule(loop.time() + timeout_s)
                    if event.get("bytes") is not None:
                        await self._on_bytes(event["bytes"])
                    elif event.get("text") is not None:
                        await self._on_text(event["text"])

    async def close(self) -> None:
        """Forget the connection; requeue or interrupt the run it held."""
        if self.registry.remove(self.conn):
            await run_in_threadpool(
                agent_db.mark_offline,
                self.sessions,
                station_id=self.conn.station_id,
                connection_id=self.conn.connection_id,
            )
            await self.dispatcher.agent_lost(self.conn)
            self.hub.stations_changed(STATIONS_CHANGED)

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
        started = await run_in_threadpool(self._mark_started, run_id)
        if started:
            self.hub.notify(run_id, messages.encode({"type": "status", "status": "running"}))
            self.hub.stations_changed(STATIONS_CHANGED)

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

    def _mark_started(self, run_id: int) -> bool:
        with self.sessions() as db:
            return lifecycle.mark_started(db, run_id=run_id, station_id=self.conn.station_id)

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
            self.hub.publish(run_id, payload)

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
        why, stored, run = await run_in_threadpool(self._finish, result, frame)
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
        self._ended(run_id, run)

    def _ended(self, run_id: int, run: Run | None) -> None:
        self.hub.end(run_id, end_message(run))
        self.hub.stations_changed(STATIONS_CHANGED)
        self.dispatcher.wake()

    async def _refuse_result(self, run_id: int, why: str) -> None:
        """Refuse an invalid result; the run it was for (if this connection holds it) ends
        interrupted with the reason, so it is neither corrupted nor left running."""
        log.warning("station %s: result for run %s refused: %s", self.station, run_id, why)
        await self._complain("bad_result", f"result for run {run_id} refused: {why}")
        if self.conn.run_id != run_id:
            return
        self.conn.run_id = None
        reason = f"the station's result was refused: {why}"[:500]
        run = await run_in_threadpool(
            self.dispatcher.interrupt_live, run_id, reason, self.conn.station_id
        )
        if run is not None and run.status == RunStatus.INTERRUPTED:
            self._ended(run_id, run)

    def _finish(
        self, result: wire.RunResult, frame: frames.Frame
    ) -> tuple[str | None, bool, Run | None]:
        """(why the log is refused or None, whether it was stored, the run) — worker thread."""
        run_id = result.run_id
        with self.sessions() as db:
            run = db.get(Run, run_id)
            mine = run is not None and run.station_id == self.conn.station_id
            if mine and run is not None and frame.n_samples > (most := _capacity(run)):
                return f"log with {frame.n_samples} samples, the run has at most {most}", False, run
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
            return None, stored, db.get(Run, run_id)
