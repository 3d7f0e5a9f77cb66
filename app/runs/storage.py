"""Compact storage of run samples: column-major little-endian float64, zlib-compressed."""

from __future__ import annotations

import hashlib
import zlib

import numpy as np
import numpy.typing as npt

from app.runs.models import RunData

ENCODING = "zlib-f8le"
FloatArray = npt.NDArray[np.float64]


def pack(*, run_id: int, names: list[str], columns: FloatArray, complete: bool) -> RunData:
    """A ``RunData`` row holding ``columns`` (shape (len(names), N))."""
    if columns.ndim != 2 or columns.shape[0] != len(names):
        raise ValueError(f"expected {len(names)} columns, got array of shape {columns.shape}")
    # Compressed and hashed from the array's own buffer: no bytes copy of the whole run.
    raw = np.ascontiguousarray(columns, dtype="<f8").reshape(-1).view(np.uint8).data
    return RunData(
        run_id=run_id,
        columns=list(names),
        n_samples=int(columns.shape[1]),
        complete=complete,
        encoding=ENCODING,
        data=zlib.compress(raw, 6),
        sha256=hashlib.sha256(raw).hexdigest(),
    )


def unpack(row: RunData) -> FloatArray:
    """The stored columns as an array of shape (C, N); checks the stored digest."""
    if row.encoding != ENCODING:
        raise ValueError(f"unknown run data encoding {row.encoding!r}")
    raw = zlib.decompress(row.data)
    if hashlib.sha256(raw).hexdigest() != row.sha256:
        raise ValueError(f"run {row.run_id}: stored data does not match its digest")
    flat = np.frombuffer(raw, dtype="<f8")
    return flat.reshape(len(row.columns), row.n_samples).astype(np.float64)
