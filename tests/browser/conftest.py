"""Playwright with Debian's Chromium (never ``playwright install``), against the live demo server.

The server is the shared session-scoped ``live_server`` fixture of ``tests/conftest.py`` (seeded
demo: instructor/instructor, student1…4/student, stations S01…S15 with simulated agents).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import pytest
from playwright.sync_api import expect

from tests.support.live import LiveServer

# Assertions wait for their condition up to 30 s (Playwright's default is 5 s): a page on a busy
# machine (both cores taken by the rest of the suite) may take that long to settle.
expect.set_options(timeout=30_000)

CHROMIUM = Path("/usr/bin/chromium")
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
]


@pytest.fixture(scope="session")
def browser_type_launch_args(browser_type_launch_args: dict[str, Any]) -> dict[str, Any]:
    """Launch Debian's Chromium; without it fail in CI (never skip silently there), else skip."""
    if not CHROMIUM.exists():
        message = f"{CHROMIUM} is missing: apt-get install chromium fonts-liberation"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return {**browser_type_launch_args, "executable_path": str(CHROMIUM), "args": CHROMIUM_ARGS}


@pytest.fixture(scope="session", autouse=True)
def _server_first(live_server: LiveServer) -> LiveServer:
    """Start the live server before Playwright, so that it stops after Playwright's event loop.

    Session fixtures stop in reverse order: torn down while Playwright's sync loop still runs in
    this thread, the server's own loops could not be shut down from here.
    """
    return live_server


@pytest.fixture(scope="session")
def base_url(live_server: LiveServer) -> str:
    """Relative ``page.goto("/lab")`` resolves against the live server."""
    return live_server.base_url
