"""The viewers role of ``bench/fanout.py`` and ``bench/scale.py`` (see ``fanout_load.py``).

Viewers use the websockets sans-I/O client inside an ``asyncio.Protocol``, so a frame's receipt
time is taken in ``data_received``, before any queueing in the client. A stalled viewer sets a
small receive buffer, completes the handshake, then stops reading its socket: TCP backpressure
reaches the server, whose write buffer fills and whose sender for that viewer blocks.
"""

from __future__ import annotations

import asyncio
import json
import socket
import time
from pathlib import Path
from typing import Any

import numpy as np
from fanout_load import (
    CONNECT_CONCURRENCY,
    CONNECT_TIMEOUT_S,
    SEQ_AT,
    emit,
    next_command,
    read_stdin,
)
from websockets.asyncio.client import connect
from websockets.client import ClientProtocol
from websockets.frames import Frame, Opcode
from websockets.http11 import Response
from websockets.uri import parse_uri

STALLED_RCVBUF = 4096


class ViewerProtocol(asyncio.Protocol):
    """A ``/ws/runs/{id}`` viewer on the websockets sans-I/O client; records (seq, receipt time).

    With ``stall`` it stops reading its socket once the handshake is done, until ``drain()``.
    """

    def __init__(self, url: str, token: str, run_id: int, *, stall: bool = False) -> None:
        self.run_id, self.stall = run_id, stall
        self.ws = ClientProtocol(parse_uri(url), max_size=None)
        self.request = self.ws.connect()
        self.request.headers["Authorization"] = f"Bearer {token}"
        self.transport: asyncio.Transport | None = None
        loop = asyncio.get_running_loop()
        self.accepted: asyncio.Future[None] = loop.create_future()  # the 101 response
        self.opened: asyncio.Future[None] = loop.create_future()  # the hello: subscribed
        self.lost: asyncio.Future[None] = loop.create_future()
        self.lost_at = 0.0
        self.local_port = 0
        self.seqs: list[int] = []
        self.times: list[float] = []
        self.texts: list[str] = []
        self.wrong_run = 0
        self.last_data = 0.0
        self.close_code: int | None = None
        self.upstream = ""  # the server process nginx picked (X-Upstream), when behind nginx
        self.failed: str | None = None  # why it never got subscribed

    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        assert isinstance(transport, asyncio.Transport)
        self.transport = transport
        self.ws.send_request(self.request)
        self._flush()

    def data_received(self, data: bytes) -> None:
        now = time.time()
        self.last_data = now
        self.ws.receive_data(data)
        for event in self.ws.events_received():
            if isinstance(event, Frame):
                self._on_frame(event, now)
            elif isinstance(event, Response):
                self._on_response(event)
        self._flush()

    def _on_frame(self, frame: Frame, now: float) -> None:
        if frame.opcode is Opcode.BINARY:
            run_id, seq = SEQ_AT.unpack_from(frame.data, 4)
            if run_id != self.run_id:
                self.wrong_run += 1
            self.seqs.append(seq)
            self.times.append(now)
        elif frame.opcode is Opcode.TEXT:
            self.texts.append(bytes(frame.data).decode())
            if not self.opened.done():
                self.opened.set_result(None)
        elif frame.opcode is Opcode.CLOSE and self.ws.close_rcvd is not None:
            self.close_code = self.ws.close_rcvd.code

    def _on_response(self, response: Response) -> None:
        if self.ws.handshake_exc is not None:
            error = RuntimeError(f"handshake refused: HTTP {response.status_code}")
            for future in (self.accepted, self.opened):
                if not future.done():
                    future.set_exception(error)
            return
        self.upstream = response.headers.get("X-Upstream", "")
        if not self.accepted.done():
            self.accepted.set_result(None)
        if self.stall and self.transport is not None:
            self.transport.pause_reading()

    def _flush(self) -> None:
        assert self.transport is not None
        for chunk in self.ws.data_to_send():
            if chunk:
                self.transport.write(chunk)
            elif self.transport.can_write_eof():
                self.transport.write_eof()

    def connection_lost(self, exc: Exception | None) -> None:
        self.lost_at = time.time()
        for future in (self.accepted, self.opened):
            if not future.done():
                future.set_exception(ConnectionError(f"connection lost: {exc}"))
        if not self.lost.done():
            self.lost.set_result(None)

    async def drain(self, idle_s: float, limit_s: float) -> None:
        """Read again until the server closes, ``idle_s`` passes without data, or ``limit_s``."""
        if self.transport is None:
            return
        self.transport.resume_reading()
        self.last_data = time.time()
        deadline = time.time() + limit_s
        while not self.lost.done() and time.time() < deadline:
            if time.time() - self.last_data > idle_s:
                break
            await asyncio.sleep(0.05)

    def close(self) -> None:
        """Drop the connection (the benchmark is over)."""
        if self.transport is not None:
            self.transport.abort()


def _viewer(cfg: dict[str, Any], run_id: int, *, stall: bool = False) -> ViewerProtocol:
    return ViewerProtocol(f"{cfg['ws_url']}/ws/runs/{run_id}", cfg["token"], run_id, stall=stall)


