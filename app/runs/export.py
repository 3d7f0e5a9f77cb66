"""Run data exports: CSV, JSON and MATLAB .mat."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from app.runs.models import Run
from hardware.station.frames import FloatArray


def to_csv(names: list[str], columns: FloatArray) -> str:
    """Header line of column names, then one line per sample (``%.9g``)."""
    buffer = io.StringIO()
    buffer.write(",".join(names) + "\n")
    np.savetxt(buffer, columns.T, delimiter=",", fmt="%.9g")
    return buffer.getvalue()


def to_json(run: Run, names: list[str], columns: FloatArray, complete: bool) -> dict[str, Any]:
    """The run's facts and its columns as lists."""
    return {
        "run_id": run.id,
        "status": run.status,
        "station_id": run.station_id,
        "simulated": run.simulated,
        "ts_ms": run.ts_ms,
        "complete": complete,
        "n_samples": int(columns.shape[1]),
        "columns": names,
        "data": {name: columns[i].tolist() for i, name in enumerate(names)},
    }


def to_mat(run: Run, names: list[str], columns: FloatArray) -> bytes:
    """A MATLAB v5 .mat file with one variable per column plus ``ts`` and ``run_id``."""
    import scipy.io  # about 20 MB resident: loaded on the first .mat export only

    buffer = io.BytesIO()
    variables: dict[str, Any] = {name: columns[i].reshape(-1, 1) for i, name in enumerate(names)}
    variables.update(ts=run.ts_ms / 1000.0, run_id=run.id, simulated=bool(run.simulated))
    scipy.io.savemat(buffer, variables, oned_as="column")
    return buffer.getvalue()
