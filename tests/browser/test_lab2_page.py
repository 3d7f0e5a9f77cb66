"""Lab 2 in Chromium: stability verdicts, Fig. 5 predictions, a PID run over its prediction."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import (
    csv_columns,
    download,
    last_value,
    log_in,
    numbers,
    png_size,
    use_the_papers_plant,
)

pytestmark = pytest.mark.browser

MOTOR_COLUMNS = ["t_s", "r", "y_pred", "y_meas", "u_meas"]
TURNING_LIVE = """() => {
  const panel = document.getElementById('motor');
  const running = panel.querySelector('[data-role=status]').dataset.status === 'running';
  const samples = Number(panel.querySelector('[data-role=samples]').textContent);
  const angle = Number(panel.querySelector('.wheel-rotor').dataset.angleDeg);
  return running && samples > 0 && samples < 300 && angle > 0;
}"""


def _predict(page: Page, **fields: str) -> None:
    """Fill the design form and predict; waits for the verdict of this very request."""
    for field, value in fields.items():
        page.locator(f"#{field}").fill(value)
    page.locator("#predict").click()  # enabled once the page's own first request is answered
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")


def test_verdicts_and_the_facts_from_the_api(page: Page) -> None:
    """kp = 10 is unstable in continuous time (kp_crit 9.5923); kp = 0.5 at 10 ms is stable."""
    log_in(page, "student3", "student", then="/labs/2")
    expect(page.locator("#nav-lab2")).to_have_attribute("aria-current", "page")
    use_the_papers_plant(page)
    page.locator("#ts-continuous").check()
    expect(page.locator("#ts_ms")).to_be_disabled()
    _predict(page, kp="10")
    verdict = page.locator("#verdict")
    expect(verdict).to_have_attribute("data-stable", "false")
    expect(verdict).to_contain_text("Unstable")
    expect(page.locator("#facts-main-head")).to_have_text("continuous")
    expect(page.locator("#fact-kp_critical-main")).to_contain_text("9.5923")
    expect(page.locator("#fact-ramp-main")).to_contain_text("unstable")
    expect(page.locator("#fact-gm-main")).to_contain_text("margins describe a stable loop")
    expect(page.locator("#motor-hint")).to_contain_text("cannot run on a motor")

    page.locator("#ts-continuous").uncheck()
    _predict(page, kp="0.5", ts_ms="10")
    expect(verdict).to_have_attribute("data-stable", "true")
    expect(verdict).to_contain_text("Stable")
    expect(page.locator("#plant-used")).to_contain_text("the paper's model")
    expect(page.locator("#facts-main-head")).to_contain_text("Ts = 10 ms")
    expect(page.locator("#fact-kp_critical-main")).to_contain_text("6.964")
    expect(page.locator("#fact-kp_critical-cont")).to_contain_text("9.5923")
    expect(page.locator("#fact-ki_critical-main")).to_contain_text("8.5265")
    expect(page.locator("#fact-ramp-main")).to_contain_text("0.23981 s")
    assert numbers(page.locator("#fact-gm-main").inner_text())[0] > 1
    expect(page.locator("#fact-poles-main")).to_contain_text("z-plane")

    rows = page.locator("#compare-table tbody tr")  # Fig. 5a: kp = 0.1 and kp = 10 alongside
    expect(rows).to_have_count(2)
    expect(rows.nth(0)).to_contain_text("kp 0.1")
    expect(rows.nth(0)).to_contain_text("1.199")
    expect(rows.nth(1)).to_contain_text("unstable")
    legend = page.locator("#fig5-plot .u-legend")
    for label in ("kp 0.5, ki 0, kd 0", "kp 0.1, ki 0, kd 0", "kp 10, ki 0, kd 0 (unstable)"):
        expect(legend).to_contain_text(label)
    fig5 = csv_columns(download(page, page.locator('#fig5-plot [data-export="csv"]')))
    assert list(fig5) == ["t_s", "r", "y0", "y1", "y2"] and len(fig5["t_s"]) == 500
    expect(page.locator("#ts-plot .u-legend")).to_contain_text("continuous y")


def test_run_on_the_motor_over_the_prediction_and_download(page: Page) -> None:
    """Fig. 7: a 3 s ramp under kp = 0.5, ki = 5 at 10 ms, measured live over its prediction."""
    log_in(page, "student3", "student", then="/labs/2")
    use_the_papers_plant(page)
    _predict(page, kp="0.5", ki="5", ts_ms="10", duration_s="3")
    expect(page.locator("#verdict")).to_have_attribute("data-stable", "true")
    expect(page.locator("#motor-hint")).to_contain_text("kp 0.5, ki 5, kd 0 at Ts = 10 ms")

    panel = page.locator("#motor")
    panel.locator('[data-role="run"]').click()
    page.wait_for_function(TURNING_LIVE, timeout=60_000)  # the wheel follows the live samples
    status = panel.locator('[data-role="status"]')
    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)
    expect(panel).to_have_attribute("data-complete", "true")
    expect(panel.locator('[data-role="samples"]')).to_have_text("300")
    legend = panel.locator(".u-legend")
    expect(legend).to_contain_text("predicted y")
    expect(legend).to_contain_text("measured y")

    data = csv_columns(download(page, panel.locator('[data-export="csv"]')))
    assert list(data) == MOTOR_COLUMNS
    assert len(data["t_s"]) == 300
    measured, predicted = last_value(data["y_meas"]), last_value(data["y_pred"])
    reference = last_value(data["r"])
    assert 200 < measured < 300 and abs(reference - 90 * 2.99) < 1e-6
    assert abs(measured - predicted) < 30, (measured, predicted)  # Figs. 5b and 7 agree
    rotor = panel.locator(".wheel-rotor")
    expect(rotor).to_have_attribute("data-angle-deg", f"{measured:g}")

    width, height = png_size(download(page, panel.locator('[data-export="png"]')))
    assert width >= 280 and height > 320  # the canvas with its axes, plus title and legend
