"""Hostile input: ids beyond 64 bits, control characters in names, runs no station can log,
state-space designs with meaningless poles and objects of another course."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx2
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.main import create_app
from tests.conftest import api_token
from tests.support.factories import PULSE_RUN, Lab
from tests.support.live import settings_for

BEYOND_64_BITS = 2**63
Operation = tuple[str, str, str, str]


def _id_like(name: str) -> bool:
    return name.endswith("_id") or name in ("offset", "limit")


def _operations() -> list[Operation]:
    """(method, path, "path" | "query", name) of every id-like parameter of the API."""
    app = create_app(settings_for("sqlite://"))
    found = []
    for path, operations in app.openapi()["paths"].items():
        for method, operation in operations.items():
            for param in operation.get("parameters", []):
                if param["in"] in ("path", "query") and _id_like(param["name"]):
                    found.append((method.upper(), path, param["in"], param["name"]))
    app.state.engine.dispose()
    return found


OPERATIONS = _operations()


def _locations(reply: httpx2.Response) -> list[str]:
    return [".".join(str(p) for p in e["loc"]) for e in reply.json()["detail"]]


@pytest.fixture
def raw_client(app: FastAPI, lab: Lab) -> Iterator[TestClient]:
    """A client that receives a server error as the 500 a browser would see."""
    with TestClient(app, raise_server_exceptions=False) as test_client:
        yield test_client


@pytest.fixture
def staff(raw_client: TestClient) -> dict[str, str]:
    """The lab instructor's bearer headers."""
    return api_token(raw_client, "instructor", "instructor")


def _request(
    client: TestClient, headers: dict[str, str], operation: Operation, value: int
) -> httpx2.Response:
    method, path, where, name = operation
    others = {p.split("}")[0] for p in path.split("{")[1:]} - {name}
    url = path.format(**dict.fromkeys(others, 1), **({name: value} if where == "path" else {}))
    params = {name: value} if where == "query" else {}
    return client.request(method, url, params=params, headers=headers)


def _is_wrong(reply: httpx2.Response, where: str, name: str, value: int) -> bool:
    wanted = {422} if where == "query" or value == BEYOND_64_BITS else {404, 422}
    if reply.status_code not in wanted:
        return True
    return reply.status_code == 422 and f"{where}.{name}" not in _locations(reply)


def test_every_kind_of_id_parameter_is_enumerated() -> None:
    """The enumeration finds the API's routes, so the test below cannot pass by finding none."""
    names = {(where, name) for _, _, where, name in OPERATIONS}
    assert {("path", "run_id"), ("path", "course_id"), ("path", "template_id")} <= names
    assert {("query", "offset"), ("query", "limit"), ("query", "team_id")} <= names
    assert len(OPERATIONS) > 60


def test_ids_out_of_range_are_refused_naming_the_parameter(
    raw_client: TestClient, staff: dict[str, str]
) -> None:
    """An id beyond 64 bits, negative or zero in a URL is a 404 or a 422 naming it, never a 500."""
    wrong = []
    for operation in OPERATIONS:
        _, _, where, name = operation
        for value in (BEYOND_64_BITS, -1, 0):
            if name == "offset" and value == 0:
                continue  # the first page
            reply = _request(raw_client, staff, operation, value)
            if _is_wrong(reply, where, name, value):
                wrong.append(f"{operation} = {value}: {reply.status_code} {reply.text[:160]}")
    assert not wrong, "\n".join(wrong)


