"""Hostile input: ids beyond 64 bits, control characters in names, runs no station can log,
state-space designs with meaningless poles and objects of another course."""

from __future__ import annotations

import asyncio
import json
from collections.abc import Iterator
from typing import Any

import httpx
import httpx2
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from websockets.asyncio.client import connect

from app.core.db import make_engine, make_sessionmaker
from app.main import create_app
from app.services import services_of
from tests.conftest import api_token
from tests.support.api import bearer
from tests.support.factories import PULSE_RUN, Lab, make_lab
from tests.support.live import serve, settings_for
from tests.support.people import People, make_people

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
    services_of(app).engine.dispose()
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


@pytest.fixture
def people(app: FastAPI, lab: Lab) -> People:
    """Courses T and U with their teams and staff."""
    with services_of(app).sessions() as db:
        return make_people(db)


def test_another_courses_template_is_missing_like_a_missing_one(
    raw_client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """An assistant of course U cannot tell course T's templates from ids that do not exist."""
    path = f"/api/v1/courses/{people.course_t}/worksheet-templates"
    template = raw_client.get(path, headers=staff).json()[0]
    template_id, content = template["id"], {k: template[k] for k in _CONTENT}
    uma = api_token(raw_client, "uma", "pw-uma")
    for wanted in (template_id, template_id + 1000):
        url = f"/api/v1/worksheet-templates/{wanted}"
        for reply in (
            raw_client.get(url, headers=uma),
            raw_client.put(url, json=content, headers=uma),
        ):
            assert reply.status_code == 404, reply.text
            assert reply.json()["detail"] == f"no worksheet template {wanted}"


_CONTENT = ("title", "intro", "due_minutes", "immediate_feedback", "sections")


def test_another_courses_session_is_missing_like_a_missing_one(
    raw_client: TestClient, people: People
) -> None:
    """An assistant of course T cannot tell course U's sessions from ids that do not exist."""
    ivan = api_token(raw_client, "ivan", "pw-ivan")
    group_id = raw_client.get(f"/api/v1/courses/{people.course_u}/groups", headers=ivan).json()
    body = {"course_id": people.course_u, "group_id": group_id[0]["id"], "lab": 1}
    times = {"starts_at": "2027-02-01T09:00:00Z", "ends_at": "2027-02-01T11:00:00Z"}
    created = raw_client.post("/api/v1/sessions", json={**body, **times}, headers=ivan)
    assert created.status_code == 201, created.text
    tina = api_token(raw_client, "tina", "pw-tina")
    for wanted in (created.json()["id"], created.json()["id"] + 1000):
        url = f"/api/v1/sessions/{wanted}"
        for reply in (
            raw_client.get(url, headers=tina),
            raw_client.patch(url, json={"title": "mine"}, headers=tina),
            raw_client.delete(url, headers=tina),
            raw_client.put(f"{url}/assignments", json=[], headers=tina),
        ):
            assert reply.status_code == 404, reply.text
            assert reply.json()["detail"] == f"no session {wanted}"


CONTROL_IN_NAMES: list[tuple[str, str, Any, str]] = [
    ("POST", "/api/v1/courses", {"code": "X\x00", "title": "X"}, "code"),
    ("POST", "/api/v1/courses", {"code": "X", "title": "Control\x00 3"}, "title"),
    ("POST", "/api/v1/courses/1/teams", {"name": "Team\x00"}, "name"),
    ("POST", "/api/v1/courses/1/teams", {"name": "Team\t1"}, "name"),
    ("PATCH", "/api/v1/courses/1/teams/1", {"name": "\x00"}, "name"),
    ("POST", "/api/v1/sessions", {"title": "Lab\x00"}, "title"),
    ("POST", "/api/v1/runs", {**PULSE_RUN, "label": "step\x00"}, "label"),
    ("POST", "/api/v1/runs", {**PULSE_RUN, "label": "step\n2"}, "label"),
    ("POST", "/api/v1/stations", {"name": "S\x0009"}, "name"),
    ("PUT", "/api/v1/models/team", {"note": "hand\x00 tuned"}, "note"),
    ("PUT", "/api/v1/worksheet-templates/1", {"title": "Lab\x00"}, "title"),
    ("POST", "/api/v1/auth/tokens", {"name": "ci\x00"}, "name"),
    ("POST", "/api/v1/auth/token", {"username": "x", "password": "y", "name": "ci\x1b"}, "name"),
]


def test_control_characters_in_names_are_refused_naming_the_field(
    raw_client: TestClient, staff: dict[str, str]
) -> None:
    """A NUL or another control character in a name or label is a 422 naming the field."""
    wrong = []
    for method, path, body, field in CONTROL_IN_NAMES:
        reply = raw_client.request(method, path, json=body, headers=staff)
        errors = {}
        if reply.status_code == 422:
            errors = {".".join(map(str, e["loc"])): e["msg"] for e in reply.json()["detail"]}
        if "control characters" not in errors.get(f"body.{field}", ""):
            wrong.append(f"{method} {path} {field}: {reply.status_code} {reply.text[:160]}")
    assert not wrong, "\n".join(wrong)


def test_a_body_that_is_not_utf8_is_a_422_naming_the_body(
    raw_client: TestClient, staff: dict[str, str]
) -> None:
    """Bytes that are not UTF-8 under ``Content-Type: application/json`` are refused like broken
    JSON (FastAPI alone answers a bare 400 "There was an error parsing the body")."""
    headers = {**staff, "Content-Type": "application/json"}
    reply = raw_client.post("/api/v1/runs", content=b'{"label": "\xff"}', headers=headers)
    assert reply.status_code == 422, reply.text
    assert reply.json()["detail"][0]["loc"] == ["body"]
    assert "UTF-8" in reply.json()["detail"][0]["msg"]


def test_multi_line_notes_keep_their_newlines(raw_client: TestClient) -> None:
    """A model's note may span lines and be indented with tabs."""
    alice = api_token(raw_client, "alice", "pw-alice")
    plant = {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0}
    body = {"plant": plant, "note": "tuned by hand\n\tzeta from Fig. 3"}
    reply = raw_client.put("/api/v1/models/team", json=body, headers=alice)
    assert reply.status_code == 200, reply.text
    assert reply.json()["note"] == body["note"]


def test_class_list_names_with_control_characters_are_refused(
    raw_client: TestClient, people: People, staff: dict[str, str]
) -> None:
    """A display name with an escape character in the class list is refused on its line."""
    text = "username,display_name\nzed,Zed\x1b[31m Red\n"
    reply = raw_client.post(
        f"/api/v1/courses/{people.course_u}/import",
        content=text.encode(),
        headers={**staff, "Content-Type": "text/csv"},
    )
    assert reply.status_code == 422, reply.text
    problem = reply.json()["detail"][0]
    assert (problem["line"], problem["field"]) == (2, "display_name")
    assert "control characters" in problem["msg"]


def test_a_run_longer_than_any_station_can_log_is_refused(raw_client: TestClient) -> None:
    """120 s at 5 ms (24 000 samples) is refused up front, saying the runner's 20 000 limit."""
    alice = api_token(raw_client, "alice", "pw-alice")
    for station in (None, 1):
        body = {**PULSE_RUN, "ts_ms": 5, "duration_s": 120.0, "station_id": station}
        reply = raw_client.post("/api/v1/runs", json=body, headers=alice)
        assert reply.status_code == 422, reply.text
        errors = {".".join(map(str, e["loc"])): e["msg"] for e in reply.json()["detail"]}
        assert "20000" in errors["body.duration_s"], errors
    assert raw_client.get("/api/v1/runs", headers=alice).json() == []


def test_a_run_a_station_can_log_is_queued(raw_client: TestClient) -> None:
    """60 s at 5 ms (12 000 samples) is queued as before."""
    alice = api_token(raw_client, "alice", "pw-alice")
    body = {**PULSE_RUN, "ts_ms": 5, "duration_s": 60.0}
    reply = raw_client.post("/api/v1/runs", json=body, headers=alice)
    assert reply.status_code == 201, reply.text


def test_the_sample_limit_follows_what_the_agents_declare(sqlite_url: str) -> None:
    """A station whose connected agent declares a longer log takes longer runs; a station whose
    agent declares nothing keeps the runner's 20 000; an any-station run gets the longest."""
    engine = make_engine(sqlite_url)
    with make_sessionmaker(engine)() as db:
        lab = make_lab(db)
    engine.dispose()
    body = {**PULSE_RUN, "ts_ms": 1, "duration_s": 90.0}  # 90 000 samples
    with serve(settings_for(sqlite_url)) as server:
        alice = bearer(server.base_url, "alice", "pw-alice")

        async def scenario() -> list[tuple[int, str]]:
            hello = {"type": "hello", "protocol": 1, "pending_results": []}
            auth = {"Authorization": f"Bearer {lab.station_tokens['S01']}"}
            async with connect(f"{server.ws_url}/ws/agent", additional_headers=auth) as ws:
                await ws.send(json.dumps({**hello, "capabilities": {"max_log_samples": 100_000}}))
                while json.loads(await ws.recv())["type"] != "welcome":
                    pass
                replies = []
                for station in ("S01", "S02", None):
                    wanted = {**body, "station_id": lab.station_ids[station] if station else None}
                    reply = await asyncio.to_thread(
                        httpx.post, f"{server.base_url}/api/v1/runs", json=wanted, headers=alice
                    )
                    replies.append((reply.status_code, reply.text))
                return replies

        (s01, s01_text), (s02, s02_text), (anywhere, _) = asyncio.run(scenario())
    assert s01 == 201, s01_text
    assert s02 == 422 and "20000" in s02_text, s02_text
    assert anywhere == 201
