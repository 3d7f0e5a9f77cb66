"""Calibration and health-check runs: queueing them, and what their results do to a station.

A calibration is the standard Lab 1 pulse run (20 units, 2.5 s on / 2.5 s off, Ts 10 ms, 10 s);
its fits become the station's baseline (a new :class:`StationCalibration` row, the history
kept): the linear eq. 1, which health checks compare with and twins run, and the fit with
Coulomb friction that the Lab 1 page makes by default, which worksheets check answers against
(:func:`lab1_model_of`), so that a student who fits as the page does is compared like with like.
A health check is a short pulse test (1.5 s on, 2.5 s in all) judged against the baseline
(:mod:`app.stations.health`). Both are runs with a ``purpose`` other than ``experiment``: the
dispatcher gives them to their station before students' runs, also while the station is faulted
(and, for a calibration, in maintenance); students never see them.

Faults this module sets and may clear again by itself start with :data:`AUTO_CLEARED`: a health
check that failed, and a run lost with its station. A failed calibration (``calibration: …``)
stays until a calibration passes or an instructor returns the station to service.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.errors import Conflict
from app.labs.plant import PlantModel
from app.runs import lifecycle, storage
from app.runs.models import ACTIVE, Run, RunData, RunPurpose, RunStatus
from app.stations import health
from app.stations.models import Station, StationCalibration, StationCheck
from app.users.models import User
from hardware.control.spec import spec_from_dict

log = logging.getLogger(__name__)
PULSE_20 = {"kind": "pulse", "amplitude": 20.0}
REQUESTS: dict[str, dict[str, Any]] = {
    RunPurpose.CALIBRATION: {
        "ts_ms": 10,
        "duration_s": 10.0,
        "reference": {**PULSE_20, "width_s": 2.5, "period_s": 5.0},
    },
    RunPurpose.HEALTH: {
        "ts_ms": 10,
        "duration_s": 2.5,
        "reference": {**PULSE_20, "width_s": 1.5, "period_s": 3.0},
    },
}
CALIBRATION_FAULT = "calibration: "
HEALTH_FAULT = "health check: "
LOST_RUN_FAULT = "lost run "
AUTO_CLEARED = (HEALTH_FAULT, LOST_RUN_FAULT)
HISTORY_LIMIT = 20
DEFAULT_TOLERANCE = 0.25


def baseline(db: Session, *, station_id: int) -> StationCalibration | None:
    """The station's current baseline (its newest calibration), or None."""
    query = select(StationCalibration).where(StationCalibration.station_id == station_id)
    return db.scalars(query.order_by(StationCalibration.id.desc()).limit(1)).first()


def baselines(db: Session) -> dict[int, StationCalibration]:
    """Every station's current baseline, by station id (one query for a station list)."""
    rows = db.scalars(select(StationCalibration).order_by(StationCalibration.id))
    return {row.station_id: row for row in rows}


def history(db: Session, *, station_id: int) -> list[StationCalibration]:
    """The station's calibrations, newest first (at most ``HISTORY_LIMIT``)."""
    query = select(StationCalibration).where(StationCalibration.station_id == station_id)
    return list(db.scalars(query.order_by(StationCalibration.id.desc()).limit(HISTORY_LIMIT)))


def model_of(row: StationCalibration) -> PlantModel:
    """The baseline's linear eq. 1 fit as a plant model."""
    return PlantModel(row.k, row.zeta, row.wn_rad_s, row.deadzone)


def lab1_model_of(row: StationCalibration) -> PlantModel:
    """The baseline as the Lab 1 page's default fit gives it: the fit with Coulomb friction
    (its dead zone the Coulomb level), or the linear fit for a row without it."""
    if (
        row.friction_k is None
        or row.friction_zeta is None
        or row.friction_wn_rad_s is None
        or row.friction_coulomb is None
    ):
        return model_of(row)
    return PlantModel(
        row.friction_k, row.friction_zeta, row.friction_wn_rad_s, row.friction_coulomb
    )


def auto_cleared(fault_reason: str | None) -> bool:
    """True for a fault that a passing health check clears."""
    return fault_reason is not None and fault_reason.startswith(AUTO_CLEARED)


