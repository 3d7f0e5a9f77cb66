"""Debian's nginx run by a test: one of deploy/nginx/'s sites, its upstream moved to live test
servers and its port to a free one, everything nginx writes in the test's directory."""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.support.live import free_port
from tests.support.patience import patient

NGINX = Path("/usr/sbin/nginx")
SITES = Path(__file__).resolve().parents[2] / "deploy" / "nginx"
UPSTREAM = re.compile(r"(?ms)^upstream nxtlab \{\n.*?^\}\n")
UPSTREAM_SERVER = re.compile(r"(?m)^[ \t]*server[ \t]+([^\s;]+)[^;\n]*;")

# The top level around the site: everything nginx writes stays in the test's directory, so it
# runs without root. Started as root, its worker must be root too to reach that directory. The
# access log names the upstream that answered each request.
MAIN_CONF = """\
{user}
worker_processes 1;
worker_shutdown_timeout 5s;
pid {dir}/nginx.pid;
error_log {dir}/error.log warn;
events {{
    worker_connections 256;
}}
http {{
    log_format upstreams '$request_method $uri $status $upstream_addr';
    access_log {dir}/access.log upstreams;
    client_body_temp_path {dir}/client_body;
    proxy_temp_path {dir}/proxy;
    fastcgi_temp_path {dir}/fastcgi;
    uwsgi_temp_path {dir}/uwsgi;
    scgi_temp_path {dir}/scgi;
    include {site};
}}
"""


@dataclass(frozen=True)
class Request:
    """One line of the access log: what was asked, the answer, and which upstream gave it."""

    method: str
    path: str
    status: int
    upstream: str


def require_nginx() -> None:
    """Without Debian's nginx fail in CI (never skip silently there), else skip."""
    if not NGINX.exists():
        message = f"{NGINX} is missing: apt-get install -y --no-install-recommends nginx"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def upstream_block(site: str) -> str:
    """The site's ``upstream nxtlab { … }`` block."""
    found = UPSTREAM.search(site)
    assert found is not None, "the site has no `upstream nxtlab` block"
    return found.group(0)


def upstream_servers(site: str) -> list[str]:
    """The addresses of the active (not commented) ``server`` lines of the site's upstream."""
    return UPSTREAM_SERVER.findall(upstream_block(site))


def site_for_test(site: Path, upstreams: Mapping[str, int], listen_port: int) -> str:
    """``site`` with each upstream address in ``upstreams`` moved to the local port it maps to,
    and its ``listen 80;`` to ``listen_port``; every address of the upstream must be moved."""
    text = site.read_text()
    assert sorted(upstream_servers(text)) == sorted(upstreams), f"{site.name}'s upstream"
    replacements = {f"server {a};": f"server 127.0.0.1:{p};" for a, p in upstreams.items()}
    replacements["listen 80;"] = f"listen 127.0.0.1:{listen_port};"
    for active, replacement in replacements.items():
        pattern = rf"(?m)^([ \t]*){re.escape(active)}"
        text, n = re.subn(pattern, rf"\g<1>{replacement}", text)
        assert n == 1, f"{site.name} should have one active `{active}`, has {n}"
    return text


def access_log(directory: Path) -> list[Request]:
    """The requests nginx has logged so far (a websocket once it has closed)."""
    log = directory / "access.log"
    lines = log.read_text().splitlines() if log.exists() else []
    fields = (line.split(" ", 3) for line in lines)  # "a:1, b:2" when nginx tried two upstreams
    return [Request(method, path, int(status), up) for method, path, status, up in fields]


def _wait_until_listening(process: subprocess.Popen[bytes], port: int, log: Path) -> None:
    deadline = time.monotonic() + patient(20)
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"nginx exited: {log.read_text(errors='replace')}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            time.sleep(0.05)
    raise TimeoutError(f"nginx did not listen on {port}: {log.read_text(errors='replace')}")


@contextmanager
def run_nginx(directory: Path, site: Path, upstreams: Mapping[str, int]) -> Iterator[int]:
    """Run nginx with ``site`` in front of the local ports ``upstreams`` maps its upstream's
    addresses to; yields the port nginx listens on. Stops it gracefully (SIGQUIT) at the end."""
    port = free_port()
    moved = directory / site.name
    moved.write_text(site_for_test(site, upstreams, port))
    conf = directory / "nginx.conf"
    user = "user root;" if os.geteuid() == 0 else ""
    conf.write_text(MAIN_CONF.format(user=user, dir=directory, site=moved))
    log = directory / "error.log"
    with (directory / "nginx.out").open("wb") as out:
        process = subprocess.Popen(
            [NGINX, "-p", f"{directory}/", "-e", log, "-c", conf, "-g", "daemon off;"],
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        _wait_until_listening(process, port, log)
        yield port
    finally:
        process.send_signal(signal.SIGQUIT)
        try:
            process.wait(timeout=patient(15))
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
