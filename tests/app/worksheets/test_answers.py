"""Opening, saving, checking and submitting a worksheet; bad answers get a 422 naming them."""

from __future__ import annotations

from datetime import timedelta
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.core.db import utcnow
from app.services import services_of
from app.stations.models import StationCalibration
from app.worksheets.models import Worksheet
from tests.app.worksheets.support import (
    WORKSHEETS,
    Cast,
    error_field,
    open_lab,
    save,
    saved_model,
    stored_run,
)
from tests.support.factories import Lab


def test_partners_open_one_worksheet_from_the_papers_form(client: TestClient, cast: Cast) -> None:
    """The first open creates the team's Lab 1 worksheet (201); the partner gets the same (200)."""
    first = client.post(WORKSHEETS, json={"lab": 1}, headers=cast["alice"])
    assert first.status_code == 201, first.text
    again = client.post(WORKSHEETS, json={"lab": 1}, headers=cast["bob"])
    assert again.status_code == 200
    ws = first.json()
    assert again.json()["id"] == ws["id"]
    assert [s["kind"] for s in ws["sections"]] == ["instruction", "observation", "conclusion"]
    assert ws["sections"][0]["steps"][0].startswith("On the Lab 1 page apply the pulse")
    k = next(q for s in ws["sections"] for q in s["questions"] if q["key"] == "k")
    assert k["unit"] == "°/s per power unit" and "expected" not in k  # not given away
    assert ws["status"] == "open" and ws["revision"] == 0 and ws["can_edit"] is True
    due_in = (ws["due_at"], ws["opened_at"])
    assert due_in[0] > due_in[1]


def test_saved_answers_come_back_with_their_author(client: TestClient, cast: Cast) -> None:
    """A save stores each answer under its question with the new revision and who wrote it."""
    ws = open_lab(client, cast["alice"])
    reply = save(client, cast["alice"], ws["id"], {"k": 8.3, "why_integrator": "ramp"}, base=0)
    assert reply.status_code == 200, reply.text
    body = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["bob"]).json()
    assert body["revision"] == 1
    assert body["answers"]["k"]["value"] == 8.3
    assert body["answers"]["k"]["updated_by"] == "alice"
    assert body["answers"]["why_integrator"]["value"] == "ramp"
    assert body["answers"]["k"]["correct"] is None  # feedback is off by default
    assert body["first_saved_at"] is not None


BAD_ANSWERS: list[tuple[str, Any]] = [
    ("k", "8.34"),
    ("k", True),
    ("k", [8.34]),
    ("why_integrator", 12),
    ("why_integrator", "x" * 4001),
    ("why_integrator", "ramp\x00"),
    ("output_shape", "spiral"),
    ("output_shape", 1),
    ("pulse_run", 5),
    ("pulse_run", []),
    ("pulse_plot", {"run_id": 1}),
    ("fitted_model", "latest"),
    ("no_such_question", "hello"),
]


@pytest.mark.parametrize(
    ("key", "value"), BAD_ANSWERS, ids=[f"{k}={v!r}"[:40] for k, v in BAD_ANSWERS]
)
def test_wrong_type_is_422_naming_the_answer_and_nothing_changes(
    client: TestClient, cast: Cast, key: str, value: Any
) -> None:
    """A value of the wrong kind names ``answers.<key>``; the good answer beside it is not kept."""
    ws = open_lab(client, cast["alice"])
    reply = save(client, cast["alice"], ws["id"], {"zeta": 1.0, key: value}, base=0)
    assert error_field(reply) == f"answers.{key}"
    after = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["alice"]).json()
    assert after["revision"] == 0 and after["answers"] == {}


def test_evidence_of_another_team_is_refused(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """Carol's run and model cannot be attached to Alice's worksheet; Alice's own can."""
    ws = open_lab(client, cast["alice"])
    carols_run = stored_run(client, app, lab, cast["carol"])
    carols_model = saved_model(app, team="B", username="carol")
    for key, value in [
        ("pulse_run", [carols_run]),
        ("pulse_plot", {"run_id": carols_run, "plot": "angle"}),
        ("fitted_model", carols_model),
        ("pulse_run", [987654]),
    ]:
        reply = save(client, cast["alice"], ws["id"], {key: value}, base=0)
        assert error_field(reply) == f"answers.{key}"
        assert "not one of your team's" in reply.json()["detail"][0]["msg"]
    own_run = stored_run(client, app, lab, cast["alice"])
    own_model = saved_model(app, team="A", username="alice")
    good = {
        "pulse_run": [own_run],
        "pulse_plot": {"run_id": own_run, "plot": "angle"},
        "fitted_model": own_model,
    }
    reply = save(client, cast["alice"], ws["id"], good, base=0)
    assert reply.status_code == 200, reply.text
    evidence = reply.json()["evidence"]
    assert [r["id"] for r in evidence["runs"]] == [own_run]
    assert [m["id"] for m in evidence["models"]] == [own_model]
    assert evidence["runs"][0]["reference"] == "pulse"


def test_a_run_still_queued_cannot_be_attached(client: TestClient, cast: Cast) -> None:
    """A run without stored data is no evidence yet: 422 saying so."""
    ws = open_lab(client, cast["alice"])
    queued = client.post(
        "/api/v1/runs",
        json={
            "ts_ms": 10,
            "duration_s": 1.0,
            "reference": {"kind": "step", "amplitude": 20},
            "controller": {"kind": "open_loop"},
        },
        headers=cast["alice"],
    ).json()["id"]
    reply = save(client, cast["alice"], ws["id"], {"pulse_run": [queued]}, base=0)
    assert error_field(reply) == "answers.pulse_run"
    assert "no stored data" in reply.json()["detail"][0]["msg"]


def test_submitted_worksheet_is_locked(client: TestClient, cast: Cast) -> None:
    """After submission saves and a second submission are 409, and nothing changes."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0)
    done = client.post(f"{WORKSHEETS}/{ws['id']}/submit", json={"revision": 1}, headers=cast["bob"])
    assert done.status_code == 200, done.text
    assert done.json()["status"] == "submitted" and done.json()["can_edit"] is False
    late_edit = save(client, cast["alice"], ws["id"], {"k": 9.0}, base=1)
    assert late_edit.status_code == 409
    assert "locked" in late_edit.json()["detail"]
    again = client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["alice"])
    assert again.status_code == 409
    after = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["alice"]).json()
    assert after["answers"]["k"]["value"] == 8.3 and after["revision"] == 1


def test_submit_refuses_a_stale_revision(client: TestClient, cast: Cast) -> None:
    """Submitting what you have not seen (the partner saved since) is a 409."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["bob"], ws["id"], {"k": 8.3}, base=0, client_id="bob")
    reply = client.post(
        f"{WORKSHEETS}/{ws['id']}/submit", json={"revision": 0}, headers=cast["alice"]
    )
    assert reply.status_code == 409
    assert client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["alice"]).json()["status"] == "open"


