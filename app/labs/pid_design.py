"""``POST /api/v1/designs/pid``: a Lab 2 design's facts, controller and predicted responses."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.labs import service, team_models, wire
from app.labs.analysis import RootLocus, bode, margins, root_locus
from app.labs.compile import compile_pid
from app.labs.continuous import is_proper, respond
from app.labs.controllers import api_fields
from app.labs.critical import CriticalGain, critical_gain, stability
from app.labs.errors import LabWarning
from app.labs.pid import (
    PidGains,
    PlantMethod,
    controller_polys,
    derivative_filter,
    loop_tf,
    pid_advice,
    plant_polys,
)
from app.labs.pid_notes import pid_notes
from app.labs.pid_response import ramp_error_per_slope
from app.labs.plant import PlantModel
from app.labs.schemas import (
    BodeOut,
    CompareOut,
    ContinuousOut,
    PidDesignIn,
    PidDesignOut,
    PredictionOut,
    RootLocusOut,
    StabilityOut,
)
from app.labs.team_models import ResolvedPlant
from app.labs.validate import ComplexArray, FloatArray, polyadd, polymul
from app.users.models import User

LOCUS_POINTS = 101


def _stability(
    model: PlantModel, gains: PidGains, ts_ms: int | None, method: PlantMethod
) -> tuple[StabilityOut, list[LabWarning]]:
    facts = stability(model, gains, ts_ms, method)
    kp_crit = critical_gain(model, vary="kp", gains=gains, ts_ms=ts_ms, plant_method=method)
    ki_crit = critical_gain(model, vary="ki", gains=gains, ts_ms=ts_ms, plant_method=method)
    out = StabilityOut(
        stable=facts.stable,
        verdict=_verdict(facts.stable, ts_ms is not None, facts.slowest_s, kp_crit),
        closed_loop_poles=wire.pairs(facts.poles),
        pole_plane="z" if ts_ms is not None else "s",
        slowest_pole_s=wire.pair(facts.slowest_s),
        kp_critical=wire.num(kp_crit.value),
        kp_stable_min=wire.num(kp_crit.lower),
        kp_critical_omega_rad_s=wire.num(kp_crit.omega_rad_s),
        kp_critical_reason=kp_crit.reason or None,
        ki_critical=wire.num(ki_crit.value),
        ki_critical_omega_rad_s=wire.num(ki_crit.omega_rad_s),
        ki_critical_reason=ki_crit.reason or None,
        ramp_error_per_slope=wire.num(ramp_error_per_slope(model, gains, ts_ms)),
    )
    advice = [*kp_crit.warnings, *ki_crit.warnings]
    if not facts.stable:
        advice.append(LabWarning("unstable", out.verdict))
    return out, advice


def _verdict(stable: bool, discrete: bool, slowest: complex, kp_crit: CriticalGain) -> str:
    if stable:
        return f"stable: the slowest closed-loop pole is at s = {wire.pole_text(slowest)} rad/s"
    where = "on or outside the unit circle" if discrete else "on the imaginary axis or right of it"
    return (
        f"unstable: a closed-loop pole lies {where}{_kp_range(kp_crit)}. The prediction shows "
        "the instability; on a station the run's limits contain it."
    )


def _kp_range(kp_crit: CriticalGain) -> str:
    """Where kp would make the loop stable at its other gains, as a parenthesis for the verdict
    (stable only for 0.28504 < kp < 6.72 at this ki, kd); empty when no kp would."""
    lower, upper = kp_crit.lower, kp_crit.value
    if upper is not None:
        return f" (stable only for {lower or 0:.5g} < kp < {upper:.5g} at this ki, kd)"
    if lower is not None:
        return f" (stable only for kp > {lower:.5g} at this ki, kd)"
    return ""


def _root_locus(
    model: PlantModel, gains: PidGains, ts_ms: int | None, method: PlantMethod, kp_crit: float
) -> RootLocusOut:
    """Poles of P0 + kp·P1 as kp varies, ki and kd held (the plane of ``ts_ms``)."""
    num_g, den_g = plant_polys(model, ts_ms, method)
    base = replace(gains, kp=0.0)
    polys = controller_polys(base, ts_ms)
    p0 = polyadd(polymul(polys.den, den_g), polymul(polys.numerator(base), num_g))
    p1 = polymul(polys.parts["kp"], num_g)
    upper = max(2.0 * kp_crit, 2.0 * abs(gains.kp), 1.0)
    grid = np.union1d(np.linspace(min(0.0, gains.kp), upper, LOCUS_POINTS), [gains.kp])
    dt = 0 if ts_ms is None else ts_ms / 1000.0
    try:
        locus = root_locus(control.tf(p1, p0, dt), grid)
    except (np.linalg.LinAlgError, ValueError):
        roots = (np.asarray(np.roots(p), dtype=np.complex128) for p in (p0, p1))
        locus = RootLocus(grid, _loci(p0, p1, grid), *roots)
    return RootLocusOut(
        vary="kp",
        plane="z" if ts_ms is not None else "s",
        gains=[float(g) for g in locus.gains],
        loci=[wire.pairs(row) for row in locus.loci],
        open_loop_poles=wire.pairs(locus.poles),
        zeros=wire.pairs(locus.zeros),
    )


def _loci(p0: FloatArray, p1: FloatArray, grid: FloatArray) -> ComplexArray:
    """The locus by brute force (python-control refuses some degenerate loops)."""
    rows = [np.roots(polyadd(p0, g * p1)) for g in grid]
    width = max(len(r) for r in rows)
    padded = [np.pad(r.astype(complex), (0, width - len(r)), constant_values=np.nan) for r in rows]
    return np.array(padded, dtype=np.complex128)


def _bode(loop: control.TransferFunction) -> BodeOut:
    data = bode(loop)
    db = 20.0 * np.log10(data.magnitude)
    return BodeOut(
        omega_rad_s=[float(w) for w in data.omega_rad_s],
        magnitude=wire.values(data.magnitude),
        magnitude_db=wire.values(db),
        phase_deg=wire.values(data.phase_deg),
    )


def _continuous_response(model: PlantModel, gains: PidGains, body: PidDesignIn) -> PredictionOut:
    """The continuous loop's response; u only when r → u is proper (a filtered derivative)."""
    num_g, den_g = plant_polys(model)
    polys = controller_polys(gains)
    num_c = polys.numerator(gains)
    den_cl = polyadd(polymul(polys.den, den_g), polymul(num_c, num_g))
    to_y = control.tf(polymul(num_c, num_g), den_cl)
    to_u = control.tf(polymul(num_c, den_g), den_cl)
    response = respond(
        to_y,
        to_u if is_proper(to_u) else None,
        reference=service.reference_of(body.reference, service.RAMP),
        duration_s=body.duration_s,
        limits=service.limits_of(body.limits),
    )
    return wire.continuous_prediction(response, u_max=body.limits.u_max)


