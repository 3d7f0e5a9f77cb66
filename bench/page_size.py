"""Transfer size of each lab page: its HTML and every stylesheet and ES module it loads.

Run from the repository root::

    .venv/bin/python bench/page_size.py [--verbose]

The app runs in-process (``create_app`` on a fresh migrated SQLite database with the demo
course; a student logs in through the form). Each page is fetched with
``Accept-Encoding: gzip, br`` as a browser would; then every ``<link rel="stylesheet">``,
``<script src>`` and, recursively, every static ``import``/``export … from`` of the ES modules
(bare names resolved through the page's import map) is fetched once. A resource's size is its
body as sent (the compressed length when the server sends ``Content-Encoding``); headers are not
counted. Beside it: what gzip -6 of each body would weigh, in case the server does not
compress. The target (issue 4) is ≤ 150 kB per page on a first visit, nothing cached. It
reports; it does not test: the exit code is 0 whatever the figures.
"""

from __future__ import annotations

import argparse
import gzip
import json
import re
import secrets
import sys
import tempfile
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path
from urllib.parse import urljoin, urlsplit

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fastapi.testclient import TestClient

from app.core.db import make_engine, make_sessionmaker, transaction
from app.core.migrate import upgrade
from app.core.settings import Settings
from app.demo import seed
from app.main import create_app

PAGES = {
    "/labs/1": "Lab 1 (modelling)",
    "/labs/2": "Lab 2 (PID)",
    "/labs/3": "Lab 3 (state space)",
    "/labs/1/worksheet": "Lab 1 worksheet",
}
TARGET_KB = 150.0
BASE = "http://testserver"
IMPORT = re.compile(
    r"""(?:^|[;\s])(?:import|export)\s*(?:[\w*{}\s,$]+?\s*from\s*)?["']([^"']+)["']""", re.M
)


@dataclass(frozen=True)
class Resource:
    """One fetched resource: its path, its body as sent, its gzip -6 size, its encoding."""

    path: str
    sent: int
    gzipped: int
    encoding: str


class PageParser(HTMLParser):
    """Stylesheets, script sources and the import map of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []
        self.imports: dict[str, str] = {}
        self._in_importmap = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "link" and a.get("rel") == "stylesheet" and a.get("href"):
            self.links.append(str(a["href"]))
        elif tag == "script" and a.get("type") == "importmap":
            self._in_importmap = True
        elif tag == "script" and a.get("src"):
            self.links.append(str(a["src"]))

    def handle_endtag(self, tag: str) -> None:
        self._in_importmap = self._in_importmap and tag != "script"

    def handle_data(self, data: str) -> None:
        if self._in_importmap and data.strip():
            self.imports.update(json.loads(data)["imports"])


def app_client(folder: Path) -> TestClient:
    """The app on a migrated SQLite database with the demo course, student1 logged in."""
    url = f"sqlite:///{folder / 'nxtlab.db'}"
    upgrade(url)
    engine = make_engine(url)
    with transaction(make_sessionmaker(engine)) as db:
        seed(db)
    engine.dispose()
    settings = Settings(
        environment="test",
        database_url=url,
        secret_key=secrets.token_urlsafe(32),
        start_dispatcher=False,
    )
    client = TestClient(create_app(settings), base_url=BASE)
    form = client.get("/login").text
    token = re.search(r'name="csrf_token" value="([^"]+)"', form)
    assert token, "no CSRF token on the login form"
    login = {"username": "student1", "password": "student", "csrf_token": token.group(1)}
    reply = client.post("/login", data=login, follow_redirects=False)
    assert reply.status_code == 303, reply.text
    return client


def fetch(client: TestClient, path: str) -> tuple[Resource, str]:
    """GET ``path`` as a browser would; the measured resource and its decoded text."""
    reply = client.get(path, headers={"Accept-Encoding": "gzip, br"})
    reply.raise_for_status()
    encoding = reply.headers.get("content-encoding", "")
    body = reply.content
    sent = reply.num_bytes_downloaded  # as received: compressed, possibly chunked
    return Resource(path, sent, len(gzip.compress(body, 6)), encoding or "none"), reply.text


def module_imports(source: str, url: str, import_map: dict[str, str]) -> list[str]:
    """The paths a module statically imports (relative, absolute, or bare via the map)."""
    found = []
    for name in IMPORT.findall(source):
        target = import_map.get(name, name)
        if target.startswith(("/", "./", "../")):
            found.append(urlsplit(urljoin(BASE + url, target)).path)
    return found


def page_resources(client: TestClient, path: str) -> list[Resource]:
    """The page and everything it loads, each once."""
    page, html = fetch(client, path)
    parser = PageParser()
    parser.feed(html)
    resources = [page]
    queue = list(parser.links)
    seen: set[str] = set()
    while queue:
        url = queue.pop(0)
        if url in seen or url.startswith("data:"):
            continue
        seen.add(url)
        resource, text = fetch(client, url)
        resources.append(resource)
        if url.endswith(".js"):
            queue.extend(module_imports(text, url, parser.imports))
    return resources


def report(resources: dict[str, list[Resource]], verbose: bool) -> None:
    """One line per page (and per resource with ``verbose``), against the target."""
    print(f"{'page':<30} {'files':>5} {'as served':>11} {'gzip -6':>9}  {'target':>8}")
    for path, items in resources.items():
        sent = sum(r.sent for r in items) / 1000
        zipped = sum(r.gzipped for r in items) / 1000
        verdict = "PASS" if sent <= TARGET_KB else "MISS"
        name = f"{path} {PAGES[path]}"
        line = f"{name:<30} {len(items):>5} {sent:>8.1f} kB {zipped:>6.1f} kB"
        print(f"{line}  ≤{TARGET_KB:.0f} kB {verdict}")
        if verbose:
            for r in items:
                kb = f"{r.sent / 1000:.1f} kB"
                print(f"    {r.path:<54} {kb:>9} {r.gzipped / 1000:>6.1f} kB  ({r.encoding})")
    encodings = {r.encoding for items in resources.values() for r in items}
    print(f"Content-Encoding sent by the server: {', '.join(sorted(encodings))}")
    if encodings == {"none"}:
        print("The server does not compress: 'gzip -6' is what the same bodies would weigh.")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--verbose", action="store_true", help="list every resource")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        client = app_client(Path(folder))
        measured = {path: page_resources(client, path) for path in PAGES}
        client.close()
    report(measured, args.verbose)


if __name__ == "__main__":
    main()
