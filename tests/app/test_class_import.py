"""POST /api/v1/courses/{id}/import: a class list from CSV, all or nothing, idempotent."""

from __future__ import annotations

from typing import Any

import httpx2
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import func, select

from app.services import services_of
from app.users.models import User
from tests.conftest import api_token
from tests.support.factories import Lab
from tests.support.people import People, make_people

CLASS = """username,display_name,email,group,team
gina,Gina Grey,gina@uni.example,A,Team 1
hal,Hal Hart,,A,Team 1
kim,"Kim, Karen",kim@uni.example,B,Team 2
lou,Lou Lane,,B,
"""


@pytest.fixture
def people(app: FastAPI, lab: Lab) -> People:
    """Courses T and U with their teams and staff."""
    with services_of(app).sessions() as db:
        return make_people(db)


@pytest.fixture
def staff(client: TestClient) -> dict[str, str]:
    """The lab instructor's bearer headers."""
    return api_token(client, "instructor", "instructor")


def _import(
    client: TestClient, course_id: int, text: str | bytes, headers: dict[str, str], **params: Any
) -> httpx2.Response:
    body = text.encode() if isinstance(text, str) else text
    return client.post(
        f"/api/v1/courses/{course_id}/import",
        content=body,
        params=params,
        headers={**headers, "Content-Type": "text/csv"},
    )


def _students(client: TestClient, course_id: int, headers: dict[str, str]) -> list[Any]:
    reply = client.get(f"/api/v1/courses/{course_id}/students", headers=headers)
    assert reply.status_code == 200
    return [(s["username"], s["group"], s["team"]) for s in reply.json()]


def _user_count(app: FastAPI) -> int:
    with services_of(app).sessions() as db:
        return int(db.scalar(select(func.count()).select_from(User)) or 0)


