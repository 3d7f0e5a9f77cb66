"""Worksheet autosave under a lab's load: every student of a 30-team group saving at once.

Run from the repository root::

    .venv/bin/python bench/worksheet_saves.py [--teams 30] [--saves 20] [--threads 8]
    NXTLAB_BENCH_DATABASE_URL=postgresql+psycopg://postgres@127.0.0.1:5432/bench ... # an empty db

The app runs in-process (``create_app`` on a fresh migrated SQLite database unless
``NXTLAB_BENCH_DATABASE_URL`` names one) with one course of ``--teams`` teams of two. Each team
opens its Lab 1 worksheet; then both partners of every team save ``--saves`` answers each
(different questions, one per save, as a debounced page would) from ``--threads`` client
threads at once. It prints saves per second, the latency percentiles, conflicts (expected: 0,
partners edit different questions) and whether every answer arrived; then how long the
gradebook and the analytics of the group take. It reports; it does not test.
"""

from __future__ import annotations

import argparse
import os
import secrets
import statistics
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from fastapi.testclient import TestClient

from app.core.db import make_engine, make_sessionmaker, transaction
from app.core.migrate import upgrade
from app.core.settings import Settings
from app.courses import service as courses
from app.main import create_app
from app.users import service as users
from app.users.models import Role

PASSWORD = secrets.token_urlsafe(12)  # the bench's throwaway accounts
KEYS = ["pulse_angle", "k", "zeta", "wn", "lag", "why_integrator", "why_refine", "model_issues"]


def _people(url: str, teams: int) -> int:
    """The course, its staff and ``teams`` teams of two; the course id."""
    engine = make_engine(url)
    with transaction(make_sessionmaker(engine)) as db:
        users.create(db, username="prof", password=PASSWORD, role=Role.INSTRUCTOR)
        course = courses.create_course(db, code="BENCH", title="Bench course")
        group = courses.create_group(db, course=course, name="A")
        for t in range(teams):
            pair = [users.create(db, username=f"s{t}_{i}", password=PASSWORD) for i in (0, 1)]
            courses.create_team(db, course=course, name=f"T{t:02d}", group=group, members=pair)
        course_id = course.id
    engine.dispose()
    return course_id


def _token(client: TestClient, username: str, password: str) -> dict[str, str]:
    reply = client.post("/api/v1/auth/token", json={"username": username, "password": password})
    return {"Authorization": f"Bearer {reply.json()['token']}"}


def _value(key: str, n: int) -> object:
    return f"answer {n}" if key.startswith(("why", "model")) else float(n)


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--teams", type=int, default=30)
    parser.add_argument("--saves", type=int, default=20, help="per student")
    parser.add_argument("--threads", type=int, default=8)
    args = parser.parse_args()
    folder = tempfile.mkdtemp(prefix="nxtlab-bench-")
    url = os.environ.get("NXTLAB_BENCH_DATABASE_URL") or f"sqlite:///{folder}/bench.db"
    upgrade(url)
    course_id = _people(url, args.teams)
    settings = Settings(database_url=url, start_dispatcher=False)
    with TestClient(create_app(settings)) as client:
        heads = {
            (t, i): _token(client, f"s{t}_{i}", PASSWORD) for t in range(args.teams) for i in (0, 1)
        }
        sheets = {
            t: client.post("/api/v1/worksheets", json={"lab": 1}, headers=heads[(t, 0)]).json()
            for t in range(args.teams)
        }
        jobs = [(t, i, n) for n in range(args.saves) for t in range(args.teams) for i in (0, 1)]

        def save(job: tuple[int, int, int]) -> tuple[float, int]:
            t, i, n = job
            key = KEYS[(2 * n + i) % len(KEYS)]
            body = {"base_revision": 0, "client_id": f"p{i}", "answers": {key: _value(key, n)}}
            start = time.perf_counter()
            reply = client.put(
                f"/api/v1/worksheets/{sheets[t]['id']}/answers", json=body, headers=heads[(t, i)]
            )
            return time.perf_counter() - start, reply.status_code

        began = time.perf_counter()
        with ThreadPoolExecutor(max_workers=args.threads) as pool:
            results = list(pool.map(save, jobs))
        elapsed = time.perf_counter() - began
        latencies = sorted(r[0] * 1000 for r in results)
        codes = [r[1] for r in results]
        staff = _token(client, "prof", PASSWORD)
        revisions = sum(
            client.get(f"/api/v1/worksheets/{ws['id']}", headers=staff).json()["revision"]
            for ws in sheets.values()
        )
        began = time.perf_counter()
        client.get(f"/api/v1/courses/{course_id}/gradebook.csv?lab=1", headers=staff)
        gradebook_s = time.perf_counter() - began
        began = time.perf_counter()
        client.get(f"/api/v1/courses/{course_id}/worksheet-analytics?lab=1", headers=staff)
        analytics_s = time.perf_counter() - began
    backend = url.split(":", 1)[0]
    print(f"{len(jobs)} saves by {2 * args.teams} students, {args.threads} threads, {backend}")
    print(
        f"  {len(jobs) / elapsed:.0f} saves/s; latency p50 {statistics.median(latencies):.1f} ms,"
        f" p99 {latencies[int(0.99 * (len(latencies) - 1))]:.1f} ms"
    )
    print(
        f"  replies: {codes.count(200)} ok, {codes.count(409)} conflicts, "
        f"{len(codes) - codes.count(200) - codes.count(409)} other"
    )
    print(f"  revisions stored: {revisions} of {len(jobs)} (every save changes one answer)")
    print(
        f"  gradebook {gradebook_s * 1000:.0f} ms, analytics {analytics_s * 1000:.0f} ms"
        f" for {args.teams} teams"
    )


if __name__ == "__main__":
    main()
