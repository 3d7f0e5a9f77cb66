"""Who may do what: a student never reads another team's worksheet, runs or grades; an
assistant sees and grades only their course; only instructors edit templates."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from tests.app.worksheets.support import WORKSHEETS, Cast, open_lab, save, stored_run
from tests.support.factories import Lab

# (person, read, save answers, grade, read a cited run's data)
MATRIX = [
    ("alice", 200, 200, 403, 200),
    ("bob", 200, 200, 403, 200),
    ("carol", 404, 404, 404, 404),
    ("ta", 200, 403, 200, 200),
    ("prof", 200, 403, 200, 200),
    ("instructor", 200, 403, 200, 200),
    ("ta2", 404, 404, 404, 404),
]


@pytest.mark.parametrize(
    ("who", "read", "write", "grade", "data"), MATRIX, ids=[m[0] for m in MATRIX]
)
def test_worksheet_access_matrix(
    client: TestClient,
    app: FastAPI,
    lab: Lab,
    cast: Cast,
    who: str,
    read: int,
    write: int,
    grade: int,
    data: int,
) -> None:
    """Team A's submitted worksheet as each person sees it."""
    ws = open_lab(client, cast["alice"])
    run_id = stored_run(client, app, lab, cast["alice"])
    save(client, cast["alice"], ws["id"], {"pulse_run": [run_id]}, base=0)
    client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["alice"])
    url = f"{WORKSHEETS}/{ws['id']}"
    headers = cast[who]
    assert client.get(url, headers=headers).status_code == read
    assert client.get(f"{url}/runs/{run_id}/data", headers=headers).status_code == data
    assert client.get(f"{url}/evidence", headers=headers).status_code == read
    body = {"base_revision": 1, "answers": {"k": 1.0}}
    expected_write = 409 if write == 200 else write  # members: submitted, so locked
    assert client.put(f"{url}/answers", json=body, headers=headers).status_code == expected_write
    grades = {"grades": {"k": {"points": 1}}}
    assert client.put(f"{url}/grades", json=grades, headers=headers).status_code == grade
    assert client.post(f"{url}/return", headers=headers).status_code == grade


def test_a_student_cannot_reach_another_teams_run_through_their_own_worksheet(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """Carol's worksheet does not serve Alice's run data, and her lists hold only team B."""
    alices_run = stored_run(client, app, lab, cast["alice"])
    open_lab(client, cast["alice"])
    carols = open_lab(client, cast["carol"])
    reply = client.get(f"{WORKSHEETS}/{carols['id']}/runs/{alices_run}/data", headers=cast["carol"])
    assert reply.status_code == 404
    evidence = client.get(f"{WORKSHEETS}/{carols['id']}/evidence", headers=cast["carol"]).json()
    assert evidence["runs"] == [] and evidence["models"] == []
    listed = client.get(WORKSHEETS, headers=cast["carol"]).json()
    assert [w["team_name"] for w in listed] == ["B"]
    assert len(client.get(WORKSHEETS, headers=cast["ta"]).json()) == 2
    assert client.get(WORKSHEETS, headers=cast["ta2"]).json() == []


def test_grades_stay_hidden_from_the_team_until_returned(client: TestClient, cast: Cast) -> None:
    """Points and comments appear for the team only once the worksheet is returned."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0)
    client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=cast["alice"])
    grades = {"grades": {"k": {"points": 1, "comment": "good"}}}
    assert (
        client.put(f"{WORKSHEETS}/{ws['id']}/grades", json=grades, headers=cast["ta"]).status_code
        == 200
    )
    before = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["bob"]).json()
    assert before["answers"]["k"]["grade"] is None and before["total_points"] is None
    assert [w["total_points"] for w in client.get(WORKSHEETS, headers=cast["bob"]).json()] == [None]
    client.post(f"{WORKSHEETS}/{ws['id']}/return", headers=cast["ta"])
    after = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["bob"]).json()
    assert after["answers"]["k"]["grade"]["comment"] == "good" and after["total_points"] == 1


@pytest.mark.parametrize(
    ("who", "read", "edit"),
    [
        ("prof", 200, 200),
        ("instructor", 200, 200),
        ("ta", 200, 403),
        ("ta2", 404, 404),
        ("alice", 404, 404),
    ],
)
def test_template_access(client: TestClient, cast: Cast, who: str, read: int, edit: int) -> None:
    """Course staff read the forms; only its instructors (and lab staff) change them."""
    listed = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    )
    lab1 = listed.json()[0]
    url = f"/api/v1/worksheet-templates/{lab1['id']}"
    assert client.get(url, headers=cast[who]).status_code == read
    content = {
        k: lab1[k] for k in ("title", "intro", "due_minutes", "immediate_feedback", "sections")
    }
    assert client.put(url, json=content, headers=cast[who]).status_code == edit
    seed = f"/api/v1/courses/{cast.course_id}/worksheet-templates/seed"
    assert client.post(seed, headers=cast[who]).status_code == edit


@pytest.mark.parametrize(("who", "code"), [("ta", 200), ("ta2", 404), ("alice", 404)])
def test_course_reports_are_for_its_staff(
    client: TestClient, cast: Cast, who: str, code: int
) -> None:
    """Gradebook, runs zip and analytics: the course's staff only."""
    base = f"/api/v1/courses/{cast.course_id}"
    for path in ("/gradebook.csv?lab=1", "/worksheet-runs.zip?lab=1", "/worksheet-analytics?lab=1"):
        assert client.get(base + path, headers=cast[who]).status_code == code, path
