"""In open loop the reference is the motor power: beyond ±100 it is refused, naming the field,
instead of being clipped to 100 without a word."""

from __future__ import annotations

from typing import Any

import pytest
from fastapi.testclient import TestClient

from tests.conftest import api_token
from tests.support.factories import PULSE_RUN

PULSE = PULSE_RUN["reference"]
PID = {"kind": "pid", "kp": 1.0, "ki": 0.0, "kd": 0.0}

TOO_STRONG: list[tuple[str, dict[str, Any]]] = [
    ("reference.amplitude", {**PULSE, "amplitude": 1000}),
    ("reference.amplitude", {**PULSE, "amplitude": -101}),
    ("reference.amplitude", {**PULSE, "amplitude": 60, "offset": 50}),
    ("reference.amplitude2", {**PULSE, "amplitude2": 140}),
    ("reference.amplitude", {"kind": "step", "amplitude": 120}),
    ("reference.amplitude", {"kind": "sine", "amplitude": 80, "freq_hz": 1, "offset": 30}),
    ("reference.slope_per_s", {"kind": "ramp", "slope_per_s": 20}),  # 200 after 10 s
]


@pytest.mark.parametrize(("field", "reference"), TOO_STRONG, ids=[str(r) for _, r in TOO_STRONG])
def test_an_open_loop_power_beyond_100_is_refused_naming_the_field(
    client: TestClient, field: str, reference: dict[str, Any]
) -> None:
    """A 422 whose location is the reference field, and whose message says the power range."""
    headers = api_token(client, "alice", "pw-alice")
    reply = client.post("/api/v1/runs", json={**PULSE_RUN, "reference": reference}, headers=headers)
    assert reply.status_code == 422, reply.text
    problems = {".".join(map(str, e["loc"][1:])): e["msg"] for e in reply.json()["detail"]}
    assert field in problems, problems
    assert "between -100 and 100" in problems[field]


def test_the_full_power_range_is_accepted(client: TestClient) -> None:
    """±100 itself, a ramp that stays within it, and 100 + a negative offset are queued."""
    headers = api_token(client, "alice", "pw-alice")
    for reference in (
        {**PULSE, "amplitude": 100, "amplitude2": -100},
        {**PULSE, "amplitude": 120, "offset": -30},
        {"kind": "ramp", "slope_per_s": 10, "delay_s": 1},  # 90 at the end of 10 s
    ):
        body = {**PULSE_RUN, "reference": reference}
        reply = client.post("/api/v1/runs", json=body, headers=headers)
        assert reply.status_code == 201, reply.text


def test_a_closed_loop_angle_reference_is_not_a_power(client: TestClient) -> None:
    """A PID run's reference is an angle in degrees: 1000° is a fine set point."""
    headers = api_token(client, "alice", "pw-alice")
    body = {**PULSE_RUN, "reference": {"kind": "step", "amplitude": 1000}, "controller": PID}
    reply = client.post("/api/v1/runs", json=body, headers=headers)
    assert reply.status_code == 201, reply.text
