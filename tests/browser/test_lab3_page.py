"""Lab 3 in Chromium: the paper's eq. 6 design, its estimator and the experiments of Fig. 11."""

from __future__ import annotations

import re

import pytest
from playwright.sync_api import Page, Request, expect

from tests.browser.helpers import (
    accessibility_problems,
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
    expect(aliasing).to_contain_text("Expected with a fast estimator")  # and why:
    expect(aliasing).to_contain_text("the paper's experiment (a) uses exactly this")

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
    assert all(y is not None and 8 <= y <= 12 for y in during_pulse)  # it holds the 10° pulse
    assert all(y is not None for y in data["y_pred"])
    expect(panel.locator(".wheel-rotor")).to_have_attribute(
        "data-angle-deg", f"{last_value(data['y_meas']):g}"
    )
    expect(panel.locator(".u-legend")).to_contain_text("measured y")
    expect(panel.locator('[data-role="station"]')).to_have_text(re.compile(r"^on S\d\d$"))


def _overshoot_pct(data: dict[str, list[float | None]], amplitude: float, width_s: float) -> float:
    """A student's reading of a run's plot: the largest measured y during the first pulse."""
    pairs = zip(data["t_s"], data["y_meas"], strict=True)
    peak = max(y for t, y in pairs if t is not None and y is not None and t < width_s)
    return 100.0 * (peak - amplitude) / amplitude


def test_saturation_is_explained_and_the_gamma_experiment_shows_what_gamma_does(
    page: Page,
) -> None:
    """The default 10° pulse stays linear (the page says up to 15.4°); the paper's 90° preset
    brings the saturation warning and its explanation; the γ experiment (k × 0.5) shows both
    designs' gain margins and, run on a motor, γ = 0.84 overshoots more than γ = 10."""
    log_in(page, "student4", "student", then="/labs/3")
    use_the_papers_plant(page)
    _compute(page, **PAPER_DESIGN, duration_s="3")
    note = page.locator("#pulse-note")
    expect(note).to_have_attribute("data-saturated", "false")
    expect(note).to_contain_text("10° stays linear: steps up to 15.4°")
    expect(page.locator("#ss-saturation")).to_contain_text(
        "0 % of the predicted samples at ±100; the largest step that stays linear is 15.4°"
    )
    saturation = page.locator('#design-warnings li[data-code="saturation"]')
    expect(saturation).to_have_count(0)
    expect(page.locator("#ss-step")).to_have_text(
        "overshoot 12.1 %, rise (10–90 %) 0.0507 s, settling (1 %) 0.235 s"
    )

    page.locator("#preset-paper").click()
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")
    expect(page.locator("#amplitude")).to_have_value("90")
    expect(note).to_have_attribute("data-saturated", "true")
    expect(note).to_contain_text("kp·90 ≈ 583 power units")
    expect(note).to_contain_text("the command is clipped")
    expect(saturation).to_be_visible()
    expect(saturation).to_contain_text("Saturation hides the designed response")
    page.locator("#preset-linear").click()
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")
    expect(page.locator("#amplitude")).to_have_value("10")
    expect(saturation).to_have_count(0)

    fast, slow = page.locator("#exp-m1"), page.locator("#exp-m2")
    expect(fast.locator('[data-role="summary"]')).to_contain_text(
        "gain margin of the design (on its model) 2.966"
    )
    expect(slow.locator('[data-role="summary"]')).to_contain_text(
        "gain margin of the design (on its model) 2.303"
    )
    expect(slow.locator('[data-role="summary"]')).to_contain_text("× 0.5 = 1.15")
    expect(page.locator("#gamma-compare")).to_contain_text("The slower estimator has less")
    predicted = [float(s.get_attribute("data-predicted-overshoot") or "nan") for s in (fast, slow)]
    assert predicted[1] >= predicted[0] + 15.0
    page.locator("#mistune").fill("0")
    page.locator("#mistune").press("Tab")
    expect(page.locator("#mistune-error")).to_have_text("must be more than 0 (and at most 100)")
    expect(slow).to_have_attribute("data-stale", "true")
    page.locator("#mistune").fill("0.5")
    page.locator("#mistune").press("Tab")
    expect(slow).to_have_attribute("data-stale", "false")
    expect(page.locator("#mistune-error")).to_be_hidden()

    page.locator("#run-gamma").click()
    measured = []
    for panel in (page.locator("#motor-m1"), page.locator("#motor-m2")):
        expect(panel.locator('[data-role="status"]')).to_have_attribute(
            "data-status", "completed", timeout=60_000
        )
        expect(panel).to_have_attribute("data-complete", "true")
        data = csv_columns(download(page, panel.locator('[data-export="csv"]')))
        measured.append(_overshoot_pct(data, 10.0, 1.5))
    assert measured[1] >= measured[0] + 10.0, measured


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


def _is_run_post(request: Request) -> bool:
    return request.method == "POST" and request.url.endswith("/api/v1/runs")


def test_experiment_b_runs_the_gamma_typed_when_run_is_clicked_at_once(page: Page) -> None:
    """γ = 2 typed into (b) and Run clicked straight away: the run carries γ = 2 (not 0.84), and
    (b)'s summary shows γ = 2's design."""
    log_in(page, "student4", "student", then="/labs/3")
    use_the_papers_plant(page)
    _compute(page, **PAPER_DESIGN, duration_s="2")
    summary_b = page.locator('#exp-b [data-role="summary"]')
    expect(summary_b).to_contain_text("gain margin 2.303")
    page.locator("#exp-b-gamma").fill("2")
    panel = page.locator("#motor-b")
    with page.expect_request(_is_run_post) as posted:
        panel.locator('[data-role="run"]').click()
    sent = posted.value.post_data_json
    assert sent is not None
    assert sent["controller"]["gamma"] == 2 and sent["label"] == "Lab 3 (b): γ = 2"
    expect(summary_b).not_to_contain_text("gain margin 2.303")
    status = panel.locator('[data-role="status"]')
    expect(status).to_have_attribute("data-status", re.compile("queued|assigned|running|completed"))
    expect(panel.locator('[data-role="run-id"]')).to_have_text(re.compile(r"#\d+"))
    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)


