"""Lab 1 in Chromium: run the pulse, fit the model, match it by hand, save the team's model."""

from __future__ import annotations

import math
import re

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import (
    accessibility_problems,
    csv_columns,
    download,
    last_value,
    log_in,
    numbers,
    png_size,
)

pytestmark = pytest.mark.browser

# One pulse of the paper's height with rest after it: enough for the area method and the fit.
SHORT_PULSE = {"amplitude": "20", "width_s": "1.5", "period_s": "3", "duration_s": "3"}
FIT_PLOT_COLUMNS = ["t_s", "y_deg", "y_integrator_deg", "y_model_deg", "y_trial_deg"]


def _rms(a: list[float | None], b: list[float | None]) -> float:
    pairs = [(x, y) for x, y in zip(a, b, strict=True) if x is not None and y is not None]
    return math.sqrt(sum((x - y) ** 2 for x, y in pairs) / len(pairs))


def _run_the_pulse(page: Page, pulse: dict[str, str] = SHORT_PULSE) -> str:
    """Fill the pulse, start it, wait for the end; the run's id."""
    for field, value in pulse.items():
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
    # A motor run is fitted with friction by default: ζ fitted with its 95 % interval, the
    # three ways to ωn, the friction model's advice; the dead-zone option is the linear one's.
    expect(page.locator("#fit-model")).to_have_value("friction")
    expect(page.locator("#fit-deadzone")).to_be_disabled()
    expect(page.locator("#fit-fixed-zeta")).to_be_enabled()
    page.locator("#fit").click()
    expect(page.locator("#fit-state")).to_have_text("Fitted", timeout=60_000)
    zeta, sigma_zeta, _, low, high = numbers(page.locator("#fit-zeta").inner_text())
    assert 1.0 <= zeta < 1.6 and sigma_zeta > 0 and low < zeta < high
    expect(page.locator("#fit-zeta")).to_contain_text("95 %")
    expect(page.locator("#fit-wn-methods")).to_contain_text("2/lag")
    expect(page.locator('#fit-warnings li[data-code="friction_model"]')).to_have_count(1)
    page.locator("#fit-model").select_option("linear")  # the paper's eq. 1, from here on
    expect(page.locator("#fit-deadzone")).to_be_enabled()
    expect(page.locator("#fit-deadzone")).not_to_be_checked()  # one pulse height: no dead zone
    expect(page.locator("#fit-deadzone-why")).to_contain_text("this run has one")
    page.locator("#fit").click()
    expect(page.locator("#fit-state")).to_have_text("Fitted", timeout=60_000)
    k, sigma_k = numbers(page.locator("#fit-k").inner_text())[:2]
    assert 7.5 < k < 9.2, k  # the simulated motor: 8.34 by the area method, friction aside
    assert 0 < sigma_k < 0.1
    assert 0.4 < numbers(page.locator("#fit-zeta").inner_text())[0] < 1.6
    assert 25 < numbers(page.locator("#fit-wn").inner_text())[0] < 70
    expect(page.locator("#fit-area")).to_contain_text("1 pulse")
    expect(page.locator("#fit-deadzone-value")).to_contain_text("not fitted")
    expect(page.locator('#fit-warnings li[data-code="deadzone_not_identifiable"]')).to_have_count(0)
    fit_rms = page.locator("#fit-rms").inner_text()
    assert 0 < numbers(fit_rms)[0] < 3.0
    expect(page.locator("#fit-curve-rms")).to_have_text(fit_rms)  # one fit error, one number
    expect(page.locator("#trial-rms")).to_have_text(fit_rms)  # the sliders start at the fit

    legend = page.locator("#fit-plot .u-legend")
    for label in ("measured y", "k/s", "fitted model", "your model"):
        expect(legend).to_contain_text(label)
    expect(legend).not_to_contain_text("input u")  # u has a plot and an axis of its own
    expect(page.locator("#fit-input-plot .u-legend")).to_contain_text("input u")
    inputs = csv_columns(download(page, page.locator('#fit-input-plot [data-export="csv"]')))
    assert list(inputs) == ["t_s", "u"]
    assert max(v for v in inputs["u"] if v is not None) == 20
    before = csv_columns(download(page, page.locator('#fit-plot [data-export="csv"]')))
    assert list(before) == FIT_PLOT_COLUMNS
    assert len(before["t_s"]) == 300
    assert _rms(before["y_model_deg"], before["y_deg"]) < 3.0  # the fit matches the measurement
    assert _rms(before["y_trial_deg"], before["y_model_deg"]) < 1e-6  # the sliders start there
    assert _rms(before["y_integrator_deg"], before["y_deg"]) > _rms(
        before["y_model_deg"], before["y_deg"]
    )  # k/s ignores the motor's lag: eq. 1 does better (Fig. 3)

    assert accessibility_problems(page) == []
    rms_text = page.locator("#trial-rms").inner_text()
    wn_before = page.locator("#trial-wn-value").inner_text()
    page.locator("#trial-wn").focus()
    for _ in range(20):
        page.keyboard.press("ArrowLeft")  # ωn down by 10 rad/s: a slower model
    expect(page.locator("#trial-wn-value")).not_to_have_text(wn_before)
    expect(page.locator("#trial-rms")).not_to_have_text(rms_text)
    expect(page.locator("#fit-curve-rms")).to_have_text(fit_rms)  # the fit's error stays
    after = csv_columns(download(page, page.locator('#fit-plot [data-export="csv"]')))
    assert _rms(after["y_trial_deg"], before["y_trial_deg"]) > 0.1  # the model curve moved
    assert after["y_model_deg"] == before["y_model_deg"]  # the fit's curve did not

    wn_chosen = page.locator("#trial-wn-value").inner_text()
    page.locator("#save-model").click()
    expect(page.locator("#save-status")).to_contain_text("Saved as your team's model #")
    team_model = page.locator("#team-model")
    expect(team_model).to_contain_text(f"trial and error of run #{run_id}")
    expect(team_model).to_contain_text(f"ωn = {wn_chosen} rad/s")


