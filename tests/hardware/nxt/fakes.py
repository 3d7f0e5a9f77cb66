"""Fakes for the NXT driver tests: a scripted transport, a tiny file system brick, a TCP brick."""

from __future__ import annotations

import errno
import socket
import struct
import threading
import time
from array import array
from collections import deque
from collections.abc import Callable

from hardware.nxt.errors import NxtError, ReplyTimeoutError
from hardware.transports.base import BT_FILE_CHUNK, BT_MAX_TELEGRAM, Transport

Reply = str | NxtError | None


def hexb(spaced: str) -> bytes:
    """Bytes from spaced hex, as the hardware doc writes them."""
    return bytes.fromhex(spaced)


def name_hex(name: str) -> str:
    """A file name as its 20-byte ASCIIZ field, in spaced hex."""
    return name.encode("ascii").ljust(20, b"\0").hex(" ")


class ScriptedTransport(Transport):
    """Holds canned replies, asserts the exact bytes sent, fails on any surprise.

    Each step is ``(request hex, reply)``; the reply is spaced hex, None (silence: the
    receive times out) or an exception to raise from the receive. ``deliver`` injects a late
    frame. ``assert_done`` fails if a step or a frame was left over.
    """

    def __init__(self, *, max_telegram: int = BT_MAX_TELEGRAM, file_chunk: int = BT_FILE_CHUNK):
        self.max_telegram = max_telegram
        self.file_chunk = file_chunk
        self._steps: deque[tuple[bytes, Reply]] = deque()
        self._inbox: deque[bytes | NxtError] = deque()
        self.sent: list[bytes] = []
        self.recv_calls = 0
        self.closed = False

    def expect(self, request: str, reply: Reply = None) -> ScriptedTransport:
        """Add a step: ``request`` must be sent next; then ``reply`` becomes receivable."""
        self._steps.append((hexb(request), reply))
        return self

    def deliver(self, frame: str) -> None:
        """A frame arrives unasked (a late reply)."""
        self._inbox.append(hexb(frame))

    def send_telegram(self, telegram: bytes) -> None:
        assert not self.closed, "send on a closed transport"
        assert self._steps, f"unexpected telegram {telegram.hex(' ')}"
        request, reply = self._steps.popleft()
        assert telegram == request, f"sent {telegram.hex(' ')}, expected {request.hex(' ')}"
        self.sent.append(telegram)
        if isinstance(reply, str):
            self._inbox.append(hexb(reply))
        elif reply is not None:
            self._inbox.append(reply)

    def recv_telegram(self, timeout_s: float) -> bytes:
        self.recv_calls += 1
        if not self._inbox:
            raise ReplyTimeoutError("scripted silence")
        frame = self._inbox.popleft()
        if isinstance(frame, NxtError):
            raise frame
        return frame

    def close(self) -> None:
        self.closed = True

    def assert_done(self) -> None:
        """Every scripted request was sent and every frame was consumed."""
        assert not self._steps, f"requests never sent: {[r.hex(' ') for r, _ in self._steps]}"
        assert not self._inbox, f"frames never read: {list(self._inbox)}"


