"""Instructor actions on stations over REST: out of service and back, identify, abort; who may."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from starlette.testclient import WebSocketTestSession

from app.realtime import agent_db
from app.realtime.agent_messages import DeviceHello
from app.services import services_of
from app.stations.models import Station
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab

ACTIONS = ["maintenance", "return", "identify", "abort"]
BODIES = {"maintenance": {"reason": "motor cable loose"}}


def _online(app: FastAPI, station_id: int) -> None:
    """Record an agent's hello for the station, as the agent endpoint does."""
    agent_db.mark_online(
        services_of(app).sessions,
        station_id=station_id,
        connection_id="c1",
        server_id="elsewhere",
        device=DeviceHello(),
        max_log_samples=None,
    )


def _set_fault(app: FastAPI, station_id: int, reason: str) -> None:
    with services_of(app).sessions() as db:
        station = db.get(Station, station_id)
        assert station is not None
        station.fault_reason = reason
        db.commit()


def test_out_of_service_with_a_reason_and_back(client: TestClient, app: FastAPI, lab: Lab) -> None:
    """Maintenance shows its reason in the list and the detail; return puts the station back."""
    teacher = api_token(client, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    _online(app, s01)
    body = {"reason": "  motor cable loose  "}
    taken = client.post(f"/api/v1/stations/{s01}/maintenance", json=body, headers=teacher)
    assert taken.status_code == 200, taken.text
    assert (taken.json()["status"], taken.json()["status_reason"]) == (
        "maintenance",
        "motor cable loose",
    )
    listed = {s["name"]: s for s in client.get("/api/v1/stations", headers=teacher).json()}
    assert (listed["S01"]["status"], listed["S01"]["status_reason"]) == (
        "maintenance",
        "motor cable loose",
    )
    assert {"battery_mv", "firmware", "last_seen_at"} <= set(listed["S01"])
    asked = client.post("/api/v1/runs", json={**PULSE_RUN, "station_id": s01}, headers=teacher)
    assert (asked.status_code, asked.json()["detail"]) == (
        409,
        "station S01 is in maintenance: motor cable loose",
    )
    assert listed["S01"]["last_seen_at"] is not None
    assert (listed["S02"]["status"], listed["S02"]["status_reason"]) == ("offline", None)
    again = {"reason": "brick replaced, firmware update"}
    client.post(f"/api/v1/stations/{s01}/maintenance", json=again, headers=teacher)
    detail = client.get(f"/api/v1/stations/{s01}", headers=teacher).json()
    assert detail["status_reason"] == "brick replaced, firmware update"
    back = client.post(f"/api/v1/stations/{s01}/return", headers=teacher)
    assert back.status_code == 200, back.text
    assert (back.json()["status"], back.json()["status_reason"]) == ("idle", None)


def test_return_also_clears_a_fault(client: TestClient, app: FastAPI, lab: Lab) -> None:
    """A faulted station shows the fault as its reason; returning it to service clears it."""
    teacher = api_token(client, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    _online(app, s01)
    _set_fault(app, s01, "response drifted: gain 40 % low")
    faulted = client.get(f"/api/v1/stations/{s01}", headers=teacher).json()
    assert (faulted["status"], faulted["status_reason"]) == (
        "faulted",
        "response drifted: gain 40 % low",
    )
    back = client.post(f"/api/v1/stations/{s01}/return", headers=teacher).json()
    assert (back["status"], back["status_reason"], back["fault_reason"]) == ("idle", None, None)


@pytest.mark.parametrize("reason", ["", "   ", "x" * 501])
def test_maintenance_needs_a_reason(client: TestClient, lab: Lab, reason: str) -> None:
    """No reason, a blank one or an essay: 422 naming the field; the station stays in service."""
    teacher = api_token(client, "instructor", "instructor")
    s01 = lab.station_ids["S01"]
    reply = client.post(
        f"/api/v1/stations/{s01}/maintenance", json={"reason": reason}, headers=teacher
    )
    assert reply.status_code == 422
    assert reply.json()["detail"][0]["loc"] == ["body", "reason"]
    assert client.get(f"/api/v1/stations/{s01}", headers=teacher).json()["status"] == "offline"


@pytest.mark.parametrize("action", ACTIONS)
def test_students_may_not_act_on_stations(client: TestClient, lab: Lab, action: str) -> None:
    """Every instructor action is 403 for a student, and changes nothing."""
    alice = api_token(client, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    reply = client.post(f"/api/v1/stations/{s01}/{action}", json=BODIES.get(action), headers=alice)
    assert reply.status_code == 403, reply.text
    station = client.get(f"/api/v1/stations/{s01}", headers=alice).json()
    assert (station["status"], station["status_reason"]) == ("offline", None)


@pytest.mark.parametrize("action", ACTIONS)
def test_unknown_station_is_404(client: TestClient, action: str) -> None:
    """An action on a station id that does not exist."""
    teacher = api_token(client, "instructor", "instructor")
    reply = client.post(f"/api/v1/stations/4242/{action}", json=BODIES.get(action), headers=teacher)
    assert reply.status_code == 404, reply.text


def test_identify_needs_a_connected_agent(client: TestClient, lab: Lab) -> None:
    """Identify on a station whose agent is not connected: 409 saying so."""
    teacher = api_token(client, "instructor", "instructor")
    reply = client.post(f"/api/v1/stations/{lab.station_ids['S01']}/identify", headers=teacher)
    assert reply.status_code == 409
    assert reply.json()["detail"] == "station S01 is offline: no agent is connected to identify it"


def test_abort_needs_a_current_run(client: TestClient, lab: Lab) -> None:
    """Abort on a station that holds no run: 409 saying so."""
    teacher = api_token(client, "instructor", "instructor")
    reply = client.post(f"/api/v1/stations/{lab.station_ids['S01']}/abort", headers=teacher)
    assert reply.status_code == 409
    assert reply.json()["detail"] == "station S01 has no current run"


def _stations_pushed(ws: WebSocketTestSession) -> dict[str, dict[str, Any]]:
    """The next ``/ws/stations`` message's stations, by name."""
    message = ws.receive_json()
    assert message["type"] == "stations.changed"
    return {s["name"]: s for s in message["stations"]}


def test_the_stations_socket_pushes_each_change_with_the_list(
    client: TestClient, app: FastAPI, lab: Lab
) -> None:
    """A ``/ws/stations`` viewer gets every station's status on connecting, then the new list
    when one goes into maintenance and when it comes back: no GET needed."""
    teacher = api_token(client, "instructor", "instructor")
    alice = api_token(client, "alice", "pw-alice")
    s01 = lab.station_ids["S01"]
    _online(app, s01)
    token = alice["Authorization"].split()[1]
    with client.websocket_connect(f"/ws/stations?token={token}") as ws:
        first = _stations_pushed(ws)
        assert (first["S01"]["status"], first["S02"]["status"]) == ("idle", "offline")
        assert first == {s["name"]: s for s in client.get("/api/v1/stations", headers=alice).json()}
        body = {"reason": "gearbox noisy"}
        client.post(f"/api/v1/stations/{s01}/maintenance", json=body, headers=teacher)
        taken = _stations_pushed(ws)
        assert (taken["S01"]["status"], taken["S01"]["status_reason"]) == (
            "maintenance",
            "gearbox noisy",
        )
        client.post(f"/api/v1/stations/{s01}/return", headers=teacher)
        assert _stations_pushed(ws)["S01"]["status"] == "idle"
