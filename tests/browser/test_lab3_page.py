"""Lab 3 in Chromium: the paper's eq. 6 design, its estimator and the experiments of Fig. 11."""

from __future__ import annotations

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import (
    csv_columns,
    download,
    last_value,
    log_in,
    numbers,
    use_the_papers_plant,
)

pytestmark = pytest.mark.browser

PAPER_DESIGN = {"zeta_cl": "0.5", "wn_cl_rad_s": "40", "p": "60", "ts_ms": "10", "gamma": "10"}
K_REF = [0.2397950815, -0.3133073426, 0.0735122611]
KP_REF = 6.477037748
LP_REF = [465.01718, 272.08267, 89.15250]


def _compute(page: Page, **fields: str) -> None:
    """Fill the design form and compute; waits for the reply to this very request."""
    for field, value in fields.items():
        page.locator(f"#{field}").fill(value)
    page.locator("#compute").click()  # enabled once the page's own first request is answered
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")


def _close(got: list[float], want: list[float], rel: float) -> bool:
    return len(got) == len(want) and all(
        abs(g - w) <= rel * abs(w) for g, w in zip(got, want, strict=True)
    )


def test_the_papers_design_and_one_experiment(page: Page) -> None:
    """(0.5, 40, 60) at 10 ms with γ = 10: eq. 6's K and kp, the aliasing warning; run (a)."""
    log_in(page, "student4", "student", then="/labs/3")
    expect(page.locator("#nav-lab3")).to_have_attribute("aria-current", "page")
    use_the_papers_plant(page)
    _compute(page, **PAPER_DESIGN, duration_s="3")
    expect(page.locator("#verdict")).to_have_attribute("data-stable", "true")
    assert _close(numbers(page.locator("#ss-K").inner_text()), K_REF, 1e-5)
    assert _close(numbers(page.locator("#ss-kp").inner_text()), [KP_REF], 1e-6)
    assert _close(numbers(page.locator("#ss-L").inner_text()), LP_REF, 1e-5)
    aliasing = page.locator('#design-warnings li[data-code="estimator_beyond_nyquist"]')
    expect(aliasing).to_be_visible()
    expect(aliasing).to_contain_text("Nyquist")

    continuous = page.locator("#continuous-matrices")
    expect(continuous.locator("figcaption")).to_have_text(["F", "G", "H"])
    expect(continuous.locator("table").first).to_contain_text("-1600")
    discrete = page.locator("#discrete-matrices")
    expect(discrete.locator("figcaption")).to_have_text(["Φ", "Γ", "H"])
    expect(discrete.locator("table").first).to_contain_text("2.34064")
    expect(page.locator("#poles-s")).to_have_text("-60, -20 ± 34.641j")
    expect(page.locator("#poles-char")).to_contain_text("-2.089004")
    expect(page.locator("#est-s")).to_have_text("-600, -200 ± 346.41j")

    summary_b = page.locator('#exp-b [data-role="summary"]')
    expect(summary_b).to_contain_text("gain margin 2.303")  # γ = 0.84 costs margin
    summary_c = page.locator('#exp-c [data-role="summary"]')
    expect(summary_c).to_contain_text("K = [0, 0, 0]")
    expect(summary_c).to_contain_text("gain margin 1.075")  # output feedback only: it rings

    panel = page.locator("#motor-a")
    panel.locator('[data-role="run"]').click()
    expect(panel.locator('[data-role="status"]')).to_have_attribute(
        "data-status", "completed", timeout=60_000
    )
    expect(panel).to_have_attribute("data-complete", "true")
    data = csv_columns(download(page, panel.locator('[data-export="csv"]')))
    assert len(data["y_meas"]) == 300
    pairs = zip(data["t_s"], data["y_meas"], strict=True)
    during_pulse = [y for t, y in pairs if t is not None and 1 < t < 1.5]
    assert all(y is not None and 80 < y < 100 for y in during_pulse)  # it holds 90°
    assert all(y is not None for y in data["y_pred"])
    expect(panel.locator(".wheel-rotor")).to_have_attribute(
        "data-angle-deg", f"{last_value(data['y_meas']):g}"
    )
    expect(panel.locator(".u-legend")).to_contain_text("measured y")


def test_instructors_open_every_lab_page(page: Page) -> None:
    """The navigation leads an instructor to the three labs; Lab 2 predicts on the paper's
    model (an instructor has no team); there is no Lab 4."""
    log_in(page, "instructor", "instructor", then="/instructor")
    for number, heading in ((1, "Lab 1"), (2, "Lab 2"), (3, "Lab 3")):
        page.locator(f"#nav-lab{number}").click()
        page.wait_for_url(f"**/labs/{number}")
        expect(page.locator("h1")).to_contain_text(heading)
        expect(page.locator(f"#nav-lab{number}")).to_have_attribute("aria-current", "page")
        expect(page.locator("#nav-instructor")).to_be_visible()
        if number == 1:
            expect(page.locator("#team-model")).to_contain_text("you have no team")
        if number == 2:
            expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")
            expect(page.locator("#plant-used")).to_contain_text("the paper's model")
    response = page.goto("/labs/4")
    assert response is not None and response.status == 404
