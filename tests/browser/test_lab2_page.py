"""Lab 2 in Chromium: stability verdicts, Fig. 5 predictions, a PID run over its prediction."""

from __future__ import annotations

import re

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
    expect(panel.locator('[data-role="station"]')).to_have_text(re.compile(r"^on S\d\d$"))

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


def test_the_kp_facts_say_at_which_ki_kd_and_the_verdict_reads_plainly(page: Page) -> None:
    """The critical kp is labelled for the design's ki and kd, the stable kp range shows its lower
    bound once ki > 0 (0.28504 < kp < 6.72 at ki = 5), and the verdict writes s = -5.917."""
    log_in(page, "student3", "student", then="/labs/2")
    use_the_papers_plant(page)
    _predict(page, kp="0.5", ki="0", kd="0", ts_ms="10")
    verdict = page.locator("#verdict")
    expect(verdict).to_contain_text("slowest closed-loop pole is at s = -5.917 rad/s")
    expect(verdict).not_to_contain_text("j")
    label = page.locator("#facts tbody th").filter(has_text="kp critical")
    expect(label).to_have_text("kp critical at this ki, kd")
    expect(page.locator("#fact-kp_range-main")).to_have_text("0 < kp < 6.964")
    expect(page.locator("#fact-kp_range-cont")).to_have_text("0 < kp < 9.5923")

    _predict(page, ki="5")
    expect(label).to_have_text("kp critical at this ki, kd")
    expect(page.locator("#fact-kp_critical-main")).to_contain_text("6.72")
    expect(page.locator("#fact-kp_range-main")).to_have_text("0.28504 < kp < 6.72")
    expect(verdict).to_contain_text(re.compile(r"s = -\d+(\.\d+)? ± \d+(\.\d+)?j rad/s"))
    expect(verdict).not_to_contain_text("+0j")


def test_a_refused_input_marks_what_is_shown_as_out_of_date(page: Page) -> None:
    """Ts = 0 after a stable prediction: no "Stable" verdict stays up, the facts and plots are
    marked as the last design's, the field says why in plain words; a good Ts clears it all."""
    log_in(page, "student3", "student", then="/labs/2")
    use_the_papers_plant(page)
    _predict(page, kp="0.5", ki="0", ts_ms="10")
    verdict = page.locator("#verdict")
    expect(verdict).to_have_attribute("data-stable", "true")

    page.locator("#ts_ms").fill("0")
    page.locator("#kp").fill("")
    page.locator("#predict").click()
    expect(page.locator("#design-form")).to_have_attribute("data-state", "error")
    expect(verdict).not_to_contain_text("Stable")
    expect(verdict).not_to_have_attribute("data-stable", "true")
    expect(verdict).to_contain_text("Not predicted")
    expect(page.locator("#ts_ms-error")).to_have_text("must be 1 or more")
    expect(page.locator("#kp-error")).to_have_text("enter a number")
    for card in ("#facts-card", "#fig5-card", "#ts-card"):
        expect(page.locator(card)).to_have_attribute("data-stale", "true")
    note = page.locator("#fig5-card .stale-note")
    expect(note).to_be_visible()
    expect(note).to_contain_text("Out of date")
    expect(note).to_contain_text("kp 0.5, ki 0, kd 0")
    opacity = page.locator("#fig5-plot").evaluate("el => getComputedStyle(el).opacity")
    assert float(opacity) < 1

    _predict(page, kp="0.5", ts_ms="10")
    expect(verdict).to_have_attribute("data-stable", "true")
    expect(page.locator("#fig5-card")).to_have_attribute("data-stale", "false")
    expect(note).to_be_hidden()
    expect(page.locator("#ts_ms-error")).to_be_hidden()


OVERFLOW = """(selector) => {
  const el = document.querySelector(selector);
  const card = el.closest('.card').getBoundingClientRect();
  const box = el.getBoundingClientRect();
  const inner = [...el.querySelectorAll('*')].map((c) => c.getBoundingClientRect().right);
  return Math.max(box.right, ...inner) - card.right;
}"""


@pytest.mark.parametrize("width", [1400, 390])
def test_the_fig5_box_stays_inside_its_card(page: Page, width: int) -> None:
    """The "Also predict (Fig. 5)" fieldset and its gain-set table fit the design card."""
    page.set_viewport_size({"width": width, "height": 900})
    log_in(page, "student3", "student", then="/labs/2")
    expect(page.locator("#gain-sets tbody tr")).to_have_count(2)
    fieldset = "#design-form fieldset:has(#gain-sets)"
    assert page.evaluate(OVERFLOW, fieldset) <= 0
    assert page.evaluate(OVERFLOW, "#gain-sets") <= 0


