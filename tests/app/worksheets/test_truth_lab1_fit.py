"""Worksheet truths from a station's calibration compare like with like: the Lab 1 page's
default fit (with Coulomb friction) is the baseline a student's fitted numbers meet."""

from __future__ import annotations

from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.services import services_of
from app.stations.models import StationCalibration
from tests.app.worksheets.support import Cast, open_lab, save, stored_run
from tests.support.factories import Lab


def _immediate_feedback(client: TestClient, cast: Cast) -> None:
    templates = client.get(
        f"/api/v1/courses/{cast.course_id}/worksheet-templates", headers=cast["prof"]
    ).json()
    lab1 = next(t for t in templates if t["lab"] == 1)
    content = {k: lab1[k] for k in ("title", "intro", "due_minutes", "sections")}
    reply = client.put(
        f"/api/v1/worksheet-templates/{lab1['id']}",
        json={**content, "immediate_feedback": True},
        headers=cast["prof"],
    )
    assert reply.status_code == 200, reply.text


def test_a_student_who_fits_as_the_page_does_is_marked_right(
    client: TestClient, app: FastAPI, lab: Lab, cast: Cast
) -> None:
    """S01 calibrated as the server does (the linear fit k 8.3, ζ 0.64, ωn 27 beside the
    friction fit k 9.6, ζ 1.0, ωn 42.5): the friction fit's k, ζ and ωn are right, the linear
    fit's biased ωn is not; a calibration without the friction fit falls back to the linear."""
    _immediate_feedback(client, cast)
    ws = open_lab(client, cast["alice"])
    stored_run(client, app, lab, cast["alice"])  # on S01
    with services_of(app).sessions() as db:
        db.add(
            StationCalibration(
                station_id=lab.station_ids["S01"],
                k=8.3,
                zeta=0.64,
                wn_rad_s=27.0,
                deadzone=0.0,
                residual_rms_deg=0.5,
                friction_k=9.6,
                friction_zeta=1.0,
                friction_wn_rad_s=42.5,
                friction_coulomb=2.4,
            )
        )
        db.commit()
    fitted = save(
        client, cast["alice"], ws["id"], {"k": 9.5, "zeta": 1.02, "wn": 41.0}, base=0
    ).json()
    answers = fitted["answers"]
    assert [answers[q]["correct"] for q in ("k", "zeta", "wn")] == [True, True, True]
    linear = save(client, cast["alice"], ws["id"], {"wn": 27.0}, base=fitted["revision"]).json()
    assert linear["answers"]["wn"]["correct"] is False  # 27 is not within 25 % of 42.5
    with services_of(app).sessions() as db:
        db.add(
            StationCalibration(
                station_id=lab.station_ids["S01"],
                k=8.3,
                zeta=0.64,
                wn_rad_s=27.0,
                deadzone=0.0,
                residual_rms_deg=0.5,
            )
        )
        db.commit()
    # no friction fit stored: the linear fit's lag gives the ζ = 1 model's ωn, 27 / 0.64 = 42.2
    old = save(client, cast["alice"], ws["id"], {"wn": 27.5}, base=linear["revision"]).json()
    assert old["answers"]["wn"]["correct"] is False
    old = save(client, cast["alice"], ws["id"], {"wn": 40.0}, base=old["revision"]).json()
    assert old["answers"]["wn"]["correct"] is True