def test_two_pulse_heights_fit_the_dead_zone_by_default(page: Page) -> None:
    """A run whose every other pulse is 40 has the dead zone ticked, and the fit finds one."""
    log_in(page, "student2", "student", then="/labs/1")
    two_heights = {**SHORT_PULSE, "period_s": "1.5", "width_s": "0.5", "amplitude2": "40"}
    _run_the_pulse(page, two_heights)
    page.locator("#fit-model").select_option("linear")
    expect(page.locator("#fit-deadzone")).to_be_checked()
    expect(page.locator("#fit-deadzone-why")).to_contain_text("two pulse heights")
    page.locator("#fit").click()
    expect(page.locator("#fit-state")).to_have_text("Fitted", timeout=60_000)
    expect(page.locator("#fit-deadzone-value")).not_to_contain_text("not fitted")


def test_the_fit_tables_terms_explain_themselves_on_hover_and_focus(page: Page) -> None:
    """Each term of the fit table has a plain label; its explanation shows on hover and on
    keyboard focus, is the term's description, and Escape hides it."""
    log_in(page, "student3", "student", then="/labs/1")
    page.evaluate("document.getElementById('fit-section').hidden = false")
    page.evaluate("document.getElementById('fit-results').hidden = false")
    terms = page.locator("#fit-table .term")
    expect(terms).to_have_count(8)
    rms = page.locator("#fit-table .term", has_text="Fit error")
    tip = page.locator("#tip-rms")
    expect(tip).to_be_hidden()
    rms.hover()
    expect(tip).to_be_visible()
    expect(tip).to_contain_text("every sample")
    page.mouse.move(0, 0)
    expect(tip).to_be_hidden()
    rms.focus()
    expect(tip).to_be_visible()
    expect(rms).to_have_accessible_description(re.compile("Root mean square"))
    page.keyboard.press("Escape")
    expect(tip).to_be_hidden()
    page.keyboard.press("Tab")
    expect(page.locator("#tip-area")).to_be_visible()  # the next term, by keyboard alone
