"""An LMS course is linked to an existing nxtlab course by an instructor of both: its next
launches land there."""

from __future__ import annotations

from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses.models import Course, CourseStaff, StaffRole
from app.users import service as users
from tests.app.lti.conftest import csrf, launch
from tests.support.lti_platform import TestPlatform


def _ids(db: Session) -> tuple[int, int]:
    made = db.scalars(select(Course).where(Course.code == "CTRL301")).one()
    existing = db.scalars(select(Course).where(Course.code == "T")).one()
    return made.id, existing.id


def test_an_instructor_of_both_links_the_lms_course_to_an_existing_one(
    client: TestClient, platform: TestPlatform, db: Session
) -> None:
    assert launch(client, platform, "ian").status_code == 303
    made, existing = _ids(db)
    ian = users.get_by_username(db, username="ian")
    assert ian is not None
    [context] = client.get(f"/api/v1/lti/courses/{made}/contexts").json()
    assert (context["context_id"], context["memberships"], context["grades"]) == (
        "course-42",
        True,
        True,
    )
    url = f"/api/v1/lti/courses/{made}/contexts/{context['id']}"
    refused = client.put(url, json={"course_id": existing}, headers=csrf(client))
    assert refused.status_code == 404  # not (yet) a teacher of T: T is not disclosed

    db.add(CourseStaff(course_id=existing, user_id=ian.id, role=StaffRole.INSTRUCTOR))
    db.commit()
    moved = client.put(url, json={"course_id": existing}, headers=csrf(client))
    assert moved.status_code == 200, moved.text
    assert [c["course_id"] for c in moved.json()] == [existing]

    assert launch(client, platform, "lena").status_code == 303
    mine = {c["code"]: c["my_role"] for c in client.get("/api/v1/courses").json()}
    assert mine == {"T": "student"}
