"""Set-up and process plumbing of ``bench/fanout.py``: database, server, children, sampling."""

from __future__ import annotations

import contextlib
import ctypes
import json
import os
import queue
import secrets
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import httpx
import psutil

ROOT = Path(__file__).resolve().parents[1]
HOST = "127.0.0.1"
INSTRUCTOR = "bench-instructor"
PR_SET_PDEATHSIG = 1


@dataclass(frozen=True)
class Lab:
    """The rows the benchmark needs: the instructor's password and each station's (id, token)."""

    password: str
    stations: list[tuple[int, str]]


def make_lab(database_url: str, n_stations: int) -> Lab:
    """Migrate a fresh database and create one instructor and ``n_stations`` stations."""
    from app.core.db import make_engine, make_sessionmaker, transaction
    from app.core.migrate import upgrade
    from app.stations import service as stations
    from app.users import service as users
    from app.users.models import Role

    upgrade(database_url)
    password = secrets.token_urlsafe(12)
    engine = make_engine(database_url)
    try:
        with transaction(make_sessionmaker(engine)) as db:
            users.create(db, username=INSTRUCTOR, password=password, role=Role.INSTRUCTOR)
            made = [stations.create(db, name=f"B{i:02d}") for i in range(1, n_stations + 1)]
            found = [(station.id, token) for station, token in made]
    finally:
        engine.dispose()
    return Lab(password, found)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nobody listens on right now."""
    with socket.socket() as sock:
        sock.bind((HOST, 0))
        return int(sock.getsockname()[1])


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the benchmark dies, even by SIGKILL (Linux)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def start_server(port: int, env: dict[str, str], log: TextIO) -> subprocess.Popen[bytes]:
    """``python -m app.cli serve`` on 127.0.0.1:``port`` with ``env`` added to ours."""
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "serve",
            "--host",
            HOST,
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env={**os.environ, **env},
        stdout=log,
        stderr=subprocess.STDOUT,
        preexec_fn=_die_with_parent,  # the server starts before any thread of ours
    )


def wait_for_server(proc: subprocess.Popen[bytes], base_url: str, timeout_s: float) -> None:
    """Until the server answers HTTP; raises if it exits or takes longer than ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"the server exited with code {proc.returncode}")
        with contextlib.suppress(httpx.TransportError):
            httpx.get(base_url + "/api/v1/me", timeout=1.0)
            return
        time.sleep(0.2)
    raise TimeoutError(f"the server did not answer within {timeout_s:g} s")


