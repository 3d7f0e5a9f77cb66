"""What speeds grading and attaching up: the points the automatic checks suggest, runs in words
with their station, and the runs an evidence question asks for."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.testclient import TestClient

from tests.app.worksheets.support import WORKSHEETS, Cast, open_lab, save, stored_run
from tests.support.factories import Lab


def _submitted(client: TestClient, cast: Cast, answers: dict[str, object]) -> int:
    ws = open_lab(client, cast["alice"])
    assert save(client, cast["alice"], ws["id"], answers, base=0).status_code == 200
    assert client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["bob"]).status_code == 200
    return int(ws["id"])


def test_staff_see_the_checks_suggested_points(client: TestClient, cast: Cast) -> None:
    """Full points for a right number, none for a wrong choice or a blank; free text is left
    out; the team sees no suggestion."""
    answers = {"k": 8.3, "output_shape": "settles", "why_integrator": "it integrates"}
    ws_id = _submitted(client, cast, answers)
    staff = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["ta"]).json()
    suggested = staff["suggested_points"]
    assert suggested["k"] == 1.0 and suggested["output_shape"] == 0.0
    assert suggested["zeta"] == 0.0 and suggested["why_refine"] == 0.0  # unanswered
    assert "why_integrator" not in suggested  # the grader's call
    team = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["alice"]).json()
    assert team["suggested_points"] == {}


def test_evidence_runs_come_in_words_with_their_station(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """The pickers' runs say their input, controller, length and station."""
    run_id = stored_run(client, app, lab, cast["alice"])
    ws = open_lab(client, cast["alice"])
    evidence = client.get(f"{WORKSHEETS}/{ws['id']}/evidence", headers=cast["alice"]).json()
    [run] = [r for r in evidence["runs"] if r["id"] == run_id]
    assert run["summary"] == "pulse 20 (2.5 s on, period 5 s) · open loop · 10 s at Ts 10 ms"
    assert run["station"] == "S01"
    assert (run["reference"], run["controller"]) == ("pulse", "open_loop")


def test_lab1_asks_for_a_pulse_in_open_loop(client: TestClient, cast: Cast) -> None:
    """The paper's Lab 1 form names the runs that fit its evidence questions; an unknown kind
    is a 422 naming the field."""
    ws = open_lab(client, cast["alice"])
    questions = {q["key"]: q for s in ws["sections"] for q in s["questions"]}
    for key in ("pulse_run", "pulse_plot"):
        assert questions[key]["reference_kinds"] == ["pulse"]
        assert questions[key]["controller_kinds"] == ["open_loop"]
    [lab1] = [
        t
        for t in client.get(
            f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
        ).json()
        if t["lab"] == 1
    ]
    content = {k: lab1[k] for k in ("title", "intro", "due_minutes", "immediate_feedback")}
    sections = lab1["sections"]
    bad = {**sections[0]["questions"][0], "controller_kinds": ["magic"]}
    body = {**content, "sections": [{**sections[0], "questions": [bad]}, *sections[1:]]}
    reply = client.put(f"/api/v1/worksheet-templates/{lab1['id']}", json=body, headers=cast["prof"])
    assert reply.status_code == 422
    loc = reply.json()["detail"][0]["loc"]
    assert loc[:5] == ["body", "sections", 0, "questions", 0] and "controller_kinds" in loc