def test_submission_after_the_deadline_is_422_on_due_at(
    client: TestClient, app: FastAPI, cast: Cast
) -> None:
    """Past ``due_at`` the worksheet still saves (nothing typed is lost) but cannot be handed in."""
    ws = open_lab(client, cast["alice"])
    with services_of(app).sessions() as db:
        row = db.get(Worksheet, ws["id"])
        assert row is not None
        row.due_at = utcnow() - timedelta(minutes=1)
        db.commit()
    assert save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0).status_code == 200
    reply = client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["alice"])
    assert error_field(reply) == "due_at"
    assert "ask your instructor to reopen" in reply.json()["detail"][0]["msg"]
    assert client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["alice"]).json()["status"] == "open"


def test_only_staff_set_the_deadline(client: TestClient, cast: Cast) -> None:
    """A student naming ``due_at`` is refused; staff open a team's worksheet with one."""
    reply = client.post(
        WORKSHEETS, json={"lab": 2, "due_at": "2099-01-01T10:00:00Z"}, headers=cast["alice"]
    )
    assert error_field(reply) == "due_at"
    past = client.post(
        WORKSHEETS,
        json={"lab": 2, "team_id": 1, "due_at": "2001-01-01T10:00:00Z"},
        headers=cast["ta"],
    )
    assert error_field(past) == "due_at"
    ws = open_lab(
        client,
        cast["ta"],
        2,
        team_id=open_lab(client, cast["alice"])["team_id"],
        due_at="2099-01-01T10:00:00Z",
    )
    assert ws["due_at"].startswith("2099-01-01T10:00") and ws["session_id"] is None


def test_immediate_feedback_when_the_instructor_allows_it(client: TestClient, cast: Cast) -> None:
    """With feedback on, the team sees whether k is within the tolerance of the paper's 8.34."""
    templates = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    ).json()
    lab1 = next(t for t in templates if t["lab"] == 1)
    content = {k: lab1[k] for k in ("title", "intro", "due_minutes", "sections")}
    reply = client.put(
        f"/api/v1/worksheet-templates/{lab1['id']}",
        json={**content, "immediate_feedback": True},
        headers=cast["prof"],
    )
    assert reply.status_code == 200, reply.text
    ws = open_lab(client, cast["alice"])
    saved = save(
        client, cast["alice"], ws["id"], {"k": 8.1, "wn": 80.0, "output_shape": "ramp"}, base=0
    )
    answers = saved.json()["answers"]
    assert answers["k"]["correct"] is True  # within 15 % of 8.34
    assert answers["wn"]["correct"] is False  # 40 rad/s ± 25 %
    assert answers["output_shape"]["correct"] is True


def test_numbers_are_checked_against_the_stations_calibration(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """Once the team has run on a calibrated station, k and ωn are checked against that
    station's baseline (a worn motor with k = 6.0), not against the paper's 8.34."""
    templates = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    ).json()
    lab1 = next(t for t in templates if t["lab"] == 1)
    content = {k: lab1[k] for k in ("title", "intro", "due_minutes", "sections")}
    reply = client.put(
        f"/api/v1/worksheet-templates/{lab1['id']}",
        json={**content, "immediate_feedback": True},
        headers=cast["prof"],
    )
    assert reply.status_code == 200, reply.text
    ws = open_lab(client, cast["alice"])
    first = save(client, cast["alice"], ws["id"], {"k": 8.1}, base=0).json()
    assert first["answers"]["k"]["correct"] is True  # no run yet: the paper's 8.34 ± 15 %
    stored_run(client, app, lab, cast["alice"])  # on S01
    with services_of(app).sessions() as db:
        db.add(
            StationCalibration(
                station_id=lab.station_ids["S01"],
                k=6.0,
                zeta=1.0,
                wn_rad_s=30.0,
                deadzone=0.0,
                residual_rms_deg=0.5,
            )
        )
        db.commit()
    again = save(client, cast["alice"], ws["id"], {"k": 8.2, "wn": 31.0}, base=first["revision"])
    answers = again.json()["answers"]
    assert answers["k"]["correct"] is False  # 8.2 is not within 15 % of this motor's 6.0
    assert answers["wn"]["correct"] is True  # 31 is within 25 % of its 30 rad/s
    fixed = save(client, cast["alice"], ws["id"], {"k": 6.3}, base=again.json()["revision"])
    assert fixed.json()["answers"]["k"]["correct"] is True
