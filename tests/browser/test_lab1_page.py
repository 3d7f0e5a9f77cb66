"""Lab 1 in Chromium: run the pulse, fit the model, match it by hand, save the team's model."""

from __future__ import annotations

import math

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import csv_columns, download, last_value, log_in, numbers, png_size

pytestmark = pytest.mark.browser

# One pulse of the paper's height with rest after it: enough for the area method and the fit.
SHORT_PULSE = {"amplitude": "20", "width_s": "1.5", "period_s": "3", "duration_s": "3"}
FIT_PLOT_COLUMNS = ["t_s", "y_deg", "y_integrator_deg", "y_model_deg", "y_trial_deg", "u"]


def _rms(a: list[float | None], b: list[float | None]) -> float:
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    return math.sqrt(sum((x - y) ** 2 for x, y in pairs) / len(pairs))


def _run_the_pulse(page: Page) -> str:
    """Fill the short pulse, start it, wait for the end; the run's id."""
    for field, value in SHORT_PULSE.items():
        page.locator(f"#{field}").fill(value)
    page.locator("#start").click()
    expect(page.locator("#run-status")).to_have_attribute(
        "data-status", "completed", timeout=60_000
    )
    expect(page.locator("#sample-count")).to_have_text("300")
    return page.locator("#run-id").inner_text().lstrip("#")


def test_pulse_fit_trial_and_error_and_save(page: Page) -> None:
    """The paper's Lab 1 from a browser: pulse, fit (k ≈ 8.3), Fig. 3 overlay, sliders, save."""
    log_in(page, "student1", "student", then="/labs/1")
    expect(page.locator("#nav-lab1")).to_have_attribute("aria-current", "page")
    expect(page.locator("#fit-section")).to_be_hidden()
    run_id = _run_the_pulse(page)

    run_csv = csv_columns(download(page, page.locator("#download-csv")))
    final_angle = last_value(run_csv["y_deg"])
    assert final_angle > 200  # 20 units for 1.5 s at k ≈ 8.3: about 250°
    rotor = page.locator("#wheel .wheel-rotor")
    expect(rotor).to_have_attribute("data-angle-deg", f"{final_angle:g}")
    expect(rotor).to_have_attribute("transform", f"rotate({final_angle:g})")
    run_png = download(page, page.locator('#plot-tools [data-export="png"]'))
    assert png_size(run_png)[0] >= 280
    client_csv = csv_columns(download(page, page.locator('#plot-tools [data-export="csv"]')))
    assert client_csv == run_csv  # the plot's own CSV holds the stored log

    expect(page.locator("#fit-section")).to_be_visible()
    expect(page.locator("#fit-run-id")).to_have_text(f"#{run_id}")
    page.locator("#fit").click()
    expect(page.locator("#fit-state")).to_have_text("Fitted", timeout=60_000)
    k, sigma_k = numbers(page.locator("#fit-k").inner_text())
    assert 7.5 < k < 9.2, k  # the simulated motor: 8.34 by the area method, friction aside
    assert 0 < sigma_k < 0.1
    assert 0.4 < numbers(page.locator("#fit-zeta").inner_text())[0] < 1.6
    assert 25 < numbers(page.locator("#fit-wn").inner_text())[0] < 70
    expect(page.locator("#fit-area")).to_contain_text("1 pulse")
    expect(page.locator('#fit-warnings li[data-code="deadzone_not_identifiable"]')).to_be_visible()

    legend = page.locator("#fit-plot .u-legend")
    for label in ("measured y", "k/s", "fitted eq. 1", "your model"):
        expect(legend).to_contain_text(label)
    before = csv_columns(download(page, page.locator('#fit-plot [data-export="csv"]')))
    assert list(before) == FIT_PLOT_COLUMNS
    assert len(before["t_s"]) == 300
    assert _rms(before["y_model_deg"], before["y_deg"]) < 3.0  # the fit matches the measurement
    assert _rms(before["y_trial_deg"], before["y_model_deg"]) < 1e-6  # the sliders start there
    assert _rms(before["y_integrator_deg"], before["y_deg"]) > _rms(
        before["y_model_deg"], before["y_deg"]
    )  # k/s ignores the motor's lag: eq. 1 does better (Fig. 3)

    rms_text = page.locator("#trial-rms").inner_text()
    wn_before = page.locator("#trial-wn-value").inner_text()
    page.locator("#trial-wn").focus()
    for _ in range(20):
        page.keyboard.press("ArrowLeft")  # ωn down by 10 rad/s: a slower model
    expect(page.locator("#trial-wn-value")).not_to_have_text(wn_before)
    expect(page.locator("#trial-rms")).not_to_have_text(rms_text)
    after = csv_columns(download(page, page.locator('#fit-plot [data-export="csv"]')))
    assert _rms(after["y_trial_deg"], before["y_trial_deg"]) > 0.1  # the model curve moved
    assert after["y_model_deg"] == before["y_model_deg"]  # the fit's curve did not

    wn_chosen = page.locator("#trial-wn-value").inner_text()
    page.locator("#save-model").click()
    expect(page.locator("#save-status")).to_contain_text("Saved as your team's model #")
    team_model = page.locator("#team-model")
    expect(team_model).to_contain_text(f"trial and error of run #{run_id}")
    expect(team_model).to_contain_text(f"ωn = {wn_chosen} rad/s")
