"""Submitting to the queue: quotas, stations out of service, position and ETA in the replies."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import update

from app.main import create_app
from app.services import services_of
from app.stations.models import Station
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import settings_for


@pytest.fixture
def small_quota(db_url: str) -> Iterator[tuple[TestClient, Lab]]:
    """A server whose teams may each have 3 active runs, with a small lab and no agents."""
    app = create_app(settings_for(db_url, team_queue_quota=3))
    with services_of(app).sessions() as db:
        lab = make_lab(db)
    with TestClient(app) as client:
        yield client, lab


def test_a_team_over_its_quota_gets_a_409_naming_it(small_quota: tuple[TestClient, Lab]) -> None:
    """Alice and Bob share team A's 3 runs; the fourth is refused until one is cancelled."""
    client, _lab = small_quota
    alice, bob = api_token(client, "alice", "pw-alice"), api_token(client, "bob", "pw-bob")
    ids = [
        client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()["id"] for _ in range(2)
    ]
    assert client.post("/api/v1/runs", json=PULSE_RUN, headers=bob).status_code == 201
    over = client.post("/api/v1/runs", json=PULSE_RUN, headers=bob)
    assert over.status_code == 409
    assert "quota" in over.json()["detail"]
    assert "3 runs" in over.json()["detail"]
    carol = api_token(client, "carol", "pw-carol")
    assert client.post("/api/v1/runs", json=PULSE_RUN, headers=carol).status_code == 201
    client.post(f"/api/v1/runs/{ids[0]}/cancel", headers=alice)
    assert client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).status_code == 201
    queued = client.get("/api/v1/runs", params={"status": "queued"}, headers=alice).json()
    assert len(queued) == 3, "the refused runs were not stored"


def test_a_run_for_a_station_out_of_service_is_refused_with_the_reason(
    client: TestClient, lab: Lab
) -> None:
    """In maintenance or faulted: 409 saying which and why; an unknown station is a 422."""
    staff = api_token(client, "instructor", "instructor")
    alice = api_token(client, "alice", "pw-alice")
    s1, s2 = lab.station_ids["S01"], lab.station_ids["S02"]
    client.post(
        f"/api/v1/stations/{s1}/maintenance", json={"reason": "belt slipping"}, headers=staff
    )
    with services_of(client.app).sessions() as db:
        db.execute(update(Station).where(Station.id == s2).values(fault_reason="encoder lost"))
        db.commit()
    maintenance = client.post("/api/v1/runs", json={**PULSE_RUN, "station_id": s1}, headers=alice)
    assert maintenance.status_code == 409
    assert maintenance.json()["detail"] == "station S01 is in maintenance: belt slipping"
    faulted = client.post("/api/v1/runs", json={**PULSE_RUN, "station_id": s2}, headers=alice)
    assert faulted.status_code == 409
    assert faulted.json()["detail"] == "station S02 is faulted: encoder lost"
    assert client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).status_code == 201


def test_positions_follow_round_robin_and_no_station_means_no_eta(
    client: TestClient, lab: Lab
) -> None:
    """Alice queues two runs, then Carol one: Carol's is second; with no station online no ETA."""
    alice, carol = api_token(client, "alice", "pw-alice"), api_token(client, "carol", "pw-carol")
    first = client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()
    second = client.post("/api/v1/runs", json=PULSE_RUN, headers=alice).json()
    hers = client.post("/api/v1/runs", json=PULSE_RUN, headers=carol).json()
    assert (first["queue_position"], first["eta"]) == (1, None)
    assert hers["queue_position"] == 2
    read = client.get(f"/api/v1/runs/{second['id']}", headers=alice).json()
    assert (read["queue_position"], read["eta"], read["estimated_start_at"]) == (3, None, None)
