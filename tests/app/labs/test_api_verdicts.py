"""Lab 3 verdicts say exactly which poles they checked (issue 15, item 6)."""

from __future__ import annotations

from typing import Any

import pytest

from tests.app.labs.api import strict_json
from tests.app.labs.conftest import LabsApi

SS = "/api/v1/designs/state-space"
POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0, "duration_s": 1.0}
ESTIMATOR = "(3 of the state feedback, 3 of the estimator)"
OUTPUT_ONLY = "the 3 closed-loop poles of the output feedback u = kp·(r − y) (K = 0, no estimator)"


@pytest.mark.parametrize(
    ("body", "n_poles", "verdict"),
    [
        (
            {"gamma": 10.0},
            6,
            f"stable: the 6 poles of the loop as compiled {ESTIMATOR} are inside the unit circle",
        ),
        (
            {"output_feedback_only": True},
            3,
            f"stable: {OUTPUT_ONLY} are inside the unit circle",
        ),
        (
            {"ts_ms": None, "gamma": 10.0},
            3,
            "stable: the 3 closed-loop poles of eq. 4 with the state measured (the estimator's "
            "poles, γ times the chosen ones, are stable for any γ > 0) are in the left half-plane",
        ),
        (
            {"ts_ms": None},
            3,
            "stable: the 3 closed-loop poles of eq. 4 with the state measured are in the left "
            "half-plane",
        ),
    ],
    ids=["estimator", "output-only", "continuous-estimator", "continuous-measured"],
)
def test_the_verdict_names_the_poles_it_lists(
    labs_api: LabsApi, body: dict[str, Any], n_poles: int, verdict: str
) -> None:
    """With no estimator the verdict does not speak of one; it counts the poles shown."""
    design = strict_json(labs_api.client.post(SS, json={**POLES, **body}, headers=labs_api.alice))
    assert len(design["closed_loop_poles"]) == n_poles
    assert design["verdict"] == verdict


def test_an_unstable_output_feedback_verdict(labs_api: LabsApi) -> None:
    """K = 0 with fast poles (kp beyond its critical value): which pole set failed, and where."""
    body = {**POLES, "zeta_cl": 0.7, "wn_cl_rad_s": 80.0, "p": 100.0, "output_feedback_only": True}
    design = strict_json(labs_api.client.post(SS, json=body, headers=labs_api.alice))
    assert design["verdict"].startswith(
        f"unstable: of {OUTPUT_ONLY}, one lies on or outside the unit circle."
    )
