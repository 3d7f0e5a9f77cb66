"""/api/v1/courses: courses, groups, teams, staff and class lists, and who may see them."""

from __future__ import annotations

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.services import services_of
from app.users import service as users
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab
from tests.support.people import People, make_people


@pytest.fixture
def people(app: FastAPI, lab: Lab) -> People:
    """Courses T and U with their teams and staff."""
    with services_of(app).sessions() as db:
        return make_people(db)


def _as(client: TestClient, username: str) -> dict[str, str]:
    return api_token(client, username, "pw-" + username if username != "instructor" else username)


def test_lab_staff_create_courses_and_others_may_not(client: TestClient) -> None:
    """An instructor adds a course (201, then 409 for the same code); a student gets 403."""
    staff = _as(client, "instructor")
    made = client.post("/api/v1/courses", json={"code": "C2", "title": "Two"}, headers=staff)
    assert made.status_code == 201 and made.json()["my_role"] == "instructor"
    again = client.post("/api/v1/courses", json={"code": "C2", "title": "x"}, headers=staff)
    assert again.status_code == 409
    student = client.post(
        "/api/v1/courses", json={"code": "C3", "title": "x"}, headers=_as(client, "alice")
    )
    assert student.status_code == 403


def test_everyone_lists_only_their_courses(client: TestClient, people: People) -> None:
    """Students and course staff see their courses; lab staff see all; others are a 404."""
    codes = {
        name: [c["code"] for c in client.get("/api/v1/courses", headers=_as(client, name)).json()]
        for name in ("alice", "erin", "tina", "uma", "instructor")
    }
    assert codes == {
        "alice": ["T"],
        "erin": ["U"],
        "tina": ["T"],
        "uma": ["U"],
        "instructor": ["T", "U"],
    }
    alice = _as(client, "alice")
    assert (
        client.get(f"/api/v1/courses/{people.course_t}", headers=alice).json()["my_role"]
        == "student"
    )
    assert client.get(f"/api/v1/courses/{people.course_u}", headers=alice).status_code == 404
    assert (
        client.get(f"/api/v1/courses/{people.course_u}", headers=_as(client, "tina")).status_code
        == 404
    )


def test_a_student_never_reads_another_teams_data(client: TestClient, people: People) -> None:
    """alice sees her team, not team B, the class list, or team B's runs."""
    alice, carol = _as(client, "alice"), _as(client, "carol")
    base = f"/api/v1/courses/{people.course_t}"
    teams = client.get(f"{base}/teams", headers=alice).json()
    assert [t["name"] for t in teams] == ["A"]
    assert [m["username"] for m in teams[0]["members"]] == ["alice", "bob"]
    assert client.get(f"{base}/teams/{people.team_b}", headers=alice).status_code == 404
    assert client.get(f"{base}/students", headers=alice).status_code == 404
    run = client.post("/api/v1/runs", json=PULSE_RUN, headers=carol).json()
    assert client.get(f"/api/v1/runs/{run['id']}", headers=alice).status_code == 404
    assert run["id"] not in [r["id"] for r in client.get("/api/v1/runs", headers=alice).json()]
    assert client.get(f"/api/v1/runs/{run['id']}", headers=carol).status_code == 200


def test_an_assistant_sees_only_their_courses_runs_and_people(
    client: TestClient, people: People
) -> None:
    """tina (assistant of T) reads T's class list and team B's run; U's are a 404 to her."""
    run_b = client.post("/api/v1/runs", json=PULSE_RUN, headers=_as(client, "carol")).json()
    run_c = client.post("/api/v1/runs", json=PULSE_RUN, headers=_as(client, "erin")).json()
    tina, uma = _as(client, "tina"), _as(client, "uma")
    assert client.get(f"/api/v1/runs/{run_b['id']}", headers=tina).status_code == 200
    assert client.get(f"/api/v1/runs/{run_c['id']}", headers=tina).status_code == 404
    assert [r["id"] for r in client.get("/api/v1/runs", headers=tina).json()] == [run_b["id"]]
    assert [r["id"] for r in client.get("/api/v1/runs", headers=uma).json()] == [run_c["id"]]
    students = client.get(f"/api/v1/courses/{people.course_t}/students", headers=tina).json()
    assert [s["username"] for s in students] == ["alice", "bob", "carol", "dave"]
    assert (
        client.get(f"/api/v1/courses/{people.course_u}/students", headers=tina).status_code == 404
    )
    assert client.get(f"/api/v1/courses/{people.course_u}/teams", headers=tina).status_code == 404
    refused = client.post(
        f"/api/v1/courses/{people.course_t}/groups", json={"name": "Z"}, headers=tina
    )
    assert refused.status_code == 403


