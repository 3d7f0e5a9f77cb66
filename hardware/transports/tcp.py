"""LCP over TCP with the Bluetooth 2-byte length framing (virtual brick, serial-to-TCP bridges)."""

from __future__ import annotations

import contextlib
import socket

from hardware.nxt.errors import TransportError
from hardware.transports.base import MAX_RAW_PACKET, FramedStream

CONNECT_TIMEOUT_S = 5.0
WRITE_TIMEOUT_S = 5.0


class TcpTransport(FramedStream):
    """A brick reached over TCP: ``tcp://host:port``.

    The bytes on the socket are exactly those of a Bluetooth link (``[len_lo][len_hi]`` +
    telegram), so the same driver talks to ``nxtlab vbrick`` or to a real brick behind a
    Bluetooth-to-TCP bridge. Nothing to set up beyond a reachable port; Nagle is off so small
    telegrams leave at once.
    """

    def __init__(self, sock: socket.socket, *, max_packet: int = MAX_RAW_PACKET) -> None:
        """Wrap a connected stream ``sock``; ``max_packet`` [bytes] bounds raw packets."""
        super().__init__(max_packet=max_packet)
        self._sock = sock
        with contextlib.suppress(OSError):
            sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)

    @classmethod
    def connect(
        cls, host: str, port: int, *, connect_timeout_s: float = CONNECT_TIMEOUT_S
    ) -> TcpTransport:
        """Connect to ``host``:``port`` within ``connect_timeout_s`` [s]; TransportError if not."""
        try:
            sock = socket.create_connection((host, port), timeout=connect_timeout_s)
        except OSError as err:
            raise TransportError(f"cannot connect to {host}:{port}: {err}") from err
        return cls(sock)

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def _read_some(self, max_bytes: int, timeout_s: float) -> bytes:
        try:
            self._sock.settimeout(timeout_s)
            data = self._sock.recv(max_bytes)
        except (TimeoutError, BlockingIOError):
            return b""
        except OSError as err:
            raise TransportError(f"TCP read failed: {err}") from err
        if not data:
            raise TransportError("the brick closed the TCP connection")
        return data

    def _write_all(self, data: bytes) -> None:
        try:
            self._sock.settimeout(WRITE_TIMEOUT_S)
            self._sock.sendall(data)
        except OSError as err:
            raise TransportError(f"TCP write failed: {err}") from err

    def _discard_input(self) -> None:
        try:
            self._sock.settimeout(0.0)
            while self._sock.recv(4096):
                pass
        except BlockingIOError:
            return
        except OSError as err:
            raise TransportError(f"TCP flush failed: {err}") from err
