"""Design controllers compiled to the universal form, on one path for designs, runs and
simulations: a design submitted as a run executes exactly the matrices its design showed."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from app.labs.compile import compile_design, compile_pid
from app.labs.controller_schemas import PidControllerIn, PoleChoiceIn, StateSpaceControllerIn
from app.labs.errors import LabInputError, LabWarning
from app.labs.estimator import Estimator, design_estimator
from app.labs.plant import PlantModel
from app.labs.statespace import DiscreteDesign, PoleSpec, design_discrete
from hardware.control.spec import LtiController

API_FIELDS = {
    "zeta_bar": "zeta_cl",
    "wn_bar_rad_s": "wn_cl_rad_s",
    "p_rad_s": "p",
    "form": "estimator",
    "poles": "gamma",  # only the estimator places poles by Ackermann; γ sets them
}


@contextmanager
def api_fields(prefix: str = "") -> Iterator[None]:
    """Re-raise a ``LabInputError`` under the request's field name, ``prefix`` prepended."""
    try:
        yield
    except LabInputError as err:
        name = err.field or ""
        raise LabInputError(prefix + API_FIELDS.get(name, name), err.reason) from err


@dataclass(frozen=True)
class StateSpaceDesign:
    """Eq. 6 (K = 0 for output feedback only), its estimator if any, the compiled controller."""

    design: DiscreteDesign
    estimator: Estimator | None
    controller: LtiController
    warnings: tuple[LabWarning, ...]


def design_state_space(
    choice: PoleChoiceIn, model: PlantModel, ts_ms: int, prefix: str = ""
) -> StateSpaceDesign:
    """Eq. 6 for ``choice`` at ``ts_ms``, with the estimator γ times faster; raises
    ``LabInputError`` under the request's field names (``prefix`` + ``gamma``, …)."""
    with api_fields(prefix):
        poles = PoleSpec(choice.zeta_cl, choice.wn_cl_rad_s, choice.p)
        design = design_discrete(model, poles, ts_ms)
        advice = poles_advice(poles, design.plant.ts_s)
        if choice.output_feedback_only:
            design = design.output_feedback_only()
            return StateSpaceDesign(design, None, compile_design(design, None), advice)
        if choice.gamma is None:
            raise LabInputError("gamma", "is required for state feedback with an estimator")
        estimator = design_estimator(design, gamma=choice.gamma, form=choice.estimator)
        controller = compile_design(design, estimator)
    return StateSpaceDesign(design, estimator, controller, advice + estimator.warnings)


def poles_advice(poles: PoleSpec, ts_s: float) -> tuple[LabWarning, ...]:
    """A warning when the controller's own poles lie beyond Nyquist (they alias when mapped)."""
    fastest = float(np.max(np.abs(poles.s_poles().imag)))
    nyquist = math.pi / ts_s
    if fastest <= nyquist:
        return ()
    return (
        LabWarning(
            "poles_beyond_nyquist",
            f"The desired poles have |Im s| = {fastest:.0f} rad/s > π/Ts = {nyquist:.0f} rad/s: "
            "z = e^(s·Ts) aliases them. Lower ω̄n or the sample period.",
        ),
    )


def compile_controller(
    controller: PidControllerIn | StateSpaceControllerIn,
    *,
    ts_ms: int,
    default_plant: PlantModel,
    prefix: str = "controller.",
) -> LtiController:
    """The universal controller of a design at the run's ``ts_ms``; a state-space design uses
    its own ``plant`` or ``default_plant``. Raises ``LabInputError`` naming ``prefix`` + field."""
    if isinstance(controller, PidControllerIn):
        with api_fields(prefix):
            return compile_pid(controller.gains(), ts_ms)
    model = controller.plant.to_model() if controller.plant else default_plant
    return design_state_space(controller, model, ts_ms, prefix).controller
