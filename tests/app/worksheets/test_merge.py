"""Autosave between two partners: different questions merge, the same one conflicts (409 with
both versions), repeated saves are harmless, and parallel saves lose nothing."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

from fastapi.testclient import TestClient

from tests.app.worksheets.support import WORKSHEETS, Cast, error_field, open_lab, save


def _read(client: TestClient, cast: Cast, ws_id: int) -> Any:
    reply = client.get(f"{WORKSHEETS}/{ws_id}", headers=cast["alice"])
    assert reply.status_code == 200
    return reply.json()


def test_partners_editing_different_questions_merge(client: TestClient, cast: Cast) -> None:
    """Both pages saved from revision 0: both answers are kept, in two revisions."""
    ws = open_lab(client, cast["alice"])
    a = save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0, client_id="alice-page")
    b = save(client, cast["bob"], ws["id"], {"wn": 40.0}, base=0, client_id="bob-page")
    assert (a.status_code, b.status_code) == (200, 200), b.text
    body = _read(client, cast, ws["id"])
    assert body["revision"] == 2
    assert {k: v["value"] for k, v in body["answers"].items()} == {"k": 8.3, "wn": 40.0}
    assert body["answers"]["wn"]["updated_by"] == "bob"


def test_same_question_edited_by_both_is_409_with_both_versions(
    client: TestClient, cast: Cast
) -> None:
    """Bob's stale save of Alice's question is refused whole, showing hers and his."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["alice"], ws["id"], {"why_integrator": "it ramps"}, base=0, client_id="a")
    reply = save(
        client,
        cast["bob"],
        ws["id"],
        {"why_integrator": "k/s", "zeta": 1.0},
        base=0,
        client_id="b",
    )
    assert reply.status_code == 409, reply.text
    body = reply.json()
    assert body["code"] == "edit_conflict" and body["revision"] == 1
    assert body["conflicts"] == [
        {
            "key": "why_integrator",
            "yours": "k/s",
            "theirs": "it ramps",
            "theirs_revision": 1,
            "theirs_by": "alice",
        }
    ]
    after = _read(client, cast, ws["id"])
    assert after["revision"] == 1 and "zeta" not in after["answers"]  # nothing else saved
    resolved = save(client, cast["bob"], ws["id"], {"why_integrator": "k/s"}, base=1, client_id="b")
    assert resolved.status_code == 200  # "keep mine", from the revision the conflict named
    assert resolved.json()["answers"]["why_integrator"]["value"] == "k/s"


def test_equal_values_are_not_a_conflict(client: TestClient, cast: Cast) -> None:
    """Both partners typing the same answer is no conflict and no new revision."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["alice"], ws["id"], {"output_shape": "ramp"}, base=0, client_id="a")
    same = save(client, cast["bob"], ws["id"], {"output_shape": "ramp"}, base=0, client_id="b")
    assert same.status_code == 200 and same.json()["revision"] == 1


def test_a_retried_save_is_harmless(client: TestClient, cast: Cast) -> None:
    """The reply was lost and the page sends the same save again: no conflict, no new revision,
    and the page's next edit from the stale base is not a conflict with itself."""
    ws = open_lab(client, cast["alice"])
    first = save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0, client_id="a")
    retry = save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0, client_id="a")
    assert (first.status_code, retry.status_code) == (200, 200)
    assert retry.json()["revision"] == 1
    onward = save(client, cast["alice"], ws["id"], {"k": 8.34}, base=0, client_id="a")
    assert onward.status_code == 200 and onward.json()["answers"]["k"]["value"] == 8.34
    other_tab = save(client, cast["alice"], ws["id"], {"k": 9.0}, base=0, client_id="a-tab2")
    assert other_tab.status_code == 409  # another page of the same student: shown, not lost


def test_a_base_revision_from_the_future_is_422(client: TestClient, cast: Cast) -> None:
    """A base the worksheet never had names ``base_revision``."""
    ws = open_lab(client, cast["alice"])
    assert error_field(save(client, cast["alice"], ws["id"], {"k": 1.0}, base=5)) == "base_revision"


def test_parallel_saves_lose_nothing(client: TestClient, cast: Cast) -> None:
    """Twelve saves of different questions at once, from both partners: every answer stored,
    one revision each (the row lock serializes them)."""
    ws = open_lab(client, cast["alice"])
    keys = [
        "pulse_angle",
        "k",
        "zeta",
        "wn",
        "lag",
        "output_shape",
        "integrator_match",
        "formulas",
        "why_integrator",
        "why_refine",
        "model_issues",
        "pulse_plot",
    ]
    values: dict[str, object] = {key: float(i) for i, key in enumerate(keys[:5])}
    values.update(output_shape="ramp", integrator_match="no", formulas="no")
    values.update(why_integrator="a", why_refine="b", model_issues="c")
    people = [cast["alice"], cast["bob"]]

    def one(i: int) -> int:
        key = list(values)[i]
        who = people[i % 2]
        reply = save(client, who, ws["id"], {key: values[key]}, base=0, client_id=f"p{i % 2}")
        return int(reply.status_code)

    with ThreadPoolExecutor(max_workers=6) as pool:
        codes = list(pool.map(one, range(len(values))))
    assert codes == [200] * len(values)
    body = _read(client, cast, ws["id"])
    assert body["revision"] == len(values)
    assert {k: v["value"] for k, v in body["answers"].items()} == values
    assert sorted(v["revision"] for v in body["answers"].values()) == list(
        range(1, len(values) + 1)
    )


def test_per_question_bases_of_a_page_that_refreshed(client: TestClient, cast: Cast) -> None:
    """Bob's page showed Alice's k (revision 1) but still had wn from revision 0: his k edit
    merges, while his stale wn edit conflicts with Alice's wn."""
    ws = open_lab(client, cast["alice"])
    save(client, cast["alice"], ws["id"], {"k": 8.3}, base=0, client_id="a")
    body = {"base_revision": 0, "bases": {"k": 1}, "client_id": "b", "answers": {"k": 8.34}}
    url = f"{WORKSHEETS}/{ws['id']}/answers"
    assert client.put(url, json=body, headers=cast["bob"]).status_code == 200
    save(client, cast["alice"], ws["id"], {"wn": 40.0}, base=2, client_id="a")
    stale = {"base_revision": 0, "bases": {"k": 2}, "client_id": "b", "answers": {"wn": 45.0}}
    reply = client.put(url, json=stale, headers=cast["bob"])
    assert reply.status_code == 409 and reply.json()["conflicts"][0]["key"] == "wn"
    ahead = {"base_revision": 0, "bases": {"k": 9}, "client_id": "b", "answers": {"k": 1.0}}
    assert error_field(client.put(url, json=ahead, headers=cast["bob"])) == "bases.k"
