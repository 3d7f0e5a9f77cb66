"""Submitting, reading, listing and cancelling runs; bad input gets a 422 naming the field."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.conftest import api_token
from tests.support.factories import PULSE_RUN


def _with(**changes: Any) -> dict[str, Any]:
    body = {**PULSE_RUN}
    body.update(changes)
    return body


BAD_BODIES = [
    ("ts_ms", _with(ts_ms=0)),
    ("ts_ms", _with(ts_ms=10.5)),
    ("ts_ms", _with(ts_ms=5000)),
    ("duration_s", _with(duration_s=1000)),
    ("duration_s", _with(duration_s=-1)),
    ("reference.pulse.amplitude", _with(reference={**PULSE_RUN["reference"], "amplitude": 1e300})),
    ("reference.pulse.width_s", _with(reference={**PULSE_RUN["reference"], "width_s": 0})),
    ("reference.width_s", _with(reference={**PULSE_RUN["reference"], "width_s": 9})),
    ("reference", _with(reference={"kind": "square", "amplitude": 1})),
    ("controller.lti.D", _with(controller={"kind": "lti"})),
    (
        "controller.B",
        _with(
            controller={
                "kind": "lti",
                "A": [[0.5]],
                "B": [[1]],
                "C": [[1]],
                "D": [[0, 0]],
                "E": [[0]],
            }
        ),
    ),
    ("limits.u_max", _with(limits={"u_max": 101})),
    ("station_id", _with(station_id=999)),
    ("colour", _with(colour="red")),
]


@pytest.mark.parametrize(("field", "body"), BAD_BODIES, ids=[f for f, _ in BAD_BODIES])
def test_bad_run_input_gets_422_naming_the_field(
    client: TestClient, field: str, body: dict[str, Any]
) -> None:
    """Every malformed experiment is refused before it is queued, saying which field and why."""
    headers = api_token(client, "alice", "pw-alice")
    reply = client.post("/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 422, reply.text
    locations = [".".join(str(p) for p in e["loc"][1:]) for e in reply.json()["detail"]]
    assert field in locations, locations
    assert all(e["msg"] for e in reply.json()["detail"])
    assert client.get("/api/v1/runs", headers=headers).json() == []


@pytest.mark.parametrize("raw", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_numbers_are_refused(client: TestClient, raw: str) -> None:
    """JSON extensions for NaN and infinity never reach a station."""
    headers = {**api_token(client, "alice", "pw-alice"), "Content-Type": "application/json"}
    text = (
        f'{{"ts_ms": 10, "duration_s": {raw}, "reference": {{"kind": "step", "amplitude": 20}},'
        ' "controller": {"kind": "open_loop"}}'
    )
    reply = client.post("/api/v1/runs", content=text, headers=headers)
    assert reply.status_code == 422
    assert reply.json()["detail"][0]["loc"] == ["body", "duration_s"]


def test_malformed_json_is_a_422_not_a_500(client: TestClient) -> None:
    """A truncated body is a client error."""
    headers = {**api_token(client, "alice", "pw-alice"), "Content-Type": "application/json"}
    assert client.post("/api/v1/runs", content='{"ts_ms": 1', headers=headers).status_code == 422


def test_a_queued_run_reports_its_position_and_can_be_cancelled(client: TestClient) -> None:
    """With no station online a run waits in the queue; its owner can cancel it once."""
    headers = api_token(client, "alice", "pw-alice")
    first = client.post("/api/v1/runs", json=PULSE_RUN, headers=headers).json()
    second = client.post("/api/v1/runs", json=PULSE_RUN, headers=headers).json()
    assert (first["status"], first["queue_position"]) == ("queued", 1)
    assert second["queue_position"] == 2
    assert client.get(f"/api/v1/runs/{first['id']}/data", headers=headers).status_code == 409
    cancelled = client.post(f"/api/v1/runs/{first['id']}/cancel", headers=headers)
    assert cancelled.json()["status"] == "cancelled"
    assert client.post(f"/api/v1/runs/{first['id']}/cancel", headers=headers).status_code == 409
    assert client.get(f"/api/v1/runs/{second['id']}", headers=headers).json()["queue_position"] == 1


def test_students_see_only_their_own_teams_runs(client: TestClient) -> None:
    """Bob shares Alice's team and sees her run; Carol gets 404; the instructor sees all."""
    alice = api_token(client, "alice", "pw-alice")
    run_id = client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()["id"]
    bob, carol = api_token(client, "bob", "pw-bob"), api_token(client, "carol", "pw-carol")
    teacher = api_token(client, "instructor", "instructor")
    assert client.get(f"/api/v1/runs/{run_id}", headers=bob).status_code == 200
    assert client.get(f"/api/v1/runs/{run_id}", headers=carol).status_code == 404
    assert client.post(f"/api/v1/runs/{run_id}/cancel", headers=carol).status_code == 404
    assert client.get(f"/api/v1/runs/{run_id}/data", headers=carol).status_code == 404
    assert client.get("/api/v1/runs", headers=carol).json() == []
    assert [r["id"] for r in client.get("/api/v1/runs", headers=teacher).json()] == [run_id]


def test_unknown_run_is_404(client: TestClient) -> None:
    """A run id that does not exist."""
    headers = api_token(client, "alice", "pw-alice")
    assert client.get("/api/v1/runs/424242", headers=headers).status_code == 404


def test_stations_list_and_registration(client: TestClient) -> None:
    """Everyone sees the stations; only instructors register one, getting its token once."""
    alice, teacher = (
        api_token(client, "alice", "pw-alice"),
        api_token(client, "instructor", "instructor"),
    )
    listed = client.get("/api/v1/stations", headers=alice).json()
    assert [(s["name"], s["status"], s["simulated"]) for s in listed] == [
        ("S01", "offline", True),
        ("S02", "offline", True),
    ]
    assert client.post("/api/v1/stations", json={"name": "S03"}, headers=alice).status_code == 403
    created = client.post("/api/v1/stations", json={"name": "S03"}, headers=teacher)
    assert created.status_code == 201 and created.json()["token"].startswith("nxs_")
    again = client.post("/api/v1/stations", json={"name": "S03"}, headers=teacher)
    assert again.status_code == 409
