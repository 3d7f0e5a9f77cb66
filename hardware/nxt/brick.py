"""Brick: one typed method per LCP command over any :class:`~hardware.transports.base.Transport`.

LCP replies carry no sequence number, so the brick keeps one reply-required command outstanding
(a lock), reads with a per-command timeout, and after a timeout or a malformed reply drains stale
frames before the next request, so a late reply is never taken for the next one. No-reply
commands (type 0x80/0x81) are sent at once without waiting, even while a reply is awaited.
Every completed transaction's start (``time.monotonic``) and round trip go to :attr:`latency`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Final, TypeVar

from hardware.nxt import lcp, replies, telegrams
from hardware.nxt.errors import (
    BrickFileNotFoundError,
    MailboxEmptyError,
    NxtError,
    ProtocolError,
    ReplyTimeoutError,
)
from hardware.nxt.lcp import Opcode, OutputMode, RegulationMode, RunState
from hardware.transports.base import Transport

T = TypeVar("T")
DEFAULT_TIMEOUT_S: Final = 2.0
SLOW_TIMEOUTS_S: Final[Mapping[Opcode, float]] = MappingProxyType(
    {op: 5.0 for op in (Opcode.STARTPROGRAM, Opcode.OPENWRITE, Opcode.CLOSE, Opcode.DELETE)}
)
"""Commands that touch flash or load a program take longer than the default."""
DRAIN_TIMEOUT_S: Final = 0.05
MAX_DRAINED_FRAMES: Final = 64
OPEN_LOOP: Final = OutputMode.MOTORON | OutputMode.BRAKE


@dataclass(frozen=True, slots=True)
class LatencySummary:
    """Round trips [s]: ``count`` transactions ever, percentiles over the recent window."""

    count: int
    timeouts: int
    p50_s: float
    p99_s: float
    max_s: float


class LatencyStats:
    """Start time and round trip of recent transactions (the last ``window``)."""

    def __init__(self, window: int = 1024) -> None:
        """Keep the last ``window`` transactions for the percentiles."""
        self._recent: deque[tuple[float, float]] = deque(maxlen=window)
        self.count = 0
        self.timeouts = 0
        self._max_s = 0.0

    def record(self, started_s: float, duration_s: float) -> None:
        """Add a transaction that started at ``started_s`` (monotonic) and took ``duration_s``."""
        self._recent.append((started_s, duration_s))
        self.count += 1
        self._max_s = max(self._max_s, duration_s)

    def recent(self) -> list[tuple[float, float]]:
        """The recent ``(started_s, duration_s)`` pairs, oldest first (a snapshot)."""
        return list(self._recent)  # one C-level copy: safe while another thread records

    def summary(self) -> LatencySummary:
        """Count, timeouts, nearest-rank p50/p99 (recent window) and max [s]; zeros if empty."""
        durations = sorted(duration for _, duration in self.recent())

        def rank(pct: int) -> float:
            return durations[max(0, -(-pct * len(durations) // 100) - 1)] if durations else 0.0

        return LatencySummary(self.count, self.timeouts, rank(50), rank(99), self._max_s)


class Brick:
    """An NXT brick running the LEGO firmware, driven over ``transport``."""

    def __init__(
        self,
        transport: Transport,
        *,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        timeouts_s: Mapping[Opcode, float] | None = None,
        drain_s: float = DRAIN_TIMEOUT_S,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Use ``transport``; reply timeout ``timeout_s`` [s], overridden per opcode by
        :data:`SLOW_TIMEOUTS_S` and ``timeouts_s``; ``drain_s`` [s]: quiet time that ends a
        resynchronisation; ``clock``: monotonic seconds, for the latency statistics.

        ``write_chunk``/``read_chunk`` [bytes] are the file data per WRITE/READ on this link
        (118/118 over Bluetooth; 60/58 over USB, where a READ reply must fit 64 bytes).
        """
        self.transport = transport
        self.write_chunk = min(transport.file_chunk, transport.max_telegram - lcp.WRITE_OVERHEAD)
        self.read_chunk = min(transport.file_chunk, transport.max_telegram - lcp.READ_OVERHEAD)
        self.latency = LatencyStats()
        self._timeouts_s = {**SLOW_TIMEOUTS_S, **(timeouts_s or {})}
        self._default_timeout_s = timeout_s
        self._drain_s = drain_s
        self._clock = clock
        self._transaction = threading.Lock()
        self._send_lock = threading.Lock()
        self._stale = False

    def start_program(self, name: str) -> None:
        """Start ``name`` (e.g. ``genctl.rxe``); motors reset. BrickFileNotFoundError, …"""
        self._ack(telegrams.start_program(name))

    def stop_program(self) -> None:
        """Stop the running program (motors reset); NoActiveProgramError if none runs."""
        self._ack(telegrams.stop_program())

    def play_tone(self, freq_hz: int, duration_ms: int, *, require_reply: bool = False) -> None:
        """Beep at ``freq_hz`` [Hz] for ``duration_ms`` [ms] (each 0..65535)."""
        self._dispatch(telegrams.play_tone(freq_hz, duration_ms, reply=require_reply))

    def set_output_state(
        self,
        port: int,
        power_pct: int,
        mode: int = OPEN_LOOP,
        regulation: int = RegulationMode.IDLE,
        turn_ratio: int = 0,
        run_state: int = RunState.RUNNING,
        tacho_limit_deg: int = 0,
        *,
        require_reply: bool = False,
    ) -> None:
        """Drive ``port`` (0–2, 0xFF all) at ``power_pct`` (−100..100); defaults: open loop.

        Sent without a reply unless ``require_reply``; ParameterError before sending when a
        value is out of range (see :func:`hardware.nxt.telegrams.set_output_state`).
        """
        fields = (port, power_pct, mode, regulation, turn_ratio, run_state, tacho_limit_deg)
        self._dispatch(telegrams.set_output_state(*fields, reply=require_reply))

    def get_output_state(self, port: int) -> replies.OutputState:
        """State and counters [deg] of ``port`` 0–2."""
        return self._request(telegrams.get_output_state(port), replies.parse_output_state)

    def reset_motor_position(
        self, port: int, relative: bool = False, *, require_reply: bool = True
    ) -> None:
        """Reset ``port``'s block tacho count (``relative``) or its rotation count."""
        self._dispatch(telegrams.reset_motor_position(port, relative, reply=require_reply))

    def message_write(self, inbox: int, text: str, *, require_reply: bool = True) -> None:
        """Put ``text`` (≤ 58 ASCII chars) into ``inbox`` 0–9; NoActiveProgramError if idle."""
        self._dispatch(telegrams.message_write(inbox, text, reply=require_reply))

    def message_read(
        self, remote_inbox: int, local_inbox: int = 0, remove: bool = True
    ) -> str | None:
        """Take the oldest message from queue ``remote_inbox`` 0–19; None when it is empty."""
        telegram = telegrams.message_read(remote_inbox, local_inbox, remove)
        try:
            return self._request(telegram, replies.parse_message_read).text
        except MailboxEmptyError:
            return None

    def get_battery_level_mv(self) -> int:
        """Battery voltage [mV]."""
        return self._request(telegrams.get_battery_level(), replies.parse_battery_level)

    def keep_alive(self) -> int:
        """Reset the brick's sleep timer; returns its sleep limit [ms]."""
        return self._request(telegrams.keep_alive(), replies.parse_keep_alive)

    def get_current_program_name(self) -> str:
        """Name of the running program; NoActiveProgramError if none runs."""
        return self._request(
            telegrams.get_current_program_name(), replies.parse_current_program_name
        )

    def get_firmware_version(self) -> replies.FirmwareVersion:
        """Protocol and firmware versions."""
        return self._request(telegrams.get_firmware_version(), replies.parse_firmware_version)

    def get_device_info(self) -> replies.BrickInfo:
        """Name, Bluetooth address, signal strength and free flash [bytes]."""
        return self._request(telegrams.get_device_info(), replies.parse_device_info)

    def open_read(self, name: str) -> replies.OpenedFile:
        """Open ``name`` for reading: handle and size [bytes]; BrickFileNotFoundError."""
        return self._request(telegrams.open_read(name), replies.parse_open_read)

    def open_write(self, name: str, size_bytes: int) -> int:
        """Create ``name`` of ``size_bytes``, open it, return the handle; BrickFileExistsError."""
        return self._request(telegrams.open_write(name, size_bytes), replies.parse_open_write)

    def read(self, handle: int, n_bytes: int) -> bytes:
        """Up to ``n_bytes`` from ``handle``; ParameterError if the reply would not fit the link."""
        lcp.check_range("n_bytes", n_bytes, 1, self.transport.max_telegram - lcp.READ_OVERHEAD)
        got, data = self._request(telegrams.read(handle, n_bytes), replies.parse_read)
        lcp.check_handle(handle, got)
        return data

    def write(self, handle: int, data: bytes) -> int:
        """Write ``data`` to ``handle``; returns the bytes written. ParameterError if too long."""
        limit = self.transport.max_telegram - lcp.WRITE_OVERHEAD
        lcp.check_range("len(data)", len(data), 1, limit)
        got, written = self._request(telegrams.write(handle, data), replies.parse_write)
        lcp.check_handle(handle, got)
        return written

    def close(self, handle: int) -> None:
        """Close the brick's file or search ``handle`` (the transport's owner closes the link)."""
        lcp.check_handle(handle, self._request(telegrams.close(handle), replies.parse_close))

    def delete(self, name: str) -> None:
        """Delete ``name``; BrickFileNotFoundError if it does not exist."""
        self._request(telegrams.delete(name), replies.parse_delete)

    def find_first(self, pattern: str) -> replies.FileEntry:
        """First file matching ``pattern`` (``*.rxe``); BrickFileNotFoundError if none."""
        return self._request(telegrams.find_first(pattern), replies.parse_find)

    def find_next(self, handle: int) -> replies.FileEntry:
        """Next file of the search ``handle``; BrickFileNotFoundError at the end."""
        return self._request(
            telegrams.find_next(handle), lambda r: replies.parse_find(r, Opcode.FINDNEXT)
        )

    def list_files(self, pattern: str = "*.*") -> dict[str, int]:
        """Name → size [bytes] of every file matching ``pattern`` (FINDFIRST, FINDNEXT, CLOSE)."""
        found: dict[str, int] = {}
        try:
            entry = self.find_first(pattern)
        except BrickFileNotFoundError:
            return found
        try:
            while True:
                found[entry.name] = entry.size_bytes
                try:
                    entry = self.find_next(entry.handle)
                except BrickFileNotFoundError:
                    return found
        finally:
            with contextlib.suppress(NxtError):
                self.close(entry.handle)

    def upload(self, name: str, data: bytes) -> None:
        """Store ``data`` as ``name``: DELETE (if present), OPENWRITE, WRITE chunks, CLOSE."""
        lcp.filename_field(name)
        lcp.check_range("len(data)", len(data), 0, 0xFFFFFFFF)
        with contextlib.suppress(BrickFileNotFoundError):
            self.delete(name)
        handle = self.open_write(name, len(data))
        try:
            for start in range(0, len(data), self.write_chunk):
                piece = data[start : start + self.write_chunk]
                if self.write(handle, piece) != len(piece):
                    raise ProtocolError(f"short WRITE to {name} at byte {start}")
        finally:
            self.close(handle)

    def download(self, name: str) -> bytes:
        """The whole content of ``name``: OPENREAD, READ chunks, CLOSE."""
        opened = self.open_read(name)
        data = bytearray()
        try:
            while len(data) < opened.size_bytes:
                n_bytes = min(self.read_chunk, opened.size_bytes - len(data))
                if not (piece := self.read(opened.handle, n_bytes)):
                    raise ProtocolError(f"empty READ from {name} at byte {len(data)}")
                data += piece
        finally:
            self.close(opened.handle)
        return bytes(data)

    def _dispatch(self, telegram: bytes) -> None:
        if telegram[0] & lcp.NO_REPLY_BIT:
            with self._send_lock:
                self.transport.send_telegram(telegram)
        else:
            self._ack(telegram)

    def _ack(self, telegram: bytes) -> None:
        opcode = Opcode(telegram[1])
        self._request(telegram, lambda reply: replies.parse_ack(reply, opcode))

    def _request(self, telegram: bytes, parse: Callable[[bytes], T]) -> T:
        opcode = Opcode(telegram[1])
        with self._transaction:
            if self._stale:
                self._drain()
            started_s = self._clock()
            try:
                with self._send_lock:
                    self.transport.send_telegram(telegram)
                reply = self.transport.recv_telegram(
                    self._timeouts_s.get(opcode, self._default_timeout_s)
                )
                self.latency.record(started_s, self._clock() - started_s)
                return parse(reply)
            except (ReplyTimeoutError, ProtocolError) as err:
                self._stale = True  # the reply may still come, or the stream lost sync
                if isinstance(err, ReplyTimeoutError):
                    self.latency.timeouts += 1
                raise

    def _drain(self) -> None:
        """Discard late replies until the link stays quiet for ``drain_s``."""
        for _ in range(MAX_DRAINED_FRAMES):
            try:
                self.transport.recv_telegram(self._drain_s)
            except ReplyTimeoutError:
                break
            except ProtocolError:
                continue
        self._stale = False
