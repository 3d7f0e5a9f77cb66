"""CSV exports cannot carry spreadsheet formulas: names and labels typed by users come out as
text (a leading ``'``), while the numbers of a run stay numbers."""

from __future__ import annotations

import csv
import io
import zipfile

import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.core.csv_export import neutralise, to_text
from tests.app.labs.api import complete_run
from tests.app.worksheets.support import Cast, make_cast, open_lab, save, team_id
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab

FORMULA = '=HYPERLINK("http://x","y")'
NEUTRALISED = "'" + FORMULA


@pytest.fixture
def cast(app: FastAPI, client: TestClient) -> Cast:
    """Course T's students and staff, with bearer headers."""
    return make_cast(app, client)


def _rename_team_a(client: TestClient, cast: Cast, app: FastAPI) -> None:
    path = f"/api/v1/courses/{cast.course_id}/teams/{team_id(app, 'A')}"
    reply = client.patch(path, json={"name": FORMULA}, headers=cast["instructor"])
    assert reply.status_code == 200, reply.text


def _labelled_run(client: TestClient, app: FastAPI, lab: Lab, headers: dict[str, str]) -> int:
    reply = client.post("/api/v1/runs", json={**PULSE_RUN, "label": FORMULA}, headers=headers)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    t = np.arange(100) * 0.01
    u = np.where(t < 0.5, -20.0, 0.0)
    columns = np.vstack([t, u, np.cumsum(u) * 0.834 - 0.5, u])
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=columns)
    return run_id


def _cite(client: TestClient, cast: Cast, run_id: int) -> None:
    ws = open_lab(client, cast["alice"])
    assert save(client, cast["alice"], ws["id"], {"pulse_run": [run_id]}, base=0).status_code == 200


@pytest.mark.parametrize("start", ["=", "+", "-", "@", "\t", "\r"])
def test_text_cells_starting_a_formula_are_quoted(start: str) -> None:
    """Whatever starts a formula in a spreadsheet is shown as text; numbers are left alone."""
    assert neutralise(start + "1+1") == "'" + start + "1+1"
    assert neutralise("Team 1") == "Team 1"
    assert neutralise(-12.5) == -12.5 and neutralise(-3) == -3 and neutralise(None) is None
    assert to_text([["-12.5", -12.5]]) == "'-12.5,-12.5\n"


def test_gradebook_team_names_are_not_formulas(
    client: TestClient, app: FastAPI, cast: Cast
) -> None:
    """A team called =HYPERLINK(…) shows as that text in the grader's spreadsheet, not a link."""
    _rename_team_a(client, cast, app)
    open_lab(client, cast["alice"])
    reply = client.get(f"/api/v1/courses/{cast.course_id}/gradebook.csv", headers=cast["ta"])
    assert reply.status_code == 200, reply.text
    rows = list(csv.DictReader(io.StringIO(reply.text)))
    assert [r["team"] for r in rows] == [NEUTRALISED]


def test_runs_zip_manifest_labels_and_teams_are_not_formulas(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """A run labelled =HYPERLINK(…) is listed in manifest.csv as text; its data keeps numbers."""
    _rename_team_a(client, cast, app)
    run_id = _labelled_run(client, app, lab, cast["alice"])
    _cite(client, cast, run_id)
    path = f"/api/v1/courses/{cast.course_id}/worksheet-runs.zip?lab=1"
    reply = client.get(path, headers=cast["ta"])
    assert reply.status_code == 200, reply.text
    archive = zipfile.ZipFile(io.BytesIO(reply.content))
    manifest = list(csv.DictReader(io.StringIO(archive.read("manifest.csv").decode())))
    assert [(m["run_id"], m["label"], m["team"]) for m in manifest] == [
        (str(run_id), NEUTRALISED, NEUTRALISED)
    ]
    data = archive.read(manifest[0]["file"]).decode().splitlines()
    assert data[1].split(",")[1] == "-20" and not any("'" in line for line in data)


def test_run_data_csv_keeps_negative_numbers(client: TestClient, app: FastAPI, lab: Lab) -> None:
    """GET /runs/{id}/data?format=csv still gives -20 and -0.5, readable as numbers."""
    headers = api_token(client, "alice", "pw-alice")
    run_id = _labelled_run(client, app, lab, headers)
    reply = client.get(f"/api/v1/runs/{run_id}/data?format=csv", headers=headers)
    assert reply.status_code == 200, reply.text
    lines = [line for line in reply.text.splitlines() if not line.startswith("#")]
    assert lines[0] == "t_s,r,y_deg,u"
    first = [float(cell) for cell in lines[1].split(",")]
    assert first[1] == -20.0 and first[3] == -20.0
    assert "'" not in reply.text


def test_class_import_credentials_display_names_are_not_formulas(client: TestClient) -> None:
    """A display name typed as =HYPERLINK(…) in the class list is text in the credentials CSV."""
    staff = api_token(client, "instructor", "instructor")
    course = client.post("/api/v1/courses", json={"code": "X1", "title": "X"}, headers=staff)
    assert course.status_code == 201, course.text
    text = f'username,display_name\nzed,"{FORMULA.replace(chr(34), chr(34) * 2)}"\n'
    reply = client.post(
        f"/api/v1/courses/{course.json()['id']}/import",
        content=text.encode(),
        headers={**staff, "Content-Type": "text/csv"},
    )
    assert reply.status_code == 200, reply.text
    rows = list(csv.DictReader(io.StringIO(reply.json()["credentials_csv"])))
    assert [(r["username"], r["display_name"]) for r in rows] == [("zed", NEUTRALISED)]
