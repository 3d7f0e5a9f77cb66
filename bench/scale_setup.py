"""Set-up of ``bench/scale.py``: a fresh PostgreSQL database, a Redis key prefix, N server
processes and nginx in front of them (run unprivileged from a temporary prefix)."""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import socket
import subprocess
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import httpx
import psutil
from fanout_setup import HOST, ROOT, free_port, start_server, stop_process, wait_for_server
from sqlalchemy import create_engine, text
from sqlalchemy.engine import make_url
from sqlalchemy.pool import NullPool

SITE = ROOT / "deploy" / "nginx" / "nxtlab.conf"
NGINX = Path("/usr/sbin/nginx")

# Everything nginx writes stays in the run's folder, so it runs without root; started as root,
# its worker must be root too to reach that folder (as tests/test_nginx.py does).
MAIN_CONF = """\
{user}
worker_processes 1;
worker_rlimit_nofile {nofile};
worker_shutdown_timeout 5s;
pid {dir}/nginx.pid;
error_log {dir}/nginx-error.log warn;
events {{
    worker_connections {connections};
}}
http {{
    access_log off;
    client_body_temp_path {dir}/client_body;
    proxy_temp_path {dir}/proxy;
    fastcgi_temp_path {dir}/fastcgi;
    uwsgi_temp_path {dir}/uwsgi;
    scgi_temp_path {dir}/scgi;
    include {site};
}}
"""
# Which server process nginx picked, on every response (the 101 of a websocket included): the
# report groups viewers by whether they share a process with their run's agent.
TRACE = "add_header X-Upstream $upstream_addr always;"
ERROR_LINE = re.compile(r" ERROR (.*)$")
EXCEPTION_HELD = re.compile(r"exception=(\w+)")


@contextlib.contextmanager
def fresh_database(admin_url: str) -> Iterator[str]:
    """A new, empty PostgreSQL database (``nxtlab_bench_…``) on ``admin_url``'s server; its
    URL, dropped (``WITH (FORCE)``) when the block ends."""
    name = f"nxtlab_bench_{uuid.uuid4().hex[:10]}"
    engine = create_engine(admin_url, isolation_level="AUTOCOMMIT", poolclass=NullPool)
    try:
        with engine.connect() as admin:
            admin.execute(text(f'CREATE DATABASE "{name}"'))
        try:
            yield make_url(admin_url).set(database=name).render_as_string(hide_password=False)
        finally:
            with engine.connect() as admin:
                admin.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
    finally:
        engine.dispose()


@contextlib.contextmanager
def redis_prefix(url: str) -> Iterator[str]:
    """A key prefix of this run's own (``nxtlab-bench:…:``); its keys deleted when it ends."""
    import redis

    prefix = f"nxtlab-bench:{uuid.uuid4().hex[:10]}:"
    client = redis.Redis.from_url(url)
    try:
        client.ping()
        yield prefix
    finally:
        with contextlib.suppress(redis.RedisError):
            keys = list(client.scan_iter(match=f"{prefix}*", count=1000))
            if keys:
                client.delete(*keys)
        client.close()


def site(upstreams: list[int], listen: int, reference: tuple[int, int] | None) -> str:
    """deploy/nginx/nxtlab.conf with its one upstream server replaced by ``upstreams`` (ports on
    127.0.0.1), listening on ``listen``, tracing the upstream picked; plus, with
    ``reference = (listen, upstream)``, the same server block in front of the reference."""
    text = SITE.read_text()
    servers = "\n".join(f"    server {HOST}:{port};" for port in upstreams)
    for active, replacement in (
        ("    server 127.0.0.1:8000;", servers),
        ("    listen 80;", f"    listen {HOST}:{listen};"),
        ("    proxy_buffering off;", f"    proxy_buffering off;\n    {TRACE}"),
    ):
        pattern = rf"(?m)^{re.escape(active)}$"
        text, n = re.subn(pattern, lambda _m, r=replacement: r, text)
        if n != 1:
            raise RuntimeError(f"{SITE.name} should have one active `{active.strip()}`, has {n}")
    if reference is not None:
        block = re.search(r"(?ms)^server \{.*?^\}", text)
        assert block is not None
        ref = block.group(0).replace("proxy_pass http://nxtlab;", "proxy_pass http://reference;")
        ref = ref.replace(f"listen {HOST}:{listen};", f"listen {HOST}:{reference[0]};")
        text += f"\nupstream reference {{\n    server {HOST}:{reference[1]};\n}}\n\n{ref}\n"
    return text


@dataclass
class Nginx:
    """nginx running from ``folder``: its master's process and the port it listens on."""

    process: subprocess.Popen[bytes]
    port: int
    reference_port: int
    folder: Path

    def stop(self) -> None:
        """Graceful stop (SIGQUIT), then SIGKILL."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGQUIT)
            try:
                self.process.wait(10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(5)

    def log_tail(self, lines: int = 20) -> str:
        """The end of nginx's error log."""
        path = self.folder / "nginx-error.log"
        text = path.read_text(errors="replace") if path.exists() else ""
        return "\n".join(text.splitlines()[-lines:])


