"""Speed of a class-list import: 120 new students through ``POST /api/v1/courses/{id}/import``.

Run from the repository root::

    .venv/bin/python bench/import_speed.py [--students 120] [--repeat 3]

Migrates a fresh SQLite database in a temporary folder, then for each repeat imports a new
class (``--students`` rows, teams of two in four groups, each a new account) into a new course
through the real endpoint (FastAPI's TestClient, bearer token), once as a dry run and once for
real; a re-import of the same file (all rows unchanged) is timed too. Separately it times the
argon2id hashing alone: the server's login profile (64 MiB, 3 passes) against the lighter
profile used for generated passwords (19 MiB, 2 passes), one thread and the import's pool.
Figures are medians (time.perf_counter). It reports; it does not test: the exit code is 0
whatever the figures.
"""

from __future__ import annotations

import argparse
import secrets
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from fastapi.testclient import TestClient

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from app.core.db import make_engine, make_sessionmaker, transaction
from app.core.migrate import upgrade
from app.core.security import hash_generated_password, hash_password, new_password
from app.core.settings import Settings
from app.courses.class_import_apply import HASH_THREADS
from app.main import create_app
from app.users import service as users
from app.users.models import Role


def class_list(prefix: str, n: int) -> bytes:
    """``n`` new students in teams of two, groups A–D."""
    rows = [f"{prefix}{i:03d},Student {i},,{'ABCD'[i // 2 % 4]},Team {i // 2}" for i in range(n)]
    return ("username,display_name,email,group,team\n" + "\n".join(rows) + "\n").encode()


def timed(call: Callable[[], object]) -> float:
    """Seconds ``call()`` takes."""
    start = time.perf_counter()
    call()
    return time.perf_counter() - start


def hashing(n: int) -> None:
    """Hashing ``n`` passwords in each profile, serially and on the import's thread pool."""
    passwords = [new_password() for _ in range(n)]
    login = timed(lambda: [hash_password(p) for p in passwords[:10]])
    light = timed(lambda: [hash_generated_password(p) for p in passwords])
    with ThreadPoolExecutor(max_workers=HASH_THREADS) as pool:
        pooled = timed(lambda: list(pool.map(hash_generated_password, passwords)))
    print(
        f"argon2id login profile (64 MiB, t=3): {login / 10 * 1000:.0f} ms per hash "
        f"→ {login / 10 * n:.1f} s for {n} on one thread"
    )
    print(
        f"argon2id generated profile (19 MiB, t=2): {light / n * 1000:.1f} ms per hash "
        f"→ {light:.2f} s for {n} on one thread, {pooled:.2f} s on {HASH_THREADS} threads"
    )


def import_once(client: TestClient, headers: dict[str, str], n: int, r: int) -> dict[str, float]:
    """Seconds for a dry run, the import and a re-import of ``n`` new students (course ``r``)."""
    course = client.post("/api/v1/courses", json={"code": f"B{r}", "title": "b"}, headers=headers)
    assert course.status_code == 201, course.text
    path, data = f"/api/v1/courses/{course.json()['id']}/import", class_list(f"r{r}s", n)
    figures = {}
    for label, params in (("dry run", {"dry_run": "true"}), ("import", {}), ("re-import", {})):
        start = time.perf_counter()
        csv_headers = {**headers, "Content-Type": "text/csv"}
        reply = client.post(path, content=data, params=params, headers=csv_headers)
        figures[label] = time.perf_counter() - start
        assert reply.status_code == 200, reply.text
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--students", type=int, default=120)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    secret = secrets.token_urlsafe(16)
    with tempfile.TemporaryDirectory() as folder:
        url = f"sqlite:///{folder}/bench.db"
        upgrade(url)
        engine = make_engine(url)
        with transaction(make_sessionmaker(engine)) as db:
            users.create(db, username="boss", password=secret, role=Role.INSTRUCTOR)
        engine.dispose()
        settings = Settings(database_url=url, start_dispatcher=False)
        with TestClient(create_app(settings)) as client:
            body = {"username": "boss", "password": secret}
            token = client.post("/api/v1/auth/token", json=body).json()["token"]
            headers = {"Authorization": f"Bearer {token}"}
            runs = [import_once(client, headers, args.students, r) for r in range(args.repeat)]
    print(f"{args.students} new students, median of {args.repeat} (SQLite, TestClient):")
    for label in runs[0]:
        print(f"  {label:10s} {statistics.median(r[label] for r in runs):.2f} s")
    hashing(args.students)


if __name__ == "__main__":
    main()
