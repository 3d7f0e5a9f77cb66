"""Reassembling a run's samples from the live frames received so far.

Each frame's body is read in place (``np.frombuffer``) and copied once into the result: no
decoded float64 copy per frame. The partial result of an interrupted run is assembled in a
worker thread while the run's other work goes on, and when a lab's agents all drop at once
(a network cut) every running run is assembled at the same time: per-frame copies of thousands
of frames each had the server's resident set jump by tens of MB.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from hardware.station.frames import (
    FLAG_F64,
    HEADER_SIZE,
    FloatArray,
    FrameError,
    FrameHeader,
    peek_header,
)
from hardware.station.messages import LOG_COLUMNS

ROWS = len(LOG_COLUMNS)


def body_of(payload: bytes, header: FrameHeader, rows: int | None = None) -> npt.NDArray[Any]:
    """The frame's columns (its first ``rows`` of them), shape (rows, N), as a view of
    ``payload`` (``header``: its checked header, ``peek_header``)."""
    dtype = "<f8" if header.flags & FLAG_F64 else "<f4"
    n, rows = header.n_samples, header.n_columns if rows is None else rows
    return np.frombuffer(payload, dtype=dtype, count=rows * n, offset=HEADER_SIZE).reshape(rows, n)


def assemble(frames: list[bytes]) -> tuple[list[str], FloatArray]:
    """Columns ``t_s, r, y_deg, u`` from live frames, in sample order, duplicates dropped.

    Frames that cannot be read, or hold fewer than those four columns, are skipped."""
    by_index: dict[int, tuple[bytes, FrameHeader]] = {}
    for payload in frames:
        try:
            header = peek_header(payload)
        except FrameError:
            continue
        if header.n_columns >= ROWS:
            by_index.setdefault(header.first_index, (payload, header))
    total = sum(header.n_samples for _, header in by_index.values())
    out = np.empty((ROWS, total))
    at = 0
    for index in sorted(by_index):
        payload, header = by_index[index]
        out[:, at : at + header.n_samples] = body_of(payload, header, ROWS)
        at += header.n_samples
    return list(LOG_COLUMNS), out
