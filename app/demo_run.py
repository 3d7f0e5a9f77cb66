"""``nxtlab demo``: migrate, seed, start the server, 15 virtual bricks and their station agents.

The stations take the real path: each agent drives its brick through ``NxtDevice`` over LCP
on a local TCP port, exactly as a lab's agents drive Bluetooth bricks; the bricks are virtual
(hardware/sim/vbrick_stations.py), each with its own seeded motor, hosted in the agents' process
(``nxtlab agent --device vbrick``) so that each station's virtual camera films its brick's motor
at the simulator's true angle.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from app.core.db import make_engine, make_sessionmaker, transaction
from app.core.migrate import upgrade
from app.core.settings import Settings
from app.demo import DEMO_LOGINS, rotate_station_tokens, seed, write_stations_file


def _prepare(settings: Settings) -> dict[str, str]:
    upgrade(settings.database_url)
    engine = make_engine(settings.database_url)
    with transaction(make_sessionmaker(engine)) as db:
        seed(db)
        tokens = rotate_station_tokens(db)
    engine.dispose()
    return tokens


def _stations_file(tokens: dict[str, str]) -> Path:
    fd, path = tempfile.mkstemp(prefix="nxtlab-demo-stations-", suffix=".json")
    os.close(fd)
    write_stations_file(Path(path), tokens)  # seeds 1, 2, … in name order: the bricks' motors
    return Path(path)


def _banner(host: str, port: int, n_stations: int) -> str:
    logins = "\n".join(f"    {name:<11} / {password}" for name, password, _ in DEMO_LOGINS)
    return (
        f"\n  nxtlab demo: http://{host}:{port}/  ({n_stations} stations on virtual NXT bricks)\n"
        f"  logins (username / password):\n{logins}\n  Ctrl-C stops everything.\n"
    )


def _raise_interrupt(_signum: int, _frame: object) -> None:
    raise KeyboardInterrupt


def _child(*args: str) -> subprocess.Popen[bytes]:
    """``python -m app.cli ARGS`` with this interpreter, as a child process."""
    return subprocess.Popen([sys.executable, "-m", "app.cli", *args])  # noqa: S603 - our own CLI


def run_demo(settings: Settings, *, host: str, port: int) -> int:
    """Run the demo until Ctrl-C; the agents and their virtual bricks and cameras run in a child
    process, over the real websocket."""
    tokens = _prepare(settings)
    stations_file = _stations_file(tokens)
    server = _child("serve", "--host", host, "--port", str(port), "--log-level", "warning")
    agents = _child(
        "agent",
        "--server",
        f"ws://{host}:{port}",
        "--device",
        "vbrick",
        "--camera",
        "virtual",
        "--stations-file",
        str(stations_file),
    )
    print(_banner(host, port, len(tokens)), flush=True)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        return server.wait()
    except KeyboardInterrupt:
        return 0
    finally:
        for child in (agents, server):
            child.terminate()
        for child in (agents, server):
            try:
                child.wait(timeout=10)
            except subprocess.TimeoutExpired:
                child.kill()
        stations_file.unlink(missing_ok=True)
