"""Vendored frontend libraries are byte-for-byte what their SHA256SUMS say (no npm in CI)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import pytest

VENDOR = Path(__file__).resolve().parent.parent / "frontend" / "static" / "vendor"
VENDOR_DIRS = sorted(p for p in VENDOR.iterdir() if p.is_dir()) if VENDOR.is_dir() else []


def _sums(directory: Path) -> list[tuple[str, str]]:
    entries = []
    for line in (directory / "SHA256SUMS").read_text().splitlines():
        if not line.strip():
            continue
        digest, name = line.split(maxsplit=1)
        entries.append((digest.lower(), name.lstrip("*")))
    return entries


@pytest.mark.parametrize("library", ["uplot", "swagger-ui-dist", "redoc"])
def test_there_is_vendored_code(library: str) -> None:
    """uPlot for the plots; Swagger UI and ReDoc for /docs and /redoc (no CDN)."""
    found = [d.name for d in VENDOR_DIRS if d.name.startswith(f"{library}-")]
    assert len(found) == 1, f"{library}-<version> in {VENDOR}: {found}"


@pytest.mark.parametrize("directory", VENDOR_DIRS, ids=lambda p: p.name)
def test_vendor_dir_has_license_and_sums(directory: Path) -> None:
    assert (directory / "LICENSE").is_file(), f"{directory.name} has no LICENSE"
    assert (directory / "SHA256SUMS").is_file(), f"{directory.name} has no SHA256SUMS"
    listed = {name for _, name in _sums(directory)}
    assert "LICENSE" in listed
    on_disk = {p.name for p in directory.iterdir() if p.is_file() and p.name != "SHA256SUMS"}
    assert on_disk == listed, f"{directory.name}: files not in SHA256SUMS: {on_disk - listed}"


@pytest.mark.parametrize("directory", VENDOR_DIRS, ids=lambda p: p.name)
def test_vendor_files_match_their_hashes(directory: Path) -> None:
    for digest, name in _sums(directory):
        path = directory / name
        assert path.resolve().parent == directory.resolve(), f"{name} escapes {directory.name}"
        assert path.is_file(), f"{directory.name}/{name} is listed but missing"
        actual = hashlib.sha256(path.read_bytes()).hexdigest()
        assert actual == digest, f"{directory.name}/{name} was modified (sha256 {actual})"
