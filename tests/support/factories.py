"""Rows for tests, made through the services (the same code paths the app uses)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from sqlalchemy.orm import Session

from app.courses import service as courses
from app.stations import service as stations
from app.users import service as users
from app.users.models import Role
from hardware.control.spec import RunSpec, spec_from_dict

PULSE_RUN: dict[str, Any] = {
    "ts_ms": 10,
    "duration_s": 10.0,
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0},
    "controller": {"kind": "open_loop"},
}


def station_spec(body: dict[str, Any]) -> RunSpec:
    """The spec a station executes for an open-loop API ``body`` like :data:`PULSE_RUN`."""
    assert body.get("controller", {"kind": "open_loop"}) == {"kind": "open_loop"}
    fields = ("ts_ms", "duration_s", "reference", "limits")
    return spec_from_dict({k: body[k] for k in fields if k in body})


@dataclass(frozen=True)
class Lab:
    """A small lab: an instructor, two teams of two, and station tokens by name."""

    station_tokens: dict[str, str]
    station_ids: dict[str, int]


def make_lab(db: Session, *, n_stations: int = 2) -> Lab:
    """instructor/instructor; alice+bob in team A, carol+dave in team B; stations S01…"""
    users.create(db, username="instructor", password="instructor", role=Role.INSTRUCTOR)
    people = {
        n: users.create(db, username=n, password="pw-" + n)
        for n in ("alice", "bob", "carol", "dave")
    }
    course = courses.create_course(db, code="T", title="Test course")
    courses.create_team(
        db, course=course, name="A", group=None, members=[people["alice"], people["bob"]]
    )
    courses.create_team(
        db, course=course, name="B", group=None, members=[people["carol"], people["dave"]]
    )
    tokens, ids = {}, {}
    for i in range(1, n_stations + 1):
        station, token = stations.create(db, name=f"S{i:02d}")
        tokens[station.name], ids[station.name] = token, station.id
    db.commit()
    return Lab(tokens, ids)
