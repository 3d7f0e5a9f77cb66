"""Load generator roles of ``bench/fanout.py`` and ``bench/scale.py``: fake station agents here,
viewers in ``fanout_viewers.py``, the reference server in ``fanout_reference.py``, real agents
in ``scale_stations.py``.

Each role runs in its own process (``fanout.py --role ROLE --config FILE``), driven by the
orchestrator through one-word commands on stdin; it answers JSON lines on stdout
(``{"event": "ready", ...}``) and writes what it recorded to a file at the end.

Agents speak protocol v1 (``hardware.station.messages``) over ``/ws/agent`` with the websockets
asyncio client (compression off): hello, welcome (``connected`` once every agent has it; the
orchestrator submits the runs only then), wait for ``run.assign``, ``run.started``, then
live float32 frames paced on the monotonic clock, plus heartbeats. Each frame's send time is
recorded on the wall clock (``time.time()``) keyed by (run id, seq): frames keep their format.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import math
import struct
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from websockets.asyncio.client import ClientConnection, connect

from hardware.station import frames, messages
from hardware.station.messages import LOG_COLUMNS

SEQ_AT = struct.Struct("<II")  # run id and seq, at offset 4 of a frame header
CONNECT_TIMEOUT_S = 30.0
CONNECT_CONCURRENCY = 16  # handshakes at once, agents (hello → welcome) and viewers alike
PROBE_SAMPLES = 10  # the log a probe run completes with
PROBE_ACK_TIMEOUT_S = 10.0


def emit(event: str, **fields: Any) -> None:
    """One JSON status line for the orchestrator."""
    print(json.dumps({"event": event, **fields}), flush=True)


async def read_stdin() -> asyncio.StreamReader:
    """Our stdin as an asyncio stream (the orchestrator's commands)."""
    loop = asyncio.get_running_loop()
    reader = asyncio.StreamReader()
    await loop.connect_read_pipe(lambda: asyncio.StreamReaderProtocol(reader), sys.stdin)
    return reader


async def next_command(reader: asyncio.StreamReader) -> str:
    """The next command; end of input counts as ``stop``."""
    line = await reader.readline()
    return line.decode().strip() or "stop"


# --------------------------------------------------------------------------- agents


@dataclass
class AgentLog:
    """What one fake agent did: per live frame its seq, wall-clock send time and pacing lag;
    per ``run.assign`` received the run and the wall-clock time; per probe run its ack time."""

    run_id: int = -1  # the run it streams
    seqs: list[int] = field(default_factory=list)
    sent_at: list[float] = field(default_factory=list)
    lag_s: list[float] = field(default_factory=list)
    assigns: list[tuple[int, float]] = field(default_factory=list)
    acked_at: dict[int, float] = field(default_factory=dict)
    heartbeats: int = 0
    assign_before_welcome: bool = False
    error: str | None = None
    lost_at: float = 0.0  # when the connection ended before the benchmark stopped it


@dataclass
class Mode:
    """Shared by the agents of a role: whether a ``run.assign`` is streamed or is a probe (the
    run is finished at once, as a station whose run took no time, so the station is idle again
    for the next probe); and ``go``, which a streamed run waits for after its ``run.started``
    (set from the start unless the role holds its frames: ``hold``)."""

    stream: bool = True
    go: asyncio.Event = field(default_factory=asyncio.Event)


class FakeAgent:
    """One station's agent: heartbeats from its welcome on; streams its run, or finishes probes.

    Heartbeats start with the welcome, not with a run: a station waiting for its run (200
    stations submitted at once take a while to dispatch) must not be timed out as silent.
    """

    def __init__(self, cfg: dict[str, Any], index: int, token: str, mode: Mode) -> None:
        self.cfg, self.index, self.token, self.mode = cfg, index, token, mode
        self.n = max(1, round(cfg["rate_hz"] * cfg["batch_ms"] / 1000))
        self.period_s = self.n / cfg["rate_hz"]
        self.log = AgentLog()
        self.upstream = ""  # the server process nginx picked (X-Upstream), when behind nginx
        self.welcomed = asyncio.Event()
        self.streaming = asyncio.Event()
        self._streamed: int | None = None
        self._acks: dict[int, asyncio.Event] = {}
        self._tasks: set[asyncio.Task[None]] = set()

    async def run(self, stop: asyncio.Event, gate: asyncio.Semaphore) -> None:
        """Connect, serve until ``stop``; errors end up in ``log.error``. ``gate`` is held from
        the connection until the welcome: a lab's agents do not all say hello in the same
        millisecond, and each hello costs the server a database write."""
        headers = {"Authorization": f"Bearer {self.token}"}
        url = self.cfg["ws_url"] + "/ws/agent"
        await gate.acquire()
        holder = asyncio.create_task(self.welcomed.wait())  # set on welcome, or on failure
        holder.add_done_callback(lambda _task: gate.release())
        try:
            async with connect(
                url, additional_headers=headers, compression=None, max_size=None, open_timeout=30
            ) as ws:
                if ws.response is not None:
                    self.upstream = ws.response.headers.get("X-Upstream", "")
                await self._session(ws, stop)
        except Exception as err:
            self.log.error = f"{type(err).__name__}: {err}"
        finally:
            if not stop.is_set():
                self.log.lost_at = time.time()
            self.welcomed.set()
            self.streaming.set()

    async def _session(self, ws: ClientConnection, stop: asyncio.Event) -> None:
        await ws.send(messages.encode(_hello()))
        reader = asyncio.create_task(self._reader(ws))
        stopped = asyncio.create_task(stop.wait())
        try:
            await asyncio.wait({reader, stopped}, return_when=asyncio.FIRST_COMPLETED)
            if reader.done() and not stop.is_set():
                reader.result()  # the server closed: raise what ended it
                raise ConnectionError(f"the server closed the connection ({ws.close_code})")
        finally:
            for task in [reader, stopped, *self._tasks]:
                task.cancel()
            await asyncio.gather(reader, stopped, *self._tasks, return_exceptions=True)

    def _spawn(self, coro: Any) -> None:
        task = asyncio.create_task(coro)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _reader(self, ws: ClientConnection) -> None:
        async for raw in ws:
            if isinstance(raw, bytes):
                continue
            message = messages.decode(raw)
            kind = message["type"]
            if kind == "welcome" and not self.welcomed.is_set():
                self.welcomed.set()
                self._spawn(self._heartbeats(ws, float(message["heartbeat_s"])))
            elif kind == "run.assign":
                self._on_assign(ws, int(message["run_id"]))
            elif kind == "run.ack":
                self._acks.setdefault(int(message["run_id"]), asyncio.Event()).set()
            elif kind in ("run.cancel", "error"):
                self.log.error = f"server said {message}"

    def _on_assign(self, ws: ClientConnection, run_id: int) -> None:
        self.log.assigns.append((run_id, time.time()))
        self.log.assign_before_welcome |= not self.welcomed.is_set()
        if not self.mode.stream:
            self._spawn(self._probe(ws, run_id))
        elif self._streamed is None:
            self._streamed = self.log.run_id = run_id
            self._spawn(self._stream(ws, run_id))
        else:
            self.log.error = f"run.assign {run_id} while streaming run {self._streamed}"

    async def _heartbeats(self, ws: ClientConnection, every_s: float) -> None:
        while True:
            await asyncio.sleep(every_s)
            heartbeat = {"type": "heartbeat", "run_id": self._streamed, "battery_mv": 8000}
            await ws.send(messages.encode(heartbeat))
            self.log.heartbeats += 1

    async def _probe(self, ws: ClientConnection, run_id: int) -> None:
        """Start the run and complete it at once with a short log; report when it is acked."""
        assigned_at = self.log.assigns[-1][1]
        acked = self._acks.setdefault(run_id, asyncio.Event())
        columns = _samples(0, PROBE_SAMPLES, 100.0)
        result = {"type": "run.result", "run_id": run_id, "outcome": "completed"}
        result |= {"reason": None, "n_samples": PROBE_SAMPLES, "columns": list(LOG_COLUMNS)}
        await ws.send(messages.encode({"type": "run.started", "run_id": run_id}))
        await ws.send(messages.encode(result))
        log = frames.encode_frame(run_id=run_id, seq=0, first_index=0, columns=columns, is_log=True)
        await ws.send(log)
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(acked.wait(), PROBE_ACK_TIMEOUT_S)
        if acked.is_set():
            self.log.acked_at[run_id] = time.time()
        emit(
            "probe", index=self.index, run_id=run_id, assigned_at=assigned_at, acked=acked.is_set()
        )

    async def _stream(self, ws: ClientConnection, run_id: int) -> None:
        """Frame k holds samples k·n … k·n+n-1 and is due when its last sample exists."""
        await ws.send(messages.encode({"type": "run.started", "run_id": run_id}))
        self.streaming.set()  # started: its frames follow at once, or once the role says go
        await self.mode.go.wait()
        rate = float(self.cfg["rate_hz"])
        offset = self.index / self.cfg["n_agents"] * self.period_s  # stations are not in phase
        start = time.monotonic() + offset
        seq = 0
        while True:
            due = start + (seq + 1) * self.period_s
            delay = due - time.monotonic()
            if delay > 0:
                await asyncio.sleep(delay)
            payload = frames.encode_frame(
                run_id=run_id,
                seq=seq,
                first_index=seq * self.n,
                columns=_samples(seq, self.n, rate),
            )
            lag = time.monotonic() - due
            sent_at = time.time()
            await ws.send(payload)
            self.log.seqs.append(seq)
            self.log.sent_at.append(sent_at)
            self.log.lag_s.append(lag)
            seq += 1


def _hello() -> messages.Message:
    return {
        "type": "hello",
        "protocol": messages.PROTOCOL_VERSION,
        "agent": "nxtlab-bench-fanout/0.1",
        "device": {
            "kind": "sim",
            "simulated": True,
            "name": "bench",
            "firmware": None,
            "battery_mv": 8000,
        },
        "capabilities": {"max_order": 8, "min_ts_ms": 1, "references": ["sine"]},
        "pending_results": [],
        "current_run_id": None,
    }


def _samples(seq: int, n: int, rate_hz: float) -> np.ndarray:
    """Columns t_s, r, y_deg, u for one batch: a sine reference and a lagging response."""
    t_s = (seq * n + np.arange(n)) / rate_hz
    r = 20.0 * np.sin(2 * math.pi * 0.5 * t_s)
    return np.vstack([t_s, r, 5.0 * np.sin(2 * math.pi * 0.5 * t_s - 0.8), r])


async def run_agents(cfg: dict[str, Any]) -> None:
    """The agents role: ``connected`` once every agent has its welcome; ``ready`` once every
    agent has started its run (or at ``ready_timeout_s``). Commands: ``stream`` (assigned runs
    are streamed from now on, when the role started with ``mode: probe``), ``go`` (the frames
    start, when the role started with ``hold: true``), ``stop``."""
    commands = await read_stdin()
    stop = asyncio.Event()
    mode = Mode(stream=cfg.get("mode", "stream") == "stream")
    if not cfg.get("hold"):
        mode.go.set()
    agents = [FakeAgent(cfg, i, token, mode) for i, token in enumerate(cfg["tokens"])]
    gate = asyncio.Semaphore(CONNECT_CONCURRENCY)
    tasks = [asyncio.create_task(agent.run(stop, gate)) for agent in agents]
    await _within(cfg["connect_timeout_s"], (a.welcomed.wait() for a in agents))
    ok = [a.welcomed.is_set() and a.log.error is None for a in agents]
    errors = [a.log.error for a in agents if a.log.error]
    upstreams = [a.upstream for a in agents]
    emit("connected", welcomed=sum(ok), ok=ok, errors=errors[:3], upstreams=upstreams)
    watcher: asyncio.Task[None] | None = None
    if mode.stream:
        watcher = asyncio.create_task(_report_ready(cfg, agents))
    while (command := await next_command(commands)) != "stop":
        if command == "stream" and watcher is None:
            mode.stream = True
            watcher = asyncio.create_task(_report_ready(cfg, agents))
        elif command == "go":
            mode.go.set()
            emit("going", at=time.time())
    stop.set()
    if watcher is not None:
        watcher.cancel()
    await asyncio.wait(tasks, timeout=10)
    _save_agents(Path(cfg["out"]), [a.log for a in agents])
    emit("done", errors=[a.log.error for a in agents if a.log.error][:3])


async def _within(timeout_s: float, waits: Any) -> None:
    """Wait for all of ``waits`` until ``timeout_s``; those not done by then are given up."""
    pending = [asyncio.ensure_future(w) for w in waits]
    _, late = await asyncio.wait(pending, timeout=timeout_s)
    for task in late:
        task.cancel()


async def _report_ready(cfg: dict[str, Any], agents: list[FakeAgent]) -> None:
    await _within(cfg["ready_timeout_s"], (a.streaming.wait() for a in agents))
    streaming = sum(a.log.run_id >= 0 and a.log.error is None for a in agents)
    errors = [a.log.error for a in agents if a.log.error]
    early = sum(a.log.assign_before_welcome for a in agents)
    emit("ready", streaming=streaming, errors=errors[:3], assign_first=early)


def _save_agents(path: Path, logs: list[AgentLog]) -> None:
    assigns = [(i, run, at) for i, lg in enumerate(logs) for run, at in lg.assigns]
    np.savez(
        path,
        run_id=np.concatenate([np.full(len(lg.seqs), lg.run_id, dtype=np.int64) for lg in logs]),
        seq=np.concatenate([np.asarray(lg.seqs, dtype=np.int64) for lg in logs]),
        sent_at=np.concatenate([np.asarray(lg.sent_at, dtype=np.float64) for lg in logs]),
        lag_s=np.concatenate([np.asarray(lg.lag_s, dtype=np.float64) for lg in logs]),
        heartbeats=np.asarray([lg.heartbeats for lg in logs]),
        agent_lost_at=np.asarray([lg.lost_at for lg in logs], dtype=np.float64),
        agent_run=np.asarray([lg.run_id for lg in logs], dtype=np.int64),
        assign_agent=np.asarray([a for a, _, _ in assigns], dtype=np.int64),
        assign_run=np.asarray([r for _, r, _ in assigns], dtype=np.int64),
        assign_at=np.asarray([t for _, _, t in assigns], dtype=np.float64),
    )


def run_role(role: str, config_path: Path) -> int:
    """Entry point of ``fanout.py --role``."""
    cfg = json.loads(config_path.read_text())
    if role == "reference":
        from fanout_reference import run_reference as main
    elif role == "stations":
        from scale_stations import run_stations as main
    elif role == "viewers":
        from fanout_viewers import run_viewers as main
    else:
        main = run_agents
    with contextlib.suppress(KeyboardInterrupt):
        asyncio.run(main(cfg))
    return 0