def test_import_creates_students_groups_and_teams_with_initial_passwords(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """New students get accounts whose initial passwords (shown once) log them in."""
    reply = _import(client, people.course_u, CLASS, staff)
    assert reply.status_code == 200, reply.text
    result = reply.json()
    assert (result["created"], result["updated"], result["unchanged"]) == (4, 0, 0)
    assert result["groups_created"] == ["B"] and result["teams_created"] == ["Team 1", "Team 2"]
    assert reply.headers["cache-control"] == "no-store"
    students = _students(client, people.course_u, staff)
    assert ("gina", "A", "Team 1") in students and ("kim", "B", "Team 2") in students
    assert ("lou", "B", None) in students
    lines = result["credentials_csv"].splitlines()
    assert lines[0] == "username,display_name,initial_password" and len(lines) == 5
    kim = next(c for c in result["credentials"] if c["username"] == "kim")
    assert kim["display_name"] == "Kim, Karen"
    token = api_token(client, "kim", kim["initial_password"])
    me = client.get("/api/v1/me", headers=token).json()
    assert me["display_name"] == "Kim, Karen" and len(me["team_ids"]) == 1


def test_semicolons_a_bom_and_a_multipart_upload_are_accepted(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """Excel's "CSV UTF-8" with ';' separators, uploaded as a file, imports the same."""
    data = "\ufeff" + CLASS.replace(",", ";").replace('"Kim; Karen"', '"Kim, Karen"')
    reply = client.post(
        f"/api/v1/courses/{people.course_u}/import",
        files={"file": ("class.csv", data.encode("utf-8"), "text/csv")},
        headers=staff,
    )
    assert reply.status_code == 200, reply.text
    assert [r["username"] for r in reply.json()["rows"]] == ["gina", "hal", "kim", "lou"]
    assert ("kim", "B", "Team 2") in _students(client, people.course_u, staff)


def test_a_dry_run_reports_and_changes_nothing(
    app: FastAPI, client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """dry_run=true returns the plan row by row, without accounts or passwords."""
    before, users = _students(client, people.course_u, staff), _user_count(app)
    reply = _import(client, people.course_u, CLASS, staff, dry_run="true")
    assert reply.status_code == 200
    result = reply.json()
    assert result["dry_run"] is True and result["created"] == 4 and result["credentials"] == []
    assert result["rows"][0]["changes"] == [
        "new account",
        "added to the class list",
        "group A",
        "team Team 1",
    ]
    assert _students(client, people.course_u, staff) == before and _user_count(app) == users


def test_importing_the_same_file_again_changes_nothing(
    app: FastAPI, client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """The second import is a 200 with every row unchanged and no new passwords."""
    assert _import(client, people.course_u, CLASS, staff).status_code == 200
    after_first, users = _students(client, people.course_u, staff), _user_count(app)
    again = _import(client, people.course_u, CLASS, staff).json()
    assert (again["created"], again["updated"], again["unchanged"]) == (0, 0, 4)
    assert again["credentials"] == [] and again["groups_created"] == again["teams_created"] == []
    assert _students(client, people.course_u, staff) == after_first and _user_count(app) == users


def test_an_update_changes_names_and_places_but_never_passwords(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """Existing students keep their password; a new display name or group is an update."""
    first = _import(client, people.course_u, CLASS, staff).json()
    lou_pw = next(c["initial_password"] for c in first["credentials"] if c["username"] == "lou")
    changed = CLASS.replace("lou,Lou Lane,,B,", "lou,Louise Lane,,A,Team 3")
    result = _import(client, people.course_u, changed, staff).json()
    assert (result["created"], result["updated"], result["unchanged"]) == (0, 1, 3)
    lou = next(r for r in result["rows"] if r["username"] == "lou")
    assert lou["changes"] == ["display name", "group A", "team Team 3"]
    assert (
        client.get("/api/v1/me", headers=api_token(client, "lou", lou_pw)).json()["display_name"]
        == "Louise Lane"
    )


def _problems(reply: httpx2.Response) -> list[tuple[int, str | None, str]]:
    assert reply.status_code == 422, reply.text
    return [(d["line"], d["field"], d["type"]) for d in reply.json()["detail"]]


def test_every_bad_row_is_listed_and_nothing_changes(
    app: FastAPI, client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """One file with one of each row problem: all are reported by line and field, nothing is
    imported (not even the good rows)."""
    text = "\n".join(
        [
            "username,display_name,email,group,team",
            "gina,Gina,,A,Team 1",  # 2: good
            "hal,Hal,,A",  # 3: a cell missing
            ",Nobody,,A,",  # 4: no username
            "ida,Ida,not-an-email,A,",  # 5
            "GINA,Gina again,,A,",  # 6: duplicate of line 2
            "alice,,,A,Team 9",  # 7: alice is in team A of course T
            "jo,Jo,,A,Team 1",  # 8
            "kai,Kai,,A,Team 1",  # 9: the third member of Team 1
            "lee,Lee,,no group!,",  # 10
            "tina,Tina,,A,",  # 11: an assistant's account
        ]
    )
    students, users = _students(client, people.course_t, staff), _user_count(app)
    reply = _import(client, people.course_t, text, staff)
    assert _problems(reply) == [
        (3, None, "malformed"),
        (4, "username", "missing"),
        (5, "email", "invalid"),
        (6, "username", "duplicate"),
        (7, "team", "conflict"),
        (9, "team", "team_size"),
        (10, "group", "invalid"),
        (11, "username", "conflict"),
    ]
    detail = {d["line"]: d for d in reply.json()["detail"]}
    assert detail[3]["msg"] == "has 4 cells but the header has 5 columns"
    assert detail[6]["msg"] == "'GINA' is listed twice (also on line 2)"
    assert "already in team 'A'" in detail[7]["msg"] and detail[7]["loc"] == [
        "body",
        "line",
        7,
        "team",
    ]
    assert detail[9]["msg"] == "team 'Team 1' would have 3 members (at most 2)"
    assert "assistant's account" in detail[11]["msg"]
    assert _students(client, people.course_t, staff) == students and _user_count(app) == users


@pytest.mark.parametrize(
    ("data", "expected"),
    [
        (b"gina,Gina,,A,Team 1\n", [(1, None, "missing")]),  # no header
        (b"", [(1, None, "missing")]),
        (b"username,team\n", [(1, None, "missing")]),  # no students
        (b"username,nickname\nann,x\n", [(1, "nickname", "malformed")]),
        (b"username,team\nann,T\n\xe9mile,T\n", [(3, None, "malformed")]),  # Latin-1
        (b'username,team\nann,"T\n', [(2, None, "malformed")]),  # an unclosed quote
    ],
)
def test_a_broken_file_is_a_422_naming_the_line(
    client: TestClient, people: People, staff: dict[str, str], data: bytes, expected: Any
) -> None:
    """Files that cannot be read are refused with the line and the reason."""
    assert _problems(_import(client, people.course_u, data, staff)) == expected


def test_groups_the_course_lacks_are_errors_when_they_are_not_to_be_created(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """create_groups=false: group B is unknown to course U (which has only A)."""
    reply = _import(client, people.course_u, CLASS, staff, create_groups="false")
    assert _problems(reply) == [(4, "group", "unknown_group"), (5, "group", "unknown_group")]
    assert "its groups: A" in reply.json()["detail"][0]["msg"]


def test_the_team_size_is_a_request_parameter(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """max_team_size=3 admits a team of three that the default (2) refuses."""
    trio = "username,team\nx1,T3\nx2,T3\nx3,T3\n"
    assert _problems(_import(client, people.course_u, trio, staff)) == [(4, "team", "team_size")]
    assert _import(client, people.course_u, trio, staff, max_team_size=3).status_code == 200


def test_only_the_courses_instructors_may_import(client: TestClient, people: People) -> None:
    """An assistant is refused (403), a student and another course's instructor get 404."""
    for name, status in (("uma", 403), ("erin", 404), ("tina", 404), ("ivan", 200)):
        headers = api_token(client, name, "pw-" + name)
        assert (
            _import(client, people.course_u, CLASS, headers, dry_run="true").status_code == status
        )


def test_a_class_of_120_imports_in_one_go(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """120 students in four groups and 60 teams of two, each with a working password."""
    rows = [f"s{i:03d},Student {i},,{'ABCD'[i // 2 % 4]},Team {i // 2}" for i in range(120)]
    text = "username,display_name,email,group,team\n" + "\n".join(rows)
    reply = _import(client, people.course_u, text, staff)
    assert reply.status_code == 200, reply.text
    result = reply.json()
    assert result["created"] == 120 and len(result["teams_created"]) == 60
    assert result["groups_created"] == ["B", "C", "D"]
    students = _students(client, people.course_u, staff)
    assert len(students) == 122  # erin and frank were there before
    last = result["credentials"][-1]
    assert (
        client.get(
            "/api/v1/me", headers=api_token(client, last["username"], last["initial_password"])
        ).status_code
        == 200
    )


def test_names_that_differ_only_in_case_are_one_group_and_one_team(
    client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """The course's spelling (else the file's first) wins; a team's group may come later."""
    text = "username,group,team\nm1,,team 5\nm2,c,Team 5\nm3,a,\n"
    result = _import(client, people.course_u, text, staff).json()
    assert result["groups_created"] == ["c"] and result["teams_created"] == ["team 5"]
    students = _students(client, people.course_u, staff)
    assert {s for s in students if s[0].startswith("m")} == {
        ("m1", "c", "team 5"),
        ("m2", "c", "team 5"),
        ("m3", "A", None),
    }
