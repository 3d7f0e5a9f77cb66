"""The demo course: an instructor, an assistant, four students in two teams, 15 stations."""

from __future__ import annotations

import json
import os
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses import service as courses
from app.courses.models import Course, CourseStaff, StaffRole
from app.stations import service as stations
from app.stations.models import Station
from app.users import service as users
from app.users.models import Role

COURSE_CODE = "CTRL3"
N_STATIONS = 15
DEMO_LOGINS = (
    ("instructor", "instructor", Role.INSTRUCTOR),
    ("assistant", "assistant", Role.ASSISTANT),
    *((f"student{i}", "student", Role.STUDENT) for i in range(1, 5)),
)

DEMO_TEAMS = (("A", "Team 1", ("student1", "student2")), ("B", "Team 2", ("student3", "student4")))


def station_name(index: int) -> str:
    """Demo station names: S01 … S15."""
    return f"S{index:02d}"


def is_seeded(db: Session) -> bool:
    """True when the demo course exists already."""
    return db.scalars(select(Course).where(Course.code == COURSE_CODE)).first() is not None


def seed(db: Session) -> bool:
    """Create the demo course unless it exists; returns True if it created it."""
    if is_seeded(db):
        return False
    people = {
        name: users.create(db, username=name, password=pw, role=role)
        for name, pw, role in DEMO_LOGINS
    }
    course = courses.create_course(db, code=COURSE_CODE, title="Control Engineering 3 (demo)")
    db.add(
        CourseStaff(course_id=course.id, user_id=people["assistant"].id, role=StaffRole.ASSISTANT)
    )
    for group_name, team_name, members in DEMO_TEAMS:
        group = courses.create_group(db, course=course, name=group_name)
        team_members = [people[m] for m in members]
        courses.create_team(db, course=course, name=team_name, group=group, members=team_members)
    for i in range(1, N_STATIONS + 1):
        stations.create(db, name=station_name(i), kind="sim")
    return True


def rotate_station_tokens(db: Session) -> dict[str, str]:
    """New agent tokens for the demo stations (the demo's own agents use them); name → token."""
    names = [station_name(i) for i in range(1, N_STATIONS + 1)]
    found = db.scalars(select(Station).where(Station.name.in_(names)).order_by(Station.name))
    return {s.name: stations.rotate_token(db, station=s) for s in found}


def write_stations_file(
    path: Path, tokens: dict[str, str], ports: dict[str, str] | None = None
) -> None:
    """Write ``[{name, token, seed[, port]}]`` for ``nxtlab agent --stations-file`` (owner-only
    file). ``seed`` is 1, 2, … in name order: each simulated station keeps its own motor (the
    demo's virtual bricks use the same seeds); ``ports`` maps a station name to its brick's link
    (``tcp://…``) for ``--device nxt``."""
    entries: list[dict[str, str | int]] = []
    for index, (name, token) in enumerate(sorted(tokens.items()), start=1):
        entry: dict[str, str | int] = {"name": name, "token": token, "seed": index}
        if ports and name in ports:
            entry["port"] = ports[name]
        entries.append(entry)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "w") as handle:
        json.dump(entries, handle, indent=1)
