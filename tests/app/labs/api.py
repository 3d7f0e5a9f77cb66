"""Helpers for the labs API tests: strict JSON, 422 locations, completed runs."""

from __future__ import annotations

import json
from typing import Any, Protocol

import numpy as np
from fastapi import FastAPI

from app.runs import lifecycle
from app.runs.models import Run
from app.services import services_of


class Reply(Protocol):
    """An HTTP response, from the TestClient or httpx."""

    @property
    def status_code(self) -> int: ...

    @property
    def text(self) -> str: ...

    def json(self) -> Any: ...


def _refuse(constant: str) -> float:
    raise AssertionError(f"the response carries {constant}, which JSON cannot")


def strict_json(reply: Reply) -> Any:
    """The body, refusing NaN and ±Infinity (Python's json would accept them)."""
    assert reply.status_code == 200, reply.text
    return json.loads(reply.text, parse_constant=_refuse)


def error_fields(reply: Reply) -> list[str]:
    """The dotted body locations of a 422's errors (``body`` or ``query`` dropped)."""
    assert reply.status_code == 422, reply.text
    details = reply.json()["detail"]
    assert all(d["msg"] for d in details)
    return [".".join(str(p) for p in d["loc"][1:]) for d in details]


def complete_run(app: FastAPI, *, run_id: int, station_id: int, columns: np.ndarray) -> None:
    """Finish a queued run as its station would, storing ``columns`` (t_s, r, y_deg, u)."""
    with services_of(app).sessions() as db:
        assert lifecycle.claim(db, run_id=run_id, station_id=station_id, simulated=True)
        assert lifecycle.mark_started(db, run_id=run_id, station_id=station_id)
        names = ["t_s", "r", "y_deg", "u"]
        assert lifecycle.finish(
            db,
            run_id=run_id,
            station_id=station_id,
            outcome="completed",
            reason=None,
            names=names,
            columns=columns,
        )
        run = db.get(Run, run_id)
        assert run is not None and run.status == "completed"
