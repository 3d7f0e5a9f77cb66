"""The reference the benchmarks compare nxtlab with: a bare ``websockets`` broadcast server.

It speaks just enough of agent protocol v1 for the fake agents of ``fanout_load.py`` (hello →
welcome, ``run.assign`` on command, ``run.ack`` for a probe's log) and hands every live frame it
receives, unchanged, to the run's viewers with ``websockets.asyncio.server.broadcast``. Nothing
else: no database, no authentication, no per-viewer queue, no record for late joiners. The same
agents and viewers, on the same machine and in the same run as the nxtlab measurement, give
figures whose ratio to nxtlab's survives a machine busy with other work far better than the
absolute numbers do.

``GET /assign/{i}`` sends a probe ``run.assign`` to the i-th agent and answers 200: the
reference for submission → assignment (one HTTP request in, one websocket message out).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from http import HTTPStatus
from pathlib import Path
from typing import Any, TextIO

import httpx
from fanout_load import emit, next_command, read_stdin
from fanout_setup import HOST, Child, Sampler, Window, deadline_s
from websockets.asyncio.server import ServerConnection, broadcast, serve
from websockets.http11 import Request, Response

from hardware.station import frames

HEARTBEAT_S = 2.0
PROBE_RUN_BASE = 1_000_000_000  # probe run ids, far from the streamed runs'
FLUSH_S = 5.0  # after a window: a frame sent in it and received later than this counts missing


class Reference:
    """The reference server's state: agents by index, viewers by run."""

    def __init__(self, tokens: list[str], run_ids: list[int]) -> None:
        self.index_of = {token: i for i, token in enumerate(tokens)}
        self.run_ids = run_ids
        self.agents: dict[int, ServerConnection] = {}
        self.viewers: dict[int, set[ServerConnection]] = {}
        self.probes = 0

    async def http(self, ws: ServerConnection, request: Request) -> Response | None:
        """``GET /assign/{i}``: a probe run for agent i; anything else goes on to the handshake."""
        if not request.path.startswith("/assign/"):
            return None
        agent = self.agents.get(int(request.path.rsplit("/", 1)[1]))
        if agent is None:
            return ws.respond(HTTPStatus.CONFLICT, "offline\n")
        self.probes += 1
        await agent.send(_assign(PROBE_RUN_BASE + self.probes))
        return ws.respond(HTTPStatus.OK, "assigned\n")

    async def handler(self, ws: ServerConnection) -> None:
        """Route a websocket by its path: ``/ws/agent`` or ``/ws/runs/{id}``."""
        assert ws.request is not None
        path = ws.request.path
        if path == "/ws/agent":
            await self._agent(ws)
        elif path.startswith("/ws/runs/"):
            await self._viewer(ws, int(path.rsplit("/", 1)[1]))

    async def _agent(self, ws: ServerConnection) -> None:
        assert ws.request is not None
        _, _, token = ws.request.headers.get("Authorization", "").partition(" ")
        index = self.index_of[token]
        await ws.recv()  # the hello
        welcome = {"type": "welcome", "station_id": index + 1, "name": f"R{index + 1:03d}"}
        await ws.send(json.dumps({**welcome, "heartbeat_s": HEARTBEAT_S}))
        self.agents[index] = ws
        try:
            async for message in ws:
                if isinstance(message, bytes):
                    await self._on_frame(ws, message)
        finally:
            self.agents.pop(index, None)

    async def _on_frame(self, ws: ServerConnection, payload: bytes) -> None:
        header = frames.peek_header(payload)
        if header.is_log:
            await ws.send(json.dumps({"type": "run.ack", "run_id": header.run_id}))
        else:
            broadcast(self.viewers.get(header.run_id, set()), payload)

    async def _viewer(self, ws: ServerConnection, run_id: int) -> None:
        group = self.viewers.setdefault(run_id, set())
        await ws.send(json.dumps({"type": "run", "run_id": run_id, "status": "running"}))
        group.add(ws)
        try:
            async for _ in ws:  # a receive loop, as nxtlab keeps one per viewer
                pass
        finally:
            group.discard(ws)

    async def assign_all(self) -> None:
        """Give every connected agent its run."""
        for index, ws in list(self.agents.items()):
            await ws.send(_assign(self.run_ids[index]))


