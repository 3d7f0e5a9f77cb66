"""A TCP relay between a driver and a virtual brick whose link can be cut, like a Bluetooth link
going out of range: :meth:`LinkProxy.cut` closes the connection and refuses new ones for a while.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time
from types import TracebackType
from typing import Self


class LinkProxy:
    """Relays one client at a time from a free local port to ``target_url`` (``tcp://h:p``)."""

    def __init__(self, target_url: str) -> None:
        """Listen now; relay from :meth:`start` until :meth:`close`."""
        host, port = target_url.removeprefix("tcp://").rsplit(":", 1)
        self._target = (host, int(port))
        self._listener = socket.create_server(("127.0.0.1", 0))
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._down_until = 0.0
        self._pair: tuple[socket.socket, socket.socket] | None = None
        self._thread = threading.Thread(target=self._serve, name="link-proxy", daemon=True)
        self.cuts = 0

    @property
    def url(self) -> str:
        """Where the driver connects."""
        host, port = self._listener.getsockname()[:2]
        return f"tcp://{host}:{port}"

    def start(self) -> Self:
        """Start relaying in a background thread."""
        self._thread.start()
        return self

    def cut(self, seconds: float) -> None:
        """Drop the current connection now and refuse new ones for ``seconds``."""
        with self._lock:
            self._down_until = time.monotonic() + seconds
            self.cuts += 1
        self._close_pair()

    def close(self) -> None:
        """Stop relaying and close every socket."""
        self._stop.set()
        self._thread.join()
        self._close_pair()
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

    def _close_pair(self) -> None:
        with self._lock:
            pair, self._pair = self._pair, None
        if pair is not None:
            for sock in pair:
                with contextlib.suppress(OSError):
                    sock.shutdown(socket.SHUT_RDWR)
                sock.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            pair = self._pair
            watched = [self._listener, *(pair or ())]
            try:
                ready, _, _ = select.select(watched, [], [], 0.02)
            except (OSError, ValueError):
                continue  # a socket of the pair was closed by cut(): look again
            if self._listener in ready:
                self._accept()
            if pair is not None and any(sock in ready for sock in pair):
                self._pump(pair)

    def _accept(self) -> None:
        client, _ = self._listener.accept()
        with self._lock:
            down = time.monotonic() < self._down_until or self._pair is not None
        if down:
            client.close()
            return
        try:
            upstream = socket.create_connection(self._target, timeout=5.0)
        except OSError:
            client.close()
            return
        for sock in (client, upstream):
            sock.setblocking(False)
        with self._lock:
            self._pair = (client, upstream)

    def _pump(self, pair: tuple[socket.socket, socket.socket]) -> None:
        for source, sink in (pair, pair[::-1]):
            try:
                data = source.recv(65536)
            except BlockingIOError:
                continue
            except OSError:
                data = b""
            if not data:
                self._close_pair()
                return
            try:
                sink.setblocking(True)
                sink.sendall(data)
                sink.setblocking(False)
            except OSError:
                self._close_pair()
                return