def start_nginx(folder: Path, upstreams: list[int], reference_upstream: int, clients: int) -> Nginx:
    """nginx in front of ``upstreams``, sized for ``clients`` connections (each one uses two:
    client side and upstream side), plus the reference's server block."""
    if not NGINX.exists():
        raise RuntimeError(f"{NGINX} is missing: apt-get install -y --no-install-recommends nginx")
    port, ref_port = free_port(), free_port()
    (folder / "nxtlab-site.conf").write_text(site(upstreams, port, (ref_port, reference_upstream)))
    connections = 2 * clients + 512
    conf = folder / "nginx.conf"
    conf.write_text(
        MAIN_CONF.format(
            user="user root;" if os.geteuid() == 0 else "",
            dir=folder,
            site=folder / "nxtlab-site.conf",
            connections=connections,
            nofile=2 * connections,
        )
    )
    log = folder / "nginx-error.log"
    with (folder / "nginx.out").open("wb") as out:
        process = subprocess.Popen(
            [NGINX, "-p", f"{folder}/", "-e", str(log), "-c", str(conf), "-g", "daemon off;"],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    nginx = Nginx(process, port, ref_port, folder)
    _wait_listening(nginx)
    return nginx


def _wait_listening(nginx: Nginx, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if nginx.process.poll() is not None:
            raise RuntimeError(f"nginx exited: {nginx.log_tail()}")
        with contextlib.suppress(OSError), socket.create_connection((HOST, nginx.port), timeout=1):
            return
        time.sleep(0.05)
    raise TimeoutError(f"nginx did not listen on {nginx.port}: {nginx.log_tail()}")


@dataclass
class Server:
    """One ``nxtlab serve`` process of the lab."""

    index: int
    port: int
    process: subprocess.Popen[bytes]
    log_path: Path

    @property
    def name(self) -> str:
        """``server0``, ``server1``, …"""
        return f"server{self.index}"

    @property
    def upstream(self) -> str:
        """How nginx names it in ``X-Upstream``."""
        return f"{HOST}:{self.port}"


def server_env(database_url: str, redis_url: str, prefix: str, work: Path) -> dict[str, str]:
    """The environment every server process shares (one secret, so any process can check any
    session; the development profile, with its argon2 cost)."""
    return {
        "NXTLAB_ENVIRONMENT": "development",
        "NXTLAB_DATABASE_URL": database_url,
        "NXTLAB_REDIS_URL": redis_url,
        "NXTLAB_REDIS_PREFIX": prefix,
        "NXTLAB_SECRET_KEY": secrets.token_urlsafe(40),
        "NXTLAB_VAR_DIR": str(work / "var"),
        "NXTLAB_MAX_RUN_SAMPLES": "200000",
    }


def start_servers(n: int, env: dict[str, str], work: Path, logs: list[TextIO]) -> list[Server]:
    """``n`` processes of ``python -m app.cli serve``, each on its own port; waits until each
    answers HTTP."""
    servers = []
    for index in range(n):
        port = free_port()
        log_path = work / f"server{index}.log"
        log = log_path.open("w")
        logs.append(log)
        servers.append(Server(index, port, start_server(port, env, log), log_path))
    for server in servers:
        wait_for_server(server.process, f"http://{HOST}:{server.port}", timeout_s=60)
    return servers


def stop_servers(servers: list[Server]) -> None:
    """SIGTERM each (SIGKILL after a grace), those still running."""
    for server in servers:
        stop_process(server.process)


def health(server: Server, timeout_s: float = 2.0) -> dict[str, Any] | None:
    """The process's ``GET /healthz``, straight to its port (not through nginx); None when it
    does not answer."""
    try:
        got = httpx.get(f"http://{HOST}:{server.port}/healthz", timeout=timeout_s)
        return dict(got.json())
    except (httpx.HTTPError, ValueError):
        return None


def find_roots(name: str) -> list[int]:
    """Processes named ``name`` whose parent is not (Redis; PostgreSQL's postmaster, whose
    children are the backends): shared with whatever else runs on this machine."""
    found = []
    for proc in psutil.process_iter(["name"]):
        if proc.info["name"] != name:
            continue
        with contextlib.suppress(psutil.Error):
            parent = proc.parent()
            if parent is None or parent.name() != name:
                found.append(proc.pid)
    return found


def postgres_max_connections(url: str) -> int:
    """PostgreSQL's ``max_connections`` (shared by every database and client of the server)."""
    engine = create_engine(url, poolclass=NullPool)
    try:
        with engine.connect() as conn:
            return int(conn.execute(text("SHOW max_connections")).scalar_one())
    finally:
        engine.dispose()


def log_findings(servers: list[Server]) -> list[str]:
    """What the servers' logs say that the figures need beside them: PostgreSQL refusing
    connections, and their ERROR lines (grouped, with the exception a lost task held)."""
    found = []
    for server in servers:
        lines = server.log_path.read_text(errors="replace").splitlines()
        refused = sum("too many clients already" in line for line in lines)
        if refused:
            found.append(f"{server.name}: PostgreSQL refused {refused} connection(s)")
        errors: Counter[str] = Counter()
        for i, line in enumerate(lines):
            if (match := ERROR_LINE.search(line)) is not None:
                held = EXCEPTION_HELD.search(lines[i + 1]) if i + 1 < len(lines) else None
                errors[match.group(1)[:70] + (f" ({held.group(1)})" if held else "")] += 1
        found += [f"{server.name}: {n} × ERROR {what}" for what, n in errors.most_common(3)]
    return found
