"""The worksheet tests' cast: course T's teams (make_lab), its assistant and instructor, an
assistant of another course, and helpers for stored runs and saves."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.courses import service as courses
from app.courses.models import Course, CourseStaff, StaffRole, Team
from app.labs import team_models
from app.labs.models import ModelSource
from app.labs.plant import PlantModel
from app.services import services_of
from app.users import service as users
from app.users.models import Role, User
from tests.app.labs.api import complete_run
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab

WORKSHEETS = "/api/v1/worksheets"


@dataclass
class Cast:
    """Bearer headers by person (made on first use: logins cost a password hash), course T."""

    client: TestClient
    course_id: int
    headers: dict[str, dict[str, str]] = field(default_factory=dict)

    def __getitem__(self, name: str) -> dict[str, str]:
        if name not in self.headers:
            password = "instructor" if name == "instructor" else "pw-" + name
            self.headers[name] = api_token(self.client, name, password)
        return self.headers[name]


def _staff(db: Session, *, username: str, course: Course, role: StaffRole) -> None:
    user = users.create(db, username=username, password="pw-" + username, role=Role.ASSISTANT)
    db.add(CourseStaff(course_id=course.id, user_id=user.id, role=role))


def make_cast(app: FastAPI, client: TestClient) -> Cast:
    """ta (assistant of T), prof (instructor of T), ta2 (assistant of another course U)."""
    with services_of(app).sessions() as db:
        course = db.scalars(select(Course).where(Course.code == "T")).one()
        other = courses.create_course(db, code="U", title="Another course")
        _staff(db, username="ta", course=course, role=StaffRole.ASSISTANT)
        _staff(db, username="prof", course=course, role=StaffRole.INSTRUCTOR)
        _staff(db, username="ta2", course=other, role=StaffRole.ASSISTANT)
        db.commit()
        course_id = course.id
    return Cast(client, course_id)


def team_id(app: FastAPI, name: str) -> int:
    """The id of team ``name`` of course T."""
    with services_of(app).sessions() as db:
        return int(db.scalars(select(Team.id).where(Team.name == name)).one())


def stored_run(client: TestClient, app: FastAPI, lab: Lab, headers: dict[str, str]) -> int:
    """A completed open-loop run of the caller's team with 200 samples of a ramp-like angle."""
    reply = client.post("/api/v1/runs", json=PULSE_RUN, headers=headers)
    assert reply.status_code == 201, reply.text
    run_id = int(reply.json()["id"])
    t = np.arange(200) * 0.01
    u = np.where(t < 1.0, 20.0, 0.0)
    columns = np.vstack([t, u, np.cumsum(u) * 0.0834 * 10, u])
    complete_run(app, run_id=run_id, station_id=lab.station_ids["S01"], columns=columns)
    return run_id


def saved_model(app: FastAPI, *, team: str, username: str) -> int:
    """A manual team model saved for ``team``; its id."""
    with services_of(app).sessions() as db:
        user = db.scalars(select(User).where(User.username == username)).one()
        row = team_models.save(
            db,
            team_id=team_id(app, team),
            user=user,
            model=PlantModel(8.2, 1.0, 41.0, 0.0),
            source=ModelSource.MANUAL,
        )
        db.commit()
        return row.id


def open_lab(client: TestClient, headers: dict[str, str], lab: int = 1, **more: Any) -> Any:
    """``POST /api/v1/worksheets`` for ``lab``; the worksheet (200 or 201)."""
    reply = client.post(WORKSHEETS, json={"lab": lab, **more}, headers=headers)
    assert reply.status_code in (200, 201), reply.text
    return reply.json()


def save(
    client: TestClient,
    headers: dict[str, str],
    ws_id: int,
    answers: dict[str, Any],
    *,
    base: int,
    client_id: str = "page-1",
) -> Any:
    """``PUT …/answers``; the reply (any status)."""
    body = {"base_revision": base, "client_id": client_id, "answers": answers}
    return client.put(f"{WORKSHEETS}/{ws_id}/answers", json=body, headers=headers)


def error_field(reply: Any) -> str:
    """The dotted field of a 422's single error."""
    assert reply.status_code == 422, reply.text
    [detail] = reply.json()["detail"]
    assert detail["msg"]
    return ".".join(str(p) for p in detail["loc"][1:])
