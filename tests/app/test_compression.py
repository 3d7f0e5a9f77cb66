"""Responses are gzipped for browsers that accept it, so a lab page's first visit stays small."""

from __future__ import annotations

import gzip

from fastapi.testclient import TestClient

UPLOT = "/static/vendor/uplot-1.6.32/uPlot.esm.js"


def test_scripts_are_sent_gzipped_and_decode_to_the_file(client: TestClient) -> None:
    """uPlot (145 kB raw) arrives gzip-encoded at under a third of its size, byte-exact."""
    plain = client.get(UPLOT, headers={"Accept-Encoding": "identity"})
    assert plain.status_code == 200
    assert "content-encoding" not in plain.headers
    with client.stream("GET", UPLOT, headers={"Accept-Encoding": "gzip"}) as packed:
        assert packed.headers["content-encoding"] == "gzip"
        wire = b"".join(packed.iter_raw())
    assert len(wire) < len(plain.content) / 3
    assert gzip.decompress(wire) == plain.content
