"""A run's live frames thinned to a few samples per second, for the lab wall's small plots.

One ``Decimator`` per live run, fed the run's frames in arrival order (the hub's record of the
run, read once per wall tick: never once per viewer). It keeps the first sample at or after each
multiple of ``period_s`` of run time (``t_s`` column) and reads only that sample's ``t_s``,
``r`` and ``y_deg``: a frame that holds no such instant costs one float read. Kept samples are
the stored run's own values (float32 on the wire), so a wall plot shows the run as stored.
"""

from __future__ import annotations

import bisect
import math
import struct
from collections import deque
from dataclasses import dataclass

from hardware.station.frames import FORMAT_VERSION, HEADER, HEADER_SIZE

PERIOD_S = 0.05  # 20 samples per second and station
HISTORY = 400  # 20 s of decimated samples, for a wall that connects mid-run
EPS_S = 1e-4  # float32 run times sit up to ~1e-8 s off the sample grid; Ts is ≥ 1 ms
_F32 = struct.Struct("<f")
T_COL, R_COL, Y_COL = 0, 1, 2


@dataclass(frozen=True, slots=True)
class Point:
    """One decimated sample: time since the run start [s], reference r, angle y [deg]."""

    t_s: float
    r: float
    y_deg: float


class Decimator:
    """Thins one run's live frames to at most one sample per ``period_s`` of run time."""

    def __init__(self, *, period_s: float = PERIOD_S, history: int = HISTORY) -> None:
        self.period_s = period_s
        self.next_t = 0.0
        self.position = 0  # frames of the run consumed so far
        self.history: deque[Point] = deque(maxlen=history)

    def feed(self, payloads: list[bytes]) -> list[Point]:
        """Consume the run's next frames; returns the samples kept from them, in order.

        LOG frames, float64 frames and frames whose length does not match their header are
        skipped (the wall is a thumbnail; the stored log stays authoritative).
        """
        kept: list[Point] = []
        for payload in payloads:
            kept.extend(self._frame(payload))
        self.position += len(payloads)
        self.history.extend(kept)
        return kept

    def _frame(self, payload: bytes) -> list[Point]:
        if len(payload) < HEADER_SIZE:
            return []
        version, flags, n_columns, _run, _seq, _first, n = HEADER.unpack_from(payload)
        plain_f32 = version == FORMAT_VERSION and flags == 0  # a live frame: neither LOG nor F64
        if not plain_f32 or n == 0 or n_columns <= Y_COL:
            return []
        if len(payload) != HEADER_SIZE + n_columns * n * 4:
            return []
        due = self.next_t - EPS_S
        if _F32.unpack_from(payload, HEADER_SIZE + (n - 1) * 4)[0] < due:
            return []  # the usual case: no decimation instant in this frame
        times = struct.unpack_from(f"<{n}f", payload, HEADER_SIZE)
        kept: list[Point] = []
        j = bisect.bisect_left(times, due)
        while j < n:
            t = times[j]
            r = _F32.unpack_from(payload, HEADER_SIZE + (R_COL * n + j) * 4)[0]
            y = _F32.unpack_from(payload, HEADER_SIZE + (Y_COL * n + j) * 4)[0]
            if math.isfinite(r) and math.isfinite(y):  # JSON (the wall's format) has no NaN
                kept.append(Point(t, r, y))
            self.next_t = (math.floor((t + EPS_S) / self.period_s) + 1) * self.period_s
            j = bisect.bisect_left(times, self.next_t - EPS_S, j + 1)
        return kept
