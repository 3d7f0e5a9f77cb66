"""Lab 1 fits (``POST /api/v1/fits``) and team models (``/api/v1/models/team``).

A fit takes a stored run the caller may see (another team's run is 404; instructors see every
run) or uploaded samples, and returns the grey-box fit with the hand estimates beside it. The
model is the caller's choice; ``auto`` fits a stored run (motor data) with Coulomb friction and
uploaded samples with the linear model.
"""

from __future__ import annotations

from dataclasses import asdict

from sqlalchemy.orm import Session

from app.core.errors import InvalidInput
from app.labs import team_models, wire
from app.labs.errors import LabInputError
from app.labs.fit import FitResult, fit_run
from app.labs.fit_csv import CsvSamples
from app.labs.fit_schemas import (
    AnalyticOut,
    AreaOut,
    FitIn,
    FitOptions,
    FitOut,
    FitSeriesOut,
    IntervalOut,
    IntervalsOut,
    PlantValues,
    SigmaOut,
    TeamModelCurrentOut,
    TeamModelOut,
    TeamModelPut,
    WnMethodsOut,
)
from app.labs.fit_uncertainty import Z_95
from app.labs.identify import analytic_estimate, area_estimate
from app.labs.model_sim import simulate_integrator, simulate_model
from app.labs.models import ModelSource, TeamModel
from app.labs.run_data import LabRun, lab_run
from app.labs.validate import FloatArray
from app.runs import service as runs
from app.runs import storage
from app.runs.models import RunData
from app.users.models import User

DATA_FIELDS = {"u", "y_deg", "t_s", "ts_ms"}


def team_model_current(db: Session, *, user: User, team_id: int | None) -> TeamModelCurrentOut:
    """The caller's (or the named) team and its current model, either None when absent;
    ``Forbidden`` for a student naming another team, ``InvalidInput`` for an unknown team."""
    team = team_models.own_team(db, user=user, team_id=team_id)
    row = None if team is None else team_models.current(db, team_id=team)
    return TeamModelCurrentOut(team_id=team, model=None if row is None else team_model_out(row))


def team_model_out(row: TeamModel) -> TeamModelOut:
    """The API view of a saved team model."""
    plant = PlantValues(k=row.k, zeta=row.zeta, wn_rad_s=row.wn_rad_s, deadzone=row.deadzone)
    return TeamModelOut(
        id=row.id,
        team_id=row.team_id,
        plant=plant,
        source=row.source,
        source_run_id=row.source_run_id,
        residual_rms_deg=row.residual_rms_deg,
        sigma=row.sigma,
        note=row.note,
        created_by_id=row.created_by_id,
        created_at=row.created_at,
    )


def _stored_run(db: Session, *, user: User, run_id: int) -> tuple[LabRun, int | None]:
    """The visible run's u and y_deg as a ``LabRun``, and the run's team."""
    run = runs.get_visible(db, user=user, run_id=run_id)
    row = db.get(RunData, run.id)
    if row is None:
        raise InvalidInput(f"has no stored data yet (status {run.status})", field="run_id")
    columns = storage.unpack(row)
    names = list(row.columns)
    try:
        data = lab_run(
            u=columns[names.index("u")], y_deg=columns[names.index("y_deg")], ts_ms=run.ts_ms
        )
    except LabInputError as err:
        raise LabInputError("run_id", f"{err.field} {err.reason}") from err
    return data, run.team_id


def _uploaded(body: FitIn | FitOptions, samples: CsvSamples | None, ts_ms: int | None) -> LabRun:
    if samples is not None:
        return lab_run(u=samples.u, y_deg=samples.y_deg, ts_ms=ts_ms, t_s=samples.t_s)
    if not isinstance(body, FitIn) or body.u is None or body.y_deg is None:
        raise InvalidInput("give run_id, or the samples u and y_deg", field="run_id")
    return lab_run(u=body.u, y_deg=body.y_deg, ts_ms=body.ts_ms, t_s=body.t_s)


def _sigma(result: FitResult) -> SigmaOut:
    s = result.sigma
    return SigmaOut(
        k=wire.num(s.k),
        zeta=wire.num(s.zeta),
        wn_rad_s=wire.num(s.wn_rad_s),
        deadzone=wire.num(s.deadzone),
        lag_s=wire.num(s.lag_s),
        breakaway=wire.num(s.breakaway),
    )


def _interval(value: float, sigma: float | None) -> IntervalOut | None:
    if sigma is None:
        return None
    return IntervalOut(low=value - Z_95 * sigma, high=value + Z_95 * sigma)


def _intervals(result: FitResult) -> IntervalsOut:
    m, s = result.model, result.sigma
    return IntervalsOut(
        k=_interval(m.k, s.k),
        zeta=_interval(m.zeta, s.zeta),
        wn_rad_s=_interval(m.wn_rad_s, s.wn_rad_s),
        deadzone=_interval(m.deadzone, s.deadzone),
        lag_s=_interval(2.0 * m.zeta / m.wn_rad_s, s.lag_s),
    )


def _wn_methods(result: FitResult) -> WnMethodsOut:
    w = result.wn_methods
    if w is None:
        return WnMethodsOut(free_fit=None, zeta_fixed=None, lag=None, spread=None)
    return WnMethodsOut(free_fit=w.free_fit, zeta_fixed=w.zeta_fixed, lag=w.lag, spread=w.spread())


