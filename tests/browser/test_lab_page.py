"""End to end in headless Chromium: log in, run the Lab 1 pulse live, download it; roles."""

from __future__ import annotations

import re
import tempfile
from pathlib import Path

import httpx
import pytest
from playwright.sync_api import Page, expect

from hardware.station.frames import encode_frame
from tests.support.api import bearer, wait_for_run
from tests.support.factories import PULSE_RUN
from tests.support.live import LiveServer

pytestmark = pytest.mark.browser


def log_in(page: Page, username: str, password: str, *, expect_path: str) -> None:
    """Log in through the form and wait for the redirect to ``expect_path``."""
    page.goto("/login")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.locator("#login").click()
    page.wait_for_url(f"**{expect_path}")
    expect(page.locator("#user-name")).to_have_text(username)


SCREENSHOT = Path(tempfile.gettempdir()) / "lab.png"  # looked at by a person after a run
PICK_STATION = """() => {
  const options = [...document.querySelectorAll('#station option')];
  const idle = options.filter((o) => o.dataset.status === 'idle');
  const s01 = idle.find((o) => o.dataset.name === 'S01');
  return (s01 || idle[0] || options[0]).value;
}"""
ROW_COUNTS_WHILE_RUNNING = """(runId) => {
  const row = document.querySelector(`#runs tr[data-run-id="${runId}"]`);
  return Boolean(row) && row.cells[3].textContent === 'Running'
    && /^([1-9]\\d*|running)$/.test(row.cells[4].textContent);
}"""
LIVE_SAMPLES = """() => Number(document.getElementById('sample-count').textContent) > 0
  && document.getElementById('run-status').dataset.status === 'running'"""


def test_student_runs_the_pulse_live_and_downloads_the_csv(page: Page) -> None:
    log_in(page, "student1", "student", expect_path="/lab")
    page.wait_for_function("() => document.querySelectorAll('#station option').length > 1")
    for field, value in {
        "amplitude": "20",
        "width_s": "2.5",
        "period_s": "5",
        "duration_s": "10",
        "ts_ms": "10",
    }.items():
        expect(page.locator(f"#{field}")).to_have_value(value)
    page.select_option("#station", page.evaluate(PICK_STATION))

    page.locator("#start").click()
    status = page.locator("#run-status")
    expect(status).to_have_attribute("data-status", re.compile("queued|assigned|running"))
    expect(page.locator("#cancel")).to_be_visible()
    page.wait_for_function(LIVE_SAMPLES, timeout=60_000)  # the plot fills while running
    live_count = int(page.locator("#sample-count").inner_text())
    expect(page.locator("#plot canvas")).to_have_count(1)
    run_id = page.locator("#run-id").inner_text().lstrip("#")
    row = page.locator(f'#runs tr[data-run-id="{run_id}"]')
    page.wait_for_function(ROW_COUNTS_WHILE_RUNNING, arg=run_id)  # not "0 samples" while running

    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)
    expect(page.locator("#sample-count")).to_have_text("1000")
    assert live_count < 1000
    expect(page.locator("#cancel")).to_be_hidden()
    expect(page.locator("#start")).to_be_enabled()
    download_link = page.locator("#download-csv")
    expect(download_link).to_be_visible()
    with page.expect_download() as info:
        download_link.click()
    csv_text = Path(info.value.path()).read_text()
    header, *rows = csv_text.strip().splitlines()
    assert header == "t_s,r,y_deg,u"
    assert len(rows) == 1000
    final_y = float(rows[-1].split(",")[2])
    assert final_y > 700, f"final angle {final_y}° (the simulated motor gives about 836°)"
    stem = info.value.suggested_filename.removesuffix(".csv")
    assert stem.startswith(f"nxtlab-run-{run_id}"), stem
    for link, extension in (("#download-json", "json"), ("#download-mat", "mat")):
        with page.expect_download() as other:
            page.locator(link).click()
        assert other.value.suggested_filename == f"{stem}.{extension}"

    expect(row).to_contain_text("Completed")
    expect(row.locator("td.num")).to_have_text("1000")
    page.screenshot(path=str(SCREENSHOT), full_page=True)