def active_system_run(db: Session, *, station_id: int) -> Run | None:
    """The station's queued, assigned or running calibration or health run, if any."""
    query = select(Run).where(
        Run.requested_station_id == station_id,
        Run.purpose != RunPurpose.EXPERIMENT,
        Run.status.in_(ACTIVE),
    )
    return db.scalars(query.limit(1)).first()


def queue(
    db: Session,
    *,
    station: Station,
    purpose: RunPurpose,
    user: User | None,
    tolerance: float = DEFAULT_TOLERANCE,
) -> Run:
    """Queue a calibration or health run on ``station`` (``user``: who asked; None for the
    server's own checks) judged with ``tolerance`` (relative); ``Conflict`` when one is pending.
    """
    pending = active_system_run(db, station_id=station.id)
    if _superseded(pending, purpose):
        assert pending is not None
        if lifecycle.withdraw(db, run_id=pending.id, reason="superseded by a calibration"):
            pending = None
        else:  # it was claimed meanwhile: it holds the station now
            db.refresh(pending)
    if pending is not None:
        raise Conflict(
            f"station {station.name} already has a {pending.purpose} run ({pending.id}, "
            f"{pending.status})"
        )
    request = {**REQUESTS[purpose], "controller": {"kind": "open_loop"}, "tolerance": tolerance}
    spec = spec_from_dict({k: v for k, v in request.items() if k != "controller"})
    run = Run(
        created_by_id=user.id if user is not None else None,
        team_id=None,
        requested_station_id=station.id,
        label=f"{purpose} of {station.name}",
        ts_ms=spec.ts_ms,
        duration_s=spec.duration_s,
        request={**request, "station_id": station.id},
        spec=spec.to_dict(),
        purpose=purpose,
        status=RunStatus.QUEUED,
    )
    db.add(run)
    db.flush()
    return run


def on_finished(db: Session, run: Run) -> None:
    """``lifecycle.finish``'s hook: a calibration's or health check's verdict.

    Runs in the transaction that stores the station's result: an unexpected error of the
    verdict is logged and recorded, never allowed to lose the result.
    """
    try:
        with db.begin_nested():
            record_outcome(db, run=run)
    except Exception as err:
        log.exception("run %s: the %s verdict failed", run.id, run.purpose)
        station = db.get(Station, run.station_id) if run.station_id is not None else None
        if station is not None:
            _record_health(db, station, run, False, f"{run.purpose}: the verdict failed: {err}")


def on_lost(db: Session, run: Run) -> None:
    """``lifecycle.interrupt``'s hook: the verdict, and a calibrated station faulted."""
    on_finished(db, run)
    fault_after_lost_run(db, run=run)


def _superseded(pending: Run | None, purpose: RunPurpose) -> bool:
    """A calibration replaces a health check that has not started (e.g. one queued just before
    the station went into maintenance)."""
    return (
        pending is not None
        and purpose == RunPurpose.CALIBRATION
        and pending.purpose == RunPurpose.HEALTH
        and pending.status == RunStatus.QUEUED
    )


def record_outcome(db: Session, *, run: Run) -> None:
    """Apply a finished calibration or health run to its station (no-op for experiments).

    Call once per status change of the run, in its transaction (the caller commits).
    """
    station = db.get(Station, run.station_id) if run.station_id is not None else None
    if station is None or run.purpose == RunPurpose.EXPERIMENT:
        return
    if run.status != RunStatus.COMPLETED:
        _not_completed(db, station, run)
        return
    u, y = _pulse_columns(db, run)
    if run.purpose == RunPurpose.CALIBRATION:
        _calibrated(db, station, run, u, y)
    else:
        _health_checked(db, station, run, u, y)


def fault_after_lost_run(db: Session, *, run: Run) -> None:
    """A run interrupted on a calibrated, fault-free station faults it until a health check
    passes (the station may be damaged); the caller commits."""
    station = db.get(Station, run.station_id) if run.station_id is not None else None
    if station is None or station.fault_reason or baseline(db, station_id=station.id) is None:
        return
    station.fault_reason = f"{LOST_RUN_FAULT}{run.id}: {run.status_reason or 'interrupted'}"[:500]


def _pulse_columns(db: Session, run: Run) -> tuple[np.ndarray, np.ndarray]:
    row = db.get(RunData, run.id)
    if row is None:
        return np.zeros(0), np.zeros(0)
    columns, names = storage.unpack(row), list(row.columns)
    return columns[names.index("u")], columns[names.index("y_deg")]