def _assign(run_id: int) -> str:
    return json.dumps({"type": "run.assign", "run_id": run_id, "spec": {}})


async def run_reference(cfg: dict[str, Any]) -> None:
    """The reference role: ``listening``, then commands ``assign`` and ``stop``."""
    commands = await read_stdin()
    state = Reference(cfg["tokens"], cfg["run_ids"])
    async with serve(
        state.handler,
        HOST,
        int(cfg["listen_port"]),
        process_request=state.http,
        compression=None,
        max_size=None,
    ):
        emit("listening")
        while (command := await next_command(commands)) != "stop":
            if command == "assign":
                await state.assign_all()
                emit("assigned", agents=len(state.agents))


@dataclass(frozen=True)
class ReferenceSpec:
    """What the reference stage runs: the same agents, frames and viewers as nxtlab's."""

    tokens: list[str]
    run_ids: list[int]  # per agent, the run id its frames carry
    viewer_runs: list[int]  # per viewer, the run it watches
    rate_hz: float
    batch_ms: float
    listen_port: int  # where the reference listens
    ws_url: str  # where agents and viewers connect (the reference, or nginx in front of it)
    connect_port: int  # the TCP port of ws_url
    idle_s: float
    seconds: float
    warmup_s: float
    probes: int = 0
    extra: dict[str, int] = field(default_factory=dict)  # more processes to measure (nginx)
    # As bench/scale.py does: the runs start, the viewers subscribe, then the frames flow
    # (window with viewers), then the viewers leave (agents-only window). Otherwise, as
    # bench/fanout.py does: agents-only window first, then the viewers join the streaming runs.
    viewers_first: bool = False


@dataclass
class ReferenceRun:
    """The reference stage's windows (idle, agents only, with viewers), its probe latencies
    [s], its peak RSS [MB] and the raw records of its agents and viewers."""

    idle: Window
    inbound: Window
    outbound: Window
    probe_s: list[float]
    peak_rss_mb: float
    agents_npz: Path
    viewers_npz: Path
    viewers_failed: int = 0
    subscribe_s: float = float("nan")  # how long the viewers took to subscribe


def run_stage(spec: ReferenceSpec, work: Path, log: TextIO) -> ReferenceRun:
    """Start the reference, connect the agents, measure idle, probe, assign the runs; then the
    agents-only window and the window with viewers, in ``spec.viewers_first`` order (see
    ``ReferenceSpec``); stop everything. Every wait has a deadline."""
    n = len(spec.tokens)
    children: list[Child] = []
    sampler = Sampler()
    try:
        ref = Child("reference", {**_ref_cfg(spec)}, work, log)
        children.append(ref)
        ref.expect("listening", timeout_s=20)
        sampler.watch("server", ref.pid, rss=True)
        for name, pid in spec.extra.items():
            sampler.watch(name, pid, children=True)
        sampler.start()
        agents = Child("agents", _agents_cfg(spec, work), work, log)
        children.append(agents)
        connected = agents.expect("connected", timeout_s=deadline_s(60, 0.2, n))
        if connected["welcomed"] < n:
            raise RuntimeError(f"reference: {connected['welcomed']} of {n} agents welcomed")
        idle = sampler.measure(spec.idle_s)
        probe_s = _probe(spec, agents)
        agents.send("stream")
        ref.send("assign")
        ref.expect("assigned", timeout_s=deadline_s(10, 0.05, n))
        agents.expect("ready", timeout_s=deadline_s(60, 0.2, n))
        streamed_at = time.time()
        windows, ready = _windows(spec, work, log, sampler, agents, children)
        agents.send("stop")
        agents.expect("done", timeout_s=30)
        peak = sampler.peak_rss_mb(since=streamed_at)
    finally:
        sampler.stop()
        for child in reversed(children):
            child.stop()
    inbound, outbound = windows
    return ReferenceRun(
        idle,
        inbound,
        outbound,
        probe_s,
        peak,
        _out(work, "agents"),
        _out(work, "viewers"),
        len(spec.viewer_runs) - int(ready["viewers"]),
        float(ready["seconds"]),
    )


