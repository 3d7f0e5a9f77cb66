"""Applying a checked class-list plan: groups, teams, accounts with initial passwords, places.

Initial passwords are random (:func:`app.core.security.new_password`) and returned once, to be
handed out; they are hashed on a few threads (argon2 releases the GIL), so a class of 120 takes
about a second rather than fifteen (``bench/import_speed.py``).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.security import hash_generated_password, new_password
from app.courses import service
from app.courses.class_import import ImportPlan, RowPlan
from app.courses.models import Course, CourseGroup, Team, TeamMember
from app.users.models import Role, User

HASH_THREADS = max(1, min(4, os.cpu_count() or 1))


@dataclass(frozen=True)
class Credential:
    """A new account's initial password, shown once."""

    username: str
    display_name: str
    password: str


def hash_all(passwords: list[str]) -> list[str]:
    """argon2id hashes of generated passwords, computed in parallel, in order."""
    if len(passwords) < 2:
        return [hash_generated_password(p) for p in passwords]
    with ThreadPoolExecutor(max_workers=HASH_THREADS, thread_name_prefix="argon2") as pool:
        return list(pool.map(hash_generated_password, passwords))


def _groups(db: Session, course: Course, plan: ImportPlan) -> dict[str, CourseGroup]:
    for name in plan.new_groups:
        service.create_group(db, course=course, name=name)
    return {g.name: g for g in service.list_groups(db, course=course)}


def _teams(
    db: Session, course: Course, plan: ImportPlan, groups: dict[str, CourseGroup]
) -> dict[str, Team]:
    for name in plan.new_teams:
        service.create_team(db, course=course, name=name, members=[], group=None)
    teams = {t.name: t for t in db.scalars(select(Team).where(Team.course_id == course.id))}
    for name, group in plan.team_groups.items():
        if group is not None and teams[name].group_id is None:
            teams[name].group_id = groups[group].id
    return teams


def _accounts(db: Session, rows: list[RowPlan]) -> list[Credential]:
    new = [p for p in rows if p.user is None]
    passwords = [new_password() for _ in new]
    for p, hashed in zip(new, hash_all(passwords), strict=True):
        name = p.row.display_name or p.row.username
        p.user = User(
            username=p.row.username,
            display_name=name,
            email=p.row.email,
            password_hash=hashed,
            role=Role.STUDENT,
        )
        db.add(p.user)
    db.flush()
    return [
        Credential(p.row.username, p.user.display_name, pw)
        for p, pw in zip(new, passwords, strict=True)
        if p.user is not None
    ]


def apply(db: Session, *, course: Course, plan: ImportPlan) -> list[Credential]:
    """Write ``plan`` (which must have no errors) in the session; the caller commits.

    Returns the new accounts' initial passwords.
    """
    assert not plan.errors, "a plan with errors is never applied"
    groups = _groups(db, course, plan)
    teams = _teams(db, course, plan, groups)
    credentials = _accounts(db, plan.rows)
    for p in plan.rows:
        user = p.user
        assert user is not None
        if p.row.display_name:
            user.display_name = p.row.display_name
        if p.row.email:
            user.email = p.row.email
        group_id = groups[p.group].id if p.group else None
        service.enroll(db, course_id=course.id, user=user, group_id=group_id)
        if p.team and p.joins_team:
            db.add(TeamMember(team_id=teams[p.team].id, user_id=user.id))
    db.flush()
    return credentials