BODY_IDS: list[tuple[str, str, Any, str]] = [
    ("POST", "/api/v1/runs", {**PULSE_RUN, "station_id": BEYOND_64_BITS}, "station_id"),
    ("POST", "/api/v1/runs", {**PULSE_RUN, "team_id": BEYOND_64_BITS}, "team_id"),
    ("POST", "/api/v1/simulations", {**PULSE_RUN, "station_id": BEYOND_64_BITS}, "station_id"),
    ("POST", "/api/v1/worksheets", {"lab": 1, "team_id": BEYOND_64_BITS}, "team_id"),
    ("POST", "/api/v1/worksheets", {"lab": 1, "session_id": BEYOND_64_BITS}, "session_id"),
    ("POST", "/api/v1/fits", {"run_id": BEYOND_64_BITS}, "run_id"),
    ("POST", "/api/v1/fits", {"run_id": 1, "save": True, "team_id": BEYOND_64_BITS}, "team_id"),
    ("PUT", "/api/v1/models/team", {"team_id": BEYOND_64_BITS}, "team_id"),
    ("PUT", "/api/v1/models/team", {"source_run_id": BEYOND_64_BITS}, "source_run_id"),
    ("POST", "/api/v1/designs/pid", {"kp": 1, "team_id": BEYOND_64_BITS}, "team_id"),
    (
        "POST",
        "/api/v1/designs/state-space",
        {"zeta_cl": 0.5, "wn_cl_rad_s": 40, "p": 60, "team_id": BEYOND_64_BITS},
        "team_id",
    ),
    ("POST", "/api/v1/courses/1/teams", {"name": "Z", "group_id": BEYOND_64_BITS}, "group_id"),
    ("PATCH", "/api/v1/courses/1/teams/1", {"group_id": BEYOND_64_BITS}, "group_id"),
    ("POST", "/api/v1/sessions", {"course_id": BEYOND_64_BITS}, "course_id"),
    ("POST", "/api/v1/sessions", {"group_id": BEYOND_64_BITS}, "group_id"),
    ("POST", "/api/v1/sessions/import", {"course_id": BEYOND_64_BITS}, "course_id"),
    (
        "PUT",
        "/api/v1/sessions/1/assignments",
        [{"team_id": BEYOND_64_BITS, "station_id": 1}],
        "0.team_id",
    ),
    (
        "PUT",
        "/api/v1/sessions/1/assignments",
        [{"team_id": 1, "station_id": BEYOND_64_BITS}],
        "0.station_id",
    ),
]


def test_body_ids_beyond_64_bits_are_refused_naming_the_field(
    raw_client: TestClient, staff: dict[str, str]
) -> None:
    """An id beyond 64 bits in a request body is a 422 naming that field, never a 500."""
    wrong = []
    for method, path, body, field in BODY_IDS:
        reply = raw_client.request(method, path, json=body, headers=staff)
        if reply.status_code != 422 or f"body.{field}" not in _locations(reply):
            wrong.append(f"{method} {path} {field}: {reply.status_code} {reply.text[:160]}")
    assert not wrong, "\n".join(wrong)


SS = "/api/v1/designs/state-space"
PAPER_POLES = {"zeta_cl": 0.5, "wn_cl_rad_s": 40.0, "p": 60.0}
MEANINGLESS_POLES = [
    ("p", {"p": 1e-300}),
    ("p", {"p": 1e-6}),
    ("wn_cl_rad_s", {"wn_cl_rad_s": 1e-160}),
    ("wn_cl_rad_s", {"wn_cl_rad_s": 1e-6}),
    ("zeta_cl", {"zeta_cl": 1e-300}),
]


@pytest.mark.parametrize(("field", "change"), MEANINGLESS_POLES)
@pytest.mark.parametrize("ts_ms", [None, 10])
def test_state_space_poles_slower_than_any_run_are_refused(
    raw_client: TestClient, field: str, change: dict[str, float], ts_ms: int | None
) -> None:
    """A pole that would take ages to decay is a 422 saying why, not a 500."""
    headers = api_token(raw_client, "alice", "pw-alice")
    body = {**PAPER_POLES, **change, "gamma": 4, "ts_ms": ts_ms}
    reply = raw_client.post(SS, json=body, headers=headers)
    assert reply.status_code == 422, (reply.status_code, reply.text[:100])
    errors = {".".join(map(str, e["loc"])): e["msg"] for e in reply.json()["detail"]}
    assert f"body.{field}" in errors, errors
    assert "rad/s" in errors[f"body.{field}"], errors


@pytest.mark.parametrize("ts_ms", [None, 10])
def test_the_papers_state_space_design_stays_valid(
    raw_client: TestClient, ts_ms: int | None
) -> None:
    """(ζ̄, ω̄n, p) = (0.5, 40, 60) and a slow but observable pole are designed as before."""
    headers = api_token(raw_client, "alice", "pw-alice")
    for poles in (PAPER_POLES, {**PAPER_POLES, "p": 0.05}):
        reply = raw_client.post(SS, json={**poles, "gamma": 4, "ts_ms": ts_ms}, headers=headers)
        assert reply.status_code == 200, reply.text
