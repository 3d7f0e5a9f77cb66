"""The virtual brick on a TCP port, with the Bluetooth link's framing, latency and failures.

The bytes on the socket are a Bluetooth link's: ``[len_lo][len_hi]`` + telegram both ways, so
the production driver reaches it with ``open_transport("tcp://127.0.0.1:PORT")``. Like a brick,
the server talks to one client at a time (a second connection is closed at once) and answers in
order. An impossible length (0 or more than 126) flushes the input received so far, as a brick
that lost sync would; a disconnect just waits for the next client. A sleeping brick drops its
client and refuses connections until :meth:`VirtualBrick.wake`.

Link faults (:class:`LinkProfile`): a latency drawn per telegram from a lognormal around
``median_s`` with a heavy tail of ``stall_probability`` stalls of 0.5–3 s, deterministic for a
``seed``; and a connection dropped after ``drop_after`` telegrams. The default profile is an
instant, reliable link (for tests); :data:`BLUETOOTH` is a realistic one.

Operator's use: ``nxtlab vbrick`` runs :func:`serve_forever`; point a station at
``tcp://127.0.0.1:7001``. Nothing to pair or configure.
"""

from __future__ import annotations

import contextlib
import math
import random
import select
import selectors
import socket
import threading
import time
from dataclasses import dataclass
from types import TracebackType
from typing import Final, Self

from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.transports.base import BT_MAX_TELEGRAM, LENGTH_PREFIX, frame

DEFAULT_PORT: Final = 7001
POLL_S: Final = 0.02
SEND_TIMEOUT_S: Final = 5.0


@dataclass(frozen=True)
class LinkProfile:
    """Latency and failures of the emulated link; all zero/None: instant and reliable.

    ``median_s`` [s] and ``sigma`` (of the log) set the lognormal per-telegram latency;
    ``stall_probability`` adds a stall of ``stall_min_s``..``stall_max_s`` [s];
    ``drop_after`` closes each connection after that many telegrams; ``seed`` makes it all
    repeatable.
    """

    median_s: float = 0.0
    sigma: float = 0.4
    stall_probability: float = 0.0
    stall_min_s: float = 0.5
    stall_max_s: float = 3.0
    drop_after: int | None = None
    seed: int = 0


BLUETOOTH: Final = LinkProfile(median_s=0.03, sigma=0.4, stall_probability=0.01)
"""nxt-hardware.md §6: 30–150 ms round trips with occasional stalls of 0.5–3 s."""


class LatencyModel:
    """Per-telegram delays [s] drawn from a :class:`LinkProfile`, repeatable for its seed."""

    def __init__(self, profile: LinkProfile) -> None:
        """Draw from ``profile`` with its own random generator."""
        self.profile = profile
        self._rng = random.Random(profile.seed)  # noqa: S311 (a simulation, not cryptography)

    def next_delay_s(self) -> float:
        """The next delay [s] (0 for an instant link)."""
        p, rng = self.profile, self._rng
        delay = rng.lognormvariate(math.log(p.median_s), p.sigma) if p.median_s > 0 else 0.0
        if p.stall_probability > 0 and rng.random() < p.stall_probability:
            delay += rng.uniform(p.stall_min_s, p.stall_max_s)
        return delay


class RealTimeClock:
    """Advances a brick's time with the wall clock on a 1 ms tick, in a background thread."""

    def __init__(self, brick: VirtualBrick, *, tick_s: float = 0.001) -> None:
        """Drive ``brick``; ``tick_s`` [s] is the thread's sleep between advances."""
        self.brick, self.tick_s = brick, tick_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="vbrick-clock", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop the thread and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        start_s, done_ms = time.monotonic(), 0
        while not self._stop.wait(self.tick_s):
            due_ms = int((time.monotonic() - start_s) * 1000)
            if due_ms > done_ms:
                self.brick.advance_ms(due_ms - done_ms)
                done_ms = due_ms


