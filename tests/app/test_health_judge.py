"""The health-check verdict on simulated pulse tests, and the dispatcher's priority for it."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TypeVar

import numpy as np
import pytest
from fastapi import FastAPI
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Conflict
from app.labs.plant import PlantModel
from app.runs.models import Run, RunPurpose
from app.runs.schemas import RunCreate
from app.runs.service import create
from app.scheduling.dispatcher import Dispatcher
from app.services import services_of
from app.stations import calibration, health
from app.stations.models import Station
from app.users.models import User
from hardware.control.spec import spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import Fault, NxtPlant, params_for_model
from tests.support.factories import PULSE_RUN, Lab

HEALTH_SPEC = spec_from_dict(dict(calibration.REQUESTS["health"]))


def _test_on(plant: NxtPlant) -> tuple[np.ndarray, np.ndarray]:
    columns = simulate(HEALTH_SPEC, plant).columns
    return columns[3], columns[2]


def _baseline() -> PlantModel:
    """The nominal motor's fit of the standard calibration run."""
    spec = spec_from_dict(dict(calibration.REQUESTS["calibration"]))
    columns = simulate(spec, NxtPlant()).columns
    return health.fit_pulse_test(columns[3], columns[2], 10).model


@pytest.mark.parametrize(
    ("k_factor", "ok"), [(1.0, True), (0.85, True), (0.5, False), (1.4, False)]
)
def test_the_verdict_follows_the_gain(k_factor: float, ok: bool) -> None:
    """Within 25 % of the baseline's gain a check passes; half or 1.4 times the gain fails."""
    u, y = _test_on(NxtPlant(params_for_model(8.34 * k_factor, 40.0)))
    verdict = health.judge(baseline=_baseline(), u=u, y_deg=y, ts_ms=10, tolerance=0.25)
    assert verdict.ok is ok, verdict.detail
    if not ok:
        assert verdict.detail.startswith("health check: gain ")
        assert verdict.detail.endswith("beyond 25 %")


@pytest.mark.parametrize("fault", [Fault.UNPLUGGED, Fault.STALL])
def test_a_motor_that_does_not_turn_is_no_motion(fault: Fault) -> None:
    """Unplugged or blocked: no fit is attempted, the verdict says there was no motion."""
    plant = NxtPlant()
    plant.set_fault(fault)
    u, y = _test_on(plant)
    verdict = health.judge(baseline=_baseline(), u=u, y_deg=y, ts_ms=10, tolerance=0.25)
    assert not verdict.ok
    assert verdict.detail.startswith("health check: no motion: the encoder moved 0°")


_T = TypeVar("_T")


@pytest.fixture
def dispatcher(app: FastAPI, lab: Lab) -> Iterator[Dispatcher]:
    """A dispatcher on the app's database with no agents (claims are called directly); the
    engine is disposed afterwards (no lifespan runs here)."""
    yield services_of(app).dispatcher
    services_of(app).engine.dispose()


def _row(db: Session, model: type[_T], key: int) -> _T:
    row = db.get(model, key)
    assert row is not None
    return row


def _queue(db: Session, app: FastAPI, station_id: int, purpose: RunPurpose | None) -> int:
    """A student's run (``purpose`` None) or a system run on the station; its id."""
    station = db.get(Station, station_id)
    assert station is not None
    if purpose is not None:
        return calibration.queue(db, station=station, purpose=purpose, user=None).id
    alice = db.scalars(select(User).where(User.username == "alice")).one()
    body = RunCreate.model_validate({**PULSE_RUN, "station_id": station_id})
    return create(db, user=alice, body=body, settings=services_of(app).settings).id


def test_system_runs_go_first_even_on_stations_out_of_service(
    app: FastAPI, lab: Lab, dispatcher: Dispatcher
) -> None:
    """Students' runs queued earlier wait: S01's health run is claimed though S01 is faulted,
    S02's calibration though S02 is in maintenance; a health run waits out maintenance."""
    s01, s02 = lab.station_ids["S01"], lab.station_ids["S02"]
    with services_of(app).sessions() as db:
        students = [_queue(db, app, s, None) for s in (s01, s02)]
        faulted, repaired = db.get(Station, s01), db.get(Station, s02)
        assert faulted is not None and repaired is not None
        faulted.fault_reason = "health check: gain 4.1 °/(s·unit) vs baseline 8.3, beyond 25 %"
        repaired.in_maintenance = True
        check = _queue(db, app, s01, RunPurpose.HEALTH)
        calibrate = _queue(db, app, s02, RunPurpose.CALIBRATION)
        db.commit()
    claimed, _retry = dispatcher._claim({s01, s02})
    assert sorted((a.run_id, a.station_id) for a in claimed) == [(check, s01), (calibrate, s02)]
    with services_of(app).sessions() as db:
        assert [_row(db, Run, r).status for r in students] == ["queued", "queued"]
        assert _row(db, Station, s01).current_run_id == check
        _row(db, Station, s01).current_run_id = None
        _row(db, Run, check).status = "completed"
        _row(db, Station, s02).current_run_id = None
        _row(db, Run, calibrate).status = "completed"
        waiting = _queue(db, app, s02, RunPurpose.HEALTH)
        db.commit()
    assert dispatcher._claim({s02})[0] == []
    with services_of(app).sessions() as db:
        assert _row(db, Run, waiting).status == "queued"


def test_a_calibration_replaces_a_health_check_not_started(
    app: FastAPI, lab: Lab, dispatcher: Dispatcher
) -> None:
    """A health check queued before the station went into maintenance does not block the
    instructor's calibration: it is cancelled, saying why; a second calibration is a conflict."""
    s01 = lab.station_ids["S01"]
    with services_of(app).sessions() as db:
        check = _queue(db, app, s01, RunPurpose.HEALTH)
        calibrate = _queue(db, app, s01, RunPurpose.CALIBRATION)
        db.commit()
        replaced = db.get(Run, check)
        assert replaced is not None
        assert (replaced.status, replaced.status_reason) == (
            "cancelled",
            "superseded by a calibration",
        )
        with pytest.raises(Conflict, match=f"already has a calibration run \\({calibrate}, queued"):
            _queue(db, app, s01, RunPurpose.CALIBRATION)