async def _open_viewer(
    cfg: dict[str, Any], proto: ViewerProtocol, *, gate: asyncio.Semaphore
) -> ViewerProtocol:
    loop = asyncio.get_running_loop()
    stall = proto.stall
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    if stall:  # a small window, so backpressure reaches the server after a few kB
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, STALLED_RCVBUF)
        if cfg["stalled_mss"]:  # keeps the server's send-buffer autotuning small, see README
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_MAXSEG, int(cfg["stalled_mss"]))
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    sock.setblocking(False)
    async with gate:
        try:
            await asyncio.wait_for(loop.sock_connect(sock, ("127.0.0.1", int(cfg["port"]))), 10)
            await loop.create_connection(lambda: proto, sock=sock)
            proto.local_port = int(sock.getsockname()[1])
            await asyncio.wait_for(proto.accepted if stall else proto.opened, CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, RuntimeError, ConnectionError) as err:
            # Kept, with no receipts: every frame of its run counts as missing for it.
            proto.failed = f"{type(err).__name__}: {err}"
            proto.lost_at = proto.lost_at or time.time()
            proto.close()
            sock.close()
    return proto


async def _open_all(
    cfg: dict[str, Any], protos: list[ViewerProtocol], gate: asyncio.Semaphore
) -> list[ViewerProtocol]:
    """Subscribe every viewer, ``CONNECT_CONCURRENCY`` at a time, until ``ready_timeout_s``:
    those not subscribed by then are given up (kept, with no receipts)."""
    tasks = [asyncio.create_task(_open_viewer(cfg, proto, gate=gate)) for proto in protos]
    _, late = await asyncio.wait(tasks, timeout=cfg.get("ready_timeout_s"))
    for task in late:
        task.cancel()
    await asyncio.gather(*late, return_exceptions=True)
    for proto, task in zip(protos, tasks, strict=True):
        if task in late:
            proto.failed = f"not subscribed within {cfg['ready_timeout_s']:g} s"
            proto.lost_at = proto.lost_at or time.time()
            proto.close()
    return protos


async def _wall_viewer(cfg: dict[str, Any], counts: dict[str, int]) -> None:
    """A lab wall viewer (``/ws/lab``): counts its messages and the samples they carry."""
    headers = {"Authorization": f"Bearer {cfg['token']}"}
    url = cfg["ws_url"] + "/ws/lab"
    async with connect(url, additional_headers=headers, compression=None, max_size=None) as ws:
        async for raw in ws:
            message = json.loads(raw)
            counts[message["type"]] = counts.get(message["type"], 0) + 1
            if message["type"] == "samples":
                counts["points"] = counts.get("points", 0) + sum(
                    len(run["t"]) for run in message["runs"]
                )


async def run_viewers(cfg: dict[str, Any]) -> None:
    """The viewers role: ``ready`` once all are subscribed; ``stall`` adds stalled ones."""
    commands = await read_stdin()
    gate = asyncio.Semaphore(CONNECT_CONCURRENCY)
    started = time.monotonic()
    healthy = await _open_all(cfg, [_viewer(cfg, rid) for rid in cfg["assign"]], gate)
    seconds = time.monotonic() - started
    wall_counts: dict[str, int] = {}
    walls = [asyncio.create_task(_wall_viewer(cfg, wall_counts)) for _ in range(cfg["wall"])]
    failed = [v.failed for v in healthy if v.failed]
    upstreams = [v.upstream for v in healthy]
    subscribed = len(healthy) - len(failed)
    emit("ready", viewers=subscribed, failed=failed[:3], upstreams=upstreams, seconds=seconds)
    stalled: list[ViewerProtocol] = []
    while (command := await next_command(commands)) != "stop":
        if command == "stall":
            stalled = [
                await _open_viewer(cfg, _viewer(cfg, cfg["stalled_run"], stall=True), gate=gate)
                for _ in range(cfg["stalled"])
            ]
            await asyncio.sleep(0.5)
            emit("stalled", ports=[v.local_port for v in stalled])
    stopped_at = time.time()
    await asyncio.gather(*(v.drain(idle_s=1.0, limit_s=8.0) for v in stalled))
    _save_viewers(Path(cfg["out"]), healthy, stalled, stopped_at)
    for viewer in [*healthy, *stalled]:
        viewer.close()
    for wall in walls:
        wall.cancel()
    await asyncio.gather(*walls, return_exceptions=True)
    emit("done", wall=wall_counts)


def _save_viewers(
    path: Path, healthy: list[ViewerProtocol], stalled: list[ViewerProtocol], stopped_at: float
) -> None:
    def pack(group: list[ViewerProtocol], prefix: str) -> dict[str, np.ndarray]:
        return {
            f"{prefix}_viewer": np.asarray(
                [i for i, v in enumerate(group) for _ in v.seqs], dtype=np.int64
            ),
            f"{prefix}_seq": np.asarray([s for v in group for s in v.seqs], dtype=np.int64),
            f"{prefix}_at": np.asarray([t for v in group for t in v.times], dtype=np.float64),
            f"{prefix}_run": np.asarray([v.run_id for v in group], dtype=np.int64),
            f"{prefix}_lost_at": np.asarray([v.lost_at for v in group], dtype=np.float64),
            f"{prefix}_wrong_run": np.asarray([v.wrong_run for v in group], dtype=np.int64),
            f"{prefix}_close": np.asarray([v.close_code or 0 for v in group], dtype=np.int64),
        }

    np.savez(path, stopped_at=stopped_at, **pack(healthy, "healthy"), **pack(stalled, "stalled"))
