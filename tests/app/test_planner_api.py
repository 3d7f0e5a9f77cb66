"""The term planner over HTTP: the paper's plan, bad input named by field, who may plan."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.courses.models import Course, CourseStaff, StaffRole
from app.services import services_of
from app.users import service as users
from app.users.models import Role
from tests.conftest import api_token

Headers = dict[str, str]
TUESDAY = {"weekday": 1, "start": "14:00", "length_min": 180}
THURSDAY = {"weekday": 3, "start": "14:00", "length_min": 180}


def paper(**changes: Any) -> dict[str, Any]:
    """The paper's course (Section II): 4 groups of 30 students, 15 stations, Tuesdays 14–17."""
    body: dict[str, Any] = {
        "groups": [{"name": name, "students": 30} for name in "ABCD"],
        "stations": 15,
        "windows": [TUESDAY],
        "term_start": "2025-07-21",
    }
    return {**body, **changes}


@pytest.fixture
def staff(client: TestClient) -> Headers:
    """The lab instructor's headers."""
    return api_token(client, "instructor", "instructor")


def plan(client: TestClient, headers: Headers, body: dict[str, Any]) -> dict[str, Any]:
    """POST a plan request that must be accepted."""
    reply = client.post("/api/v1/planner", json=body, headers=headers)
    assert reply.status_code == 200, reply.text
    answer: dict[str, Any] = reply.json()
    return answer


def refusal(client: TestClient, headers: Headers, body: dict[str, Any]) -> tuple[str, str]:
    """The field (dotted, without ``body``) and reason of a request that must be a 422."""
    reply = client.post("/api/v1/planner", json=body, headers=headers)
    assert reply.status_code == 422, reply.text
    first = reply.json()["detail"][0]
    return ".".join(str(part) for part in first["loc"][1:]), first["msg"]


def test_the_papers_case_is_18_instructor_hours_over_six_weeks(
    client: TestClient, staff: Headers
) -> None:
    """12 sessions of 1.5 h, two each Tuesday from 22 July 2025, as short as any plan can be;
    each session is what the calendar import takes."""
    answer = plan(client, staff, paper())
    assert (answer["instructor_h"], answer["weeks"], answer["lower_bound_weeks"]) == (18.0, 6, 6)
    assert answer["team_h"] == 4.5
    assert answer["windows"] == ["Tue 14:00–17:00"]
    sessions = answer["sessions"]
    assert len(sessions) == 12
    assert [(s["lab"], s["who"], s["week"]) for s in sessions[:3]] == [
        (1, "A", 1),
        (1, "B", 1),
        (1, "C", 2),
    ]
    first = (sessions[0]["start"], sessions[0]["end"])
    assert first == ("2025-07-22T14:00:00", "2025-07-22T15:30:00")
    assert sessions[0]["teams"] == sessions[0]["stations"] == list(range(1, 16))
    assert "12 sessions: 18 instructor hours (4.5 h of lab per team)." in answer["explanation"]
    assert [o["weeks"] for o in answer["options"]] == [6]


def test_a_second_window_halves_the_term_and_says_so(client: TestClient, staff: Headers) -> None:
    """Tuesdays and Thursdays: three weeks, the same 18 h; the options show what each buys."""
    answer = plan(client, staff, paper(windows=[TUESDAY, THURSDAY]))
    assert (answer["weeks"], answer["instructor_h"]) == (3, 18.0)
    assert [(o["windows"], o["weeks"]) for o in answer["options"]] == [
        (["Tue 14:00–17:00"], 6),
        (["Tue 14:00–17:00", "Thu 14:00–17:00"], 3),
    ]


def test_teams_or_students_a_group_of_forty_is_split(client: TestClient, staff: Headers) -> None:
    """A group given as 20 teams on 15 stations gets two sessions of 10 teams per lab."""
    groups = [{"name": name, "teams": 15} for name in "ABC"] + [{"name": "D", "teams": 20}]
    answer = plan(client, staff, paper(groups=groups))
    split = [s for s in answer["sessions"] if s["group"] == "D"]
    assert sorted({s["who"] for s in split}) == ["D 1/2", "D 2/2"]
    assert answer["instructor_h"] == 22.5


BAD_INPUT: list[tuple[dict[str, Any], str, str]] = [
    ({"stations": 0}, "stations", "greater than or equal to 1"),
    ({"windows": []}, "windows", "add at least one"),
    ({"windows": [{**TUESDAY, "length_min": 60}]}, "windows.0.length_min", "shorter than"),
    ({"windows": [TUESDAY, {**TUESDAY, "start": "15:00"}]}, "windows.1", "overlaps"),
    ({"windows": [{**TUESDAY, "weekday": 7}]}, "windows.0.weekday", "less than or equal"),
    ({"windows": [{**TUESDAY, "start": "14:00+02:00"}]}, "windows.0.start", "without an offset"),
    ({"groups": [{"name": "A"}]}, "groups.0.teams", "either teams or students"),
    ({"groups": [{"name": " ", "teams": 3}]}, "groups.0.name", "must not be empty"),
    ({"groups": [{"name": "A", "teams": 2}] * 2}, "groups.1.name", "duplicate"),
    ({"labs": [{"number": 1}, {"number": 2, "duration_min": 240}]}, "labs.1.duration_min", "no"),
    ({"labs": [{"number": 4}]}, "labs.0.number", "less than or equal to 3"),
    ({"max_weeks": 5}, "max_weeks", "needs 6 weeks"),
    ({"term_start": "9999-12-27"}, "term_start", "between"),
    ({"groups": [{"name": "A", "teams": 500}], "stations": 1}, "groups", "more than the 400"),
]


def test_bad_input_is_a_422_naming_the_field(client: TestClient, staff: Headers) -> None:
    """Each refusal names the field of the body and says why, in words."""
    for changes, field, words in BAD_INPUT:
        got_field, reason = refusal(client, staff, paper(**changes))
        assert (got_field, words in reason) == (field, True), (changes, reason)


def test_a_student_may_not_plan_a_course_instructor_may(client: TestClient, app: FastAPI) -> None:
    """A student is refused (403); an instructor of one course who is not lab staff plans."""
    student = api_token(client, "alice", "pw-alice")
    reply = client.post("/api/v1/planner", json=paper(), headers=student)
    assert reply.status_code == 403
    assert reply.json()["detail"] == "only instructors plan a term"
    with services_of(app).sessions() as db:
        course = db.scalars(select(Course).where(Course.code == "T")).one()
        teacher = users.create(db, username="tess", password="pw-tess", role=Role.ASSISTANT)
        db.add(CourseStaff(course_id=course.id, user_id=teacher.id, role=StaffRole.INSTRUCTOR))
        db.commit()
    assert plan(client, api_token(client, "tess", "pw-tess"), paper())["weeks"] == 6