def test_groups_crud(client: TestClient, people: People) -> None:
    """A course instructor adds, renames and deletes groups; names are unique; a group with
    teams cannot be deleted."""
    ivan, base = _as(client, "ivan"), f"/api/v1/courses/{people.course_u}/groups"
    made = client.post(base, json={"name": "B"}, headers=ivan)
    assert made.status_code == 201
    assert client.post(base, json={"name": "B"}, headers=ivan).status_code == 409
    assert client.post(base, json={"name": " bad!"}, headers=ivan).status_code == 422
    renamed = client.patch(f"{base}/{made.json()['id']}", json={"name": "D"}, headers=ivan)
    assert renamed.json()["name"] == "D"
    group_a = next(g for g in client.get(base, headers=ivan).json() if g["name"] == "A")
    assert client.delete(f"{base}/{group_a['id']}", headers=ivan).status_code == 409
    assert client.delete(f"{base}/{made.json()['id']}", headers=ivan).status_code == 204
    assert [g["name"] for g in client.get(base, headers=ivan).json()] == ["A"]
    assert (
        client.post(
            f"/api/v1/courses/{people.course_t}/groups", json={"name": "X"}, headers=ivan
        ).status_code
        == 404
    )


def test_teams_crud_and_one_team_per_student(
    app: FastAPI, client: TestClient, people: People
) -> None:
    """Teams of two in a group; a student in another team is a 409, a third member too."""
    staff, base = _as(client, "instructor"), f"/api/v1/courses/{people.course_t}"
    group = client.post(f"{base}/groups", json={"name": "A"}, headers=staff).json()
    with services_of(app).sessions() as db:
        for name in ("gina", "hal", "kim"):
            users.create(db, username=name, password="pw-" + name)
        db.commit()
    body = {"name": "E", "group_id": group["id"], "members": ["gina", "alice"]}
    taken = client.post(f"{base}/teams", json=body, headers=staff)
    assert taken.status_code == 409 and "already in team A" in taken.json()["detail"]
    three = {"name": "E", "members": ["gina", "hal", "kim"]}
    assert client.post(f"{base}/teams", json=three, headers=staff).status_code == 422
    made = client.post(f"{base}/teams", json={**body, "members": ["gina", "hal"]}, headers=staff)
    assert made.status_code == 201 and made.json()["group"] == "A"
    team = made.json()["id"]
    full = client.post(f"{base}/teams/{team}/members", json={"username": "kim"}, headers=staff)
    assert full.status_code == 409
    hal = next(m["id"] for m in made.json()["members"] if m["username"] == "hal")
    left = client.delete(f"{base}/teams/{team}/members/{hal}", headers=staff).json()
    assert [m["username"] for m in left["members"]] == ["gina"]
    added = client.post(f"{base}/teams/{team}/members", json={"username": "kim"}, headers=staff)
    assert [m["username"] for m in added.json()["members"]] == ["gina", "kim"]
    moved = client.patch(
        f"{base}/teams/{team}", json={"group_id": None, "name": "E2"}, headers=staff
    )
    assert moved.json()["group"] is None and moved.json()["name"] == "E2"
    students = {s["username"]: s for s in client.get(f"{base}/students", headers=staff).json()}
    assert students["kim"]["team"] == "E2" and students["hal"]["team"] is None
    assert client.delete(f"{base}/teams/{team}", headers=staff).status_code == 204


def test_a_team_with_runs_cannot_be_deleted(client: TestClient, people: People) -> None:
    """Deleting a team would orphan its runs: 409, and the team stays."""
    client.post("/api/v1/runs", json=PULSE_RUN, headers=_as(client, "alice"))
    base = f"/api/v1/courses/{people.course_t}/teams/{people.team_a}"
    staff = _as(client, "instructor")
    refused = client.delete(base, headers=staff)
    assert refused.status_code == 409
    assert refused.json()["detail"] == (
        "team A has 1 run(s) and 0 saved model(s), which must be kept: "
        "move its members to other teams instead"
    )
    assert client.get(base, headers=staff).status_code == 200


