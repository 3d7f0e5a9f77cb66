"""Lab sessions over the API: the calendar, its conflicts, stations per team, who sees what."""

from __future__ import annotations

from datetime import date, time
from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.courses import service as courses
from app.courses.models import Course, CourseStaff, StaffRole, Team
from app.scheduling.plan_import import PlannedSessionIn
from app.scheduling.planner import plan_term
from app.scheduling.planner_model import Group, PlanRequest, Window
from app.services import services_of
from app.users import service as users
from tests.conftest import api_token
from tests.support.factories import Lab

Headers = dict[str, str]
MORNING = {"starts_at": "2027-02-01T09:00:00Z", "ends_at": "2027-02-01T11:00:00Z"}


@pytest.fixture
def course(app: FastAPI, lab: Lab) -> dict[str, int]:
    """The test course with group G1 (teams A and B), group G2 (team C) and an assistant."""
    with services_of(app).sessions() as db:
        course = db.scalars(select(Course).where(Course.code == "T")).one()
        g1 = courses.create_group(db, course=course, name="G1")
        g2 = courses.create_group(db, course=course, name="G2")
        for team in db.scalars(select(Team).where(Team.course_id == course.id)):
            team.group_id = g1.id
        erin = users.create(db, username="erin", password="pw-erin")
        team_c = courses.create_team(db, course=course, name="C", members=[erin], group=g2)
        ta = users.create(db, username="ta", password="pw-ta")
        db.add(CourseStaff(course_id=course.id, user_id=ta.id, role=StaffRole.ASSISTANT))
        db.commit()
        teams = {t.name: t.id for t in db.scalars(select(Team))}
        return {"course": course.id, "g1": g1.id, "g2": g2.id, "C": team_c.id, **teams}


@pytest.fixture
def staff(client: TestClient) -> Headers:
    """The instructor's headers."""
    return api_token(client, "instructor", "instructor")


def new_session(course: dict[str, int], group: str = "g1", **changes: Any) -> dict[str, Any]:
    """A session body for ``group`` (default: the morning of 1 February 2027, lab 1)."""
    return {
        "course_id": course["course"],
        "group_id": course[group],
        "lab": 1,
        **MORNING,
        **changes,
    }


def create(client: TestClient, headers: Headers, body: dict[str, Any]) -> dict[str, Any]:
    """POST a session that must be accepted."""
    reply = client.post("/api/v1/sessions", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
    created: dict[str, Any] = reply.json()
    return created


def test_an_instructor_plans_a_session_and_assigns_stations(
    client: TestClient, staff: Headers, course: dict[str, int], lab: Lab
) -> None:
    """Created, listed in its time range, assigned automatically, read back with stations."""
    session = create(client, staff, new_session(course, title="Lab 1: modelling"))
    assert (session["lab"], session["group_name"], session["active"]) == (1, "G1", False)
    assert session["starts_at"].startswith("2027-02-01T09:00:00")
    auto = client.post(f"/api/v1/sessions/{session['id']}/assignments/auto", headers=staff)
    assert auto.status_code == 200, auto.text
    assert [(a["team_name"], a["station_name"]) for a in auto.json()] == [
        ("A", "S01"),
        ("B", "S02"),
    ]
    listed = client.get(
        "/api/v1/sessions",
        params={"from": "2027-02-01T00:00:00Z", "to": "2027-02-02T00:00:00Z"},
        headers=staff,
    ).json()
    assert [s["id"] for s in listed] == [session["id"]]
    assert len(listed[0]["assignments"]) == 2
    later = client.get("/api/v1/sessions", params={"from": "2027-02-01T12:00:00Z"}, headers=staff)
    assert later.json() == []


def test_a_group_cannot_be_in_two_sessions_at_once(
    client: TestClient, staff: Headers, course: dict[str, int]
) -> None:
    """An overlapping session of the same group is a 409 naming starts_at; another group, or
    later, is fine."""
    first = create(client, staff, new_session(course))
    clash = client.post(
        "/api/v1/sessions",
        json=new_session(course, starts_at="2027-02-01T10:30:00Z", ends_at="2027-02-01T12:00:00Z"),
        headers=staff,
    )
    assert clash.status_code == 409
    assert f"session {first['id']}" in clash.json()["detail"]
    assert clash.json()["field"] == "starts_at"
    create(client, staff, new_session(course, group="g2"))
    later = create(
        client,
        staff,
        new_session(course, starts_at=MORNING["ends_at"], ends_at="2027-02-01T13:00:00Z"),
    )
    moved = client.patch(
        f"/api/v1/sessions/{later['id']}", json={"starts_at": "2027-02-01T10:00:00Z"}, headers=staff
    )
    assert moved.status_code == 409
    assert (
        client.get(f"/api/v1/sessions/{later['id']}", headers=staff)
        .json()["starts_at"]
        .startswith("2027-02-01T11:00")
    ), "the refused change is not stored"


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"ends_at": "2027-02-01T09:00:00Z"}, "ends_at"),
        ({"lab": 4}, "lab"),
        ({"lab": 0}, "lab"),
        ({"starts_at": "2027-02-01T09:00:00"}, "starts_at"),
        ({"group_id": 9999}, "group_id"),
    ],
)
def test_bad_sessions_get_422_naming_the_field(
    client: TestClient, staff: Headers, course: dict[str, int], changes: dict[str, Any], field: str
) -> None:
    """End before start, a lab outside 1–3, a naive time, a group of no course."""
    reply = client.post("/api/v1/sessions", json=new_session(course, **changes), headers=staff)
    assert reply.status_code == 422, reply.text
    assert reply.json()["detail"][0]["loc"][:2] == ["body", field]


