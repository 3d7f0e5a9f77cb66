"""A station's history: its calibrations and verdicts, newest first, and a calibration's fit
drawn against the pulse run it was fitted to."""

from __future__ import annotations

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import NotFound
from app.labs.model_sim import simulate_model
from app.runs import storage
from app.runs.models import RunData
from app.stations.calibration import model_of
from app.stations.models import StationCalibration, StationCheck
from app.stations.schemas import CalibrationFit

MAX_POINTS = 500
"""The fit plot's resolution: a 10 s calibration at 10 ms is thinned to every 2nd sample."""


def calibrations(
    db: Session, *, station_id: int, limit: int, offset: int
) -> list[StationCalibration]:
    """The station's calibrations, newest first: ``limit`` of them after skipping ``offset``."""
    query = select(StationCalibration).where(StationCalibration.station_id == station_id)
    query = query.order_by(StationCalibration.id.desc()).offset(offset).limit(limit)
    return list(db.scalars(query))


def checks(db: Session, *, station_id: int, limit: int, offset: int) -> list[StationCheck]:
    """The station's health-check and calibration verdicts, newest first (paged likewise)."""
    query = select(StationCheck).where(StationCheck.station_id == station_id)
    query = query.order_by(StationCheck.id.desc()).offset(offset).limit(limit)
    return list(db.scalars(query))


def calibration_row(db: Session, *, station_id: int, calibration_id: int) -> StationCalibration:
    """One calibration of the station; ``NotFound`` when it is not the station's."""
    row = db.get(StationCalibration, calibration_id)
    if row is None or row.station_id != station_id:
        raise NotFound(
            f"station {station_id} has no calibration {calibration_id}", field="calibration_id"
        )
    return row


def fit_curve(db: Session, *, row: StationCalibration) -> CalibrationFit:
    """The calibration run's input and measured angle with the fitted model's response.

    The model's response is shifted by the fit's constant offset (the mean residual is 0),
    so that the two curves are compared as the fit compared them. ``NotFound`` when the run
    or its samples are gone.
    """
    data = db.get(RunData, row.run_id) if row.run_id is not None else None
    if data is None:
        raise NotFound(f"the samples of calibration {row.id} are no longer stored")
    columns, names = storage.unpack(data), list(data.columns)
    t, u, y = (columns[names.index(name)] for name in ("t_s", "u", "y_deg"))
    ts_s = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    fitted = simulate_model(u, ts_s, model_of(row))
    fitted = fitted + float(np.mean(y) - np.mean(fitted))
    step = max(1, -(-len(t) // MAX_POINTS))
    return CalibrationFit(
        calibration_id=row.id,
        run_id=data.run_id,
        residual_rms_deg=row.residual_rms_deg,
        t_s=_rounded(t[::step], 4),
        u=_rounded(u[::step], 3),
        measured_deg=_rounded(y[::step], 2),
        fitted_deg=_rounded(fitted[::step], 2),
    )


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    return [round(float(v), digits) for v in values]