def _discrete_response(
    plant: ResolvedPlant, gains: PidGains, body: PidDesignIn, ts_ms: int
) -> tuple[PredictionOut, tuple[LabWarning, ...]]:
    spec = service.run_spec(
        ts_ms=ts_ms,
        duration_s=body.duration_s,
        reference=service.reference_dict(body.reference, service.RAMP),
        controller=compile_pid(gains, ts_ms),
        limits=body.limits,
    )
    return service.predicted(spec, plant, model=body.model, seed=body.seed)


def _response(
    plant: ResolvedPlant, gains: PidGains, body: PidDesignIn
) -> tuple[PredictionOut, tuple[LabWarning, ...]]:
    if body.ts_ms is None:
        out = _continuous_response(plant.model, gains, body)
        return out, tuple(wire.saturation_advice(out))
    return _discrete_response(plant, gains, body, body.ts_ms)


def _continuous(model: PlantModel, gains: PidGains, body: PidDesignIn) -> ContinuousOut:
    facts, _ = _stability(model, gains, None, "zoh")
    loop = loop_tf(model, gains)
    found, _notes = wire.guarded_margins(lambda: margins(loop, stable=facts.stable))
    prediction = _continuous_response(model, gains, body)
    return ContinuousOut(**facts.model_dump(), **found.model_dump(), prediction=prediction)