def test_assignment_conflicts_and_bad_rows(
    client: TestClient, staff: Headers, course: dict[str, int], lab: Lab
) -> None:
    """A team twice or a station twice is a 409 naming the row's field; another group's team or
    no station a 422."""
    session = create(client, staff, new_session(course))
    url = f"/api/v1/sessions/{session['id']}/assignments"
    s1, s2 = lab.station_ids["S01"], lab.station_ids["S02"]
    a, b = course["A"], course["B"]
    twice = client.put(
        url,
        json=[{"team_id": a, "station_id": s1}, {"team_id": a, "station_id": s2}],
        headers=staff,
    )
    assert twice.status_code == 409
    assert "team A is assigned twice" in twice.json()["detail"]
    assert twice.json()["field"] == "1.team_id"
    shared = client.put(
        url,
        json=[{"team_id": a, "station_id": s1}, {"team_id": b, "station_id": s1}],
        headers=staff,
    )
    assert shared.status_code == 409
    assert "station S01 is given to two teams" in shared.json()["detail"]
    assert shared.json()["field"] == "1.station_id"
    other_group = client.put(url, json=[{"team_id": course["C"], "station_id": s1}], headers=staff)
    assert other_group.status_code == 422
    assert other_group.json()["detail"][0]["loc"] == ["body", "0", "team_id"]
    no_station = client.put(url, json=[{"team_id": a, "station_id": 999}], headers=staff)
    assert no_station.json()["detail"][0]["loc"] == ["body", "0", "station_id"]
    assert client.get(url, headers=staff).json() == [], "nothing refused was stored"
    ok = client.put(url, json=[{"team_id": a, "station_id": s2}], headers=staff)
    assert [(r["team_name"], r["station_name"]) for r in ok.json()] == [("A", "S02")]


def test_a_station_is_not_given_to_two_sessions_at_the_same_time(
    client: TestClient, staff: Headers, course: dict[str, int], lab: Lab
) -> None:
    """G2's session at the same time cannot have G1's station; auto-assign skips it."""
    g1 = create(client, staff, new_session(course))
    g2 = create(client, staff, new_session(course, group="g2"))
    s1 = lab.station_ids["S01"]
    client.put(
        f"/api/v1/sessions/{g1['id']}/assignments",
        json=[{"team_id": course["A"], "station_id": s1}],
        headers=staff,
    )
    taken = client.put(
        f"/api/v1/sessions/{g2['id']}/assignments",
        json=[{"team_id": course["C"], "station_id": s1}],
        headers=staff,
    )
    assert taken.status_code == 409
    assert f"station S01 is taken by session {g1['id']}" in taken.json()["detail"]
    auto = client.post(f"/api/v1/sessions/{g2['id']}/assignments/auto", headers=staff).json()
    assert [(a["team_name"], a["station_name"]) for a in auto] == [("C", "S02")]
    full = client.post(f"/api/v1/sessions/{g1['id']}/assignments/auto", headers=staff)
    assert full.status_code == 409
    assert "2 teams with members but only 1 stations" in full.json()["detail"]


def test_auto_assign_gives_no_station_to_a_team_nobody_is_in(
    app: FastAPI, client: TestClient, staff: Headers, course: dict[str, int]
) -> None:
    """G1 has A and B (two students each) and an empty team AA, first by name, on two stations:
    A and B get S01 and S02, AA nothing, and no 409 for three teams on two stations."""
    with services_of(app).sessions() as db:
        lab_course = db.get(Course, course["course"])
        assert lab_course is not None
        group = courses.get_group(db, course=lab_course, group_id=course["g1"])
        courses.create_team(db, course=lab_course, name="AA", members=[], group=group)
        db.commit()
    session = create(client, staff, new_session(course))
    auto = client.post(f"/api/v1/sessions/{session['id']}/assignments/auto", headers=staff)
    assert auto.status_code == 200, auto.text
    assert [(a["team_name"], a["station_name"]) for a in auto.json()] == [
        ("A", "S01"),
        ("B", "S02"),
    ]


