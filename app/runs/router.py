"""Run routes (authenticated): submit, read, list, cancel, data."""

from __future__ import annotations

from typing import Annotated, Literal

from fastapi import APIRouter, Query, Response, status
from fastapi.responses import JSONResponse, PlainTextResponse

from app.core.deps import CurrentUser, SessionDep, SettingsDep
from app.core.errors import Conflict
from app.core.inputs import Id, Limit, Offset
from app.core.openapi_errors import ErrorReply, errors
from app.runs import cancel, capacity, export, service, storage
from app.runs.models import ACTIVE, Run, RunPurpose, RunStatus
from app.runs.schemas import RunCreate, RunRead
from app.services import Services, ServicesDep

router = APIRouter(prefix="/api/v1/runs", tags=["runs"])


def _reads(
    services: Services, db: SessionDep, runs: list[Run], *, submitted: bool = False
) -> list[RunRead]:
    """The runs as the API shows them; a queued run's position and start estimate computed now,
    or (``submitted``: the reply to a submission) from the leader's pass that it woke."""
    timeout_s = services.settings.agent_timeout_s
    forecast = services.queue_estimates(service.queued_ids(runs)) if submitted else None
    found = service.estimates_for(db, runs=runs, timeout_s=timeout_s, forecast=forecast)
    return [service.to_read(db, run=run, estimate=found.get(run.id)) for run in runs]


def _read(services: Services, db: SessionDep, run: Run, *, submitted: bool = False) -> RunRead:
    return _reads(services, db, [run], submitted=submitted)[0]


def _wake_dispatcher(services: Services) -> None:
    services.call_soon(services.wake)


@router.post(
    "",
    response_model=RunRead,
    status_code=status.HTTP_201_CREATED,
    responses={
        409: {
            "model": ErrorReply,
            "description": "The station is out of service, or the team's quota is full.",
        }
    },
)
def create_run(
    body: RunCreate, services: ServicesDep, db: SessionDep, settings: SettingsDep, user: CurrentUser
) -> RunRead:
    """Queue an experiment; it starts on the first idle station it may use."""
    declared = capacity.declared_max_samples(db)
    run = service.create(db, user=user, body=body, settings=settings, declared=declared)
    db.commit()
    _wake_dispatcher(services)
    return _read(services, db, run, submitted=True)


@router.get("", response_model=list[RunRead])
def read_runs(
    services: ServicesDep,
    db: SessionDep,
    user: CurrentUser,
    status_filter: Annotated[RunStatus | None, Query(alias="status")] = None,
    station_id: Id | None = None,
    limit: Limit = 50,
    offset: Offset = 0,
    purpose: RunPurpose | None = None,
) -> list[RunRead]:
    """Runs the caller may see, newest first (students: their experiments only)."""
    found = service.list_visible(
        db,
        user=user,
        status=status_filter,
        station_id=station_id,
        limit=limit,
        offset=offset,
        purpose=purpose,
    )
    return _reads(services, db, found)


@router.get("/{run_id}", response_model=RunRead)
def read_run(run_id: Id, services: ServicesDep, db: SessionDep, user: CurrentUser) -> RunRead:
    """One run with its status and queue position."""
    return _read(services, db, service.get_visible(db, user=user, run_id=run_id))


@router.post("/{run_id}/cancel", response_model=RunRead, responses=errors(409))
def cancel_run(run_id: Id, services: ServicesDep, db: SessionDep, user: CurrentUser) -> RunRead:
    """Cancel a queued run at once, or ask its station to stop it (motor stopped, data kept)."""
    run = service.get_visible(db, user=user, run_id=run_id)
    if run.status not in ACTIVE:
        raise Conflict(f"run {run_id} is already {run.status}")
    cancel.request_cancel(db, run=run, services=services)
    _wake_dispatcher(services)
    return _read(services, db, run)


@router.get(
    "/{run_id}/data",
    responses={
        200: {
            "content": {"text/csv": {}, "application/json": {}, "application/x-matlab-data": {}},
            "description": "The samples in the format asked for.",
        },
        **errors(409),
    },
)
def read_run_data(
    run_id: Id,
    db: SessionDep,
    user: CurrentUser,
    format: Literal["csv", "json", "mat"] = "csv",
) -> Response:
    """The run's samples: columns ``t_s, r, y_deg, u`` (+ states), as CSV, JSON or .mat."""
    run = service.get_visible(db, user=user, run_id=run_id)
    row = service.stored_data(db, run=run)
    columns, names = storage.unpack(row), list(row.columns)
    stem = f"nxtlab-run-{run.id}{'-twin' if run.twin_of_station_id else ''}"
    stem += "-simulated" if run.simulated else ""
    if format == "json":
        return JSONResponse(
            export.to_json(run, names, columns, row.complete),
            headers={"Content-Disposition": f'attachment; filename="{stem}.json"'},
        )
    twin_label = export.twin_label(run)
    if format == "mat":
        return Response(
            export.to_mat(run, names, columns),
            media_type="application/x-matlab-data",
            headers={"Content-Disposition": f'attachment; filename="{stem}.mat"'},
        )
    return PlainTextResponse(
        export.to_csv(names, columns, comment=twin_label),
        media_type="text/csv",
        headers={"Content-Disposition": f'attachment; filename="{stem}.csv"'},
    )
