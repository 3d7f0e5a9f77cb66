"""app/courses/access.py: who may see and manage which course, team and student."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi import FastAPI
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.errors import Forbidden, NotFound
from app.courses import access
from app.services import services_of
from app.users import service as users
from app.users.models import Role, User
from tests.support.factories import Lab
from tests.support.people import People, make_people


@pytest.fixture
def db(app: FastAPI, lab: Lab) -> Iterator[Session]:
    """A session on the app's database; the engine is disposed after (no server runs here to
    dispose of it, and PostgreSQL connections must not be left to the garbage collector)."""
    with services_of(app).sessions() as session:
        yield session
    services_of(app).engine.dispose()


@pytest.fixture
def people(db: Session) -> People:
    """Courses T and U with their teams and staff."""
    return make_people(db)


def _user(db: Session, username: str) -> User:
    return db.scalars(select(User).where(User.username == username)).one()


def test_a_student_sees_their_own_team_and_course_only(db: Session, people: People) -> None:
    """alice (team A of T) sees team A and course T; not team B, not course U."""
    alice = _user(db, "alice")
    assert access.can_see_team(db, user=alice, team_id=people.team_a)
    assert not access.can_see_team(db, user=alice, team_id=people.team_b)
    assert not access.can_see_team(db, user=alice, team_id=people.team_c)
    assert access.visible_team_ids(db, user=alice) == {people.team_a}
    assert access.visible_course_ids(db, user=alice) == {people.course_t}
    assert access.require_course_member(db, user=alice, course_id=people.course_t).code == "T"
    with pytest.raises(NotFound):
        access.require_course_member(db, user=alice, course_id=people.course_u)
    with pytest.raises(NotFound):
        access.require_team(db, user=alice, team_id=people.team_b)
    with pytest.raises(NotFound):  # a student is no staff: the course's staff pages are a 404
        access.require_course(db, user=alice, course_id=people.course_t)


def test_an_assistant_sees_their_course_but_cannot_manage_it(db: Session, people: People) -> None:
    """tina (assistant of T) sees T's teams, not U's; managing T is a 403, U a 404."""
    tina = _user(db, "tina")
    assert access.visible_team_ids(db, user=tina) == {people.team_a, people.team_b}
    assert access.visible_course_ids(db, user=tina) == {people.course_t}
    assert access.staff_role(db, user=tina, course_id=people.course_t) == "assistant"
    assert access.require_course(db, user=tina, course_id=people.course_t).code == "T"
    with pytest.raises(Forbidden):
        access.require_course(db, user=tina, course_id=people.course_t, manage=True)
    with pytest.raises(NotFound):
        access.require_course(db, user=tina, course_id=people.course_u)
    assert not access.can_see_team(db, user=tina, team_id=people.team_c)


def test_lab_staff_see_and_manage_every_course(db: Session, people: People) -> None:
    """The lab's instructor sees every team and course without being on any staff list."""
    instructor = _user(db, "instructor")
    assert access.visible_team_ids(db, user=instructor) is None
    assert access.visible_course_ids(db, user=instructor) is None
    course = access.require_course(db, user=instructor, course_id=people.course_u, manage=True)
    assert course.code == "U"
    assert access.can_see_team(db, user=instructor, team_id=people.team_c)


def test_a_course_instructor_manages_their_course_only(db: Session, people: People) -> None:
    """ivan (instructor of U, not lab staff) manages U; T does not exist for him."""
    ivan = _user(db, "ivan")
    assert access.require_course(db, user=ivan, course_id=people.course_u, manage=True).code == "U"
    with pytest.raises(NotFound):
        access.require_course(db, user=ivan, course_id=people.course_t, manage=True)
    assert access.visible_team_ids(db, user=ivan) == {people.team_c}


def test_who_may_act_on_a_students_account(db: Session, people: People) -> None:
    """Course staff act on their own students (assistants not on passwords); others get 404."""
    erin, alice = _user(db, "erin"), _user(db, "alice")
    ivan, uma, tina = _user(db, "ivan"), _user(db, "uma"), _user(db, "tina")
    assert access.require_student(db, user=ivan, student_id=erin.id, manage=True) is erin
    assert access.require_student(db, user=uma, student_id=erin.id) is erin
    with pytest.raises(Forbidden):
        access.require_student(db, user=uma, student_id=erin.id, manage=True)
    with pytest.raises(NotFound):
        access.require_student(db, user=tina, student_id=erin.id)
    with pytest.raises(NotFound):  # a student never acts on a classmate
        access.require_student(db, user=alice, student_id=_user(db, "bob").id)
    with pytest.raises(NotFound):  # a course instructor cannot touch a colleague's account
        access.require_student(db, user=ivan, student_id=uma.id, manage=True)


def test_lab_staff_act_on_students_but_only_admins_on_instructors(
    db: Session, people: People
) -> None:
    """An instructor resets any student; an instructor's account needs an admin."""
    instructor, alice = _user(db, "instructor"), _user(db, "alice")
    assert access.require_student(db, user=instructor, student_id=alice.id, manage=True) is alice
    other = users.create(db, username="inst2", password="pw-inst2", role=Role.INSTRUCTOR)
    with pytest.raises(Forbidden):
        access.require_student(db, user=instructor, student_id=other.id, manage=True)
    admin = users.create(db, username="root", password="pw-root", role=Role.ADMIN)
    assert access.require_student(db, user=admin, student_id=other.id, manage=True) is other
