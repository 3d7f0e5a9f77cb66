"""One agent connection's life: hello, heartbeats, run events, frames, results, goodbye."""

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
from app.realtime.agents import AgentConnection
from app.runs import lifecycle, storage
from app.runs.models import Run, RunData
from app.scheduling.dispatcher import end_message
from app.stations import calibration
from hardware.station import frames, messages

log = logging.getLogger(__name__)


class AgentSession:
    """Serves one authenticated agent connection (see ``hardware.station.messages``)."""

    def __init__(self, *, conn: AgentConnection, state: Any) -> None:
        self.conn = conn
        self.sessions: sessionmaker[Session] = state.sessions
        self.registry = state.agents
        self.hub = state.hub
        self.dispatcher = state.dispatcher
        self.settings = state.settings
        self._result_meta: dict[str, Any] | None = None
        self._stray_frames = 0
        self._last_seen_write = time.monotonic()
        self._battery_mv: object = None

    async def open(self, *, name: str, hello: dict[str, Any]) -> None:
        """Register the connection, record the device, send welcome.

        The connection takes no run until its welcome is sent (``ready``): a ``run.assign``
        must never overtake the welcome.
        """
        current, pending = hello.get("current_run_id"), hello.get("pending_results")
        self.conn.run_id = current if isinstance(current, int) else None
        old = self.registry.add(self.conn)
        if old is not None:
            await old.close(code=messages.CLOSE_REPLACED)
        raw_device = hello.get("device")
        device: dict[str, Any] = raw_device if isinstance(raw_device, dict) else {}
        await run_in_threadpool(
            agent_db.mark_online,
            self.sessions,
            station_id=self.conn.station_id,
            connection_id=self.conn.connection_id,
            device=device,
        )
        if self.conn.run_id is not None:
            received = await run_in_threadpool(self._resume, self.conn.run_id)
            if received is not None:
                self.hub.publish(self.conn.run_id, received)
        await self.dispatcher.reconcile(
            self.conn, pending={p for p in pending or [] if isinstance(p, int)}
        )
        await self.conn.send(
            {
                "type": "welcome",
                "station_id": self.conn.station_id,
                "name": name,
                "heartbeat_s": self.settings.agent_heartbeat_s,
            }
        )
        self.conn.ready = True
        self.hub.stations_changed(messages.encode({"type": "stations.changed"}))
        self.dispatcher.wake()

    async def serve(self) -> None:
        """Receive until the agent disconnects or falls silent for ``agent_timeout_s``."""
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
            self.hub.stations_changed(messages.encode({"type": "stations.changed"}))

    async def _on_text(self, text: str) -> None:
        try:
            message = messages.decode(text)
        except messages.MessageError as err:
            await self.conn.send({"type": "error", "code": "bad_message", "message": str(err)})
            return
        kind = message["type"]
        if kind == "heartbeat":
            await self._on_heartbeat(message.get("battery_mv"))
        elif kind == "run.started":
            await self._on_started(message.get("run_id"))
        elif kind == "run.result":
            self._result_meta = message
        elif kind == "station.identified":
            self.conn.identified(message)
        elif kind == "error":
            log.warning("station %s reports: %s", self.conn.station_id, message)

    async def _on_heartbeat(self, battery_mv: object) -> None:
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

    async def _on_started(self, run_id: object) -> None:
        if not isinstance(run_id, int) or run_id != self.conn.run_id:
            log.warning("station %s started run %r it was not given", self.conn.station_id, run_id)
            return
        started = await run_in_threadpool(self._mark_started, run_id)
        if started:
            self.hub.notify(run_id, messages.encode({"type": "status", "status": "running"}))
            self.hub.stations_changed(messages.encode({"type": "stations.changed"}))

    def _resume(self, run_id: int) -> bytes | None:
        """The agent still executes a run that was interrupted when it lost us: running again.

        Returns the samples stored at the interruption as one live frame, so that the resumed
        run's stream (late joiners, a second interruption) starts with them; None when the run
        was not resumed or had none.
        """
        with self.sessions() as db:
            if not lifecycle.resume(db, run_id=run_id, station_id=self.conn.station_id):
                return None
            row = db.get(RunData, run_id)
            if row is None or row.complete or row.n_samples == 0:
                return None
            columns = storage.unpack(row)
        return frames.encode_frame(run_id=run_id, seq=0, first_index=0, columns=columns)

    def _mark_started(self, run_id: int) -> bool:
        with self.sessions() as db:
            return lifecycle.mark_started(db, run_id=run_id, station_id=self.conn.station_id)

    async def _on_bytes(self, payload: bytes) -> None:
        try:
            header = frames.peek_header(payload)
        except frames.FrameError as err:
            await self.conn.send({"type": "error", "code": "bad_frame", "message": str(err)})
            return
        run_id = header.run_id
        if header.is_log:
            await self._on_log(run_id, payload)
        elif run_id == self.conn.run_id:
            self.hub.publish(run_id, payload)
        else:
            self._stray_frames += 1
            if self._stray_frames in (1, 100, 10_000):
                log.warning(
                    "station %s: frames for run %s it does not hold (rejected, %d so far)",
                    self.conn.station_id,
                    run_id,
                    self._stray_frames,
                )

    async def _on_log(self, run_id: int, payload: bytes) -> None:
        meta, self._result_meta = self._result_meta, None
        if meta is None or meta.get("run_id") != run_id:
            log.warning(
                "station %s: log for run %s without its run.result", self.conn.station_id, run_id
            )
            return
        try:
            frame = frames.decode_frame(payload)
        except frames.FrameError as err:
            await self.conn.send({"type": "error", "code": "bad_frame", "message": str(err)})
            return
        stored, run = await run_in_threadpool(self._finish, run_id, meta, frame)
        if self.conn.run_id == run_id:
            self.conn.run_id = None
        if not stored:
            # Not this station's run (or no longer one it may finish): nothing is stored, the
            # run's live viewers go on, and without an ack the agent keeps the result.
            refused = f"result for run {run_id} refused: the station does not hold that run"
            await self.conn.send({"type": "error", "code": "result_refused", "message": refused})
            return
        await self.conn.send({"type": "run.ack", "run_id": run_id})
        self.hub.end(run_id, end_message(run))
        self.hub.stations_changed(messages.encode({"type": "stations.changed"}))
        self.dispatcher.wake()

    def _finish(
        self, run_id: int, meta: dict[str, Any], frame: frames.Frame
    ) -> tuple[bool, Run | None]:
        names = [str(c) for c in meta.get("columns", messages.LOG_COLUMNS)]
        if len(names) != frame.columns.shape[0]:
            names = [*messages.LOG_COLUMNS, *(f"x{i}" for i in range(frame.columns.shape[0] - 4))]
        reason = meta.get("reason")
        with self.sessions() as db:
            stored = lifecycle.finish(
                db,
                run_id=run_id,
                station_id=self.conn.station_id,
                outcome=str(meta.get("outcome", "failed")),
                reason=str(reason) if reason else None,
                names=names,
                columns=frame.columns,
                then=calibration.on_finished,  # a calibration or health run's verdict
            )
            if not stored:
                log.warning(
                    "station %s: result for run %s not accepted", self.conn.station_id, run_id
                )
            return stored, db.get(Run, run_id)
