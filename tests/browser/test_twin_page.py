"""The Lab 1 page offers the simulated twin and says so while and after the run executes."""

from __future__ import annotations

from pathlib import Path

import pytest
from playwright.sync_api import Page, expect

from tests.browser.helpers import log_in

pytestmark = pytest.mark.browser


def test_student_runs_the_pulse_on_a_simulated_twin(page: Page) -> None:
    """Ticking "simulated twin" runs on the server's simulator; the status names the twin and
    the downloaded CSV opens with the twin's label."""
    log_in(page, "student2", "student", then="/lab")
    page.wait_for_function("() => document.querySelectorAll('#station option').length > 1")
    twin = page.get_by_label("Run on the simulated twin", exact=False)
    expect(twin).to_be_visible()
    twin.check()
    page.locator("#duration_s").fill("3")
    page.locator("#start").click()
    status = page.locator("#run-status")
    expect(page.locator("#run-station")).to_contain_text("Simulated twin of station")
    expect(status).to_have_attribute("data-status", "completed", timeout=60_000)
    expect(page.locator("#sample-count")).to_have_text("300")
    with page.expect_download() as info:
        page.locator("#download-csv").click()
    first, header = Path(info.value.path()).read_text().splitlines()[:2]
    assert first.startswith("# simulated twin of station ")
    assert header == "t_s,r,y_deg,u"
