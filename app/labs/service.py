"""Labs services shared by the designs, and the simulations of run-like requests.

Every prediction compiles to the universal controller and runs it with
:func:`app.labs.predict.predict`, the stations' semantics, against the model plant (``linear``)
or the simulated NXT motor (``faithful``). Bad input raises ``InvalidInput`` naming the field.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import InvalidInput, invalid_from_spec
from app.core.settings import Settings
from app.labs import saturation, team_models, wire
from app.labs.errors import LabWarning
from app.labs.predict import predict
from app.labs.schemas import (
    PlantOut,
    PredictionModel,
    PredictionOut,
    SimulationIn,
    SimulationOut,
)
from app.labs.team_models import ResolvedPlant
from app.runs import service as runs
from app.runs.schemas import LimitsIn
from app.stations.models import Station
from app.users.models import User
from hardware.control.errors import SpecError
from hardware.control.references import Reference, reference_from_dict
from hardware.control.spec import Limits, LtiController, RunSpec, spec_from_dict

RAMP = {"kind": "ramp", "slope_per_s": 90.0}
STEP = {"kind": "step", "amplitude": 90.0}


def plant_out(plant: ResolvedPlant) -> PlantOut:
    """The API view of a resolved plant."""
    m = plant.model
    return PlantOut(
        k=m.k,
        zeta=m.zeta,
        wn_rad_s=m.wn_rad_s,
        deadzone=m.deadzone,
        source=plant.source,
        team_model_id=plant.team_model_id,
    )


def reference_dict(given: BaseModel | None, default: dict[str, Any]) -> dict[str, Any]:
    """The reference as the runtime takes it, ``default`` when none is given."""
    return dict(default) if given is None else given.model_dump()


def reference_of(given: BaseModel | None, default: dict[str, Any]) -> Reference:
    """The reference signal object; raises ``InvalidInput`` (``reference.…``)."""
    try:
        return reference_from_dict(reference_dict(given, default))
    except SpecError as err:
        raise invalid_from_spec(err) from err


def limits_of(limits: LimitsIn) -> Limits:
    """The runtime's limits for the request's."""
    return Limits(u_max=limits.u_max, max_angle_deg=limits.max_angle_deg)


def check_duration(duration_s: float, ts_ms: int | None, settings: Settings) -> None:
    """Predictions obey the runs' limits on duration and sample count."""
    if duration_s > settings.max_duration_s:
        raise InvalidInput(f"must be at most {settings.max_duration_s:g} s", field="duration_s")
    if duration_s * 1000 / (ts_ms or 1) > runs.MAX_SAMPLES:
        raise InvalidInput(f"gives over {runs.MAX_SAMPLES} samples", field="duration_s")


def run_spec(
    *,
    ts_ms: int,
    duration_s: float,
    reference: dict[str, Any],
    controller: LtiController,
    limits: LimitsIn,
) -> RunSpec:
    """The spec a station would execute; raises ``InvalidInput`` naming the field."""
    raw = {
        "ts_ms": ts_ms,
        "duration_s": duration_s,
        "reference": reference,
        "controller": controller.to_dict(),
        "limits": limits.model_dump(),
    }
    try:
        return spec_from_dict(raw)
    except SpecError as err:
        raise invalid_from_spec(err) from err


def predicted(
    spec: RunSpec, plant: ResolvedPlant, *, model: PredictionModel, seed: int | None
) -> tuple[PredictionOut, tuple[LabWarning, ...]]:
    """``spec`` run against the model plant or the faithful motor, and the advice (with the
    ``saturation`` warning when the power limit hides the designed response)."""
    faithful = model == "faithful"
    result = predict(spec, plant.model, faithful=faithful, seed=seed if faithful else None)
    u_max = float(spec.limits.u_max)
    largest = saturation.largest_linear_step(spec.controller, plant.model.zoh(spec.ts_ms), u_max)
    cols = result.result.columns
    found = saturation.measure(cols[1], cols[3], u_max=u_max, largest_step=largest)
    out = wire.prediction(
        result.result, model=model, seed=seed if faithful else None, saturation=found
    )
    return out, (*result.warnings, *saturation.advice(found))


def controller_out(controller: LtiController) -> dict[str, Any]:
    """A compiled controller as a run's ``lti`` controller."""
    return {"kind": "lti", **controller.to_dict()}


def twin_seed(db: Session, *, station_id: int) -> int:
    """The seed of a station's simulated twin: its 1-based position in name order, the way the
    demo's virtual bricks are seeded (S01 → 1, S02 → 2, …)."""
    names = list(db.scalars(select(Station.name).order_by(Station.name)))
    station = db.get(Station, station_id)
    if station is None:
        raise InvalidInput(f"no station with id {station_id}", field="station_id")
    return names.index(station.name) + 1


@wire.quiet
def simulate(db: Session, *, user: User, body: SimulationIn, settings: Settings) -> SimulationOut:
    """Predict a run-like request without queueing it; raises ``InvalidInput``."""
    team_id = team_models.own_team(db, user=user, team_id=body.team_id)
    spec_dict, _request = runs.compile_spec(db, body=body, settings=settings, team_id=team_id)
    plant = team_models.resolve(db, user=user, given=body.plant, team_id=team_id)
    seed = body.seed
    if body.station_id is not None:
        twin = twin_seed(db, station_id=body.station_id)
        seed = twin if seed is None and body.model == "faithful" else seed
    spec = spec_from_dict(spec_dict)
    prediction, advice = predicted(spec, plant, model=body.model, seed=seed)
    return SimulationOut(
        **prediction.model_dump(),
        plant=plant_out(plant),
        controller=controller_out(spec.controller),
        warnings=wire.warnings_out(advice),
    )
