"""Launches from the test LMS: learners and instructors signed in (made on their first launch,
matched by issuer and subject after), in the course of their LMS context, on the linked page."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import Course, CourseStaff, CourseStudent
from app.lti.models import LtiUser
from app.users import service as users
from app.users.models import User
from tests.app.lti.conftest import authorize, counts, launch, post_launch
from tests.support.lti_platform import TestPlatform


def _me(client: TestClient) -> dict[str, object]:
    reply = client.get("/api/v1/me")
    assert reply.status_code == 200, reply.text
    body: dict[str, object] = reply.json()
    return body


def _course(db: Session) -> Course:
    return db.scalars(select(Course).where(Course.title == "Control Engineering 3")).one()


def test_a_learner_is_made_signed_in_and_lands_on_the_linked_page(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    reply = launch(client, platform, "lena")
    assert reply.status_code == 303, reply.text
    assert reply.headers["location"] == "/labs/1"
    me = _me(client)
    assert me["display_name"] == "Lena Learner"
    assert me["role"] == "student"
    page = client.get("/labs/1")
    assert page.status_code == 200 and "Lena Learner" in page.text

    course = _course(db)
    assert course.code == "CTRL301"
    user = db.get(User, me["id"])
    assert user is not None and user.username == "lena" and user.email == "lena@uni.example.edu"
    assert db.get(CourseStudent, (course.id, user.id)) is not None
    courses = client.get("/api/v1/courses").json()
    assert [(c["code"], c["my_role"]) for c in courses] == [("CTRL301", "student")]


def test_an_instructor_teaches_the_same_course_and_a_teaching_assistant_assists(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    assert launch(client, platform, "lena").status_code == 303
    assert launch(client, platform, "ian").status_code == 303
    ian = _me(client)
    assert ian["role"] == "assistant"  # course staff only: not lab staff
    course = _course(db)
    staff = db.get(CourseStaff, (course.id, ian["id"]))
    assert staff is not None and staff.role == "instructor"
    mine = client.get(f"/api/v1/courses/{course.id}").json()
    assert mine["my_role"] == "instructor"
    students = client.get(f"/api/v1/courses/{course.id}/students").json()
    assert [s["username"] for s in students] == ["lena"]

    assert launch(client, platform, "tara").status_code == 303
    tara = _me(client)
    staff = db.get(CourseStaff, (course.id, tara["id"]))
    assert staff is not None and staff.role == "assistant"
    assert len(db.scalars(select(Course)).all()) == 2  # make_lab's T, and this one


def test_the_next_launch_matches_the_user_by_issuer_and_subject(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    assert launch(client, platform, "lena").status_code == 303
    first = _me(client)["id"]
    before = counts(db)
    platform.users["lena"].name = "Lena L. Learner"  # renamed in the LMS
    platform.users["lena"].email = "lena.learner@uni.example.edu"
    assert launch(client, platform, "lena").status_code == 303
    again = _me(client)
    assert again["id"] == first
    assert again["display_name"] == "Lena L. Learner"
    after = counts(db)
    assert {k: after[k] - before[k] for k in after} == {k: 0 for k in after}
    link = db.scalars(select(LtiUser)).one()
    assert (link.issuer, link.subject) == (platform.issuer, "sub-lena")


def test_an_lms_user_never_takes_over_a_local_account_of_the_same_name(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    platform.add_user("alice", role="learner", email="alice@uni.example.edu")
    assert launch(client, platform, "alice").status_code == 303
    me = _me(client)
    local = users.get_by_username(db, username="alice")
    assert local is not None and me["id"] != local.id
    assert me["username"] == "alice-2"


def test_the_launch_session_may_be_framed_by_its_lms_only(
    client: TestClient, platform: TestPlatform
) -> None:
    before = client.get("/login")
    assert "frame-ancestors 'none'" in before.headers["content-security-policy"]
    assert launch(client, platform, "lena").status_code == 303
    page = client.get("/labs/1")
    policy = page.headers["content-security-policy"]
    assert f"frame-ancestors 'self' {platform.base_url}" in policy
    assert "x-frame-options" not in page.headers


def test_two_logins_at_once_in_one_browser_both_land(
    client: TestClient, platform: TestPlatform
) -> None:
    """Two of the LMS's frames on one page log in at once: each keeps its own state cookie."""
    first = authorize(client, platform, "lena")
    second = authorize(client, platform, "lena")
    assert post_launch(client, first).status_code == 303
    assert post_launch(client, second).status_code == 303
