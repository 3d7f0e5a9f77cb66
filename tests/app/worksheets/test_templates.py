"""The paper's forms per course: seeded on first use, edited by instructors, validated."""

from __future__ import annotations

from typing import Any

from fastapi.testclient import TestClient

from tests.app.worksheets.support import Cast, open_lab


def _templates(client: TestClient, cast: Cast) -> dict[int, Any]:
    reply = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    )
    assert reply.status_code == 200, reply.text
    return {t["lab"]: t for t in reply.json()}


def _question(template: Any, key: str) -> Any:
    return next(q for s in template["sections"] for q in s["questions"] if q["key"] == key)


def test_the_three_papers_forms_are_seeded_once(client: TestClient, cast: Cast) -> None:
    """Instruction, observation and conclusion with the paper's facts and reference numbers."""
    first, second = _templates(client, cast), _templates(client, cast)
    assert sorted(first) == [1, 2, 3] and [t["id"] for t in first.values()] == [
        t["id"] for t in second.values()
    ]
    for template in first.values():
        assert [s["kind"] for s in template["sections"]] == [
            "instruction",
            "observation",
            "conclusion",
        ]
        assert template["due_minutes"] == 90  # the paper's 1.5-h session
    assert _question(first[1], "k")["expected"] == 8.34
    assert _question(first[2], "kp10")["expected"] == "unstable"  # kp = 10: unstable
    assert _question(first[2], "kp_critical")["expected"] == 9.5923
    assert _question(first[3], "which_better")["expected"] == "state"
    assert (
        "State feedback outperforms output feedback"
        in _question(first[3], "why_state")["model_answer"]
    )
    # What an honest student sees: γ is invisible on the exact model, visible on a mistuned one.
    assert _question(first[3], "gamma084")["expected"] == "same"
    assert _question(first[3], "gamma_mistuned")["expected"] == "worse"
    assert "separation" in _question(first[3], "about_gamma")["model_answer"]


def test_an_edit_reaches_new_worksheets_only(client: TestClient, cast: Cast) -> None:
    """Overriding k's expected value: the open worksheet keeps its copy, a new one gets it."""
    open_lab(client, cast["alice"])
    lab1 = _templates(client, cast)[1]
    _question(lab1, "k").update(expected=9.6, tolerance=0.1)
    content = {
        k: lab1[k] for k in ("title", "intro", "due_minutes", "immediate_feedback", "sections")
    }
    reply = client.put(
        f"/api/v1/worksheet-templates/{lab1['id']}", json=content, headers=cast["prof"]
    )
    assert reply.status_code == 200 and reply.json()["version"] == lab1["version"] + 1
    alices = open_lab(client, cast["ta"], team_id=open_lab(client, cast["alice"])["team_id"])
    carols = open_lab(client, cast["ta"], team_id=open_lab(client, cast["carol"])["team_id"])
    assert _question(alices, "k")["expected"] == 8.34
    assert _question(carols, "k")["expected"] == 9.6
    reset = client.post(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates/seed?reset=true",
        headers=cast["prof"],
    )
    assert _question(next(t for t in reset.json() if t["lab"] == 1), "k")["expected"] == 8.34


def test_bad_template_content_is_422_naming_the_field(client: TestClient, cast: Cast) -> None:
    """Repeated keys, an expected option that is not an option, an unknown kind."""
    lab1 = _templates(client, cast)[1]
    url = f"/api/v1/worksheet-templates/{lab1['id']}"
    base = {k: lab1[k] for k in ("title", "intro", "due_minutes", "immediate_feedback", "sections")}
    sections = base["sections"]
    repeated = [{**sections[0], "questions": sections[0]["questions"] * 2}, *sections[1:]]
    reply = client.put(url, json={**base, "sections": repeated}, headers=cast["prof"])
    assert reply.status_code == 422 and "repeated: pulse_plot, pulse_run" in reply.text
    choice = {
        "kind": "choice",
        "key": "c",
        "prompt": "?",
        "expected": "z",
        "options": [{"key": "a", "label": "A"}, {"key": "b", "label": "B"}],
    }
    bad_choice = [{**sections[0], "questions": [choice]}]
    reply = client.put(url, json={**base, "sections": bad_choice}, headers=cast["prof"])
    assert reply.status_code == 422
    assert reply.json()["detail"][0]["loc"][:5] == ["body", "sections", 0, "questions", 0]
    bad_kind = [{**sections[0], "questions": [{"kind": "essay", "key": "e", "prompt": "?"}]}]
    assert (
        client.put(url, json={**base, "sections": bad_kind}, headers=cast["prof"]).status_code
        == 422
    )
    assert _templates(client, cast)[1]["version"] == lab1["version"]  # nothing changed