def _record_health(db: Session, station: Station, run: Run, ok: bool, detail: str) -> None:
    """The station's newest verdict, and one more row of its history."""
    now, detail = utcnow(), detail[:500]
    station.last_health_at, station.last_health_ok, station.last_health_detail = now, ok, detail
    db.add(
        StationCheck(
            station_id=station.id,
            run_id=run.id,
            purpose=run.purpose,
            ok=ok,
            detail=detail,
            checked_at=now,
        )
    )


def _not_completed(db: Session, station: Station, run: Run) -> None:
    why = f"run {run.id} {run.status}" + (f" ({run.status_reason})" if run.status_reason else "")
    if run.purpose == RunPurpose.CALIBRATION:
        if run.status != RunStatus.CANCELLED:
            station.fault_reason = f"{CALIBRATION_FAULT}{why}"[:500]
        return
    _record_health(db, station, run, False, f"{HEALTH_FAULT}{why}")
    if run.status == RunStatus.FAILED and not station.fault_reason:
        station.fault_reason = f"{HEALTH_FAULT}{why}"[:500]


def _calibrated(db: Session, station: Station, run: Run, u: np.ndarray, y: np.ndarray) -> None:
    try:
        fitted = health.fit_pulse_test(u, y, run.ts_ms)
    except health.PulseTestFailed as err:
        station.fault_reason = f"{CALIBRATION_FAULT}{err}"[:500]
        _record_health(db, station, run, False, f"{CALIBRATION_FAULT}{err}")
        return
    m = fitted.model
    lab1 = _friction_fit(u, y, run.ts_ms)
    db.add(
        StationCalibration(
            station_id=station.id,
            run_id=run.id,
            k=m.k,
            zeta=m.zeta,
            wn_rad_s=m.wn_rad_s,
            deadzone=m.deadzone,
            residual_rms_deg=fitted.residual_rms_deg,
            fitted_at=utcnow(),
            friction_k=None if lab1 is None else lab1.k,
            friction_zeta=None if lab1 is None else lab1.zeta,
            friction_wn_rad_s=None if lab1 is None else lab1.wn_rad_s,
            friction_coulomb=None if lab1 is None else lab1.deadzone,
        )
    )
    if station.fault_reason and station.fault_reason.startswith((CALIBRATION_FAULT, *AUTO_CLEARED)):
        station.fault_reason = None
    detail = f"calibrated: k = {m.k:.3f} °/(s·unit), ωn = {m.wn_rad_s:.1f}"
    if lab1 is not None:
        detail += (
            f"; with friction (the Lab 1 fit): k = {lab1.k:.3f}, ζ = {lab1.zeta:.2f}, "
            f"ωn = {lab1.wn_rad_s:.1f}, Coulomb {lab1.deadzone:.2f}"
        )
    _record_health(db, station, run, True, detail)


def _friction_fit(u: np.ndarray, y: np.ndarray, ts_ms: int) -> PlantModel | None:
    """The Lab 1 page's default fit of the calibration run; None (logged) when it fails."""
    try:
        return health.fit_pulse_test(u, y, ts_ms, friction=True).model
    except health.PulseTestFailed as err:
        log.warning("the friction fit of a calibration failed: %s", err)
        return None


def _health_checked(db: Session, station: Station, run: Run, u: np.ndarray, y: np.ndarray) -> None:
    row = baseline(db, station_id=station.id)
    if row is None:
        _record_health(db, station, run, False, f"{HEALTH_FAULT}no baseline to compare with")
        return
    verdict = health.judge(
        baseline=model_of(row), u=u, y_deg=y, ts_ms=run.ts_ms, tolerance=_tolerance(run)
    )
    _record_health(db, station, run, verdict.ok, verdict.detail)
    if not verdict.ok and (station.fault_reason is None or auto_cleared(station.fault_reason)):
        station.fault_reason = verdict.detail[:500]
    elif verdict.ok and auto_cleared(station.fault_reason):
        station.fault_reason = None


def _tolerance(run: Run) -> float:
    return float(run.request.get("tolerance", DEFAULT_TOLERANCE))