def _windows(
    spec: ReferenceSpec,
    work: Path,
    log: TextIO,
    sampler: Sampler,
    agents: Child,
    children: list[Child],
) -> tuple[tuple[Window, Window], dict[str, Any]]:
    """(agents-only, with viewers) windows, and the viewers' ``ready`` event."""
    inbound = None
    if not spec.viewers_first:
        time.sleep(spec.warmup_s)
        inbound = sampler.measure(spec.seconds)
    viewers = Child("viewers", _viewers_cfg(spec, work), work, log)
    children.append(viewers)
    ready = viewers.expect("ready", timeout_s=deadline_s(90, 0.1, len(spec.viewer_runs)))
    sampler.watch("viewers", viewers.pid)
    if spec.viewers_first:
        agents.send("go")
        agents.expect("going", timeout_s=30)
    time.sleep(spec.warmup_s)
    outbound = sampler.measure(spec.seconds)
    time.sleep(FLUSH_S)  # the window's last frames reach the viewers
    viewers.send("stop")
    viewers.expect("done", timeout_s=deadline_s(30, 0.01, len(spec.viewer_runs)))
    if inbound is None:
        time.sleep(spec.warmup_s)
        inbound = sampler.measure(spec.seconds)
    return (inbound, outbound), ready


def _out(work: Path, role: str) -> Path:
    return work / f"reference-{role}.npz"


def _ref_cfg(spec: ReferenceSpec) -> dict[str, Any]:
    return {"tokens": spec.tokens, "run_ids": spec.run_ids, "listen_port": spec.listen_port}


def _agents_cfg(spec: ReferenceSpec, work: Path) -> dict[str, Any]:
    n = len(spec.tokens)
    return {
        "ws_url": spec.ws_url,
        "rate_hz": spec.rate_hz,
        "batch_ms": spec.batch_ms,
        "tokens": spec.tokens,
        "n_agents": n,
        "mode": "probe" if spec.probes else "stream",
        "hold": spec.viewers_first,
        "connect_timeout_s": deadline_s(30, 0.2, n),
        "ready_timeout_s": deadline_s(30, 0.2, n),
        "out": str(_out(work, "agents")),
    }


def _viewers_cfg(spec: ReferenceSpec, work: Path) -> dict[str, Any]:
    return {
        "ws_url": spec.ws_url,
        "port": spec.connect_port,
        "rate_hz": spec.rate_hz,
        "token": "reference",
        "assign": spec.viewer_runs,
        "stalled": 0,
        "stalled_mss": 0,
        "stalled_run": spec.viewer_runs[0],
        "wall": 0,
        "ready_timeout_s": deadline_s(60, 0.1, len(spec.viewer_runs)),
        "out": str(_out(work, "viewers")),
    }


def _probe(spec: ReferenceSpec, agents: Child) -> list[float]:
    """``spec.probes`` probe assignments, one at a time: GET /assign/i → the agent's receipt."""
    http_url = spec.ws_url.replace("ws://", "http://", 1)
    found = []
    with httpx.Client(base_url=http_url, timeout=10) as http:
        for k in range(spec.probes):
            sent_at = time.time()
            http.get(f"/assign/{k % len(spec.tokens)}").raise_for_status()
            got = agents.expect("probe", timeout_s=15)
            found.append(float(got["assigned_at"]) - sent_at)
    return found
