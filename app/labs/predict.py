"""Predicted responses: a run spec executed, with station semantics, against a model plant.

:func:`predict` runs ``hardware.sim.loop.simulate`` (the universal runtime, the single
definition of an experiment's semantics) against either

- the faithful simulated motor (:class:`hardware.sim.plant.NxtPlant`: friction, backlash,
  battery sag) whose identified gain is the model's k (its core gain is steeper by the friction,
  :func:`hardware.sim.plant.params_for_model`) and whose ωn is the model's; the paper's model
  gives exactly the nominal station. It is critically damped and models friction rather
  than a dead zone, so a model's ζ ≠ 1 or dead zone is not used (a warning says so); ``seed``
  draws the per-station spread of ``hardware.sim.plant.spread_params`` around those values;
- or the model itself (:class:`app.labs.linear_plant.LinearPlant`: exact zero-order hold, the
  model's dead zone, encoder truncation, power saturated at 100).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from app.labs.errors import LabWarning
from app.labs.linear_plant import LinearPlant
from app.labs.plant import PlantModel
from hardware.control.runtime import RunResult
from hardware.control.spec import RunSpec
from hardware.sim.loop import Plant, simulate
from hardware.sim.plant import NxtPlant, params_for_model


@dataclass(frozen=True)
class Prediction:
    """The simulated run (columns ``t_s, r, y_deg, u``), which plant ran it, and advice."""

    result: RunResult
    plant: Literal["faithful", "model"]
    warnings: tuple[LabWarning, ...]


def predict(
    spec: RunSpec, model: PlantModel, *, faithful: bool, seed: int | None = None
) -> Prediction:
    """Run ``spec`` (already validated) against the faithful plant or the model plant.

    ``seed`` applies to the faithful plant only (None: exactly the model's k and ωn).
    """
    if not faithful:
        return Prediction(simulate(spec, LinearPlant(model)), "model", ())
    base = params_for_model(model.k, model.wn_rad_s)
    plant: Plant = NxtPlant(base) if seed is None else NxtPlant.from_seed(seed, base)
    return Prediction(simulate(spec, plant), "faithful", _faithful_advice(model))


def _faithful_advice(model: PlantModel) -> tuple[LabWarning, ...]:
    warnings = []
    if model.zeta != 1.0:
        warnings.append(
            LabWarning(
                "faithful_plant_critically_damped",
                f"The faithful plant is critically damped: ζ = {model.zeta:.3g} is not used.",
            )
        )
    if model.deadzone != 0.0:
        warnings.append(
            LabWarning(
                "faithful_plant_has_friction",
                "The faithful plant models stick-slip friction instead of a dead zone: "
                f"the dead zone of {model.deadzone:.3g} units is not used.",
            )
        )
    return tuple(warnings)