class VirtualBrickServer:
    """Serves ``brick`` on ``host``:``port`` (0: any free port) until :meth:`close`.

    A context manager; ``realtime`` also runs a :class:`RealTimeClock` (otherwise the caller
    advances the brick's time). :attr:`url` is the ``tcp://`` URL for ``open_transport``.
    """

    def __init__(
        self,
        brick: VirtualBrick,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        link: LinkProfile | None = None,
        realtime: bool = False,
    ) -> None:
        """Bind and listen now (OSError if the port is taken); serve from :meth:`start`."""
        self.brick = brick
        self.link = link or LinkProfile()
        self._latency = LatencyModel(self.link)
        self._clock = RealTimeClock(brick) if realtime else None
        self._listener = socket.create_server((host, port))
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._client: socket.socket | None = None
        self._buffer = bytearray()
        self._count = self._conn_count = 0
        self._drop_at: int | None = None
        self.connections = 0
        """Connections accepted so far (refused extra clients are not counted)."""

    @property
    def address(self) -> tuple[str, int]:
        """The bound ``(host, port)``."""
        host, port = self._listener.getsockname()[:2]
        return str(host), int(port)

    @property
    def url(self) -> str:
        """``tcp://host:port`` of this server."""
        host, port = self.address
        return f"tcp://{host}:{port}"

    def start(self) -> Self:
        """Start serving (and the real-time clock) in background threads."""
        if self._thread is None:
            if self._clock is not None:
                self._clock.start()
            self._thread = threading.Thread(target=self._serve, name="vbrick-server", daemon=True)
            self._thread.start()
        return self

    def drop_connection_after(self, n_telegrams: int) -> None:
        """Close the current (or next) connection once ``n_telegrams`` more have arrived."""
        self._drop_at = self._count + n_telegrams

    def close(self) -> None:
        """Stop serving, close every socket and join the threads."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._clock is not None:
            self._clock.stop()
        self._listener.close()

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _serve(self) -> None:
        with selectors.DefaultSelector() as selector:
            selector.register(self._listener, selectors.EVENT_READ)
            try:
                while not self._stop.is_set():
                    for key, _ in selector.select(POLL_S):
                        if key.fileobj is self._listener:
                            self._accept(selector)
                        else:
                            self._receive(selector)
                    if self.brick.asleep and self._client is not None:
                        self._drop(selector)
            finally:
                self._drop(selector)

    def _accept(self, selector: selectors.BaseSelector) -> None:
        conn, _ = self._listener.accept()
        self._catch_up(selector)
        if self._client is not None or self.brick.asleep:
            conn.close()
            return
        conn.settimeout(SEND_TIMEOUT_S)
        with contextlib.suppress(OSError):
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self._client, self._buffer, self._conn_count = conn, bytearray(), 0
        self.connections += 1
        selector.register(conn, selectors.EVENT_READ)

    def _catch_up(self, selector: selectors.BaseSelector) -> None:
        """Read what the current client has sent, so that one that has gone is noticed."""
        while self._client is not None:
            ready, _, _ = select.select([self._client], [], [], 0.0)
            if not ready:
                return
            self._receive(selector)

    def _drop(self, selector: selectors.BaseSelector) -> None:
        client, self._client = self._client, None
        if client is not None:
            selector.unregister(client)
            client.close()

    def _receive(self, selector: selectors.BaseSelector) -> None:
        assert self._client is not None
        try:
            data = self._client.recv(4096)
        except OSError:
            data = b""
        if not data:
            self._drop(selector)
            return
        self._buffer += data
        while self._client is not None and len(self._buffer) >= LENGTH_PREFIX.size:
            (length,) = LENGTH_PREFIX.unpack_from(self._buffer)
            if not 0 < length <= BT_MAX_TELEGRAM:
                self._buffer.clear()  # lost sync: throw away what has arrived
                return
            end = LENGTH_PREFIX.size + length
            if len(self._buffer) < end:
                return
            telegram = bytes(self._buffer[LENGTH_PREFIX.size : end])
            del self._buffer[:end]
            self._process(selector, telegram)

    def _process(self, selector: selectors.BaseSelector, telegram: bytes) -> None:
        self._count += 1
        self._conn_count += 1
        if self._stop.wait(self._latency.next_delay_s()):
            return
        reply = self.brick.handle(telegram)
        if reply is not None and self._client is not None:
            try:
                self._client.sendall(frame(reply))
            except OSError:
                self._drop(selector)
                return
        if self._count == self._drop_at or self._per_connection_drop():
            self._drop_at = None
            self._drop(selector)

    def _per_connection_drop(self) -> bool:
        limit = self.link.drop_after
        return limit is not None and self._conn_count >= limit


def serve_tcp(
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    *,
    brick: VirtualBrick | None = None,
    seed: int | None = None,
    link: LinkProfile | None = None,
    realtime: bool = True,
) -> VirtualBrickServer:
    """A started server for ``brick`` (default: a new brick whose plant is drawn from ``seed``,
    or the nominal plant); the caller closes it (or uses it as a context manager)."""
    if brick is None:
        brick = VirtualBrick(NxtPlant.from_seed(seed) if seed is not None else None)
    return VirtualBrickServer(brick, host, port, link=link, realtime=realtime).start()


def serve_forever(
    host: str = "127.0.0.1",
    port: int = DEFAULT_PORT,
    *,
    seed: int | None = None,
    link: LinkProfile | None = None,
    stop: threading.Event | None = None,
) -> None:
    """Serve a real-time virtual brick until ``stop`` is set or KeyboardInterrupt (the CLI)."""
    stop = stop or threading.Event()
    with (
        serve_tcp(host, port, seed=seed, link=link, realtime=True),
        contextlib.suppress(KeyboardInterrupt),
    ):
        while not stop.wait(0.5):
            pass
