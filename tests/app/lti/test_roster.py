"""Names and roles: the course's class list synchronised from the test LMS (its token endpoint
and paged memberships service over HTTP), by the CSV import's rules and report."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import Course
from app.users import service as users
from app.users.models import Role
from tests.app.lti.conftest import counts, launch
from tests.support.lti_platform import TestPlatform
from tests.support.lti_services import NRPS_SCOPE


def _instructor_launch(client: TestClient, lms: TestPlatform) -> int:
    """Ian launches (the course is made); the course's id. The tool's keys are the LMS's to
    check the client assertions with."""
    assert launch(client, lms, "ian").status_code == 303
    lms.tool_jwks = client.get("/lti/jwks").json()
    course = client.get("/api/v1/courses").json()
    return int(next(c["id"] for c in course if c["code"] == "CTRL301"))


def _sync(client: TestClient, course_id: int) -> dict[str, object]:
    reply = client.post(
        f"/api/v1/lti/courses/{course_id}/roster", headers={"X-CSRF-Token": _csrf(client)}
    )
    assert reply.status_code == 200, reply.text
    body: dict[str, object] = reply.json()
    return body


def _csrf(client: TestClient) -> str:
    page = client.get("/settings").text
    return page.split('name="csrf-token" content="')[1].split('"')[0]


def test_the_class_list_comes_from_the_lms_with_the_imports_report(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    platform.add_user("lou", role="learner", name="Lou Student")
    platform.add_user("old", role="learner", name="Gone Student")
    platform.statuses["old"] = "Inactive"
    course_id = _instructor_launch(client, platform)

    report = _sync(client, course_id)
    assert report["created"] == 3  # lena, lou, tara: ian launched already
    rows = {r["username"]: r for r in report["rows"]}  # type: ignore[attr-defined]
    assert set(rows) == {"lena", "lou"}
    assert rows["lou"]["action"] == "create"
    assert "added to the class list" in rows["lou"]["changes"]
    assert {(s["username"], s["role"]) for s in report["staff"]} == {  # type: ignore[attr-defined]
        ("ian", "instructor"),
        ("tara", "assistant"),
    }
    assert report["skipped"] == ["Gone Student"]
    assert [s for s in platform.access_tokens.values()] == [NRPS_SCOPE]
    students = client.get(f"/api/v1/courses/{course_id}/students").json()
    assert sorted(s["username"] for s in students) == ["lena", "lou"]
    lou = users.get_by_username(db, username="lou")
    assert lou is not None and lou.display_name == "Lou Student" and lou.role == Role.STUDENT

    platform.users["lou"].name = "Louise Student"
    again = _sync(client, course_id)
    again_rows = {r["username"]: r for r in again["rows"]}  # type: ignore[attr-defined]
    assert again["created"] == 0
    assert again_rows["lou"]["action"] == "update"
    assert again_rows["lou"]["changes"] == ["display name"]
    assert again_rows["lena"]["action"] == "unchanged"
    db.expire_all()
    assert users.get_by_username(db, username="lou").display_name == "Louise Student"  # type: ignore[union-attr]
    lena_launch = launch(client, platform, "lena")  # a synced student launches: the same user
    assert lena_launch.status_code == 303
    assert client.get("/api/v1/me").json()["username"] == "lena"


def test_a_sync_the_import_rules_refuse_changes_nothing(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    course_id = _instructor_launch(client, platform)
    platform.add_user("newbie", role="learner")
    platform.users["ian"].roles = platform.users["lena"].roles  # a teacher listed as a learner
    before = counts(db)
    reply = client.post(
        f"/api/v1/lti/courses/{course_id}/roster", headers={"X-CSRF-Token": _csrf(client)}
    )
    assert reply.status_code == 422, reply.text
    [problem] = reply.json()["detail"]
    assert "not a student's" in problem["msg"] and problem["field"] == "username"
    assert counts(db) == before  # not even newbie's account


def test_an_lms_that_is_down_is_reported_and_nothing_changes(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    course_id = _instructor_launch(client, platform)
    platform.down = True
    before = counts(db)
    reply = client.post(
        f"/api/v1/lti/courses/{course_id}/roster", headers={"X-CSRF-Token": _csrf(client)}
    )
    assert reply.status_code == 502
    assert "Test LMS refused" in reply.json()["detail"]
    assert counts(db) == before
    platform.down = False
    assert _sync(client, course_id)["created"] == 2


def test_a_course_never_launched_from_an_lms_has_no_lms_class_list(
    client: TestClient, platform: TestPlatform, staff: dict[str, str], db: Session
) -> None:
    course = db.scalars(select(Course).where(Course.code == "T")).one()
    reply = client.post(f"/api/v1/lti/courses/{course.id}/roster", headers=staff)
    assert reply.status_code == 409
    assert "has no LMS class list" in reply.json()["detail"]


def test_only_the_courses_instructors_sync_it(client: TestClient, platform: TestPlatform) -> None:
    course_id = _instructor_launch(client, platform)
    assert launch(client, platform, "tara").status_code == 303
    reply = client.post(
        f"/api/v1/lti/courses/{course_id}/roster", headers={"X-CSRF-Token": _csrf(client)}
    )
    assert reply.status_code == 403


def test_an_instructors_launch_synchronises_the_class_list(
    client: TestClient, platform: TestPlatform
) -> None:
    platform.add_user("lou", role="learner", name="Lou Student")
    platform.tool_jwks = client.get("/lti/jwks").json()
    assert launch(client, platform, "lena").status_code == 303
    assert platform.access_tokens == {}  # a learner's launch does not sync
    assert launch(client, platform, "ian").status_code == 303  # the sync runs after the reply
    course = next(c for c in client.get("/api/v1/courses").json() if c["code"] == "CTRL301")
    students = client.get(f"/api/v1/courses/{course['id']}/students").json()
    assert sorted(s["username"] for s in students) == ["lena", "lou"]
