"""``nxtlab`` command line: serve, agent, db upgrade, seed, demo."""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import logging
import os
import signal
import sys
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError
from pydantic_core import ErrorDetails

from app.core.log_setup import configure_logging
from app.core.settings import Settings, get_settings

log = logging.getLogger("nxtlab")
APP_FACTORY = "app.asgi:app_from_environment"


def _settings() -> Settings:
    """The process's settings, or exit with what is wrong with them (one line, no traceback)."""
    try:
        return get_settings()
    except ValidationError as err:
        raise SystemExit(f"nxtlab: {'; '.join(map(_reason, err.errors()))}") from None


def _reason(error: ErrorDetails) -> str:
    message = error["msg"].removeprefix("Value error, ")
    if not error["loc"]:
        return message
    return f"NXTLAB_{'_'.join(map(str, error['loc'])).upper()}: {message}"


def _serve(args: argparse.Namespace) -> int:
    import uvicorn

    from app.realtime import wsproto

    settings = _settings()
    refusal = settings.workers_refusal(args.workers)
    if refusal is not None:
        raise SystemExit(f"nxtlab serve --workers {args.workers}: {refusal}")
    # Per-message deflate costs 2.6–3.7× the CPU for float32 frames that barely compress.
    options: dict[str, Any] = {
        "host": args.host or settings.host,
        "port": args.port or settings.port,
        "log_level": args.log_level,
        "ws": wsproto.PROTOCOL,
        "ws_per_message_deflate": False,
    }
    if args.workers == 1:
        from app.main import create_app

        uvicorn.run(create_app(settings), **options)
    else:
        # Each worker is a new interpreter (spawned): it imports the factory and builds its
        # own app from the same environment; they share the one listening socket.
        uvicorn.run(APP_FACTORY, factory=True, workers=args.workers, **options)
    return 0


