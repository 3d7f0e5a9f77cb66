"""Grading, returning and reopening; the gradebook CSV and the zip of the cited runs."""

from __future__ import annotations

import csv
import io
import zipfile
from datetime import timedelta

from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.core.db import utcnow
from app.services import services_of
from app.worksheets.models import Worksheet
from tests.app.worksheets.support import WORKSHEETS, Cast, error_field, open_lab, save, stored_run
from tests.support.factories import Lab


def _submitted(client: TestClient, cast: Cast, answers: dict[str, object]) -> int:
    ws = open_lab(client, cast["alice"])
    assert save(client, cast["alice"], ws["id"], answers, base=0).status_code == 200
    assert client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["bob"]).status_code == 200
    return int(ws["id"])


def test_grade_per_question_and_return(client: TestClient, cast: Cast) -> None:
    """The assistant grades two questions and comments; the total is theirs; the team then sees
    the grades and the expected values."""
    ws_id = _submitted(client, cast, {"k": 8.3, "why_integrator": "the angle ramps"})
    staff_view = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["ta"]).json()
    k = next(q for s in staff_view["sections"] for q in s["questions"] if q["key"] == "k")
    assert k["expected"] == 8.34 and k["truth"] == "plant.area_gain"
    assert staff_view["answers"]["k"]["correct"] is True  # staff always see the check
    grades = {
        "k": {"points": 1, "comment": "right"},
        "why_integrator": {"points": 1.5, "comment": "say why", "matched": True},
    }
    reply = client.put(f"{WORKSHEETS}/{ws_id}/grades", json={"grades": grades}, headers=cast["ta"])
    assert reply.status_code == 200, reply.text
    assert reply.json()["total_points"] == 2.5
    assert reply.json()["max_points"] == 16.0
    partial = {"grades": {"k": {"comment": "right, 8.3 vs 8.34"}}}
    reply = client.put(f"{WORKSHEETS}/{ws_id}/grades", json=partial, headers=cast["ta"])
    assert reply.json()["answers"]["k"]["grade"]["points"] == 1  # left out: unchanged
    back = client.post(f"{WORKSHEETS}/{ws_id}/return", headers=cast["ta"]).json()
    assert back["status"] == "returned"
    team_view = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["alice"]).json()
    assert team_view["answers"]["why_integrator"]["grade"]["comment"] == "say why"
    assert team_view["answers"]["k"]["correct"] is True and team_view["total_points"] == 2.5
    assert any("model_answer" in q for s in team_view["sections"] for q in s["questions"])


def test_bad_grades_are_422_naming_the_question(client: TestClient, cast: Cast) -> None:
    """Too many points or an unknown question; nothing is stored."""
    ws_id = _submitted(client, cast, {"k": 8.3})
    url = f"{WORKSHEETS}/{ws_id}/grades"
    too_many = {"grades": {"zeta": {"points": 1}, "k": {"points": 3}}}
    assert error_field(client.put(url, json=too_many, headers=cast["ta"])) == "grades.k.points"
    unknown = {"grades": {"nope": {"points": 1}}}
    assert error_field(client.put(url, json=unknown, headers=cast["ta"])) == "grades.nope"
    negative = {"grades": {"k": {"points": -1}}}
    assert client.put(url, json=negative, headers=cast["ta"]).status_code == 422
    view = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["ta"]).json()
    assert view["total_points"] is None and "zeta" not in view["answers"]


def test_an_open_worksheet_is_not_graded(client: TestClient, cast: Cast) -> None:
    """Grading or returning before submission is a 409."""
    ws = open_lab(client, cast["alice"])
    grades = {"grades": {"k": {"points": 1}}}
    assert (
        client.put(f"{WORKSHEETS}/{ws['id']}/grades", json=grades, headers=cast["ta"]).status_code
        == 409
    )
    assert client.post(f"{WORKSHEETS}/{ws['id']}/return", headers=cast["ta"]).status_code == 409


def test_reopen_for_an_extra_session(client: TestClient, app: FastAPI, cast: Cast) -> None:
    """After the deadline, reopening needs a new one; the team can then edit and submit."""
    ws_id = _submitted(client, cast, {"k": 8.3})
    with services_of(app).sessions() as db:
        row = db.get(Worksheet, ws_id)
        assert row is not None
        row.due_at = utcnow() - timedelta(hours=1)
        db.commit()
    url = f"{WORKSHEETS}/{ws_id}/reopen"
    assert error_field(client.post(url, headers=cast["prof"])) == "due_at"
    new_due = (utcnow() + timedelta(hours=2)).isoformat()
    reopened = client.post(url, json={"due_at": new_due}, headers=cast["prof"])
    assert reopened.status_code == 200, reopened.text
    assert reopened.json()["status"] == "open"
    assert save(client, cast["alice"], ws_id, {"k": 8.34}, base=1).status_code == 200
    again = client.post(f"{WORKSHEETS}/{ws_id}/submit", headers=cast["alice"])
    assert again.status_code == 200 and again.json()["status"] == "submitted"


def test_gradebook_csv(client: TestClient, cast: Cast) -> None:
    """One row per team: points per question and the total; a team without a worksheet says so."""
    ws_id = _submitted(client, cast, {"k": 8.3})
    client.put(
        f"{WORKSHEETS}/{ws_id}/grades", json={"grades": {"k": {"points": 0.5}}}, headers=cast["ta"]
    )
    reply = client.get(f"/api/v1/courses/{cast.course_id}/gradebook.csv?lab=1", headers=cast["ta"])
    assert reply.status_code == 200 and reply.headers["content-type"].startswith("text/csv")
    rows = list(csv.DictReader(io.StringIO(reply.text)))
    assert [(r["team"], r["status"]) for r in rows] == [("A", "submitted"), ("B", "not opened")]
    assert rows[0]["members"] == "alice bob" and rows[0]["in_time"] == "yes"
    assert rows[0]["k"] == "0.5" and rows[0]["total"] == "0.5" and rows[0]["max_points"] == "16"
    assert rows[0]["zeta"] == ""


def test_zip_of_the_cited_runs(client: TestClient, app: FastAPI, lab: Lab, cast: Cast) -> None:
    """Every run cited in the lab's worksheets, as its CSV export, plus a manifest."""
    first = stored_run(client, app, lab, cast["alice"])
    second = stored_run(client, app, lab, cast["bob"])
    stored_run(client, app, lab, cast["alice"])  # not cited: not exported
    _submitted(
        client, cast, {"pulse_run": [first], "pulse_plot": {"run_id": second, "plot": "angle"}}
    )
    reply = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-runs.zip?lab=1", headers=cast["ta"]
    )
    assert reply.status_code == 200 and reply.headers["content-type"] == "application/zip"
    archive = zipfile.ZipFile(io.BytesIO(reply.content))
    manifest = list(csv.DictReader(io.StringIO(archive.read("manifest.csv").decode())))
    assert [(m["run_id"], m["questions"]) for m in manifest] == [
        (str(first), "pulse_run"),
        (str(second), "pulse_plot"),
    ]
    for entry in manifest:
        data = client.get(f"/api/v1/runs/{entry['run_id']}/data", headers=cast["alice"]).text
        assert archive.read(entry["file"]).decode() == data
        assert entry["status"] == "completed" and entry["n_samples"] == "200"
    empty = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-runs.zip?lab=2", headers=cast["ta"]
    )
    assert zipfile.ZipFile(io.BytesIO(empty.content)).namelist() == ["manifest.csv"]
