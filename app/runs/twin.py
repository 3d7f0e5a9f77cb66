"""Simulated twins: a station's calibrated model on the server's simulator.

When no real station can serve a run soon, a user may run it on a station's twin: the faithful
simulator (:class:`~hardware.sim.plant.NxtPlant`) with the parameters whose identified gain and
ωn are the station's baseline (:func:`~hardware.sim.plant.params_for_model`), or the nominal
motor (the paper's model) for a station without a baseline. The simulator is deterministic, so
a twin run is reproduced exactly by ``hardware.sim.loop.simulate(spec, plant_for(twin))``.
A twin run never occupies its station; it is labelled in the run (``simulated``,
``twin_of_station_id``, ``twin``) and in every export. Execution: :mod:`app.runs.twin_runner`.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import InvalidInput
from app.labs.plant import PlantModel
from app.runs.schemas import TwinRead
from app.stations import calibration
from app.stations.models import Station
from hardware.sim.plant import NxtPlant, params_for_model


def choose_station(db: Session, *, station_id: int | None) -> Station:
    """The station whose twin runs: the one asked for, else the first calibrated one by name
    (else the first one); ``InvalidInput`` (``station_id``) when there is none."""
    if station_id is not None:
        station = db.get(Station, station_id)
        if station is None:
            raise InvalidInput(f"no station with id {station_id}", field="station_id")
        return station
    stations = list(db.scalars(select(Station).order_by(Station.name)))
    if not stations:
        raise InvalidInput("there is no station whose twin could run", field="station_id")
    calibrated = calibration.baselines(db)
    return next((s for s in stations if s.id in calibrated), stations[0])


def twin_of(db: Session, *, station: Station) -> TwinRead:
    """The model the station's twin runs now (recorded with the run when it is queued)."""
    row = calibration.baseline(db, station_id=station.id)
    model = calibration.model_of(row) if row is not None else PlantModel.paper()
    source = "model" if row is not None else "no calibration: the paper's model"
    label = (
        f"simulated twin of station {station.name} "
        f"({source} k={model.k:.4g}, wn={model.wn_rad_s:.4g})"
    )
    return TwinRead(
        station_id=station.id,
        station_name=station.name,
        calibration_id=row.id if row is not None else None,
        k=model.k,
        zeta=model.zeta,
        wn_rad_s=model.wn_rad_s,
        label=label,
    )


def plant_for(twin: TwinRead) -> NxtPlant:
    """The simulated motor of ``twin``: its k and ωn on the faithful plant (the paper's model
    gives the nominal station motor)."""
    return NxtPlant(params_for_model(twin.k, twin.wn_rad_s))


def stored_twin(request: dict[str, Any]) -> TwinRead | None:
    """The twin recorded in a run's ``request``, or None for a run on a station."""
    raw = request.get("twin")
    return TwinRead.model_validate(raw) if isinstance(raw, dict) else None
