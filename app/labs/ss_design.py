"""``POST /api/v1/designs/state-space``: a Lab 3 design (eq. 6, or eq. 4 when continuous).

Margins are those of the loop cut at the measurement y with the estimator in it, in both: the
compiled controller with the zoh plant (discrete), the continuous estimator with the same
γ-times-faster poles with the plant (continuous). The step figures (overshoot, rise, settling)
are those of the linear loop's unit step: no rounding, saturation or quantization.
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np
from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.labs import controllers, service, team_models, wire
from app.labs.analysis import is_stable, margins
from app.labs.compile import measurement_loop
from app.labs.continuous import respond
from app.labs.controllers import api_fields
from app.labs.errors import LabWarning
from app.labs.saturation import linear_closed_loop
from app.labs.schemas import StateSpaceDesignIn, StateSpaceDesignOut
from app.labs.statespace import PoleSpec, acker, continuous_measurement_loop, design_continuous
from app.labs.step_figures import StepFigures, continuous_step_figures, discrete_step_figures
from app.labs.team_models import ResolvedPlant
from app.users.models import User


def _checked(discrete: bool, n_poles: int, *, estimator: bool, output_only: bool) -> str:
    """Which poles the verdict checked, in words that match the pole list shown."""
    if output_only:
        return (
            f"the {n_poles} closed-loop poles of the output feedback u = kp·(r − y) "
            "(K = 0, no estimator)"
        )
    if discrete:
        return (
            f"the {n_poles} poles of the loop as compiled ({n_poles - 3} of the state feedback, "
            f"3 of the estimator)"
            if estimator
            else f"the {n_poles} poles of the loop as compiled"
        )
    which = f"the {n_poles} closed-loop poles of eq. 4 with the state measured"
    if estimator:
        return which + " (the estimator's poles, γ times the chosen ones, are stable for any γ > 0)"
    return which


def _verdict(
    stable: bool, discrete: bool, n_poles: int, *, estimator: bool, output_only: bool
) -> str:
    checked = _checked(discrete, n_poles, estimator=estimator, output_only=output_only)
    if stable:
        where = "inside the unit circle" if discrete else "in the left half-plane"
        return f"stable: {checked} are {where}"
    return (
        f"unstable: of {checked}, one lies "
        + ("on or outside the unit circle" if discrete else "on or right of the imaginary axis")
        + ". The prediction shows it; on a station the run's limits contain it."
    )


def _figures(found: StepFigures | None) -> dict[str, float | None]:
    """The step figures as response fields (all null when there are none)."""
    if found is None:
        return {"overshoot_pct": None, "rise_s": None, "settling_s": None}
    return {
        "overshoot_pct": wire.num(found.overshoot_pct),
        "rise_s": wire.num(found.rise_s),
        "settling_s": wire.num(found.settling_s),
    }


def _common(plant: ResolvedPlant, body: StateSpaceDesignIn) -> dict[str, Any]:
    f, g, h = plant.model.realization()
    return {
        "plant": service.plant_out(plant),
        "ts_ms": body.ts_ms,
        "zeta_cl": body.zeta_cl,
        "wn_cl_rad_s": body.wn_cl_rad_s,
        "p": body.p,
        "output_feedback_only": body.output_feedback_only,
        "F": wire.matrix(f, "plant"),
        "G": wire.matrix(g, "plant"),
        "H_continuous": wire.matrix(h, "plant"),
    }


def _discrete(plant: ResolvedPlant, body: StateSpaceDesignIn, ts_ms: int) -> StateSpaceDesignOut:
    found = controllers.design_state_space(body, plant.model, ts_ms)
    design, estimator, controller = found.design, found.estimator, found.controller
    dp = design.plant
    loop = measurement_loop(controller, dp)
    closed = linear_closed_loop(controller, dp)
    poles = np.asarray(np.linalg.eigvals(closed[0]), dtype=np.complex128)
    stable = is_stable(poles, True)
    margins_found, notes = wire.guarded_margins(lambda: margins(loop, stable=stable))
    figures = discrete_step_figures(*closed, 0.0, dp.ts_s) if stable else None
    spec = service.run_spec(
        ts_ms=ts_ms,
        duration_s=body.duration_s,
        reference=service.reference_dict(body.reference, service.STEP),
        controller=controller,
        limits=body.limits,
    )
    prediction, advice = service.predicted(spec, plant, model=body.model, seed=body.seed)
    est_fields: dict[str, Any] = {
        "gamma": None,
        "estimator": "none",
        "L": None,
        "Lp": None,
        "Lc": None,
        "estimator_poles_s": None,
        "estimator_poles_z": None,
    }
    if estimator is not None:
        est_fields = {
            "gamma": estimator.gamma,
            "estimator": estimator.form,
            "L": wire.matrix(estimator.L, "gamma"),
            "Lp": wire.matrix(estimator.Lp, "gamma"),
            "Lc": wire.matrix(estimator.Lc, "gamma"),
            "estimator_poles_s": wire.pairs(estimator.s_poles),
            "estimator_poles_z": wire.pairs(estimator.z_poles),
        }
    verdict = _verdict(
        stable,
        True,
        len(poles),
        estimator=estimator is not None,
        output_only=body.output_feedback_only,
    )
    unstable = [] if stable else [LabWarning("unstable", verdict)]
    return StateSpaceDesignOut(
        **_common(plant, body),
        **est_fields,
        **margins_found.model_dump(),
        H=wire.matrix(dp.H, "ts_ms"),
        alpha=None,
        a=wire.vector(dp.a, "ts_ms"),
        b=wire.vector(dp.b, "ts_ms"),
        Phi=wire.matrix(dp.Phi, "ts_ms"),
        Gamma=wire.matrix(dp.Gamma, "ts_ms"),
        beta=wire.vector(design.beta, "ts_ms"),
        K=wire.matrix(design.K, "ts_ms"),
        kp=design.kp,
        k_total=wire.matrix(design.k_total, "ts_ms"),
        desired_poles_s=wire.pairs(design.poles.s_poles()),
        desired_poles_z=wire.pairs(design.z_poles),
        closed_loop_poles=wire.pairs(poles),
        pole_plane="z",
        stable=stable,
        verdict=verdict,
        **_figures(figures),
        controller=service.controller_out(controller),
        prediction=prediction,
        warnings=wire.warnings_out([*found.warnings, *unstable, *notes, *advice]),
    )


def _continuous(plant: ResolvedPlant, body: StateSpaceDesignIn) -> StateSpaceDesignOut:
    model = plant.model
    with api_fields():
        poles = PoleSpec(body.zeta_cl, body.wn_cl_rad_s, body.p)
        design = design_continuous(model, poles)
    f, g, h = model.realization()
    k = np.zeros((1, 3)) if body.output_feedback_only else design.K
    k_total = k + design.kp * h
    a_cl = f - g @ k_total
    closed = np.asarray(np.linalg.eigvals(a_cl), dtype=np.complex128)
    stable = is_stable(closed, False)
    response = respond(
        control.ss(a_cl, g * design.kp, h, 0),
        control.ss(a_cl, g * design.kp, -k_total, design.kp),
        reference=service.reference_of(body.reference, service.STEP),
        duration_s=body.duration_s,
        limits=service.limits_of(body.limits),
    )
    no_estimator = body.gamma is None or body.output_feedback_only
    est_poles = None if no_estimator else poles.s_poles() * (body.gamma or 1.0)
    gain = None
    if est_poles is not None:
        with api_fields():
            gain = acker(f.T, h.T, est_poles).T
    loop = continuous_measurement_loop(model, k, design.kp, gain)
    margins_found, notes = wire.guarded_margins(lambda: margins(loop, stable=stable))
    figures = continuous_step_figures(a_cl, g * design.kp, h) if stable else None
    verdict = _verdict(
        stable,
        False,
        len(closed),
        estimator=est_poles is not None,
        output_only=body.output_feedback_only,
    )
    unstable = [] if stable else [LabWarning("unstable", verdict)]
    prediction = wire.continuous_prediction(response, u_max=body.limits.u_max)
    return StateSpaceDesignOut(
        **_common(plant, body),
        **margins_found.model_dump(),
        gamma=None if est_poles is None else body.gamma,
        estimator="none" if est_poles is None else body.estimator,
        H=wire.matrix(h, "plant"),
        alpha=wire.vector(design.alpha, "p"),
        a=[2.0 * model.zeta * model.wn_rad_s, model.wn_rad_s**2, 0.0],
        b=[model.k * model.wn_rad_s**2],
        Phi=None,
        Gamma=None,
        beta=None,
        K=wire.matrix(k, "p"),
        kp=design.kp,
        k_total=wire.matrix(k_total, "p"),
        L=None if gain is None else wire.matrix(gain, "gamma"),
        Lp=None,
        Lc=None,
        desired_poles_s=wire.pairs(design.poles),
        desired_poles_z=None,
        estimator_poles_s=None if est_poles is None else wire.pairs(est_poles),
        estimator_poles_z=None,
        closed_loop_poles=wire.pairs(closed),
        pole_plane="s",
        stable=stable,
        verdict=verdict,
        **_figures(figures),
        controller=None,
        prediction=prediction,
        warnings=wire.warnings_out([*unstable, *notes, *wire.saturation_advice(prediction)]),
    )


@wire.quiet
def design_state_space(
    db: Session, *, user: User, body: StateSpaceDesignIn, settings: Settings
) -> StateSpaceDesignOut:
    """Eq. 6 with its estimator (or eq. 4 when ``ts_ms`` is null), compiled and predicted;
    raises ``InvalidInput`` naming the field."""
    service.check_duration(body.duration_s, body.ts_ms, settings)
    plant = team_models.resolve(db, user=user, given=body.plant, team_id=body.team_id)
    if body.ts_ms is None:
        return _continuous(plant, body)
    return _discrete(plant, body, body.ts_ms)
