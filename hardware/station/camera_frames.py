"""Binary video frames: agent → server on ``/ws/agent/video``, server → browser.

One frame is a 38-byte little-endian header followed by one JPEG picture (nothing for a LOST
frame)::

    offset  size  type  field
    0       4     4s    magic b"NXV1" (its first byte is never a sample frame's version 1)
    4       1     u8    flags: bit 0 LOST (no picture: the camera failed, see the reason)
    5       1     u8    picture format: 1 JPEG
    6       2     u16   width [px]
    8       2     u16   height [px]
    10      4     u32   station id (0 from the agent; the server writes the station's)
    14      4     u32   run id (0: no run on the station when it was captured)
    18      4     u32   frame sequence number per video connection (0, 1, 2 …)
    22      8     f64   captured_s: the agent's monotonic clock at capture [s]
    30      8     f64   run_t_s: seconds since the run's start on the same clock (NaN: no run)
    38      …           the JPEG (a LOST frame: the reason, UTF-8)

``run_t_s`` is on the samples' clock (their ``t_s``, time since the run start), so a viewer
shows the frame captured at the plot's cursor time.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

MAGIC = b"NXV1"
FLAG_LOST = 0x01
FORMAT_JPEG = 1
HEADER = struct.Struct("<4sBBHHIIIdd")
HEADER_SIZE = HEADER.size
STATION_OFFSET = 10
MAX_PICTURE_BYTES = 2 * 2**20


class VideoFrameError(ValueError):
    """A video frame that cannot be decoded: wrong magic, short, oversized, not a JPEG."""


@dataclass(frozen=True, slots=True)
class VideoFrame:
    """One decoded video frame (``picture`` is the JPEG, or the reason of a LOST frame)."""

    station_id: int
    run_id: int
    seq: int
    captured_s: float
    run_t_s: float
    width: int
    height: int
    picture: bytes
    lost: bool = False

    @property
    def reason(self) -> str:
        """Why the camera is lost ("" for a picture)."""
        return self.picture.decode("utf-8", "replace") if self.lost else ""


def encode_video_frame(
    *,
    picture: bytes,
    width: int,
    height: int,
    seq: int,
    captured_s: float,
    run_id: int | None = None,
    run_t_s: float | None = None,
    station_id: int = 0,
    lost: bool = False,
) -> bytes:
    """Pack one frame; ``run_id`` None (no run) is sent as 0 with ``run_t_s`` NaN."""
    t = math.nan if run_id is None or run_t_s is None else run_t_s
    flags = FLAG_LOST if lost else 0
    header = HEADER.pack(
        MAGIC,
        flags,
        FORMAT_JPEG,
        width,
        height,
        station_id,
        run_id or 0,
        seq & 0xFFFFFFFF,
        captured_s,
        t,
    )
    return header + picture


def lost_frame(reason: str, *, seq: int, captured_s: float) -> bytes:
    """A LOST frame: the camera failed (``reason`` for the people watching)."""
    return encode_video_frame(
        picture=reason.encode()[:500], width=0, height=0, seq=seq, captured_s=captured_s, lost=True
    )


def is_video_frame(payload: bytes) -> bool:
    """Whether ``payload`` starts like a video frame."""
    return payload[:4] == MAGIC


def decode_video_frame(payload: bytes) -> VideoFrame:
    """Unpack and check one frame (a picture must be a JPEG of at most 2 MiB)."""
    if len(payload) < HEADER_SIZE or not is_video_frame(payload):
        raise VideoFrameError("not a video frame (short, or without the NXV1 magic)")
    _, flags, fmt, width, height, station, run_id, seq, captured, run_t = HEADER.unpack_from(
        payload
    )
    picture = payload[HEADER_SIZE:]
    lost = bool(flags & FLAG_LOST)
    if fmt != FORMAT_JPEG:
        raise VideoFrameError(f"unknown picture format {fmt}")
    if len(picture) > MAX_PICTURE_BYTES:
        raise VideoFrameError(f"picture of {len(picture)} bytes (at most {MAX_PICTURE_BYTES})")
    if not lost and not picture.startswith(b"\xff\xd8"):
        raise VideoFrameError("the picture is not a JPEG")
    if not math.isfinite(captured):
        raise VideoFrameError("captured_s must be finite")
    return VideoFrame(station, run_id, seq, captured, run_t, width, height, picture, lost)


def with_station(payload: bytes, station_id: int) -> bytes:
    """The same frame stamped with the station it came from (the server's, never the agent's)."""
    return payload[:STATION_OFFSET] + struct.pack("<I", station_id) + payload[STATION_OFFSET + 4 :]