def _compare(
    plant: ResolvedPlant, body: PidDesignIn, index: int
) -> tuple[CompareOut, tuple[LabWarning, ...]]:
    with api_fields(f"compare.{index}."):
        gains = body.compare[index].gains()
    prediction, found = _response(plant, gains, body)
    which = f"Compared design kp = {gains.kp:g}, ki = {gains.ki:g}, kd = {gains.kd:g}: "
    advice = tuple(
        replace(w, message=which + w.message) if w.code == "saturation" else w for w in found
    )
    continuous = None
    wanted = body.compare_continuous and "compare.continuous" not in body.omit
    if wanted and body.ts_ms is not None:
        continuous = _continuous_response(plant.model, gains, body)
    out = CompareOut(
        kp=gains.kp,
        ki=gains.ki,
        kd=gains.kd,
        filter_rad_s=gains.filter_rad_s,
        stable=stability(plant.model, gains, body.ts_ms, body.plant_method).stable,
        ramp_error_per_slope=wire.num(ramp_error_per_slope(plant.model, gains, body.ts_ms)),
        prediction=prediction,
        continuous=continuous,
    )
    return out, advice


@wire.quiet
def design_pid(db: Session, *, user: User, body: PidDesignIn, settings: Settings) -> PidDesignOut:
    """Analyse, compile and predict a PID design; raises ``InvalidInput`` naming the field."""
    service.check_duration(body.duration_s, body.ts_ms, settings)
    plant = team_models.resolve(db, user=user, given=body.plant, team_id=body.team_id)
    model, ts_ms, method = plant.model, body.ts_ms, body.plant_method
    with api_fields():
        gains = body.gains()
    facts, advice = _stability(model, gains, ts_ms, method)
    loop = loop_tf(model, gains, ts_ms, method)
    found, notes = wire.guarded_margins(lambda: margins(loop, stable=facts.stable))
    prediction, predict_advice = _response(plant, gains, body)
    compared = [_compare(plant, body, i) for i in range(len(body.compare))]
    continuous = None
    if body.compare_continuous and ts_ms is not None:
        continuous = _continuous(model, gains, body)
    if ts_ms is not None:
        advice.extend(pid_advice(gains, ts_ms))
    warnings = [*advice, *notes, *predict_advice, *(w for _, ws in compared for w in ws)]
    return PidDesignOut(
        **facts.model_dump(),
        **found.model_dump(),
        plant=service.plant_out(plant),
        ts_ms=ts_ms,
        plant_method=method,
        kp=gains.kp,
        ki=gains.ki,
        kd=gains.kd,
        filter_rad_s=_filter(gains, ts_ms),
        controller=None if ts_ms is None else service.controller_out(compile_pid(gains, ts_ms)),
        root_locus=_root_locus(model, gains, ts_ms, method, facts.kp_critical or 0.0)
        if "root_locus" not in body.omit
        else None,
        bode=_bode(loop) if "bode" not in body.omit else None,
        prediction=prediction,
        continuous=continuous,
        compare=[c for c, _ in compared],
        warnings=wire.warnings_out(warnings),
        notes=wire.warnings_out(_notes(gains, facts.stable, [c for c, _ in compared], ts_ms)),
    )


def _notes(
    gains: PidGains, stable: bool, compared: list[CompareOut], ts_ms: int | None
) -> list[LabWarning]:
    """How the design looks on the motor (app/labs/pid_notes.py)."""
    sets = [
        (gains.kp, gains.ki, gains.kd, stable),
        *((c.kp, c.ki, c.kd, c.stable) for c in compared),
    ]
    unstable = [f"kp {kp:g}, ki {ki:g}, kd {kd:g}" for kp, ki, kd, ok in sets if not ok]
    return pid_notes(unstable=unstable, discrete=ts_ms is not None)


def _filter(gains: PidGains, ts_ms: int | None) -> float | None:
    if gains.kd == 0.0:
        return gains.filter_rad_s
    return gains.filter_rad_s if ts_ms is None else derivative_filter(gains, ts_ms)
