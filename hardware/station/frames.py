"""Binary sample frames, agent → server and server → browser.

One frame is a 20-byte little-endian header followed by the samples, column-major::

    offset  size  type     field
    0       1     u8       format version (1)
    1       1     u8       flags: bit 0 LOG (the run's complete, authoritative log),
                                  bit 1 F64 (columns are float64; otherwise float32)
    2       2     u16      column count C
    4       4     u32      run id
    8       4     u32      frame sequence number (0, 1, 2 … per run and stream)
    12      4     u32      index of the first sample in the run
    16      4     u32      sample count N
    20      …     f32/f64  C columns of N values each: column 0 all samples, then column 1 …

Live frames carry float32 columns (``t_s, r, y_deg, u`` and any states), time relative to the run
start; a gap in ``seq`` or in ``first_index`` tells a viewer it missed samples. The final log is
one frame with LOG|F64 holding every sample of the run from index 0.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

FORMAT_VERSION = 1
FLAG_LOG = 0x01
FLAG_F64 = 0x02
HEADER = struct.Struct("<BBHIIII")
HEADER_SIZE = HEADER.size
MAX_COLUMNS = 64

FloatArray = npt.NDArray[np.float64]


class FrameError(ValueError):
    """A frame that cannot be decoded: wrong version, lying length, too many columns."""


@dataclass(frozen=True, slots=True)
class Frame:
    """A decoded frame; ``columns`` has shape (C, N) and dtype float64."""

    run_id: int
    seq: int
    first_index: int
    columns: FloatArray
    is_log: bool = False

    @property
    def n_samples(self) -> int:
        """Number of samples (rows) in the frame."""
        return int(self.columns.shape[1])


def encode_frame(
    *,
    run_id: int,
    seq: int,
    first_index: int,
    columns: npt.ArrayLike,
    is_log: bool = False,
    f64: bool | None = None,
) -> bytes:
    """Pack ``columns`` (shape (C, N)) into one frame.

    ``f64`` defaults to True for the log and False for live frames.
    Raises ``FrameError`` for a non-2-D array or more than ``MAX_COLUMNS`` columns.
    """
    data = np.asarray(columns, dtype=np.float64)
    if data.ndim != 2 or data.shape[0] > MAX_COLUMNS:
        raise FrameError(f"columns must be a 2-D array of at most {MAX_COLUMNS} rows")
    wide = is_log if f64 is None else f64
    flags = (FLAG_LOG if is_log else 0) | (FLAG_F64 if wide else 0)
    body = data.astype("<f8" if wide else "<f4", copy=False).tobytes(order="C")
    n_cols, n_samples = data.shape
    return HEADER.pack(FORMAT_VERSION, flags, n_cols, run_id, seq, first_index, n_samples) + body


class FrameHeader(NamedTuple):
    """A checked frame header (the body is not decoded).

    A named tuple rather than a frozen dataclass: one is built for every frame the server
    relays, and a frozen dataclass costs three times as much to build."""

    flags: int
    n_columns: int
    run_id: int
    seq: int
    first_index: int
    n_samples: int

    @property
    def is_log(self) -> bool:
        """True for a run's complete log."""
        return bool(self.flags & FLAG_LOG)


def peek_header(payload: bytes) -> FrameHeader:
    """Check a frame's header against its length without decoding the samples.

    Raises ``FrameError`` for a short frame, an unknown version, too many columns or a length
    that does not match the header: cheap enough to run on every relayed live frame.
    """
    if len(payload) < HEADER_SIZE:
        raise FrameError(f"frame of {len(payload)} bytes is shorter than its header")
    version, flags, n_cols, run_id, seq, first, n = HEADER.unpack_from(payload)
    if version != FORMAT_VERSION:
        raise FrameError(f"unsupported frame version {version}")
    if n_cols > MAX_COLUMNS:
        raise FrameError(f"frame claims {n_cols} columns (at most {MAX_COLUMNS})")
    width = 8 if flags & FLAG_F64 else 4
    if len(payload) != HEADER_SIZE + n_cols * n * width:
        raise FrameError("frame length does not match its header")
    return FrameHeader(flags, n_cols, run_id, seq, first, n)


def decode_frame(payload: bytes) -> Frame:
    """Unpack one frame; raises ``FrameError`` when the header and the length disagree."""
    header = peek_header(payload)
    n_cols, n, first = header.n_columns, header.n_samples, header.first_index
    run_id, seq, flags = header.run_id, header.seq, header.flags
    dtype = "<f8" if flags & FLAG_F64 else "<f4"
    flat = np.frombuffer(payload, dtype=dtype, offset=HEADER_SIZE)
    columns = flat.reshape(n_cols, n).astype(np.float64)
    return Frame(run_id, seq, first, columns, bool(flags & FLAG_LOG))
