"""The transport seam: one small interface to a brick, one URL factory, one length framing.

Every link to a brick is a :class:`Transport`: it moves whole LCP telegrams and knows its size
limits. Open links only through :func:`open_transport`, so ``COM3``, ``/dev/rfcomm0``,
``socket://127.0.0.1:7001``, ``loop://``, ``tcp://host:port`` and ``usb`` share one code path.

Bluetooth (and TCP, which carries the same bytes) frames each telegram as ``[len_lo][len_hi]``
followed by the telegram; the length excludes its own two bytes. :class:`FramedStream` does that
framing over any byte stream: exact-length reads that loop over short reads, a receive buffer
that survives a timeout in the middle of a frame (the rest of a late frame is not mistaken for a
length), and resynchronisation (input flushed) after an impossible length.
"""

from __future__ import annotations

import struct
import time
from abc import ABC, abstractmethod
from types import TracebackType
from typing import Final, Self
from urllib.parse import urlsplit

from hardware.nxt.errors import ParameterError, ProtocolError, ReplyTimeoutError

LENGTH_PREFIX: Final = struct.Struct("<H")
BT_MAX_TELEGRAM: Final = 126
"""Largest telegram [bytes] over Bluetooth: the 128-byte buffer minus the length prefix."""
BT_FILE_CHUNK: Final = 118
"""File data per WRITE/READ [bytes] over Bluetooth."""
MAX_RAW_PACKET: Final = 254
"""Default limit [bytes] of a raw (nxtOSEK/ECRobot) packet; raise it if a program sends more."""


class Transport(ABC):
    """A link to one brick that moves whole telegrams (no framing visible to the caller).

    ``max_telegram`` is the largest telegram [bytes] the link carries, ``file_chunk`` the file
    data [bytes] one WRITE carries. Implementations raise
    :class:`~hardware.nxt.errors.ReplyTimeoutError` when nothing arrives in time,
    :class:`~hardware.nxt.errors.ProtocolError` for an impossible frame and
    :class:`~hardware.nxt.errors.TransportError` when the link fails.
    """

    max_telegram: int = BT_MAX_TELEGRAM
    file_chunk: int = BT_FILE_CHUNK

    @abstractmethod
    def send_telegram(self, telegram: bytes) -> None:
        """Send one telegram (2..max_telegram bytes); ParameterError if it does not fit."""

    @abstractmethod
    def recv_telegram(self, timeout_s: float) -> bytes:
        """The next whole telegram, waiting at most ``timeout_s`` [s]."""

    @abstractmethod
    def close(self) -> None:
        """Release the link; further calls fail with TransportError."""

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def frame(payload: bytes) -> bytes:
    """``payload`` with the Bluetooth 2-byte little-endian length prefix."""
    return LENGTH_PREFIX.pack(len(payload)) + payload


class FramedStream(Transport):
    """Length-framed telegrams (and raw packets) over a byte stream: serial port or socket.

    Raw-packet mode (:meth:`send_packet`, :meth:`recv_packet`) carries nxtOSEK/ECRobot packets
    with the same framing but no LCP meaning and a limit of ``max_packet`` bytes.
    """

    def __init__(self, *, max_packet: int = MAX_RAW_PACKET) -> None:
        """Start with an empty receive buffer; ``max_packet`` [bytes] bounds raw packets."""
        self.max_packet = max_packet
        self._buffer = bytearray()

    @abstractmethod
    def _read_some(self, max_bytes: int, timeout_s: float) -> bytes:
        """Up to ``max_bytes`` bytes, waiting at most ``timeout_s``; ``b""`` on a timeout."""

    @abstractmethod
    def _write_all(self, data: bytes) -> None:
        """Write all of ``data``."""

    @abstractmethod
    def _discard_input(self) -> None:
        """Throw away whatever input is pending in the OS or device buffers."""

    def send_telegram(self, telegram: bytes) -> None:
        """Send ``telegram`` (2..max_telegram bytes) framed; ParameterError if it does not fit."""
        self._send_frame(telegram, 2, self.max_telegram)

    def recv_telegram(self, timeout_s: float) -> bytes:
        """The next telegram within ``timeout_s`` [s]; ProtocolError on length 0 or > max."""
        return self._recv_frame(timeout_s, self.max_telegram)

    def send_packet(self, payload: bytes) -> None:
        """Raw mode: send ``payload`` (1..max_packet bytes) framed, without LCP checks."""
        self._send_frame(payload, 1, self.max_packet)

    def recv_packet(self, timeout_s: float) -> bytes:
        """Raw mode: the next packet within ``timeout_s`` [s]; ProtocolError on a bad length."""
        return self._recv_frame(timeout_s, self.max_packet)

    def resync(self) -> None:
        """Drop the partial frame in the buffer and all pending input."""
        self._buffer.clear()
        self._discard_input()

    def _send_frame(self, payload: bytes, min_len: int, max_len: int) -> None:
        if not min_len <= len(payload) <= max_len:
            raise ParameterError(f"frame of {len(payload)} bytes, allowed {min_len}..{max_len}")
        self._write_all(frame(payload))

    def _recv_frame(self, timeout_s: float, max_len: int) -> bytes:
        deadline = time.monotonic() + timeout_s
        self._fill(LENGTH_PREFIX.size, deadline)
        (length,) = LENGTH_PREFIX.unpack_from(self._buffer)
        if not 0 < length <= max_len:
            self.resync()
            raise ProtocolError(f"impossible frame length {length} (allowed 1..{max_len})")
        end = LENGTH_PREFIX.size + length
        self._fill(end, deadline)
        payload = bytes(self._buffer[LENGTH_PREFIX.size : end])
        del self._buffer[:end]
        return payload

    def _fill(self, n_bytes: int, deadline: float) -> None:
        while len(self._buffer) < n_bytes:
            remaining_s = deadline - time.monotonic()
            chunk = self._read_some(n_bytes - len(self._buffer), max(remaining_s, 0.0))
            self._buffer += chunk
            if not chunk and remaining_s <= 0:
                raise ReplyTimeoutError(f"{len(self._buffer)} of {n_bytes} bytes arrived in time")


def open_transport(url: str) -> Transport:
    """Open the link named by ``url``.

    ``usb`` → :class:`~hardware.transports.usb.UsbTransport` (needs the ``usb`` extra);
    ``tcp://host:port`` → :class:`~hardware.transports.tcp.TcpTransport` (virtual brick or a
    bridge, Bluetooth framing); anything else (``COM3``, ``/dev/rfcomm0``, ``/dev/tty.NXT-DevB``,
    ``socket://host:port``, ``loop://``) → :class:`~hardware.transports.serial_link.SerialTransport`
    through pyserial's ``serial_for_url``. Raises TransportError when the link cannot be opened,
    ParameterError for a ``tcp://`` URL without host or port.
    """
    if url in ("usb", "usb://"):
        from hardware.transports.usb import UsbTransport

        return UsbTransport.open()
    if url.startswith("tcp://"):
        from hardware.transports.tcp import TcpTransport

        host, port = _host_port(url)
        return TcpTransport.connect(host, port)
    from hardware.transports.serial_link import SerialTransport

    return SerialTransport.open(url)


def _host_port(url: str) -> tuple[str, int]:
    try:
        parts = urlsplit(url)
        host, port = parts.hostname, parts.port
    except ValueError as err:
        raise ParameterError(f"expected tcp://host:port, got {url!r}") from err
    if not host or port is None:
        raise ParameterError(f"expected tcp://host:port, got {url!r}")
    return host, port
