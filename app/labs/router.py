"""Labs routes (authenticated): designs, fits, simulations and team models."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Body, Query

from app.core.deps import CurrentUser, SessionDep, SettingsDep
from app.core.inputs import Id, Limit
from app.core.openapi_errors import errors
from app.labs import fit_csv, fit_service, pid_design, service, ss_design, team_models
from app.labs.fit_schemas import (
    FitCsvQuery,
    FitIn,
    FitOut,
    TeamModelCurrentOut,
    TeamModelOut,
    TeamModelPut,
)
from app.labs.schemas import (
    PidDesignIn,
    PidDesignOut,
    SimulationIn,
    SimulationOut,
    StateSpaceDesignIn,
    StateSpaceDesignOut,
)

router = APIRouter(prefix="/api/v1", tags=["labs"])
CSV_EXAMPLE = "u,y_deg\n0,0\n20,0\n20,1\n"


@router.post("/designs/pid", response_model=PidDesignOut)
def create_pid_design(
    body: PidDesignIn, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> PidDesignOut:
    """Lab 2: stability, critical gains, margins, root locus, Bode, the compiled controller and
    the predicted responses of a PID design (``ts_ms`` null: continuous)."""
    return pid_design.design_pid(db, user=user, body=body, settings=settings)


@router.post("/designs/state-space", response_model=StateSpaceDesignOut)
def create_state_space_design(
    body: StateSpaceDesignIn, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> StateSpaceDesignOut:
    """Lab 3: eq. 6 with its estimator (``ts_ms`` null: eq. 4), compiled and predicted."""
    return ss_design.design_state_space(db, user=user, body=body, settings=settings)


@router.post("/simulations", response_model=SimulationOut)
def create_simulation(
    body: SimulationIn, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> SimulationOut:
    """Predict a run (the body of ``POST /api/v1/runs`` plus ``plant``, ``model``, ``seed``)."""
    return service.simulate(db, user=user, body=body, settings=settings)


@router.post("/fits", response_model=FitOut, responses=errors(404))
def create_fit(body: FitIn, db: SessionDep, user: CurrentUser) -> FitOut:
    """Lab 1: fit k, ζ, ωn and the dead zone to a stored run or to uploaded samples."""
    result = fit_service.fit(db, user=user, body=body)
    db.commit()
    return result


@router.post("/fits/csv", response_model=FitOut)
def create_fit_from_csv(
    options: Annotated[FitCsvQuery, Query()],
    db: SessionDep,
    user: CurrentUser,
    csv: Annotated[bytes, Body(media_type="text/csv", examples=[CSV_EXAMPLE])] = b"",
) -> FitOut:
    """Lab 1 on samples recorded elsewhere: a ``text/csv`` body (columns ``u, y_deg`` and
    optionally ``t_s``; see app/labs/fit_csv.py), options as query parameters."""
    samples = fit_csv.parse(csv)
    result = fit_service.fit(db, user=user, body=options, samples=samples, ts_ms=options.ts_ms)
    db.commit()
    return result


@router.get("/models/team", response_model=TeamModelOut, responses=errors(403, 404))
def read_team_model(db: SessionDep, user: CurrentUser, team_id: Id | None = None) -> TeamModelOut:
    """The team's current model (the caller's first team by default); 404 when none."""
    return fit_service.team_model_out(team_models.get_current(db, user=user, team_id=team_id))


@router.get("/models/team/current", response_model=TeamModelCurrentOut, responses=errors(403))
def read_team_model_current(
    db: SessionDep, user: CurrentUser, team_id: Id | None = None
) -> TeamModelCurrentOut:
    """The team (the caller's first by default) and its current model, ``null`` when it has
    none yet: what a page asks, where "no model yet" is an ordinary answer, not a 404."""
    return fit_service.team_model_current(db, user=user, team_id=team_id)


@router.put("/models/team", response_model=TeamModelOut, responses=errors(404))
def update_team_model(body: TeamModelPut, db: SessionDep, user: CurrentUser) -> TeamModelOut:
    """Make ``plant`` the team's current model; the previous ones stay in the history."""
    row = fit_service.put_team_model(db, user=user, body=body)
    db.commit()
    return fit_service.team_model_out(row)


@router.get("/models/team/history", response_model=list[TeamModelOut], responses=errors(403))
def read_team_model_history(
    db: SessionDep,
    user: CurrentUser,
    team_id: Id | None = None,
    limit: Limit = 50,
) -> list[TeamModelOut]:
    """The team's saved models, newest first."""
    team = team_models.required_team(db, user=user, team_id=team_id)
    return [
        fit_service.team_model_out(r) for r in team_models.history(db, team_id=team, limit=limit)
    ]
