"""Station video benchmark: S stations × F pictures/s through one server process to V viewers.

Run from the repository root::

    .venv/bin/python bench/camera.py [--stations 15] [--fps 10] [--viewers-per-station 3]
                                     [--seconds 15] [--width 640] [--height 480]

It migrates a fresh SQLite database in a temporary folder, creates an instructor and the
stations, starts ``python -m app.cli serve`` on 127.0.0.1 and, in this process, one video link
per station (``/ws/agent/video`` with the station's token, sending JPEGs drawn by the virtual
camera at ``--fps``), ``--viewers-per-station`` staff viewers per station
(``/ws/stations/{id}/video``) and one lab wall (``/ws/lab/video``). Phase 1 measures with every
viewer healthy; phase 2 adds one stalled viewer (it stops reading its socket) on station 1.
Then the same load runs against a bare ``websockets`` relay (each link's pictures to its
viewers, one a second to the wall) in its own process: every figure is printed beside the
reference's, with the ratio. Latency is capture (the link's monotonic clock when it sends) →
viewer receipt, on this machine's one monotonic clock. Missed targets never fail the exit code.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parent
for _path in (str(BENCH.parent), str(BENCH)):
    if _path not in sys.path:
        sys.path.insert(0, _path)

import httpx  # noqa: E402
import numpy as np  # noqa: E402
import psutil  # noqa: E402
from fanout_setup import (  # noqa: E402
    HOST,
    INSTRUCTOR,
    free_port,
    make_lab,
    start_server,
    stop_process,
    wait_for_server,
)
from websockets.asyncio.client import ClientConnection, connect  # noqa: E402

from hardware.station.camera import CameraSettings, VirtualCamera  # noqa: E402
from hardware.station.camera_frames import HEADER, encode_video_frame  # noqa: E402

TARGET_P99_MS = 150.0
TARGET_CPU = 0.30


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (``--reference PORT`` runs the bare relay, for this script itself)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stations", type=int, default=15)
    parser.add_argument("--fps", type=float, default=10.0)
    parser.add_argument("--viewers-per-station", type=int, default=3)
    parser.add_argument("--seconds", type=float, default=15.0, help="length of each phase")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--reference", type=int, help=argparse.SUPPRESS)
    return parser.parse_args(argv)


def pictures(width: int, height: int, n: int = 36) -> list[bytes]:
    """``n`` JPEGs of the virtual camera, the pointer a tenth of a turn apart."""
    camera = VirtualCamera(CameraSettings("virtual", width, height), lambda: (0.0, ""))
    return [camera.render(i * 10.0, f"B01  run 1  t = {i / 10:.2f} s") for i in range(n)]


@dataclass
class Viewer:
    """What one viewer received: its latencies [s] and bytes."""

    station: int | None
    latencies: list[float] = field(default_factory=list)
    bytes: int = 0


@dataclass
class Load:
    """Links, viewers and counters of one phase against one server."""

    sent: dict[int, int] = field(default_factory=dict)
    sent_bytes: int = 0
    viewers: list[Viewer] = field(default_factory=list)
    measuring: bool = False


async def _link(
    url: str,
    token: str,
    station: int,
    load: Load,
    frames: list[bytes],
    fps: float,
    width: int,
    height: int,
    stop: asyncio.Event,
) -> None:
    headers = {"Authorization": f"Bearer {token}"}
    async with connect(url, additional_headers=headers, compression=None, max_size=None) as ws:
        period, seq = 1.0 / fps, 0
        next_at = time.monotonic()
        while not stop.is_set():
            picture = frames[seq % len(frames)]
            payload = encode_video_frame(
                picture=picture,
                width=width,
                height=height,
                seq=seq,
                captured_s=time.monotonic(),
                run_id=None,
            )
            await ws.send(payload)
            if load.measuring:
                load.sent[station] = load.sent.get(station, 0) + 1
                load.sent_bytes += len(payload)
            seq += 1
            next_at += period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))


async def _view(url: str, headers: dict[str, str], viewer: Viewer, load: Load) -> None:
    async with connect(url, additional_headers=headers, compression=None, max_size=None) as ws:
        async for raw in ws:
            if isinstance(raw, str) or not load.measuring:
                continue
            captured = HEADER.unpack_from(raw)[8]
            viewer.latencies.append(time.monotonic() - captured)
            viewer.bytes += len(raw)


async def _stalled(url: str, headers: dict[str, str]) -> ClientConnection:
    """A viewer that never reads: its client stops reading the socket once one message waits."""
    ws = await connect(
        url, additional_headers=headers, compression=None, max_queue=1, max_size=None
    )
    transport: Any = ws.transport
    transport.pause_reading()
    return ws


async def drive(
    base_ws: str,
    stations: list[tuple[int, str]],
    headers: dict[str, str],
    args: argparse.Namespace,
    server_pid: int,
) -> dict[str, Any]:
    """Both phases against one server; the figures of each."""
    frames = pictures(args.width, args.height)
    stop = asyncio.Event()
    load = Load()
    tasks = []
    for station_id, _ in stations:
        for _ in range(args.viewers_per_station):
            viewer = Viewer(station_id)
            load.viewers.append(viewer)
            url = f"{base_ws}/ws/stations/{station_id}/video"
            tasks.append(asyncio.create_task(_view(url, headers, viewer, load)))
    wall = Viewer(None)
    tasks.append(asyncio.create_task(_view(f"{base_ws}/ws/lab/video", headers, wall, load)))
    await asyncio.sleep(1.0)
    for station_id, token in stations:
        link = _link(
            f"{base_ws}/ws/agent/video",
            token,
            station_id,
            load,
            frames,
            args.fps,
            args.width,
            args.height,
            stop,
        )
        tasks.append(asyncio.create_task(link))
    await asyncio.sleep(3.0)  # warm-up: every link sending, every viewer receiving
    figures = {"healthy": await _phase(load, wall, args.seconds, server_pid)}
    first = stations[0][0]
    stalled = await _stalled(f"{base_ws}/ws/stations/{first}/video", headers)
    for viewer in [*load.viewers, wall]:
        viewer.latencies.clear()
        viewer.bytes = 0
    load.sent.clear()
    load.sent_bytes = 0
    figures["stalled"] = await _phase(load, wall, args.seconds, server_pid)
    stop.set()
    await stalled.close()
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    return figures


async def _phase(load: Load, wall: Viewer, seconds: float, pid: int) -> dict[str, Any]:
    proc = psutil.Process(pid)
    before, t0 = proc.cpu_times(), time.monotonic()
    load.measuring = True
    await asyncio.sleep(seconds)
    load.measuring = False
    after, elapsed = proc.cpu_times(), time.monotonic() - t0
    busy = (after.user - before.user) + (after.system - before.system)
    await asyncio.sleep(0.5)  # what was in flight arrives (not counted: measuring is off)
    sent = sum(load.sent.values())
    got = sum(len(v.latencies) for v in load.viewers)
    expected = sum(load.sent.get(v.station or 0, 0) for v in load.viewers)
    lat = np.array([x for v in load.viewers for x in v.latencies] or [np.nan])
    return {
        "sent": sent,
        "delivered": got / expected if expected else 0.0,
        "p50_ms": float(np.nanpercentile(lat, 50) * 1000),
        "p99_ms": float(np.nanpercentile(lat, 99) * 1000),
        "cpu": busy / elapsed,
        "in_mb_s": load.sent_bytes / elapsed / 1e6,
        "out_mb_s": (sum(v.bytes for v in load.viewers) + wall.bytes) / elapsed / 1e6,
        "wall_per_station_s": len(wall.latencies) / elapsed / max(1, len(load.sent)),
    }


# -- the reference: a bare websockets relay ----------------------------------------------------


async def reference_server(port: int) -> None:
    """Each link's pictures to its station's viewers at once, one a second to the wall."""
    from websockets.asyncio.server import ServerConnection, broadcast, serve

    viewers: dict[int, set[ServerConnection]] = {}
    walls: set[ServerConnection] = set()
    tokens: dict[str, int] = json.loads(os.environ["CAMERA_REF_TOKENS"])

    async def handler(ws: ServerConnection) -> None:
        path = ws.request.path if ws.request else ""
        if path == "/ws/agent/video":
            token = (ws.request.headers.get("Authorization", "") if ws.request else "")[7:]
            station, last = tokens[token], 0.0
            async for raw in ws:
                broadcast(viewers.get(station, set()), raw)
                if time.monotonic() - last >= 1.0:
                    last = time.monotonic()
                    broadcast(walls, raw)
            return
        group = (
            walls if path == "/ws/lab/video" else viewers.setdefault(int(path.split("/")[3]), set())
        )
        group.add(ws)
        try:
            await ws.wait_closed()
        finally:
            group.discard(ws)

    async with serve(handler, HOST, port, compression=None, max_size=None):
        await asyncio.Future()


def _row(name: str, ours: float, ref: float, unit: str, target: str = "") -> str:
    ratio = f"{ours / ref:.2f}×" if ref else "–"
    return f"  {name:<34} {ours:>9.2f} {unit:<5} {ref:>9.2f} {unit:<5} {ratio:>7}  {target}"


def report(args: argparse.Namespace, ours: dict[str, Any], ref: dict[str, Any]) -> str:
    """The figures of both phases, nxtlab beside the bare relay."""
    kb = float(np.mean([len(p) for p in pictures(args.width, args.height, 6)])) / 1000
    lines = [
        f"bench/camera.py: {args.stations} stations × {args.fps:g} pictures/s of "
        f"{args.width}×{args.height}, {args.viewers_per_station} viewers each + 1 wall, "
        f"{args.seconds:g} s per phase, JPEGs of {kb:.1f} kB; the machine "
        f"{psutil.cpu_percent(interval=0.5):.0f} % busy after the run",
        f"  {'':<34} {'nxtlab':>15} {'reference':>15} {'ratio':>7}",
    ]
    for phase in ("healthy", "stalled"):
        a, b = ours[phase], ref[phase]
        lines.append(f" {phase} phase ({a['sent']} pictures sent):")
        lines += [
            _row("delivered to healthy viewers", a["delivered"] * 100, b["delivered"] * 100, "%"),
            _row("latency p50", a["p50_ms"], b["p50_ms"], "ms"),
            _row("latency p99", a["p99_ms"], b["p99_ms"], "ms", f"target ≤ {TARGET_P99_MS:g} ms"),
            _row(
                "server CPU (one core = 100)",
                a["cpu"] * 100,
                b["cpu"] * 100,
                "%",
                f"target ≤ {TARGET_CPU * 100:g} %",
            ),
            _row("in (links → server)", a["in_mb_s"], b["in_mb_s"], "MB/s"),
            _row("out (server → viewers, wall)", a["out_mb_s"], b["out_mb_s"], "MB/s"),
            _row(
                "wall pictures per station",
                a["wall_per_station_s"],
                b["wall_per_station_s"],
                "/s",
                "≤ 1/s",
            ),
        ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run both servers under the same load and print the figures."""
    args = parse_args(argv)
    if args.reference:
        asyncio.run(reference_server(args.reference))
        return 0
    with tempfile.TemporaryDirectory(prefix="nxtlab-camera-bench-") as tmp:
        work = Path(tmp)
        database_url = f"sqlite:///{work / 'bench.db'}"
        lab = make_lab(database_url, args.stations)
        port = free_port()
        env = {
            "NXTLAB_DATABASE_URL": database_url,
            "NXTLAB_ENVIRONMENT": "development",
            "NXTLAB_VAR_DIR": str(work / "var"),
        }
        with (work / "server.log").open("w") as log:
            server = start_server(port, env, log)
            try:
                base = f"http://{HOST}:{port}"
                wait_for_server(server, base, 60)
                body = {"username": INSTRUCTOR, "password": lab.password}
                token = httpx.post(f"{base}/api/v1/auth/token", json=body).json()["token"]
                headers = {"Authorization": f"Bearer {token}"}
                ours = asyncio.run(
                    drive(f"ws://{HOST}:{port}", lab.stations, headers, args, server.pid)
                )
            finally:
                stop_process(server)
        ref_port = free_port()
        tokens = json.dumps({token: sid for sid, token in lab.stations})
        ref_proc = subprocess.Popen(
            [sys.executable, __file__, "--reference", str(ref_port)],
            env={**os.environ, "CAMERA_REF_TOKENS": tokens},
        )
        try:
            time.sleep(2.0)
            ref = asyncio.run(
                drive(f"ws://{HOST}:{ref_port}", lab.stations, {}, args, ref_proc.pid)
            )
        finally:
            stop_process(ref_proc)
    print(report(args, ours, ref))
    return 0


if __name__ == "__main__":
    sys.exit(main())
