"""The binary frame codec: round trips and refusal of malformed frames."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.station.frames import (
    FLAG_F64,
    FLAG_LOG,
    HEADER,
    HEADER_SIZE,
    FrameError,
    decode_frame,
    encode_frame,
)


def _columns(n: int = 5) -> np.ndarray:
    t = np.arange(n) * 0.01
    return np.vstack([t, np.full(n, 20.0), np.arange(n) * 1.0, np.full(n, -7.0)])


def test_live_frame_round_trips_as_float32() -> None:
    """A live frame keeps its header fields and carries float32 columns."""
    cols = _columns()
    payload = encode_frame(run_id=42, seq=3, first_index=100, columns=cols)
    frame = decode_frame(payload)
    assert (frame.run_id, frame.seq, frame.first_index, frame.is_log) == (42, 3, 100, False)
    assert frame.n_samples == 5
    assert len(payload) == HEADER_SIZE + 4 * 5 * 4
    assert_array_equal(frame.columns, cols.astype(np.float32).astype(np.float64))


def test_log_frame_round_trips_exactly_as_float64() -> None:
    """The LOG frame defaults to float64, so the stored log is bit-exact."""
    cols = _columns() + 1e-9
    frame = decode_frame(encode_frame(run_id=1, seq=0, first_index=0, columns=cols, is_log=True))
    assert frame.is_log
    assert_array_equal(frame.columns, cols)


def test_header_layout_is_little_endian_as_documented() -> None:
    """Version, flags, column count, run id, seq, first index and count sit where documented."""
    payload = encode_frame(
        run_id=0x01020304, seq=7, first_index=9, columns=_columns(2), is_log=True
    )
    assert payload[:4] == bytes([1, FLAG_LOG | FLAG_F64, 4, 0])
    assert payload[4:8] == bytes.fromhex("04 03 02 01")
    assert HEADER.unpack_from(payload)[4:] == (7, 9, 2)


def test_empty_frame_round_trips() -> None:
    """A frame with zero samples (a failed run's log) is valid."""
    frame = decode_frame(encode_frame(run_id=5, seq=0, first_index=0, columns=np.zeros((4, 0))))
    assert frame.columns.shape == (4, 0)


@pytest.mark.parametrize("cut", [1, 4, 17])
def test_truncated_frame_is_refused(cut: int) -> None:
    """A frame shorter than its header claims raises FrameError."""
    payload = encode_frame(run_id=1, seq=0, first_index=0, columns=_columns())
    with pytest.raises(FrameError):
        decode_frame(payload[:-cut])


def test_lying_sample_count_is_refused() -> None:
    """A header that claims more samples than the body holds raises FrameError."""
    payload = bytearray(encode_frame(run_id=1, seq=0, first_index=0, columns=_columns()))
    payload[16:20] = (6).to_bytes(4, "little")
    with pytest.raises(FrameError, match="length"):
        decode_frame(bytes(payload))


def test_trailing_bytes_are_refused() -> None:
    """Extra bytes after the columns raise FrameError."""
    payload = encode_frame(run_id=1, seq=0, first_index=0, columns=_columns())
    with pytest.raises(FrameError):
        decode_frame(payload + b"\x00")


def test_wrong_version_short_header_and_too_many_columns_are_refused() -> None:
    """Unknown versions, headerless payloads and absurd column counts raise FrameError."""
    payload = bytearray(encode_frame(run_id=1, seq=0, first_index=0, columns=_columns()))
    with pytest.raises(FrameError, match="version"):
        decode_frame(bytes([2]) + bytes(payload[1:]))
    with pytest.raises(FrameError):
        decode_frame(bytes(payload[:10]))
    payload[2:4] = (65).to_bytes(2, "little")
    with pytest.raises(FrameError, match="columns"):
        decode_frame(bytes(payload))
    with pytest.raises(FrameError):
        encode_frame(run_id=1, seq=0, first_index=0, columns=np.zeros(3))