def test_the_other_plant_inputs_only_while_other_is_chosen(page: Page) -> None:
    """The typed-in plant is disabled (and looks it) unless "Other" is picked."""
    log_in(page, "student3", "student", then="/labs/2")
    inputs = [page.locator(f"#plant-{name}") for name in ("k", "zeta", "wn", "deadzone")]
    expect(page.get_by_role("radio", name=re.compile("^Our team's model"))).to_be_checked()
    for field in inputs:
        expect(field).to_be_disabled()
    background = "el => getComputedStyle(el).backgroundColor"
    looks_disabled = inputs[0].evaluate(background)
    page.get_by_role("radio", name="Other:").check()
    for field in inputs:
        expect(field).to_be_enabled()
    assert inputs[0].evaluate(background) != looks_disabled
    use_the_papers_plant(page)
    for field in inputs:
        expect(field).to_be_disabled()


ACTIVE = "() => [document.activeElement.id || document.activeElement.getAttribute('aria-label'),"
ACTIVE += " getComputedStyle(document.activeElement).outlineStyle]"


def test_the_design_form_works_from_the_keyboard(page: Page) -> None:
    """Type a gain and press Enter to predict; Tab moves on with a visible focus ring; removing
    a gain set with Enter keeps the focus in the table."""
    log_in(page, "student3", "student", then="/labs/2")
    expect(page.locator("#design-form")).to_have_attribute("data-state", "ready")
    page.locator("#kp").focus()
    page.keyboard.press("Control+A")
    page.keyboard.type("0.4")
    page.keyboard.press("Enter")
    expect(page.locator("#fig5-plot .u-legend")).to_contain_text("kp 0.4, ki 0, kd 0")
    page.keyboard.press("Tab")
    assert page.evaluate(ACTIVE) == ["ki", "solid"]
    page.get_by_role("button", name="Remove gain set 1").focus()
    page.keyboard.press("Enter")
    expect(page.locator("#gain-sets tbody tr")).to_have_count(1)
    assert page.evaluate(ACTIVE) == ["Remove gain set 1", "solid"]  # the row that moved up


def test_ts_up_to_50_ms_and_what_the_motor_shows(page: Page) -> None:
    """The Ts field suggests 1, 5, 10, 20 and 50 ms. At 50 ms kp = 5 is unstable where the
    continuous loop is stable; the note under the verdict says the unstable set shows on the
    motor as a limit cycle that still follows the ramp, and the Ts card says the encoder masks
    the effect of Ts; a stable design without unstable sets has no limit-cycle note."""
    log_in(page, "student3", "student", then="/labs/2")
    use_the_papers_plant(page)
    choices = page.locator("#ts_ms-choices option")
    expect(choices).to_have_count(5)
    assert [choices.nth(i).get_attribute("value") for i in range(5)] == ["1", "5", "10", "20", "50"]
    assert page.locator("#ts_ms").get_attribute("list") == "ts_ms-choices"
    removes = page.locator("#gain-sets").get_by_role("button", name=re.compile("^Remove"))
    while removes.count():
        removes.first.click()
    _predict(page, kp="5", ts_ms="50")
    expect(page.locator("#verdict")).to_have_attribute("data-stable", "false")
    expect(page.locator("#facts-main-head")).to_contain_text("Ts = 50 ms")
    expect(page.locator("#fact-stable-cont")).to_have_text("stable")
    expect(page.locator("#fact-kp_critical-main")).to_contain_text("3.687")
    note = page.locator("#verdict-note")
    expect(note).to_be_visible()
    expect(note).to_contain_text("Unstable (kp 5, ki 0, kd 0)")
    expect(note).to_contain_text("limit cycle")
    expect(note).to_contain_text("still follows it on average")
    encoder = page.locator("#ts-encoder-note")
    expect(encoder).to_contain_text("1° encoder hides most of the difference")
    expect(encoder).to_contain_text("0.40° at 1 ms")

    _predict(page, kp="0.5", ts_ms="10")
    expect(page.locator("#verdict")).to_have_attribute("data-stable", "true")
    expect(note).to_be_hidden()
    expect(encoder).to_be_visible()
