"""Lab 3's worksheet checks K, kp and the gain margins against the team's own model (issue 15):
the Lab 3 page designs for it, so the honest answer is what the page shows for that model; the
paper's values (the template's ``expected``) apply while the team has no saved model."""

from __future__ import annotations

import math
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.labs.plant import PlantModel
from app.worksheets import truth
from app.worksheets.papers import PAPER_LABS
from app.worksheets.questions import NumberQuestion, questions_of
from tests.app.worksheets.support import Cast, open_lab, save, saved_model

LAB3 = questions_of(PAPER_LABS[3].sections)
FROM_MODEL = {
    key: q
    for key, q in LAB3.items()
    if isinstance(q, NumberQuestion) and q.truth is not None and q.truth.startswith("model.")
}
POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0}


def _value(key: str, model: PlantModel) -> float:
    """The truth of question ``key`` for ``model``."""
    quantity = FROM_MODEL[key].truth
    assert quantity is not None
    found = truth.quantity_value(quantity, model)
    assert found is not None
    return found


def test_every_model_dependent_lab3_number_has_a_team_model_truth() -> None:
    """kp, k2, kp at 10 ms and the three gain margins all follow the team's model."""
    assert set(FROM_MODEL) == {
        "kp_continuous",
        "k2_continuous",
        "kp_discrete",
        "gm_gamma10",
        "gm_gamma084",
        "gm_left_gamma084",
    }


@pytest.mark.parametrize("key", sorted(FROM_MODEL))
def test_the_papers_values_are_the_truths_of_the_papers_model(key: str) -> None:
    """The template's ``expected`` (used without a team model) is what the same computation
    gives for the paper's motor (k = 8.34, ζ = 1, ωn = 40)."""
    question = FROM_MODEL[key]
    assert question.expected is not None
    value = _value(key, PlantModel.paper())
    assert truth.number_is_close(value, question.expected, question), (key, value)


def test_a_margin_left_below_the_design_is_the_designs_times_the_factor() -> None:
    """On a model unlike the paper's (ζ = 0.7, ωn = 30) the margins differ from 2.97/2.30, and
    what is left on the motor is still the γ = 0.84 design's × 0.5."""
    model = PlantModel(9.0, 0.7, 30.0)
    slow, left = (_value(key, model) for key in ("gm_gamma084", "gm_left_gamma084"))
    assert not math.isclose(slow, 2.30, rel_tol=0.02)
    assert math.isclose(left, 0.5 * slow, rel_tol=1e-6)


def _feedback_on(client: TestClient, cast: Cast) -> None:
    templates = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    ).json()
    lab3 = next(t for t in templates if t["lab"] == 3)
    content = {k: lab3[k] for k in ("title", "intro", "due_minutes", "sections")}
    reply = client.put(
        f"/api/v1/worksheet-templates/{lab3['id']}",
        json={**content, "immediate_feedback": True},
        headers=cast["prof"],
    )
    assert reply.status_code == 200, reply.text


def _design(client: TestClient, headers: dict[str, str], gamma: float) -> Any:
    """The Lab 3 page's design for the team's model (plant null), Ts = 10 ms."""
    reply = client.post(
        "/api/v1/designs/state-space", json={**POLES, "gamma": gamma}, headers=headers
    )
    assert reply.status_code == 200, reply.text
    return reply.json()


def test_answers_are_checked_against_the_teams_model_once_it_has_one(
    client: TestClient, app: FastAPI, cast: Cast
) -> None:
    """Without a saved model the paper's kp 6.477 and GM 2.97 are right. With team A's model
    (k = 8.2, ζ = 1, ωn = 41) the page's own design for it gives other values: those are
    accepted, the paper's kp is not (GM does not depend on k: 2.97 stays within 2 %)."""
    _feedback_on(client, cast)
    ws = open_lab(client, cast["alice"], lab=3)
    paper = {"kp_discrete": 6.477, "gm_gamma10": 2.97, "kp_continuous": 7.194}
    first = save(client, cast["alice"], ws["id"], paper, base=0).json()
    assert all(first["answers"][k]["correct"] is True for k in paper), first["answers"]

    saved_model(app, team="A", username="alice")
    fast, slow = _design(client, cast["alice"], 10.0), _design(client, cast["alice"], 0.84)
    assert fast["plant"]["k"] == 8.2  # the page designed for the team's model
    again = save(client, cast["alice"], ws["id"], paper, base=first["revision"]).json()
    assert again["answers"]["kp_discrete"]["correct"] is False  # 6.477 is the paper's motor's
    assert again["answers"]["kp_continuous"]["correct"] is False
    honest = {
        "kp_discrete": fast["kp"],
        "gm_gamma10": fast["gain_margin"],
        "gm_gamma084": slow["gain_margin"],
        "gm_left_gamma084": 0.5 * slow["gain_margin"],
    }
    fixed = save(client, cast["alice"], ws["id"], honest, base=again["revision"]).json()
    assert all(fixed["answers"][k]["correct"] is True for k in honest), fixed["answers"]