def stop_process(proc: subprocess.Popen[Any], grace_s: float = 10.0) -> None:
    """SIGTERM, then SIGKILL after ``grace_s``; a process that already ended is left alone."""
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)
    try:
        proc.wait(grace_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(5)


class Child:
    """A load-generator role: ``fanout.py --role ROLE``, commands on stdin, events on stdout."""

    def __init__(self, role: str, config: dict[str, Any], workdir: Path, log: TextIO) -> None:
        path = workdir / f"{role}.json"
        path.write_text(json.dumps(config))
        self.role = role
        self.proc = subprocess.Popen(
            [
                sys.executable,
                str(ROOT / "bench" / "fanout.py"),
                "--role",
                role,
                "--config",
                str(path),
            ],
            cwd=ROOT,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
        )  # a role stops by itself at the end of its stdin, when we die
        self._events: queue.Queue[dict[str, Any] | None] = queue.Queue()
        self._unclaimed: list[dict[str, Any]] = []  # events that came while waiting for others
        self._ended = False
        threading.Thread(target=self._read, daemon=True).start()

    @property
    def pid(self) -> int:
        """The child's process id."""
        return self.proc.pid

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            with contextlib.suppress(ValueError):
                self._events.put(json.loads(line))
        self._events.put(None)

    def send(self, command: str) -> None:
        """Write one command line."""
        assert self.proc.stdin is not None
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()

    def expect(
        self, event: str, timeout_s: float, match: dict[str, Any] | None = None
    ) -> dict[str, Any]:
        """Wait for ``event`` (whose fields include ``match``, if given); raises if the child
        ends first or ``timeout_s`` passes.

        Other events that arrive meanwhile are kept, in order, for a later ``expect``."""

        def wanted(got: dict[str, Any]) -> bool:
            fields = match or {}
            return got.get("event") == event and all(got.get(k) == v for k, v in fields.items())

        for i, got in enumerate(self._unclaimed):
            if wanted(got):
                return self._unclaimed.pop(i)
        deadline = time.monotonic() + timeout_s
        while not self._ended and (left := deadline - time.monotonic()) > 0:
            try:
                got = self._events.get(timeout=left)
            except queue.Empty:
                break
            if got is None:
                self._ended = True
            elif wanted(got):
                return got
            else:
                self._unclaimed.append(got)
        if self._ended:
            raise RuntimeError(f"{self.role} exited ({self.proc.poll()}) before {event!r}")
        raise TimeoutError(f"{self.role}: no {event!r} within {timeout_s:g} s")

    def stop(self) -> None:
        """Close stdin (the role stops at end of input), then make sure the process ends."""
        with contextlib.suppress(OSError, ValueError):
            assert self.proc.stdin is not None
            self.proc.stdin.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.proc.wait(5)
        stop_process(self.proc, grace_s=5)


def deadline_s(base_s: float, per_item_s: float, items: int) -> float:
    """A wait's deadline that grows with what it waits for: ``base_s + per_item_s × items``."""
    return base_s + per_item_s * items


@dataclass
class Window:
    """One measurement window: wall-clock bounds, CPU seconds and peak RSS per watched process."""

    started_at: float
    ended_at: float = 0.0
    cpu_s: dict[str, float] = field(default_factory=dict)  # "machine": all processes
    peak_rss: dict[str, float] = field(default_factory=dict)  # MB, processes whose RSS is sampled

    @property
    def seconds(self) -> float:
        """Length of the window [s]."""
        return self.ended_at - self.started_at

    @property
    def peak_rss_mb(self) -> float:
        """The server's peak RSS in the window [MB]."""
        return self.peak_rss.get("server", 0.0)

    def cpu_pct(self, name: str) -> float:
        """CPU of process ``name`` over the window, % of one core."""
        return 100.0 * self.cpu_s.get(name, 0.0) / self.seconds


def _busy_s(times: Any) -> float:
    """CPU seconds the whole machine spent not idle (all cores added up)."""
    busy = ("user", "nice", "system", "irq", "softirq", "steal")  # guest is inside user
    return float(sum(getattr(times, name, 0.0) for name in busy))


def _cpu_times(proc: psutil.Process, children: bool) -> tuple[float, float]:
    """(user + system, system) CPU seconds of ``proc``, plus its live children's if asked."""
    procs = [proc, *(proc.children(recursive=True) if children else [])]
    total = system = 0.0
    for one in procs:
        with contextlib.suppress(psutil.Error):
            times = one.cpu_times()
            total, system = total + times.user + times.system, system + times.system
    return total, system


class Sampler:
    """Samples RSS every ``every_s`` and measures CPU over windows, for named processes.

    ``Sampler(pid)`` follows one process named ``server``; ``watch`` adds more."""

    def __init__(self, server_pid: int | None = None, every_s: float = 0.5) -> None:
        self.procs: dict[str, psutil.Process] = {}
        self._children: set[str] = set()
        self.every_s = every_s
        self.rss_of: dict[str, list[tuple[float, float]]] = {}  # name → (wall time, RSS in MB)
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        if server_pid is not None:
            self.watch("server", server_pid, rss=True)

    @property
    def rss(self) -> list[tuple[float, float]]:
        """The server's RSS samples, (wall time, MB)."""
        return self.rss_of.get("server", [])

    def start(self) -> None:
        """Start sampling RSS."""
        self._thread.start()

    def watch(self, name: str, pid: int, *, rss: bool = False, children: bool = False) -> None:
        """Also measure the CPU of process ``pid`` (with its children's if ``children``) in the
        windows, as ``name``; with ``rss`` sample its resident set too."""
        with self._lock:
            self.procs[name] = psutil.Process(pid)
            if children:
                self._children.add(name)
            if rss:
                self.rss_of.setdefault(name, [])

    def stop(self) -> None:
        """Stop sampling."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(2)

    def _loop(self) -> None:
        while not self._stop.is_set():
            self._sample()
            self._stop.wait(self.every_s)

    def _sample(self) -> None:
        now = time.time()
        with self._lock:
            for name, samples in self.rss_of.items():
                with contextlib.suppress(psutil.Error):
                    samples.append((now, self.procs[name].memory_info().rss / 2**20))

    def _cpu(self) -> dict[str, float]:
        found = {}
        with self._lock:
            procs = dict(self.procs)
        for name, proc in procs.items():
            if not proc.is_running():
                continue  # killed (the failover): its CPU is no longer counted
            found[name], found[name + "_sys"] = _cpu_times(proc, name in self._children)
        return found

    def measure(self, seconds: float) -> Window:
        """Sleep ``seconds`` and return what the watched processes used meanwhile."""
        before, machine = self._cpu(), psutil.cpu_times()
        window = Window(started_at=time.time())
        time.sleep(seconds)
        window.ended_at = time.time()
        after, machine_after = self._cpu(), psutil.cpu_times()
        self._sample()
        window.cpu_s = {name: after[name] - before[name] for name in after if name in before}
        window.cpu_s["machine"] = _busy_s(machine_after) - _busy_s(machine)
        for name in self.rss_of:
            window.peak_rss[name] = self.peak_rss_mb(window.started_at, window.ended_at, name)
        return window

    def peak_rss_mb(
        self, since: float = 0.0, until: float = float("inf"), name: str = "server"
    ) -> float:
        """The largest RSS of ``name`` sampled between two wall-clock times [MB]."""
        with self._lock:
            samples = list(self.rss_of.get(name, []))
        return max((mb for t, mb in samples if since <= t <= until), default=0.0)

    @property
    def first_rss_mb(self) -> float:
        """The server's RSS when sampling started (before any load)."""
        return self.rss[0][1] if self.rss else 0.0


def tcp_queues(server_port: int, client_ports: list[int]) -> list[tuple[int, int]]:
    """(server send queue, client receive queue) in bytes per client port, from /proc/net/tcp.

    Zeros when the connection is gone or the file cannot be read (not Linux).
    """
    found: dict[tuple[int, int], tuple[int, int]] = {}
    with contextlib.suppress(OSError):
        for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
            fields = line.split()
            local, remote, queues = fields[1], fields[2], fields[4]
            tx, rx = (int(x, 16) for x in queues.split(":"))
            ports = int(local.split(":")[1], 16), int(remote.split(":")[1], 16)
            found[ports] = (tx, rx)
    return [
        (found.get((server_port, port), (0, 0))[0], found.get((port, server_port), (0, 0))[1])
        for port in client_ports
    ]
