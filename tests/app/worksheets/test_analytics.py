"""The paper's figures per group: finished in time, expected observations, time on task."""

from __future__ import annotations

from datetime import datetime, timedelta

from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.core.db import utcnow
from app.courses import service as courses
from app.courses.models import Course, Team
from app.services import services_of
from app.users import service as users
from app.worksheets.models import Worksheet
from tests.app.worksheets.support import WORKSHEETS, Cast, open_lab, save

EXPECTED_LAB1 = {
    "output_shape": "ramp",
    "pulse_angle": 410.0,
    "k": 8.2,
    "integrator_match": "no",
    "zeta": 1.0,
    "wn": 42.0,
    "lag": 0.048,
    "formulas": "no",
    "why_integrator": "constant input, ramp output",
    "why_refine": "lag",
    "model_issues": "packet loss",
}
TEXT = ("why_integrator", "why_refine", "model_issues")


def _groups(app: FastAPI) -> None:
    """Team A and a new team C (erin) in group X, team B in group Y."""
    with services_of(app).sessions() as db:
        course = db.scalars(select(Course).where(Course.code == "T")).one()
        x = courses.create_group(db, course=course, name="X")
        y = courses.create_group(db, course=course, name="Y")
        for team in db.scalars(select(Team).where(Team.course_id == course.id)):
            team.group_id = x.id if team.name == "A" else y.id
        erin = users.create(db, username="erin", password="pw-erin")
        courses.create_team(db, course=course, name="C", group=x, members=[erin])
        db.commit()


def _times(app: FastAPI, ws_id: int, *, minutes: float, late: bool = False) -> None:
    start = datetime(2027, 2, 1, 10, 0, tzinfo=utcnow().tzinfo)
    with services_of(app).sessions() as db:
        row = db.get(Worksheet, ws_id)
        assert row is not None
        row.first_saved_at, row.last_saved_at = start, start + timedelta(minutes=minutes)
        if late and row.first_submitted_at is not None:  # handed in in an extra session
            row.initial_due_at = row.first_submitted_at - timedelta(minutes=5)
        db.commit()


def _submit(client: TestClient, headers: dict[str, str], answers: dict[str, object]) -> int:
    ws = open_lab(client, headers)
    assert save(client, headers, ws["id"], answers, base=0).status_code == 200
    assert client.post(f"{WORKSHEETS}/{ws['id']}/submit", headers=headers).status_code == 200
    return int(ws["id"])


def test_analytics_per_group(client: TestClient, app: FastAPI, cast: Cast) -> None:
    """X: A finished in time with the expected observations (once the grader marks the free
    text), C opened but never submitted; Y: B submitted late with a wrong k."""
    _groups(app)
    a = _submit(client, cast["alice"], EXPECTED_LAB1)
    b = _submit(client, cast["carol"], {**EXPECTED_LAB1, "k": 12.5})
    c = open_lab(client, cast["erin"])["id"]
    save(client, cast["erin"], c, {"k": 8.3}, base=0)
    _times(app, a, minutes=40)
    _times(app, b, minutes=70, late=True)
    _times(app, c, minutes=20)
    url = f"/api/v1/courses/{cast.course_id}/worksheet-analytics?lab=1"

    before = client.get(url, headers=cast["ta"]).json()
    x = before["groups"][0]
    assert (x["group_name"], x["teams"], x["opened"], x["submitted"]) == ("X", 2, 2, 1)
    assert x["observations_matched"] == 0 and x["awaiting_review"] == 1  # free text unmarked

    marks = {"grades": {key: {"matched": True} for key in TEXT}}
    for ws_id in (a, b):
        client.put(f"{WORKSHEETS}/{ws_id}/grades", json=marks, headers=cast["ta"])
    report = client.get(url, headers=cast["ta"]).json()
    x, y = report["groups"]
    assert x["finished_in_time"] == 1 and x["finished_in_time_share"] == 0.5
    assert x["observations_matched"] == 1 and x["observations_match_share"] == 1.0
    assert x["time_on_task_median_min"] == 30.0  # 40 and 20 minutes
    assert (y["group_name"], y["teams"], y["submitted"]) == ("Y", 1, 1)
    assert y["finished_in_time"] == 0 and y["finished_in_time_share"] == 0.0
    assert y["observations_matched"] == 0 and y["observations_match_share"] == 0.0
    total = report["total"]
    assert (total["teams"], total["finished_in_time"], total["observations_matched"]) == (3, 1, 1)
    assert total["finished_in_time_share"] == round(1 / 3, 4)
    assert total["time_on_task_mean_min"] == round((40 + 70 + 20) / 3, 2)


def test_a_grader_mark_overrides_the_automatic_check(
    client: TestClient, app: FastAPI, cast: Cast
) -> None:
    """A wrong k marked "matched" by the grader (e.g. a motor far from nominal) counts."""
    a = _submit(client, cast["alice"], {**EXPECTED_LAB1, "k": 12.5})
    marks = {key: {"matched": True} for key in (*TEXT, "k")}
    client.put(f"{WORKSHEETS}/{a}/grades", json={"grades": marks}, headers=cast["ta"])
    url = f"/api/v1/courses/{cast.course_id}/worksheet-analytics?lab=1"
    [group] = client.get(url, headers=cast["ta"]).json()["groups"]
    assert group["group_name"] == "(no group)" and group["observations_matched"] == 1


def test_due_window_selects_worksheets(client: TestClient, cast: Cast) -> None:
    """Only worksheets due inside the window count."""
    _submit(client, cast["alice"], EXPECTED_LAB1)
    url = f"/api/v1/courses/{cast.course_id}/worksheet-analytics"
    inside = client.get(
        url, params={"lab": 1, "due_from": "2000-01-01T00:00:00Z"}, headers=cast["ta"]
    )
    outside = client.get(
        url, params={"lab": 1, "due_to": "2000-01-01T00:00:00Z"}, headers=cast["ta"]
    )
    assert inside.json()["total"]["submitted"] == 1
    assert outside.json()["total"]["submitted"] == 0 and outside.json()["total"]["teams"] == 2
