"""Reassembling a run's samples from the live frames received so far."""

from __future__ import annotations

import numpy as np

from hardware.station.frames import FloatArray, FrameError, decode_frame
from hardware.station.messages import LOG_COLUMNS


def assemble(frames: list[bytes]) -> tuple[list[str], FloatArray]:
    """Columns ``t_s, r, y_deg, u`` from live frames, in sample order, duplicates dropped."""
    by_index: dict[int, FloatArray] = {}
    for payload in frames:
        try:
            frame = decode_frame(payload)
        except FrameError:
            continue
        by_index.setdefault(frame.first_index, frame.columns[: len(LOG_COLUMNS)])
    parts = [by_index[i] for i in sorted(by_index)]
    if not parts:
        return list(LOG_COLUMNS), np.zeros((len(LOG_COLUMNS), 0))
    return list(LOG_COLUMNS), np.concatenate(parts, axis=1)
