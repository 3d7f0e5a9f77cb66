"""Rules that hold across the whole tree."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from app.main import create_app
from tests.support.live import settings_for

ROOT = Path(__file__).resolve().parents[1]
FORBIDDEN_IN_HARDWARE = {"app", "fastapi", "starlette", "sqlalchemy", "alembic", "jinja2"}


def _imported_roots(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    roots: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            roots.add(node.module.split(".")[0])
    return roots


@pytest.mark.parametrize("path", sorted((ROOT / "hardware").rglob("*.py")), ids=str)
def test_hardware_never_imports_the_server(path: Path) -> None:
    """hardware/ is a library of its own: no app/, web or database imports."""
    assert not _imported_roots(path) & FORBIDDEN_IN_HARDWARE


def test_the_import_check_catches_a_wrong_arrow(tmp_path: Path) -> None:
    """The rule above really detects ``from app… import`` and ``import sqlalchemy``."""
    sample = tmp_path / "bad.py"
    sample.write_text("from app.core.db import Base\nimport sqlalchemy.orm\n")
    assert _imported_roots(sample) & FORBIDDEN_IN_HARDWARE == {"app", "sqlalchemy"}


def test_every_api_operation_has_tags_and_a_documented_reply(sqlite_url: str) -> None:
    """Every JSON operation in the OpenAPI description is grouped and documents its reply."""
    schema = create_app(settings_for(sqlite_url)).openapi()
    operations = [
        (path, method, op)
        for path, item in schema["paths"].items()
        if path.startswith("/api/")
        for method, op in item.items()
    ]
    assert len(operations) >= 8
    for path, method, op in operations:
        assert op.get("tags"), f"{method} {path} has no tags"
        success = [code for code in op["responses"] if code.startswith("2")]
        assert success, f"{method} {path} documents no success reply"
        if success[0] != "204":  # No Content: a reply with no body, by definition
            assert op["responses"][success[0]].get("content"), f"{method} {path}: undescribed"