class FileBrick(Transport):
    """A minimal brick file system speaking the LCP file commands (and nothing else)."""

    def __init__(self, *, max_telegram: int = BT_MAX_TELEGRAM, file_chunk: int = BT_FILE_CHUNK):
        self.max_telegram = max_telegram
        self.file_chunk = file_chunk
        self.files: dict[str, bytes] = {}
        self.log: list[tuple[int, bytes]] = []
        self._open: dict[int, tuple[str, bytearray, int | None]] = {}
        self._replies: deque[bytes] = deque()

    def send_telegram(self, telegram: bytes) -> None:
        assert 2 <= len(telegram) <= self.max_telegram, f"{len(telegram)}-byte telegram"
        assert telegram[0] == 0x01, f"not a reply-required system command: {telegram.hex(' ')}"
        opcode, args = telegram[1], telegram[2:]
        self.log.append((opcode, args))
        status, values = self._handle(opcode, args)
        self._replies.append(bytes((0x02, opcode, status)) + values)

    def recv_telegram(self, timeout_s: float) -> bytes:
        if not self._replies:
            raise ReplyTimeoutError("no request outstanding")
        reply = self._replies.popleft()
        assert len(reply) <= self.max_telegram, f"{len(reply)}-byte reply does not fit the link"
        return reply

    def close(self) -> None:
        pass

    def _handle(self, opcode: int, args: bytes) -> tuple[int, bytes]:
        name = args[:20].split(b"\0")[0].decode("latin-1")
        handle = args[0] if args else 0
        if opcode == 0x85:
            return (0x00 if self.files.pop(name, None) is not None else 0x87), args[:20]
        if opcode == 0x81:
            if name in self.files:
                return 0x8F, b"\0"
            size = struct.unpack_from("<I", args, 20)[0]
            return 0x00, bytes((self._new_handle(name, bytearray(), size),))
        if opcode == 0x80:
            if name not in self.files:
                return 0x87, bytes(5)
            data = self.files[name]
            return 0x00, struct.pack(
                "<BI", self._new_handle(name, bytearray(data), None), len(data)
            )
        if opcode == 0x83:
            self._open[handle][1].extend(args[1:])
            return 0x00, struct.pack("<BH", handle, len(args) - 1)
        if opcode == 0x82:
            n_bytes = struct.unpack_from("<H", args, 1)[0]
            buffer = self._open[handle][1]
            chunk = bytes(buffer[:n_bytes])
            del buffer[:n_bytes]
            return 0x00, struct.pack("<BH", handle, len(chunk)) + chunk
        if opcode == 0x84:
            name, buffer, size = self._open.pop(handle)
            if size is not None:
                assert len(buffer) == size, "file closed before all bytes were written"
                self.files[name] = bytes(buffer)
            return 0x00, bytes((handle,))
        raise AssertionError(f"FileBrick does not know opcode 0x{opcode:02X}")

    def _new_handle(self, name: str, buffer: bytearray, size: int | None) -> int:
        handle = max(self._open, default=0) + 1
        self._open[handle] = (name, buffer, size)
        return handle


class USBTimeoutError(OSError):
    """Stands in for pyusb's ``usb.core.USBTimeoutError`` (an OSError with ETIMEDOUT)."""


class FakeUsbDevice:
    """Speaks pyusb's ``Device.write/read`` (timeouts in ms); answers from a reply table."""

    def __init__(self, replies: dict[bytes, bytes] | None = None):
        self.replies = replies or {}
        self.written: list[tuple[int, bytes, int]] = []
        self.reads: list[tuple[int, int, int]] = []
        self.pending: deque[bytes] = deque()
        self.read_error: OSError | None = None

    def write(self, endpoint: int, data: bytes, timeout: int, /) -> int:
        self.written.append((endpoint, bytes(data), timeout))
        if bytes(data) in self.replies:
            self.pending.append(self.replies[bytes(data)])
        return len(data)

    def read(self, endpoint: int, size: int, timeout: int, /) -> array[int]:
        self.reads.append((endpoint, size, timeout))
        if self.read_error is not None:
            raise self.read_error
        if not self.pending:
            raise USBTimeoutError(errno.ETIMEDOUT, "Operation timed out")
        return array("B", self.pending.popleft())


class TcpBrick:
    """A fake brick on 127.0.0.1 speaking the Bluetooth framing; replies dribble byte by byte.

    ``answer`` maps a received telegram to the reply telegram (or None for no reply).
    ``received`` holds the raw bytes as they arrived on the wire, frame by frame.
    """

    def __init__(self, answer: Callable[[bytes], bytes | None]):
        self.answer = answer
        self.received: list[bytes] = []
        self._server = socket.create_server(("127.0.0.1", 0))
        self._server.settimeout(10.0)
        self.port = self._server.getsockname()[1]
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def url(self, scheme: str) -> str:
        """``scheme://127.0.0.1:port`` of this brick."""
        return f"{scheme}://127.0.0.1:{self.port}"

    def __enter__(self) -> TcpBrick:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._thread.join(timeout=10.0)
        self._server.close()
        assert not self._thread.is_alive(), "fake brick thread did not stop"

    def _serve(self) -> None:
        conn, _ = self._server.accept()
        with conn:
            conn.settimeout(10.0)
            while header := _recv_exact(conn, 2):
                body = _recv_exact(conn, struct.unpack("<H", header)[0])
                self.received.append(header + body)
                reply = self.answer(body)
                if reply is not None:
                    for byte in struct.pack("<H", len(reply)) + reply:
                        conn.sendall(bytes((byte,)))
                        time.sleep(0.0005)  # so the driver really sees short reads


def _recv_exact(conn: socket.socket, n_bytes: int) -> bytes:
    data = b""
    while len(data) < n_bytes:
        chunk = conn.recv(n_bytes - len(data))
        if not chunk:
            return b""
        data += chunk
    return data
