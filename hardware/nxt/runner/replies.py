"""Decoding what the on-brick runner sends back: acknowledgements, status, live sample batches
and the log file (see PROTOCOL.md next to this module). Pure functions, no I/O.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from hardware.control.spec import FloatArray
from hardware.nxt.runner.protocol import (
    LOG_MARK,
    LOG_RECORD_BYTES,
    MAX_MESSAGE_CHARS,
    RUNNER_VERSION,
    ProtocolError,
    Reason,
    State,
    decode_int,
)


@dataclass(frozen=True)
class Ack:
    """Reply to a set end: ``ok`` (``A<g>:<sum>``) or not (``N<g>:<count> <sum>``)."""

    set_index: int
    checksum: int
    ok: bool
    count: int | None = None


@dataclass(frozen=True)
class Status:
    """``V<version>:<state> <reason> <samples> <max_late_ms>``."""

    version: int
    state: State
    reason: Reason
    samples: int
    max_late_ms: int


@dataclass(frozen=True)
class Batch:
    """Live samples ``B<first>:<y>,<u> ...``: angles [deg] and powers from sample ``first``."""

    first_index: int
    y_deg: tuple[int, ...]
    u: tuple[int, ...]


def _split(message: str, tag: str) -> tuple[int, str]:
    if len(message) > MAX_MESSAGE_CHARS:
        raise ProtocolError(f"message longer than {MAX_MESSAGE_CHARS} characters")
    if not message.startswith(tag):
        raise ProtocolError(f"expected a {tag!r} message, got {message[:8]!r}")
    head, sep, body = message[1:].partition(":")
    if not sep:
        raise ProtocolError(f"{message[:12]!r}: missing ':'")
    number = decode_int(head, "index")
    if number < 0:
        raise ProtocolError(f"{message[:12]!r}: negative index")
    return number, body


def _ints(body: str, count: int, what: str) -> list[int]:
    parts = body.split(" ")
    if len(parts) != count:
        raise ProtocolError(f"{what}: expected {count} fields, got {len(parts)}")
    return [decode_int(p, what) for p in parts]


def parse_ack(message: str) -> Ack:
    """Decode an acknowledgement (``A…``) or negative acknowledgement (``N…``)."""
    if message.startswith("A"):
        g, body = _split(message, "A")
        (value,) = _ints(body, 1, "ack")
        return Ack(g, value, ok=True)
    g, body = _split(message, "N")
    count, value = _ints(body, 2, "nak")
    return Ack(g, value, ok=False, count=count)


def parse_status(message: str) -> Status:
    """Decode a status message ``V<version>:<state> <reason> <samples> <max_late_ms>``."""
    version, body = _split(message, "V")
    state, reason, samples, late = _ints(body, 4, "status")
    try:
        return Status(version, State(state), Reason(reason), samples, late)
    except ValueError as err:
        raise ProtocolError(f"status {message!r}: {err}") from err


def parse_batch(message: str) -> Batch:
    """Decode a live batch ``B<first>:<y>,<u> <y>,<u> ...`` (at least one sample)."""
    first, body = _split(message, "B")
    ys: list[int] = []
    us: list[int] = []
    for pair in body.split(" "):
        y_text, sep, u_text = pair.partition(",")
        if not sep:
            raise ProtocolError(f"batch sample {pair!r} is not '<y>,<u>'")
        u = decode_int(u_text, "batch u")
        if abs(u) > 100:
            raise ProtocolError(f"batch u {u} is outside -100..100")
        ys.append(decode_int(y_text, "batch y"))
        us.append(u)
    return Batch(first, tuple(ys), tuple(us))


# ---------------------------------------------------------------- log file


@dataclass(frozen=True)
class RunnerLog:
    """The decoded log file: header fields, the samples as columns, and the trailer."""

    version: int
    ts_ms: int
    planned_samples: int
    r: FloatArray
    y_deg: FloatArray
    u: FloatArray
    late_ms: FloatArray
    max_late_ms: int
    reason: Reason

    @property
    def t_s(self) -> FloatArray:
        """Nominal sample times ``k·Ts`` [s] (``late_ms`` says how late each sample was read)."""
        return np.arange(len(self.r), dtype=np.float64) * self.ts_ms / 1000.0

    def columns(self) -> FloatArray:
        """The (4, N) array ``t_s, r, y_deg, u`` (as ``runtime.samples_to_columns``)."""
        return np.ascontiguousarray(np.vstack([self.t_s, self.r, self.y_deg, self.u]))


_RECORD = struct.Struct("<fibb")
_HEADER = struct.Struct("<3sBHi")
_TRAILER = struct.Struct("<iibb")


def log_size_bytes(n_samples: int) -> int:
    """Size [bytes] of the log file the runner creates for ``n_samples`` samples."""
    return (n_samples + 2) * LOG_RECORD_BYTES


def parse_log(data: bytes) -> RunnerLog:
    """Decode the runner's log file strictly; bytes after the trailer are ignored.

    Layout (little-endian, 10-byte records): header ``"NXL" version:u8 ts_ms:u16 n:i32``;
    per sample ``r:f32 y:i32 u:i8 late:i8``; trailer ``count:i32 max_late:i32 127:i8
    reason:i8``. Raises :class:`ProtocolError` on a bad header, a missing trailer, a count that
    does not match, or a power outside -100..100.
    """
    if len(data) < 2 * LOG_RECORD_BYTES:
        raise ProtocolError("log file is shorter than a header and a trailer")
    magic, version, ts_ms, planned = _HEADER.unpack_from(data, 0)
    if magic != b"NXL":
        raise ProtocolError("log file does not start with 'NXL'")
    rows: list[tuple[float, int, int, int]] = []
    offset = LOG_RECORD_BYTES
    while True:
        if offset + LOG_RECORD_BYTES > len(data):
            raise ProtocolError(f"log file has no trailer after {len(rows)} samples")
        r, y, u, late = _RECORD.unpack_from(data, offset)
        if u == LOG_MARK:
            count, max_late, _, reason = _TRAILER.unpack_from(data, offset)
            break
        if abs(u) > 100:
            raise ProtocolError(f"log sample {len(rows)}: power {u} is outside -100..100")
        rows.append((r, y, u, late))
        offset += LOG_RECORD_BYTES
    if count != len(rows) or count > planned:
        raise ProtocolError(f"log trailer counts {count} samples, the file holds {len(rows)}")
    try:
        why = Reason(reason)
    except ValueError as err:
        raise ProtocolError(f"log trailer has an unknown reason code {reason}") from err
    table = np.array(rows, dtype=np.float64).reshape(len(rows), 4).T
    return RunnerLog(version, ts_ms, planned, table[0], table[1], table[2], table[3], max_late, why)


def encode_log(
    ts_ms: int,
    planned: int,
    samples: Sequence[tuple[float, int, int, int]],
    reason: Reason,
    *,
    version: int = RUNNER_VERSION,
) -> bytes:
    """A log file as the runner writes it, from ``(r, y, u, late_ms)`` samples (for tests and
    the virtual brick)."""
    out = bytearray(_HEADER.pack(b"NXL", version, ts_ms, planned))
    for r, y, u, late in samples:
        out += _RECORD.pack(float(np.float32(r)), y, u, min(late, 126))
    max_late = max((s[3] for s in samples), default=0)
    out += _TRAILER.pack(len(samples), max_late, LOG_MARK, int(reason))
    return bytes(out)