def test_students_see_their_own_sessions_and_station_only(
    client: TestClient, staff: Headers, course: dict[str, int]
) -> None:
    """Alice (G1) sees G1's session with her team's station; Erin (G2) gets 404; no writes."""
    session = create(client, staff, new_session(course))
    client.post(f"/api/v1/sessions/{session['id']}/assignments/auto", headers=staff)
    alice = api_token(client, "alice", "pw-alice")
    mine = client.get(f"/api/v1/sessions/{session['id']}", headers=alice).json()
    assert [(a["team_name"], a["station_name"]) for a in mine["assignments"]] == [("A", "S01")]
    assert [s["id"] for s in client.get("/api/v1/sessions", headers=alice).json()] == [
        session["id"]
    ]
    erin = api_token(client, "erin", "pw-erin")
    assert client.get(f"/api/v1/sessions/{session['id']}", headers=erin).status_code == 404
    assert client.get("/api/v1/sessions", headers=erin).json() == []
    assert (
        client.post("/api/v1/sessions", json=new_session(course), headers=alice).status_code == 404
    )
    assert client.delete(f"/api/v1/sessions/{session['id']}", headers=alice).status_code == 404


def test_an_assistant_reads_but_cannot_change_sessions(
    client: TestClient, staff: Headers, course: dict[str, int]
) -> None:
    """The course's assistant sees every assignment; creating or deleting is a 403."""
    session = create(client, staff, new_session(course))
    client.post(f"/api/v1/sessions/{session['id']}/assignments/auto", headers=staff)
    ta = api_token(client, "ta", "pw-ta")
    read = client.get(f"/api/v1/sessions/{session['id']}/assignments", headers=ta)
    assert len(read.json()) == 2
    assert client.post("/api/v1/sessions", json=new_session(course), headers=ta).status_code == 403
    assert client.delete(f"/api/v1/sessions/{session['id']}", headers=ta).status_code == 403
    gone = client.delete(f"/api/v1/sessions/{session['id']}", headers=staff)
    assert gone.status_code == 200
    assert client.get(f"/api/v1/sessions/{session['id']}", headers=staff).status_code == 404


def test_a_term_plan_becomes_the_calendar_all_or_nothing(
    client: TestClient, staff: Headers, course: dict[str, int]
) -> None:
    """The planner's sessions for G1 (2 teams) and G2 (1 team) on 2 stations, Madrid time:
    stored in UTC with each team at its station; importing it twice is a 409 adding nothing."""
    request = PlanRequest(
        groups=(Group("G1", teams=2), Group("G2", teams=1)),
        stations=2,
        windows=(Window(1, time(14, 0), 180),),
        term_start=date(2027, 2, 1),
    )
    plan = plan_term(request)
    body = {
        "course_id": course["course"],
        "timezone": "Europe/Madrid",
        "sessions": [PlannedSessionIn.of(s).model_dump(mode="json") for s in plan.sessions],
    }
    reply = client.post("/api/v1/sessions/import", json=body, headers=staff)
    assert reply.status_code == 201, reply.text
    made = reply.json()
    assert len(made) == len(plan.sessions) == 6
    first = plan.sessions[0]
    assert made[0]["starts_at"].startswith(f"{first.start:%Y-%m-%d}T13:00:00")  # 14:00 CET
    assert {(s["group_name"], len(s["assignments"])) for s in made} == {("G1", 2), ("G2", 1)}
    again = client.post("/api/v1/sessions/import", json=body, headers=staff)
    assert again.status_code == 409
    assert again.json()["detail"].startswith("sessions.0: the group already has session")
    assert again.json()["field"] == "sessions.0.starts_at"
    assert len(client.get("/api/v1/sessions", headers=staff).json()) == 6
    bad = client.post(
        "/api/v1/sessions/import", json={**body, "timezone": "Mars/Olympus"}, headers=staff
    )
    assert bad.json()["detail"][0]["loc"] == ["body", "timezone"]


def test_a_term_plan_on_a_station_in_maintenance_is_refused_naming_it(
    client: TestClient, staff: Headers, course: dict[str, int], lab: Lab
) -> None:
    """S02 is in maintenance: a plan that puts a team on station 2 is a 409 naming the station,
    its reason and the field, and stores no session; once S02 is back the plan is taken."""
    s2 = lab.station_ids["S02"]
    out = client.post(
        f"/api/v1/stations/{s2}/maintenance", json={"reason": "gearbox"}, headers=staff
    )
    assert out.status_code == 200, out.text
    request = PlanRequest(
        groups=(Group("G1", teams=2),),
        stations=2,
        windows=(Window(1, time(14, 0), 180),),
        term_start=date(2027, 2, 1),
    )
    body = {
        "course_id": course["course"],
        "sessions": [
            PlannedSessionIn.of(s).model_dump(mode="json") for s in plan_term(request).sessions
        ],
    }
    refused = client.post("/api/v1/sessions/import", json=body, headers=staff)
    assert refused.status_code == 409
    assert refused.json()["field"] == "sessions.0.stations"
    assert refused.json()["detail"].startswith(
        "sessions.0: station S02 is in maintenance (gearbox): put it back in service"
    )
    assert client.get("/api/v1/sessions", headers=staff).json() == []
    client.post(f"/api/v1/stations/{s2}/return", headers=staff)
    taken = client.post("/api/v1/sessions/import", json=body, headers=staff)
    assert taken.status_code == 201, taken.text
