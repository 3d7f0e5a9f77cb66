"""Run data exports: CSV, JSON and MATLAB .mat."""

from __future__ import annotations

import io
from typing import Any

import numpy as np

from app.core import csv_export
from app.runs.models import Run
from app.runs.twin import stored_twin
from hardware.station.frames import FloatArray


def twin_label(run: Run) -> str | None:
    """ "simulated twin of station S03 (model k=…, wn=…)" for a twin run, else None."""
    twin = stored_twin(run.request)
    return twin.label if twin is not None else None


def to_csv(names: list[str], columns: FloatArray, *, comment: str | None = None) -> str:
    """Header line of column names (through :mod:`app.core.csv_export`), then one line of
    numbers per sample (``%.9g``, negative numbers as they are); ``comment`` first as a
    ``# …`` line (MATLAB's ``readmatrix(..., 'CommentStyle', '#')``, numpy's ``loadtxt``)."""
    buffer = io.StringIO()
    if comment:
        buffer.write(f"# {comment}\n")
    csv_export.Writer(buffer).writerow(names)
    np.savetxt(buffer, columns.T, delimiter=",", fmt="%.9g")
    return buffer.getvalue()


def to_json(run: Run, names: list[str], columns: FloatArray, complete: bool) -> dict[str, Any]:
    """The run's facts and its columns as lists."""
    return {
        "run_id": run.id,
        "status": run.status,
        "station_id": run.station_id,
        "simulated": run.simulated,
        "purpose": run.purpose,
        "twin_of": _twin_json(run),
        "ts_ms": run.ts_ms,
        "complete": complete,
        "n_samples": int(columns.shape[1]),
        "columns": names,
        "data": {name: columns[i].tolist() for i, name in enumerate(names)},
    }


def to_mat(run: Run, names: list[str], columns: FloatArray) -> bytes:
    """A MATLAB v5 .mat file with one variable per column plus ``ts``, ``run_id`` and
    ``simulated``; a twin run adds ``twin_of_station`` (name), ``twin_of_station_id``,
    ``twin_k``, ``twin_zeta``, ``twin_wn_rad_s`` and ``twin_label``."""
    import scipy.io  # about 20 MB resident: loaded on the first .mat export only

    buffer = io.BytesIO()
    variables: dict[str, Any] = {name: columns[i].reshape(-1, 1) for i, name in enumerate(names)}
    variables.update(ts=run.ts_ms / 1000.0, run_id=run.id, simulated=bool(run.simulated))
    twin = stored_twin(run.request)
    if twin is not None:
        variables.update(
            twin_of_station=twin.station_name,
            twin_of_station_id=twin.station_id,
            twin_k=twin.k,
            twin_zeta=twin.zeta,
            twin_wn_rad_s=twin.wn_rad_s,
            twin_label=twin.label,
        )
    scipy.io.savemat(buffer, variables, oned_as="column")
    return buffer.getvalue()


def _twin_json(run: Run) -> dict[str, Any] | None:
    twin = stored_twin(run.request)
    return twin.model_dump(mode="json") if twin is not None else None
