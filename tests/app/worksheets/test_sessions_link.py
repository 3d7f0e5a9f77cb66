"""Worksheets belong to their team's group's lab session: chosen on opening, checked when staff
name one, its end is the deadline, and it survives the session's deletion as no session."""

from __future__ import annotations

from datetime import datetime, timedelta

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from sqlalchemy import select

from app.core.db import utcnow
from app.courses import service as courses
from app.courses.models import Course, Team
from app.scheduling.models import LabSession
from app.services import services_of
from tests.app.worksheets.support import WORKSHEETS, Cast, error_field, open_lab


@pytest.fixture
def groups(app: FastAPI, cast: Cast) -> dict[str, int]:
    """Team A in group X, team B in group Y; their ids."""
    with services_of(app).sessions() as db:
        course = db.scalars(select(Course).where(Course.code == "T")).one()
        ids: dict[str, int] = {}
        for name, group_name in (("A", "X"), ("B", "Y")):
            group = courses.create_group(db, course=course, name=group_name)
            team = db.scalars(select(Team).where(Team.name == name)).one()
            team.group_id = group.id
            ids[group_name], ids[name] = group.id, team.id
        db.commit()
    return ids


def _session(app: FastAPI, *, group_id: int, lab: int, starts: float, hours: float = 2) -> int:
    """A session of ``group_id`` for ``lab`` starting ``starts`` hours from now."""
    start = utcnow() + timedelta(hours=starts)
    with services_of(app).sessions() as db:
        course_id = db.scalars(select(Course.id).where(Course.code == "T")).one()
        row = LabSession(
            course_id=course_id,
            group_id=group_id,
            lab=lab,
            starts_at=start,
            ends_at=start + timedelta(hours=hours),
        )
        db.add(row)
        db.commit()
        return row.id


def _ends_at(app: FastAPI, session_id: int) -> datetime:
    with services_of(app).sessions() as db:
        row = db.get(LabSession, session_id)
        assert row is not None
        ends: datetime = row.ends_at
        return ends


def _at(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def test_the_session_on_now_is_the_worksheets_and_its_end_the_deadline(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """Of group X's lab-1 sessions (one on now, one next week, one yesterday) and group Y's
    session on now, team A's worksheet gets X's current one, due when it ends."""
    _session(app, group_id=groups["X"], lab=1, starts=-26)
    now_x = _session(app, group_id=groups["X"], lab=1, starts=-0.5)
    _session(app, group_id=groups["X"], lab=1, starts=24 * 7)
    _session(app, group_id=groups["Y"], lab=1, starts=-0.5, hours=3)
    _session(app, group_id=groups["X"], lab=2, starts=-0.5 + 5)
    ws = open_lab(client, cast["alice"], 1)
    assert ws["session_id"] == now_x
    assert _at(ws["due_at"]) == _at(ws["initial_due_at"]) == _ends_at(app, now_x)


def test_without_a_session_on_the_next_one_is_taken(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """Only past and future sessions: the next one, and its end is the deadline."""
    _session(app, group_id=groups["X"], lab=2, starts=-5)
    later = _session(app, group_id=groups["X"], lab=2, starts=48)
    soon = _session(app, group_id=groups["X"], lab=2, starts=3)
    ws = open_lab(client, cast["bob"], 2)
    assert ws["session_id"] == soon != later
    assert _at(ws["due_at"]) == _ends_at(app, soon)


def test_no_session_to_come_keeps_the_templates_deadline(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """A group whose lab-3 session is over, and a team without a group: no session, due the
    template's 90 minutes after opening."""
    _session(app, group_id=groups["X"], lab=3, starts=-3)
    late = open_lab(client, cast["alice"], 3)
    with services_of(app).sessions() as db:
        team = db.get(Team, groups["B"])
        assert team is not None
        team.group_id = None
        db.commit()
    lonely = open_lab(client, cast["carol"], 3)
    for ws in (late, lonely):
        assert ws["session_id"] is None
        assert _at(ws["due_at"]) - _at(ws["opened_at"]) == timedelta(minutes=90)


def test_staff_name_a_session_and_their_due_at_wins(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """The assistant names next week's session for team A with an own deadline."""
    _session(app, group_id=groups["X"], lab=1, starts=-0.5)
    chosen = _session(app, group_id=groups["X"], lab=1, starts=24 * 7)
    body = {"team_id": groups["A"], "session_id": chosen, "due_at": "2099-01-01T10:00:00Z"}
    ws = open_lab(client, cast["ta"], 1, **body)
    assert ws["session_id"] == chosen and ws["due_at"].startswith("2099-01-01T10:00")
    student = client.post(WORKSHEETS, json={"lab": 2, "session_id": chosen}, headers=cast["bob"])
    assert error_field(student) == "session_id"


def test_a_session_that_is_not_the_teams_is_refused(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """No such session, another group's, another lab's: 422 on session_id, nothing opened;
    an ended session without a due_at: 422 on due_at."""
    other_group = _session(app, group_id=groups["Y"], lab=1, starts=1)
    other_lab = _session(app, group_id=groups["X"], lab=2, starts=1)
    ended = _session(app, group_id=groups["X"], lab=1, starts=-5)
    for wrong in (987654, other_group, other_lab):
        body = {"lab": 1, "team_id": groups["A"], "session_id": wrong}
        reply = client.post(WORKSHEETS, json=body, headers=cast["ta"])
        assert error_field(reply) == "session_id"
    body = {"lab": 1, "team_id": groups["A"], "session_id": ended}
    assert error_field(client.post(WORKSHEETS, json=body, headers=cast["ta"])) == "due_at"
    mine = client.get(WORKSHEETS, params={"lab": 1}, headers=cast["alice"])
    assert mine.status_code == 200 and mine.json() == []


def test_deleting_the_session_leaves_the_worksheet_without_one(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """The instructor deletes the session: the worksheet stays, with no session, same deadline."""
    session_id = _session(app, group_id=groups["X"], lab=1, starts=-0.5)
    ws = open_lab(client, cast["alice"], 1)
    reply = client.delete(f"/api/v1/sessions/{session_id}", headers=cast["prof"])
    assert reply.status_code == 200, reply.text
    after = client.get(f"{WORKSHEETS}/{ws['id']}", headers=cast["alice"])
    assert after.status_code == 200
    assert after.json()["session_id"] is None and after.json()["due_at"] == ws["due_at"]


def test_analytics_per_session(
    app: FastAPI, client: TestClient, cast: Cast, groups: dict[str, int]
) -> None:
    """Group X's and group Y's sessions are reported apart."""
    x = _session(app, group_id=groups["X"], lab=1, starts=-0.5)
    y = _session(app, group_id=groups["Y"], lab=1, starts=-0.5)
    open_lab(client, cast["alice"], 1)
    open_lab(client, cast["carol"], 1)
    assert open_lab(client, cast["dave"], 1)["session_id"] == y
    url = f"/api/v1/courses/{cast.course_id}/worksheet-analytics"
    counts = []
    for session_id in (x, y):
        params = {"lab": 1, "session_id": session_id}
        reply = client.get(url, params=params, headers=cast["ta"])
        assert reply.status_code == 200, reply.text
        counts.append(reply.json()["total"]["opened"])
    assert counts == [1, 1]
    everything = client.get(url, params={"lab": 1}, headers=cast["ta"]).json()
    assert everything["total"]["opened"] == 2