def _positive(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be 1 or more, not {value}")
    return value


def _camera_size(text: str) -> tuple[int, int]:
    width, sep, height = text.lower().partition("x")
    if not sep or not width.isdigit() or not height.isdigit():
        raise argparse.ArgumentTypeError(f"give WIDTHxHEIGHT such as 640x480, not {text!r}")
    return int(width), int(height)


def _camera_of(entry: Any, args: argparse.Namespace, where: str) -> Any:
    """The station's ``CameraSettings`` (or None): a stations-file entry's ``"camera"`` (a
    source string, or ``{source, width, height, fps}``) wins over ``--camera``."""
    from hardware.station.camera import CameraSettings

    width, height = args.camera_size
    spec = entry if entry is not None else args.camera
    if spec is None:
        return None
    try:
        if isinstance(spec, str):
            return CameraSettings(spec, width, height, args.camera_fps)
        if isinstance(spec, dict) and isinstance(spec.get("source"), str):
            return CameraSettings(
                spec["source"],
                int(spec.get("width", width)),
                int(spec.get("height", height)),
                float(spec.get("fps", args.camera_fps)),
            )
    except (TypeError, ValueError) as err:
        raise SystemExit(f"nxtlab agent: {where}: camera: {err}") from err
    raise SystemExit(f'nxtlab agent: {where}: camera: give a source or {{"source": …}}')


def _stations_from(args: argparse.Namespace) -> list[tuple[Any, str | None]]:
    """``(StationConfig, brick link or None)`` per station, from the file or the flags."""
    from hardware.station.agent import StationConfig

    if args.stations_file:
        entries = json.loads(Path(args.stations_file).read_text())
        return [
            (
                StationConfig(
                    token=e["token"],
                    name=e.get("name", "sim"),
                    seed=e.get("seed"),
                    camera=_camera_of(e.get("camera"), args, f"station {e.get('name', 'sim')!r}"),
                ),
                e.get("port") or args.port,
            )
            for e in entries
        ]
    token = args.token or os.environ.get("NXTLAB_STATION_TOKEN")
    if not token:
        raise SystemExit("nxtlab agent: give --token, NXTLAB_STATION_TOKEN or --stations-file")
    camera = _camera_of(None, args, "--camera")
    return [(StationConfig(token=token, name=args.name, seed=args.seed, camera=camera), args.port)]


def _nxt_station(station: Any, port: str | None, loop: str) -> Any:
    """The station driving a brick at ``port`` (tcp://…, /dev/rfcomm0, COM3, usb)."""
    from hardware.nxt.device import NxtDevice

    mode: Literal["brick", "pc"] = "pc" if loop == "pc" else "brick"
    if station.camera is not None and station.camera.source == "virtual":
        raise SystemExit(
            f"nxtlab agent: station {station.name!r}: the virtual camera films a simulated motor; "
            "a brick needs a real camera (--camera /dev/video0), or --device vbrick"
        )
    if not port:
        raise SystemExit(
            f"nxtlab agent: station {station.name!r} needs --port (tcp://…, /dev/rfcomm0, COM3, "
            'usb) or a "port" in the stations file'
        )
    return dataclasses.replace(
        station,
        kind="nxt",
        device_factory=lambda: NxtDevice(port, name=station.name, loop=mode),
    )


def _agent(args: argparse.Namespace) -> int:
    from hardware.station.agent import run_agents

    entries = _stations_from(args)
    fleet = None
    if args.device == "nxt":
        stations = [_nxt_station(s, port, args.loop) for s, port in entries]
    elif args.device == "vbrick":  # virtual bricks in this process, driven over LCP
        from hardware.sim.vbrick_stations import vbrick_stations

        fleet, stations = vbrick_stations([s for s, _ in entries], loop=args.loop)
    else:
        stations = [s for s, _ in entries]

    async def main() -> None:
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await run_agents(args.server, stations, stop=stop)

    try:
        asyncio.run(main())
    finally:
        if fleet is not None:
            fleet.close()
    return 0


def _vbrick(args: argparse.Namespace) -> int:
    from hardware.sim.vbrick_pty import PtyUnavailableError, serve_pty_forever
    from hardware.sim.vbrick_server import BLUETOOTH, serve_forever

    link = BLUETOOTH if args.bluetooth_latency else None
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # SIGTERM stops it as Ctrl-C does

    def announce(where: str) -> None:
        print(f"virtual NXT brick on {where} (Bluetooth framing)", flush=True)

    if args.pty:
        try:
            serve_pty_forever(seed=args.seed, link=link, on_ready=announce)
        except PtyUnavailableError as err:
            raise SystemExit(f"nxtlab vbrick --pty: {err}") from err
        return 0
    host, _, port = args.listen.rpartition(":")
    if not host or not port.isdigit():
        raise SystemExit("nxtlab vbrick: --listen must be HOST:PORT, e.g. 127.0.0.1:7001")
    announce(f"tcp://{host}:{port}")
    serve_forever(host, int(port), seed=args.seed, link=link)
    return 0


def _db_upgrade(_args: argparse.Namespace) -> int:
    from app.core.migrate import upgrade

    upgrade(_settings().database_url)
    return 0


def _seed(args: argparse.Namespace) -> int:
    from app.core.db import make_engine, make_sessionmaker, transaction
    from app.core.security import configure_password_hashing
    from app.demo import rotate_station_tokens, seed, write_stations_file

    configure_password_hashing(_settings().password_hash_cost)
    engine = make_engine(_settings().database_url)
    with transaction(make_sessionmaker(engine)) as db:
        created = seed(db)
        tokens = rotate_station_tokens(db) if args.stations_file else {}
    engine.dispose()
    print("demo course created" if created else "demo course already present")
    if args.stations_file:
        write_stations_file(Path(args.stations_file), tokens)
        print(f"new agent tokens for {len(tokens)} demo stations in {args.stations_file}")
    return 0


def _demo(args: argparse.Namespace) -> int:
    from app.demo_run import run_demo

    return run_demo(_settings(), host=args.host, port=args.port)


def build_parser() -> argparse.ArgumentParser:
    """The ``nxtlab`` argument parser (its sub-commands are checked by the tests)."""
    parser = argparse.ArgumentParser(prog="nxtlab", description="nxtlab remote control lab")
    sub = parser.add_subparsers(dest="command", required=True)
    serve = sub.add_parser("serve", help="run the web server")
    serve.add_argument("--host")
    serve.add_argument("--port", type=int)
    serve.add_argument("--log-level", default="info")
    serve.add_argument(
        "--workers",
        type=_positive,
        default=1,
        metavar="N",
        help="server processes on the port (more than 1 needs PostgreSQL and NXTLAB_REDIS_URL)",
    )
    serve.set_defaults(func=_serve)
    agent = sub.add_parser("agent", help="run station agent(s)")
    agent.add_argument("--server", default="ws://127.0.0.1:8000", help="ws://host:port")
    agent.add_argument("--token", help="station token (or NXTLAB_STATION_TOKEN)")
    agent.add_argument("--name", default="sim")
    agent.add_argument("--seed", type=int)
    agent.add_argument(
        "--device",
        default="sim",
        choices=["sim", "nxt", "vbrick"],
        help="sim (in-process model), nxt (a brick at --port), vbrick (a virtual brick per "
        "station in this process, driven over LCP; --camera virtual films its true angle)",
    )
    agent.add_argument("--stations-file", help="JSON list of {token, name, seed, port, camera}")
    agent.add_argument("--port", help="the brick's link for --device nxt: tcp://…, COM3, usb")
    agent.add_argument(
        "--loop",
        default="brick",
        choices=["brick", "pc"],
        help="--device nxt: run the loop on the brick (the runner) or on the PC (slow Ts only)",
    )
    agent.add_argument(
        "--camera",
        help="the station's camera: /dev/video0 (ffmpeg), virtual (the simulated motor), lavfi:…",
    )
    agent.add_argument(
        "--camera-size", type=_camera_size, default=(640, 480), metavar="WxH", help="640x480"
    )
    agent.add_argument("--camera-fps", type=float, default=10.0, metavar="FPS", help="10")
    agent.set_defaults(func=_agent)
    vbrick = sub.add_parser(
        "vbrick", help="a virtual NXT brick speaking LCP over TCP or a pseudo-terminal"
    )
    where = vbrick.add_mutually_exclusive_group()
    where.add_argument("--listen", default="127.0.0.1:7001", help="HOST:PORT")
    where.add_argument(
        "--pty", action="store_true", help="serve on a new serial device /dev/pts/N instead"
    )
    vbrick.add_argument("--seed", type=int, help="motor parameter spread (default: nominal)")
    vbrick.add_argument(
        "--bluetooth-latency",
        action="store_true",
        help="add Bluetooth-like latency, with occasional stalls",
    )
    vbrick.set_defaults(func=_vbrick)
    db = sub.add_parser("db", help="database commands")
    db_sub = db.add_subparsers(dest="db_command", required=True)
    db_sub.add_parser("upgrade", help="apply migrations").set_defaults(func=_db_upgrade)
    seed = sub.add_parser("seed", help="create the demo course if missing")
    seed.add_argument("--stations-file", help="also write new demo station tokens here (0600)")
    seed.set_defaults(func=_seed)
    demo = sub.add_parser("demo", help="migrate, seed, serve and run 15 simulated stations")
    demo.add_argument("--host", default="127.0.0.1")
    demo.add_argument("--port", type=int, default=8000)
    demo.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``nxtlab`` console script."""
    # The labs solve many tiny matrix problems per request: BLAS threads only add overhead
    # (2-3x slower designs measured with OpenBLAS's default threading). Set before numpy loads.
    for name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    configure_logging()
    args = build_parser().parse_args(argv)
    code: int = args.func(args)
    return code


if __name__ == "__main__":
    sys.exit(main())
