"""A course of its own for the review-page tests, made through the API as a script would:
three one-student teams ("Team 1", "Team 2", "Team 3") whose Lab 1 worksheets are handed in."""

from __future__ import annotations

import secrets
from dataclasses import dataclass, field
from typing import Any

import httpx

from tests.browser.course_steps import hand_in_lab1
from tests.support.api import bearer, wait_for_run
from tests.support.live import LiveServer

PULSE_RUN = {
    "ts_ms": 10,
    "duration_s": 1.0,
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 0.5, "period_s": 1.0},
    "controller": {"kind": "open_loop"},
    "label": "pulse for the worksheet",
}
PID_RAMP_RUN = {
    "ts_ms": 10,
    "duration_s": 0.5,
    "reference": {"kind": "ramp", "slope_per_s": 50},
    "controller": {"kind": "pid", "kp": 0.5, "ki": 0.0, "kd": 0.0},
    "label": "a PID ramp",
}
# Team 1 right, Team 2 wrong on k; Team 3 leaves k out. Free text for the grader everywhere.
ANSWERS: dict[str, dict[str, object]] = {
    "Team 1": {"k": 8.3, "output_shape": "ramp", "why_integrator": "the angle integrates speed"},
    "Team 2": {"k": 5.0, "output_shape": "ramp", "why_integrator": "a ramp follows a step"},
    "Team 3": {"output_shape": "settles", "why_integrator": "no idea"},
}


@dataclass
class GradingCourse:
    """The course's id and code; by team: its student's bearer headers and (username,
    password), and its Lab 1 worksheet's id."""

    server: LiveServer
    course_id: int
    code: str
    students: dict[str, dict[str, str]] = field(default_factory=dict)
    logins: dict[str, tuple[str, str]] = field(default_factory=dict)
    worksheets: dict[str, int] = field(default_factory=dict)

    def api(self, method: str, path: str, headers: dict[str, str], **kw: Any) -> Any:
        """One API call that must succeed; its JSON (or None)."""
        reply = httpx.request(method, f"{self.server.base_url}{path}", headers=headers, **kw)
        assert reply.status_code < 300, f"{method} {path}: {reply.status_code} {reply.text}"
        return reply.json() if reply.content else None

    def run(self, team: str, spec: dict[str, Any]) -> int:
        """A completed run of ``team`` (on a simulated station of the live demo)."""
        run = self.api("POST", "/api/v1/runs", self.students[team], json=spec)
        headers = self.students[team]
        wait_for_run(self.server.base_url, headers, run["id"], {"completed"}, timeout_s=60)
        return int(run["id"])


def _course(server: LiveServer, staff: dict[str, str], title: str) -> tuple[int, str]:
    code = f"GR{secrets.token_hex(3).upper()}"
    body = {"code": code, "title": title}
    reply = httpx.post(f"{server.base_url}/api/v1/courses", json=body, headers=staff)
    assert reply.status_code == 201, reply.text
    return int(reply.json()["id"]), code


def _import(server: LiveServer, staff: dict[str, str], course_id: int, rows: str) -> Any:
    data = ("username,display_name,email,group,team\n" + rows).encode()
    headers = {**staff, "Content-Type": "text/csv"}
    url = f"{server.base_url}/api/v1/courses/{course_id}/import"
    reply = httpx.post(url, content=data, headers=headers)
    assert reply.status_code == 200, reply.text
    return {c["username"]: c["initial_password"] for c in reply.json()["credentials"]}


def make_course(server: LiveServer, *, hand_in: bool = True) -> GradingCourse:
    """The course, its three teams, and (``hand_in``) their Lab 1 worksheets answered and
    submitted."""
    staff = bearer(server.base_url, "instructor", "instructor")
    course_id, code = _course(server, staff, "Grading at speed")
    tag = code.lower()
    rows = "".join(f"{tag}_{n},,,G,Team {n}\n" for n in (1, 2, 3))
    passwords = _import(server, staff, course_id, rows)
    course = GradingCourse(server, course_id, code)
    for n in (1, 2, 3):
        username = f"{tag}_{n}"
        course.logins[f"Team {n}"] = (username, passwords[username])
        course.students[f"Team {n}"] = bearer(server.base_url, username, passwords[username])
    for team, answers in ANSWERS.items() if hand_in else []:
        course.worksheets[team] = hand_in_lab1(server.base_url, course.students[team], answers)
    return course


def make_assistant(server: LiveServer, course: GradingCourse) -> tuple[str, str]:
    """A student of another course made an assistant of ``course``: (username, password)."""
    staff = bearer(server.base_url, "instructor", "instructor")
    other, code = _course(server, staff, "Where the assistant studies")
    username = f"{code.lower()}_ta"
    password = _import(server, staff, other, f"{username},,,A,\n")[username]
    body = {"username": username, "role": "assistant"}
    course.api("PUT", f"/api/v1/courses/{course.course_id}/staff", staff, json=body)
    return username, password