def test_a_refused_gamma_of_b_shows_beside_b_and_runs_nothing(page: Page) -> None:
    """γ = 0 in (b): the reason shows beside (b)'s own field in plain words (the main γ stays
    clean), (b)'s prediction is marked out of date, and its Run submits nothing."""
    log_in(page, "student4", "student", then="/labs/3")
    use_the_papers_plant(page)
    _compute(page, **PAPER_DESIGN, duration_s="2")
    posts: list[Request] = []
    page.on("request", lambda request: posts.append(request) if _is_run_post(request) else None)
    page.locator("#exp-b-gamma").fill("0")
    page.locator("#exp-b-gamma").press("Tab")
    own = page.locator("#exp-b-gamma-error")
    expect(own).to_be_visible()
    expect(own).to_have_text("must be more than 0")
    expect(page.locator("#exp-b-gamma")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#gamma-error")).to_be_hidden()
    expect(page.locator("#gamma")).not_to_have_attribute("aria-invalid", "true")
    expect(page.locator("#form-error")).to_be_hidden()
    expect(page.locator("#exp-b")).to_have_attribute("data-stale", "true")
    expect(page.locator("#exp-b .stale-note")).to_contain_text("γ = 0.84")

    panel = page.locator("#motor-b")
    panel.locator('[data-role="run"]').click()
    error = panel.locator('[data-role="error"]')
    expect(error).to_contain_text("Not run: the γ of experiment (b) was refused")
    expect(panel.locator('[data-role="run"]')).to_be_enabled()
    assert posts == []

    page.locator("#exp-b-gamma").fill("0.84")
    page.locator("#exp-b-gamma").press("Tab")
    expect(own).to_be_hidden()
    expect(page.locator("#exp-b")).to_have_attribute("data-stale", "false")


def test_a_refused_design_marks_what_is_shown_as_out_of_date(page: Page) -> None:
    """ζ̄ = 2 after a stable design: the "Stable" verdict goes, the design, the prediction and
    the experiments are marked as the last design's; ζ̄ says why in plain words."""
    log_in(page, "student4", "student", then="/labs/3")
    use_the_papers_plant(page)
    _compute(page, **PAPER_DESIGN)
    verdict = page.locator("#verdict")
    expect(verdict).to_have_attribute("data-stable", "true")
    page.locator("#zeta_cl").fill("2")
    page.locator("#compute").click()
    expect(page.locator("#design-form")).to_have_attribute("data-state", "error")
    expect(verdict).not_to_contain_text("Stable")
    expect(verdict).to_contain_text("Not computed")
    expect(page.locator("#zeta_cl-error")).to_have_text("must be 1 or less")
    for card in ("#design-card", "#pred-card", "#exp-a", "#exp-b", "#exp-c"):
        expect(page.locator(card)).to_have_attribute("data-stale", "true")
    expect(page.locator("#pred-card .stale-note")).to_contain_text("ζ̄ = 0.5")
    page.locator("#zeta_cl").fill("0.5")
    page.locator("#width_s").fill("5")
    page.locator("#compute").click()
    width_error = page.locator('[id="reference.width_s-error"]')
    expect(width_error).to_have_text("must not exceed “Period [s]”")  # not "period_s"
    expect(page.locator("#zeta_cl-error")).to_be_hidden()
    _compute(page, width_s="1.5")
    expect(page.locator("#pred-card")).to_have_attribute("data-stale", "false")
    expect(page.locator("#pred-card .stale-note")).to_be_hidden()


SELECT_FITS = """() => {
  const select = document.getElementById('estimator');
  const style = getComputedStyle(select);
  const probe = document.createElement('span');
  probe.style.font = style.font;
  probe.style.whiteSpace = 'pre';
  document.body.append(probe);
  const widest = Math.max(...[...select.options].map((o) => {
    probe.textContent = o.text;
    return probe.getBoundingClientRect().width;
  }));
  probe.remove();
  const room = select.clientWidth - parseFloat(style.paddingLeft) - parseFloat(style.paddingRight);
  return room - 20 - widest;  // 20 px: the drop-down arrow
}"""


@pytest.mark.parametrize("width", [1400, 390])
def test_the_estimator_select_shows_its_whole_choice(page: Page, width: int) -> None:
    """The estimator's choices, "prediction (Lp)" and "current (Lc)", fit their select, wide
    and narrow."""
    page.set_viewport_size({"width": width, "height": 900})
    log_in(page, "student4", "student", then="/labs/3")
    assert page.evaluate(SELECT_FITS) >= 0


# The compressed bytes of the page and of everything it fetched (a cached file counts in full).
TRANSFER = """() => [...performance.getEntriesByType('navigation'),
  ...performance.getEntriesByType('resource')].reduce((sum, e) => sum + e.encodedBodySize, 0)"""


@pytest.mark.parametrize("path", ["/labs/2", "/labs/3"])
@pytest.mark.parametrize(
    ("who", "password"), [("student2", "student"), ("instructor", "instructor")]
)
def test_a_normal_load_is_quiet_small_and_accessible(
    page: Page, path: str, who: str, password: str
) -> None:
    """No console error (no 404 for "no team model yet", no 422 for an instructor without a
    team), at most 150 kB transferred, and no serious axe-core violation, as a student and as
    an instructor."""
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda err: problems.append(str(err)))
    log_in(page, who, password, then=path)
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")
    expect(page.locator("#team-model-text")).not_to_have_text("(loading…)")
    assert problems == []
    assert page.evaluate(TRANSFER) <= 150_000
    assert accessibility_problems(page) == []