def _model_angles(run: LabRun, result: FitResult) -> FloatArray:
    if result.fitted_deg is not None:  # the friction model's curve, offset included
        return result.fitted_deg - result.offset_deg
    return simulate_model(run.u, run.ts_s, result.model)


def _estimates(
    run: LabRun, truncated: bool
) -> tuple[AreaOut | None, str | None, AnalyticOut | None, str | None]:
    area = analytic = None
    area_error = analytic_error = None
    try:
        found = area_estimate(run, truncated_encoder=truncated)
        area = AreaOut(k=found.k, deadzone=wire.num(found.deadzone), n_pulses=len(found.pulses))
    except LabInputError as err:
        area_error = str(err)
    try:
        est = analytic_estimate(run, truncated_encoder=truncated)
        analytic = AnalyticOut(
            k=est.k,
            zeta=est.zeta,
            wn_rad_s=est.wn_rad_s,
            deadzone=wire.num(est.deadzone),
            lag_s=est.lag_s,
        )
    except LabInputError as err:
        analytic_error = str(err)
    return area, area_error, analytic, analytic_error


def _series(run: LabRun, result: FitResult, integrator_k: float) -> FitSeriesOut:
    y = run.y_deg - run.y_deg[0]
    k_over_s = simulate_integrator(run.u, run.ts_s, integrator_k)
    model = _model_angles(run, result) + result.offset_deg
    stride = max(1, -(-len(y) // wire.MAX_POINTS))
    return FitSeriesOut(
        t_s=[float(v) for v in run.t_s[::stride]],
        u=[float(v) for v in run.u[::stride]],
        y_deg=[float(v) for v in y[::stride]],
        y_integrator_deg=[float(v) for v in k_over_s[::stride]],
        y_model_deg=[float(v) for v in model[::stride]],
        integrator_k=integrator_k,
        n_samples=len(y),
        stride=stride,
    )


def _save_team(db: Session, *, user: User, options: FitOptions, run_team: int | None) -> int:
    if options.team_id is None and user.is_staff and run_team is not None:
        return run_team
    return team_models.required_team(db, user=user, team_id=options.team_id)


@wire.quiet
def fit(
    db: Session,
    *,
    user: User,
    body: FitIn | FitOptions,
    samples: CsvSamples | None = None,
    ts_ms: int | None = None,
) -> FitOut:
    """Fit a stored run (``body.run_id``) or uploaded samples (JSON ``body`` or ``samples``
    from a CSV) and save the model when asked; raises ``InvalidInput`` naming the field."""
    run_id = body.run_id if isinstance(body, FitIn) else None
    if isinstance(body, FitIn) and run_id is not None and (body.u or body.y_deg or body.t_s):
        raise InvalidInput("give run_id or uploaded samples, not both", field="run_id")
    run_team = None
    if run_id is not None:
        run, run_team = _stored_run(db, user=user, run_id=run_id)
    else:
        run = _uploaded(body, samples, ts_ms)
    save_team = _save_team(db, user=user, options=body, run_team=run_team) if body.save else None
    try:
        result = fit_run(
            run,
            fit_deadzone=body.fit_deadzone,
            zeta=body.fixed_zeta,
            truncated_encoder=body.truncated_encoder,
            friction=body.model == "friction" or (body.model == "auto" and run_id is not None),
        )
    except LabInputError as err:
        field = "fixed_zeta" if err.field == "zeta" else err.field or ""
        if run_id is not None and field in DATA_FIELDS:
            raise LabInputError("run_id", f"{field} {err.reason}") from err
        raise LabInputError(field, err.reason) from err
    area, area_error, analytic, analytic_error = _estimates(run, body.truncated_encoder)
    sigma = _sigma(result)
    saved = None
    if save_team is not None:
        saved = team_models.save(
            db,
            team_id=save_team,
            user=user,
            model=result.model,
            source=ModelSource.FIT,
            source_run_id=run_id,
            residual_rms_deg=result.residual_rms_deg,
            sigma=sigma.model_dump(),
            note=body.note,
        )
    m = result.model
    return FitOut(
        run_id=run_id,
        ts_s=run.ts_s,
        n_samples=result.n_samples,
        k=m.k,
        zeta=m.zeta,
        wn_rad_s=m.wn_rad_s,
        deadzone=m.deadzone,
        plant=PlantValues(**asdict(m)),
        sigma=sigma,
        offset_deg=result.offset_deg,
        residual_rms_deg=result.residual_rms_deg,
        deadzone_fitted=result.deadzone_fitted,
        zeta_fixed=body.fixed_zeta is not None,
        area=area,
        area_error=area_error,
        analytic=analytic,
        analytic_error=analytic_error,
        series=_series(run, result, area.k if area is not None else m.k),
        saved_model=None if saved is None else team_model_out(saved),
        warnings=wire.warnings_out(result.warnings),
        model="friction" if result.friction else "linear",
        breakaway=result.breakaway,
        intervals=_intervals(result),
        wn_methods=_wn_methods(result),
    )


def put_team_model(db: Session, *, user: User, body: TeamModelPut) -> TeamModel:
    """Save ``body.plant`` as the team's current model (``source`` manual)."""
    team = team_models.required_team(db, user=user, team_id=body.team_id)
    if body.source_run_id is not None:
        runs.get_visible(db, user=user, run_id=body.source_run_id)
    return team_models.save(
        db,
        team_id=team,
        user=user,
        model=body.plant.to_model(),
        source=ModelSource.MANUAL,
        source_run_id=body.source_run_id,
        note=body.note,
    )
