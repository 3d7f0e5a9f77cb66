"""The virtual brick on a TCP port, with the Bluetooth link's framing, latency and failures.

The bytes on the socket are a Bluetooth link's: ``[len_lo][len_hi]`` + telegram both ways, so
the production driver reaches it with ``open_transport("tcp://127.0.0.1:PORT")``. Like a brick,
the server talks to one client at a time (a second connection is closed at once) and answers in
order. An impossible length (0 or more than 126) flushes the input received so far, as a brick
that lost sync would; a disconnect just waits for the next client. A sleeping brick drops its
client and refuses connections until :meth:`VirtualBrick.wake`.

Link faults (:class:`LinkProfile`, shared with the pseudo-terminal in
:mod:`hardware.sim.vbrick_link`): a latency drawn per telegram from a lognormal around
``median_s`` with a heavy tail of ``stall_probability`` stalls of 0.5–3 s, deterministic for a
``seed``; and a connection dropped after ``drop_after`` telegrams. The default profile is an
instant, reliable link (for tests); :data:`BLUETOOTH` is a realistic one.

Operator's use: ``nxtlab vbrick`` runs :func:`serve_forever`; point a station at
``tcp://127.0.0.1:7001``. Nothing to pair or configure.
"""

from __future__ import annotations

import contextlib
import select
import selectors
import socket
import threading
from types import TracebackType
from typing import Final, Self

from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_link import (
    BLUETOOTH,
    POLL_S,
    SEND_TIMEOUT_S,
    BrickLink,
    LatencyModel,
    LinkProfile,
    RealTimeClock,
    new_brick,
    wait_until_stopped,
)

__all__ = [
    "BLUETOOTH",
    "DEFAULT_PORT",
    "POLL_S",
    "SEND_TIMEOUT_S",
    "LatencyModel",
    "LinkProfile",
    "RealTimeClock",
    "VirtualBrickServer",
    "serve_forever",
    "serve_tcp",
]

DEFAULT_PORT: Final = 7001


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
        self._clock = RealTimeClock(brick) if realtime else None
        self._listener = socket.create_server((host, port))
        self._stop = threading.Event()
        self._link = BrickLink(brick, self.link, self._stop)
        self._thread: threading.Thread | None = None
        self._client: socket.socket | None = None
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
        self._link.drop_after(n_telegrams)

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
        self._client = conn
        self._link.connect()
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
        if not data or not self._link.receive(data, self._send):
            self._drop(selector)

    def _send(self, data: bytes) -> bool:
        assert self._client is not None
        try:
            self._client.sendall(data)
        except OSError:
            return False
        return True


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
    brick = new_brick(seed) if brick is None else brick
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
    with serve_tcp(host, port, seed=seed, link=link, realtime=True):
        wait_until_stopped(stop)
