"""Shared steps of the lab-page walks: log in, pick the paper's plant, read a download."""

from __future__ import annotations

import re
from pathlib import Path

from playwright.sync_api import Locator, Page, expect

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
NUMBER = re.compile(r"-?\d+(?:\.\d+)?(?:e-?\d+)?")


def log_in(page: Page, username: str, password: str, *, then: str) -> None:
    """Log in through the form, then open ``then``."""
    page.goto("/login")
    page.get_by_label("Username").fill(username)
    page.get_by_label("Password").fill(password)
    page.locator("#login").click()
    expect(page.locator("#user-name")).to_have_text(username)
    page.goto(then)


def numbers(text: str) -> list[float]:
    """Every number written in ``text``, in order."""
    return [float(n) for n in NUMBER.findall(text)]


def download(page: Page, button: Locator) -> bytes:
    """Click ``button`` and return the bytes of the download it starts."""
    with page.expect_download() as info:
        button.click()
    return Path(info.value.path()).read_bytes()


def csv_columns(data: bytes) -> dict[str, list[float | None]]:
    """A downloaded CSV as columns by header name (empty cells are None)."""
    header, *rows = data.decode().strip().splitlines()
    names = header.split(",")
    cells = [row.split(",") for row in rows]
    return {name: [float(r[i]) if r[i] else None for r in cells] for i, name in enumerate(names)}


def png_size(data: bytes) -> tuple[int, int]:
    """Width and height of a PNG (its IHDR chunk); fails if ``data`` is not a PNG."""
    assert data[:8] == PNG_MAGIC, data[:8]
    assert data[12:16] == b"IHDR"
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def last_value(values: list[float | None]) -> float:
    """The last non-empty value of a column."""
    found = [v for v in values if v is not None]
    assert found, "the column is empty"
    return found[-1]


def use_the_papers_plant(page: Page) -> None:
    """Design for the paper's plant, whatever the team has saved."""
    page.get_by_role("radio", name=re.compile("^The paper's")).check()


SERIOUS = {"serious", "critical"}


def accessibility_problems(page: Page) -> list[str]:
    """axe-core's serious and critical violations on the page as it is now, one line each
    (rule, impact, the first offending elements): an empty list is a pass."""
    from axe_playwright_python.sync_playwright import Axe

    results = Axe().run(page)
    problems = []
    for violation in results.response["violations"]:
        if violation["impact"] in SERIOUS:
            targets = ", ".join(str(n["target"]) for n in violation["nodes"][:3])
            problems.append(f"{violation['id']} ({violation['impact']}): {targets}")
    return problems