def test_a_run_waiting_for_a_busy_station_shows_its_place_and_start(
    page: Page, live_server: LiveServer
) -> None:
    """S15 busy with the instructor's run: the student's run for S15 shows "position 1, starts ≈
    HH:MM:SS" while it waits, then runs."""
    staff = bearer(live_server.base_url, "instructor", "instructor")
    found = httpx.get(f"{live_server.base_url}/api/v1/stations", headers=staff).json()
    s15 = next(s["id"] for s in found if s["name"] == "S15")
    # Long enough to still hold S15 after a login and a page load on a loaded machine.
    body = {**PULSE_RUN, "duration_s": 10.0, "station_id": s15}
    busy = httpx.post(f"{live_server.base_url}/api/v1/runs", json=body, headers=staff).json()
    wait_for_run(live_server.base_url, staff, busy["id"], {"running"}, 10)
    log_in(page, "student4", "student", expect_path="/lab")
    page.wait_for_function("() => document.querySelectorAll('#station option').length > 1")
    page.locator("#duration_s").fill("1")
    page.select_option("#station", str(s15))
    page.locator("#start").click()
    status = page.locator("#run-status")
    expect(status).to_contain_text(re.compile(r"position 1, starts ≈ \d\d:\d\d:\d\d"))
    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)


def test_bad_input_is_shown_next_to_its_field(page: Page) -> None:
    """In words a student understands, not the validator's ("Input should be …")."""
    log_in(page, "student2", "student", expect_path="/lab")
    page.get_by_label(re.compile("^Sample period")).fill("0")
    page.get_by_label(re.compile("^Width")).fill("")
    page.locator("#start").click()
    error = page.locator('[id="ts_ms-error"]')
    expect(error).to_have_text("The sample period must be at least 1 ms.")
    expect(page.locator("#ts_ms")).to_have_attribute("aria-invalid", "true")
    expect(page.locator('[id="reference.width_s-error"]')).to_have_text(
        "Enter a number for the width."
    )
    expect(page.locator("#form-error")).to_have_text("Please correct the marked fields.")
    expect(page.locator("#run-status")).to_have_attribute("data-status", "none")


def test_an_open_loop_amplitude_beyond_100_is_refused_beside_its_field(page: Page) -> None:
    """An amplitude of 1000 would be clipped to 100 without a word: it is refused, at the
    amplitude, saying the motor's power range, and no run starts."""
    log_in(page, "student2", "student", expect_path="/lab")
    page.get_by_label("Amplitude").fill("1000")
    page.locator("#start").click()
    error = page.locator('[id="reference.amplitude-error"]')
    expect(error).to_contain_text("between -100 and 100")
    expect(error).to_contain_text("1000")
    expect(page.get_by_label("Amplitude")).to_have_attribute("aria-invalid", "true")
    expect(page.locator("#run-status")).to_have_attribute("data-status", "none")
    expect(page.locator("#start")).to_be_enabled()


def test_wrong_password_shows_an_error(page: Page) -> None:
    page.goto("/login")
    page.get_by_label("Username").fill("student1")
    page.get_by_label("Password").fill("wrong")
    page.locator("#login").click()
    expect(page.locator("#login-error")).to_contain_text("Wrong username or password")


def test_student_gets_403_on_the_instructor_page(page: Page) -> None:
    log_in(page, "student3", "student", expect_path="/lab")
    expect(page.locator("#nav-instructor")).to_have_count(0)
    response = page.goto("/instructor")
    assert response is not None
    assert response.status == 403
    expect(page.locator("#forbidden h1")).to_contain_text("403")


def test_instructor_sees_all_15_stations(page: Page) -> None:
    log_in(page, "instructor", "instructor", expect_path="/instructor")
    rows = page.locator("#stations tbody tr")
    expect(rows).to_have_count(15)
    expect(rows.first).to_contain_text("S01")
    expect(page.locator("#station-summary")).to_contain_text("15 online")
    expect(page.locator("#ws-state")).to_have_attribute("data-state", "live")


DECODE = """async (bytes) => {
  const { decodeFrame } = await import('/static/js/frames.js');
  const f = decodeFrame(new Uint8Array(bytes).buffer);
  return { ...f, columns: f.columns.map((c) => Array.from(c)) };
}"""


@pytest.mark.parametrize("is_log", [False, True], ids=["live-f32", "log-f64"])
def test_frame_decoder_matches_the_python_encoder(page: Page, is_log: bool) -> None:
    columns = [[0.0, 0.01, 0.02], [20.0, 20.0, 0.0], [0.5, 1.25, -3.75], [20.0, 20.0, 0.0]]
    payload = encode_frame(run_id=7, seq=3, first_index=120, columns=columns, is_log=is_log)
    page.goto("/login")
    frame = page.evaluate(DECODE, list(payload))
    assert (frame["runId"], frame["seq"], frame["firstIndex"], frame["n"]) == (7, 3, 120, 3)
    assert frame["isLog"] is is_log
    for got, want in zip(frame["columns"], columns, strict=True):
        assert got == pytest.approx(want, rel=1e-6)
