"""``GET /api/v1/models/team/current``: "no model yet" and "no team" as plain 200 answers."""

from __future__ import annotations

from fastapi.testclient import TestClient

from tests.app.labs.api import error_fields, strict_json
from tests.conftest import api_token

CURRENT = "/api/v1/models/team/current"
PLANT = {"k": 8.0, "zeta": 0.9, "wn_rad_s": 38.0, "deadzone": 0.0}


def test_a_team_without_a_model_then_with_one(client: TestClient) -> None:
    """None saved yet: 200 with the team and a null model (the old route says 404); after a
    save both routes give the same model."""
    alice = api_token(client, "alice", "pw-alice")
    empty = strict_json(client.get(CURRENT, headers=alice))
    assert empty["model"] is None and isinstance(empty["team_id"], int)
    assert client.get("/api/v1/models/team", headers=alice).status_code == 404
    saved = client.put("/api/v1/models/team", json={"plant": PLANT}, headers=alice)
    assert saved.status_code == 200, saved.text
    now = strict_json(client.get(CURRENT, headers=alice))
    assert now == {"team_id": empty["team_id"], "model": saved.json()}
    assert now["model"] == strict_json(client.get("/api/v1/models/team", headers=alice))


def test_instructors_and_other_teams(client: TestClient) -> None:
    """An instructor naming no team gets nulls, naming one gets its model, naming an unknown
    one a 422 on team_id; a student naming another team is refused (403)."""
    alice = api_token(client, "alice", "pw-alice")
    team_a = strict_json(client.get(CURRENT, headers=alice))["team_id"]
    client.put("/api/v1/models/team", json={"plant": PLANT}, headers=alice)
    teacher = api_token(client, "instructor", "instructor")
    assert strict_json(client.get(CURRENT, headers=teacher)) == {"team_id": None, "model": None}
    named = strict_json(client.get(f"{CURRENT}?team_id={team_a}", headers=teacher))
    assert named["team_id"] == team_a and named["model"]["plant"] == PLANT
    assert error_fields(client.get(f"{CURRENT}?team_id=987654", headers=teacher)) == ["team_id"]
    carol = api_token(client, "carol", "pw-carol")
    assert client.get(f"{CURRENT}?team_id={team_a}", headers=carol).status_code == 403
    assert strict_json(client.get(CURRENT, headers=carol))["model"] is None  # team B has none
