"""Lab 3's truths for the team's model: what the Lab 3 page computes when it designs for it.

The Lab 3 worksheet has the student design for their own saved model (the page's default plant)
with the paper's poles (ζ̄, ω̄n, p) = (0.5, 40, 60): eq. 4 (continuous) and eq. 6 at Ts = 10 ms,
the estimator γ times faster. K, kp and the gain margins then depend on that model; the paper's
values (kp 7.19, k2 2400, kp 6.48 at 10 ms, gain margins 2.97 and 2.30) are those of its model
(k = 8.34, ζ = 1, ωn = 40). The functions are the page's own (app/labs/statespace.py,
app/labs/controllers.py, the margins of the loop cut at y that ``POST /designs/state-space``
reports).
"""

from __future__ import annotations

import math

from app.labs.compile import loop_margins
from app.labs.controller_schemas import PoleChoiceIn
from app.labs.controllers import design_state_space
from app.labs.plant import PlantModel
from app.labs.statespace import PoleSpec, design_continuous, design_discrete

POLES = (0.5, 40.0, 60.0)
"""The worksheet's (ζ̄, ω̄n [rad/s], p [rad/s]) (the paper's, the page's defaults)."""
TS_MS = 10
"""The worksheet's sample period [ms]."""
MISTUNE = 0.5
"""The γ experiment's factor on the model's k (the page's default)."""


def _spec() -> PoleSpec:
    return PoleSpec(*POLES)


def kp_continuous(model: PlantModel) -> float:
    """kp of eq. 4 for ``model``: α₃/(k·ωn²)."""
    return design_continuous(model, _spec()).kp


def k2_continuous(model: PlantModel) -> float:
    """The second entry of eq. 4's K for ``model``: α₂ − ωn²."""
    return float(design_continuous(model, _spec()).K[0, 1])


def kp_discrete(model: PlantModel) -> float:
    """kp of eq. 6 for ``model`` at Ts = 10 ms (zoh)."""
    return design_discrete(model, _spec(), TS_MS).kp


def gain_margin(model: PlantModel, gamma: float, *, factor: float = 1.0) -> float | None:
    """The gain margin of the loop cut at y (estimator included) of the γ design at 10 ms for
    ``model`` with its k times ``factor``: the design's own margin for factor 1; for another
    factor what is left of it on the motor, the design's margin × factor (K, kp and L scale
    with 1/k), as the Lab 3 page prints it. None when the design has no finite margin."""
    zeta, wn, p = POLES
    choice = PoleChoiceIn(zeta_cl=zeta, wn_cl_rad_s=wn, p=p, gamma=gamma)
    wrong = PlantModel(model.k * factor, model.zeta, model.wn_rad_s, model.deadzone)
    controller = design_state_space(choice, wrong, TS_MS).controller
    # The design's margin on its own model, times the factor: what the page prints (a margin
    # left below 1, an unstable loop on the motor, has no margin of its own to compute).
    found = loop_margins(controller, wrong.zoh(TS_MS)).gain_margin
    return found * factor if math.isfinite(found) else None