def test_course_staff_are_managed_by_instructors(client: TestClient, people: People) -> None:
    """Lab staff and course instructors add and remove staff; assistants may not; a course's
    own student cannot be on its staff."""
    base = f"/api/v1/courses/{people.course_u}/staff"
    ivan, uma = _as(client, "ivan"), _as(client, "uma")
    assert (
        client.put(base, json={"username": "tina", "role": "assistant"}, headers=uma).status_code
        == 403
    )
    staff = client.put(base, json={"username": "tina", "role": "assistant"}, headers=ivan).json()
    assert [(s["username"], s["role"]) for s in staff] == [
        ("ivan", "instructor"),
        ("tina", "assistant"),
        ("uma", "assistant"),
    ]
    assert client.put(base, json={"username": "erin"}, headers=ivan).status_code == 409
    assert client.put(base, json={"username": "nobody"}, headers=ivan).status_code == 422
    tina_id = next(s["user_id"] for s in staff if s["username"] == "tina")
    after = client.delete(f"{base}/{tina_id}", headers=ivan).json()
    assert [s["username"] for s in after] == ["ivan", "uma"]
    assert (
        client.get(f"/api/v1/courses/{people.course_u}", headers=_as(client, "tina")).status_code
        == 404
    )


def _team_members(client: TestClient, base: str, headers: dict[str, str]) -> dict[str, list[str]]:
    teams = client.get(f"{base}/teams", headers=headers).json()
    return {t["name"]: [m["username"] for m in t["members"]] for t in teams}


def test_a_student_moves_between_teams_in_one_step(
    app: FastAPI, client: TestClient, people: People
) -> None:
    """PUT …/students/{uid}/team moves alice into a team with room; into a full team it is a
    409 naming team_id and she stays where she was; null takes her out of any team."""
    staff, base = _as(client, "instructor"), f"/api/v1/courses/{people.course_t}"
    students = {s["username"]: s for s in client.get(f"{base}/students", headers=staff).json()}
    alice = students["alice"]["id"]
    group = client.post(f"{base}/groups", json={"name": "G"}, headers=staff).json()
    spare = client.post(f"{base}/teams", json={"name": "S", "group_id": group["id"]}, headers=staff)
    assert spare.json()["members"] == [] and spare.json()["max_members"] == 2
    move = f"{base}/students/{alice}/team"

    full = client.put(move, json={"team_id": people.team_b}, headers=staff)
    assert full.status_code == 409
    assert full.json() == {
        "detail": "team B already has 2 members (at most 2)",
        "code": "conflict",
        "field": "team_id",
    }
    assert _team_members(client, base, staff) == {
        "A": ["alice", "bob"],
        "B": ["carol", "dave"],
        "S": [],
    }

    moved = client.put(move, json={"team_id": spare.json()["id"]}, headers=staff)
    assert moved.status_code == 200, moved.text
    assert (moved.json()["team"], moved.json()["group"]) == ("S", "G")
    assert _team_members(client, base, staff)["A"] == ["bob"]
    assert client.put(move, json={"team_id": spare.json()["id"]}, headers=staff).status_code == 200

    out = client.put(move, json={"team_id": None}, headers=staff)
    assert (out.json()["team"], out.json()["group"]) == (None, "G")
    assert _team_members(client, base, staff)["S"] == []


def test_moving_a_student_is_refused_in_words(client: TestClient, people: People) -> None:
    """Another course's team is a 422 naming team_id; a user not on the class list a 404; an
    assistant a 403; a missing team_id a 422."""
    staff, base = _as(client, "instructor"), f"/api/v1/courses/{people.course_t}"
    students = {s["username"]: s for s in client.get(f"{base}/students", headers=staff).json()}
    move = f"{base}/students/{students['alice']['id']}/team"
    foreign = client.put(move, json={"team_id": people.team_c}, headers=staff)
    assert foreign.status_code == 422
    assert foreign.json()["detail"][0]["loc"] == ["body", "team_id"]
    assert "has no team" in foreign.json()["detail"][0]["msg"]
    other = client.get(f"/api/v1/courses/{people.course_u}/students", headers=staff).json()
    stranger = f"{base}/students/{other[0]['id']}/team"
    assert client.put(stranger, json={"team_id": None}, headers=staff).status_code == 404
    tina = client.put(move, json={"team_id": None}, headers=_as(client, "tina"))
    assert tina.status_code == 403
    assert client.put(move, json={}, headers=staff).status_code == 422
    assert _team_members(client, base, staff)["A"] == ["alice", "bob"]


def test_a_bad_group_name_is_refused_in_words(client: TestClient, people: People) -> None:
    """Not a regular expression: the rule, in a sentence, on the name field."""
    staff = _as(client, "instructor")
    base = f"/api/v1/courses/{people.course_t}/groups"
    for name in ("", " A", "A/B", "x" * 33):
        reply = client.post(base, json={"name": name}, headers=staff)
        assert reply.status_code == 422, name
        [problem] = reply.json()["detail"]
        assert problem["loc"] == ["body", "name"]
        assert problem["msg"].startswith("a group name is 1 to 32 letters, digits"), problem
