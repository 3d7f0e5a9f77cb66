"""The stylesheets parse as written: balanced braces, no merge conflict left in them (a rule
block left open swallows every rule after it into the wrong media query)."""

from __future__ import annotations

from pathlib import Path

import pytest

CSS = sorted((Path(__file__).resolve().parents[1] / "frontend" / "static" / "css").glob("*.css"))
MARKERS = ("<<<<<<<", "=======", ">>>>>>>")


@pytest.mark.parametrize("path", CSS, ids=[p.name for p in CSS])
def test_every_rule_block_closes_where_it_should(path: Path) -> None:
    """Braces balance, never go below zero, and every top-level comment starts at depth 0."""
    depth = 0
    for number, line in enumerate(path.read_text().splitlines(), 1):
        assert not line.startswith(MARKERS), f"{path.name}:{number}: merge conflict marker"
        if line.startswith("/* ==") and depth:
            pytest.fail(f"{path.name}:{number}: a section starts inside an open block")
        depth += line.count("{") - line.count("}")
        assert depth >= 0, f"{path.name}:{number}: a brace closes nothing"
    assert depth == 0, f"{path.name}: {depth} block(s) left open"
