"""Dispatch benchmark: 15 simulated stations, 120 students (60 teams) and a backlog of 10 s runs.

Prints station utilization, the gap between a run's end and the next run's start on the same
station, queue waits, and how far the start time shown at submission was from the real start.
It reports; it does not test (exit 1 only when it could not run).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import random
import secrets
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import httpx

BENCH = Path(__file__).resolve().parent
for _path in (str(BENCH.parent), str(BENCH)):
    if _path not in sys.path:
        sys.path.insert(0, _path)

from dispatch_report import report, timed_runs  # noqa: E402
from fanout_setup import ROOT, free_port, start_server, stop_process, wait_for_server  # noqa: E402


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stations", type=int, default=15, help="simulated stations")
    parser.add_argument("--students", type=int, default=120, help="students, in teams of two")
    parser.add_argument("--runs", type=int, default=180, help="runs submitted in all")
    parser.add_argument("--duration-s", type=float, default=10.0, help="length of each run")
    parser.add_argument(
        "--submit-share",
        type=float,
        default=0.4,
        help="the runs after each student's first arrive within this share of the expected time",
    )
    parser.add_argument("--min-wait-s", type=float, default=5.0, help="ETA error only for waits ≥")
    parser.add_argument("--database-url", help="default: a fresh SQLite file in a temp folder")
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--save", help="write the runs and the ETAs shown to this JSON file")
    return parser.parse_args(argv)


def make_lab(database_url: str, n_stations: int, n_students: int) -> dict[str, Any]:
    """Migrate, then create a course of ``n_students`` in teams of two, their API tokens and the
    stations; returns the station tokens, the student tokens and the instructor's token."""
    from app.core.db import make_engine, make_sessionmaker, transaction
    from app.core.migrate import upgrade
    from app.core.security import hash_password
    from app.courses import service as courses
    from app.stations import service as stations
    from app.users import service as users
    from app.users.models import Role, User

    upgrade(database_url)
    engine = make_engine(database_url)
    shared_hash = hash_password(secrets.token_urlsafe(12))  # nobody logs in with a password
    try:
        with transaction(make_sessionmaker(engine)) as db:
            staff = User(username="bench-staff", password_hash=shared_hash, role=Role.INSTRUCTOR)
            students = [
                User(username=f"s{i:03d}", password_hash=shared_hash) for i in range(n_students)
            ]
            db.add_all([staff, *students])
            db.flush()
            course = courses.create_course(db, code="BENCH", title="Dispatch benchmark")
            for k in range(0, n_students, 2):
                courses.create_team(
                    db,
                    course=course,
                    name=f"T{k // 2:02d}",
                    members=students[k : k + 2],
                    group=None,
                )
            station_tokens = [
                stations.create(db, name=f"D{i:02d}")[1] for i in range(1, n_stations + 1)
            ]
            tokens = [users.create_api_token(db, user=u)[1] for u in students]
            staff_token = users.create_api_token(db, user=staff)[1]
    finally:
        engine.dispose()
    return {"stations": station_tokens, "students": tokens, "staff": staff_token}


def schedule(args: argparse.Namespace, rng: random.Random) -> list[tuple[float, int]]:
    """(submission time [s], student) for every run: each student's first run in the first 5 s,
    the rest at random within ``submit_share`` of the expected total time."""
    expected_s = args.runs * (args.duration_s + 0.5) / args.stations
    first = [(rng.uniform(0, 5), s) for s in range(min(args.students, args.runs))]
    rest = [
        (rng.uniform(5, max(6.0, args.submit_share * expected_s)), rng.randrange(args.students))
        for _ in range(args.runs - len(first))
    ]
    return sorted(first + rest)


RUN = {
    "ts_ms": 10,
    "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0},
    "controller": {"kind": "open_loop"},
}


async def submit_all(
    base: str, tokens: list[str], plan: list[tuple[float, int]], duration_s: float
) -> dict[int, str | None]:
    """Submit every run at its time; run id → the ``eta`` of the reply."""
    shown: dict[int, str | None] = {}
    t0 = time.monotonic()
    limits = httpx.Limits(max_connections=64)
    async with httpx.AsyncClient(base_url=base, timeout=30, limits=limits) as client:

        async def one(at: float, student: int) -> None:
            await asyncio.sleep(max(0.0, at - (time.monotonic() - t0)))
            headers = {"Authorization": f"Bearer {tokens[student]}"}
            reply = await client.post(
                "/api/v1/runs", json={**RUN, "duration_s": duration_s}, headers=headers
            )
            if reply.status_code == 201:
                shown[reply.json()["id"]] = reply.json()["eta"]
            else:
                print(
                    f"submission refused: {reply.status_code} {reply.text[:120]}", file=sys.stderr
                )

        await asyncio.gather(*(one(at, s) for at, s in plan))
    return shown


def wait_until_done(base: str, staff: str, n_runs: int, timeout_s: float) -> list[dict[str, Any]]:
    """Poll until every run has ended; the runs as the API reports them."""
    headers = {"Authorization": f"Bearer {staff}"}
    deadline = time.monotonic() + timeout_s
    while True:
        runs: list[dict[str, Any]] = []
        for offset in range(0, n_runs, 500):
            page = httpx.get(
                f"{base}/api/v1/runs",
                params={"limit": 500, "offset": offset},
                headers=headers,
                timeout=30,
            )
            runs += page.json()
        if (
            all(r["status"] not in ("queued", "assigned", "running") for r in runs)
            or time.monotonic() > deadline
        ):
            return runs
        time.sleep(1.0)


def main(argv: list[str] | None = None) -> int:
    """Set up, run, report."""
    args = parse_args(argv)
    rng = random.Random(args.seed)
    with tempfile.TemporaryDirectory(prefix="nxtlab-dispatch-") as tmp:
        workdir = Path(tmp)
        database_url = args.database_url or f"sqlite:///{workdir / 'bench.db'}"
        lab = make_lab(database_url, args.stations, args.students)
        port = free_port()
        env = {
            "NXTLAB_DATABASE_URL": database_url,
            "NXTLAB_ENVIRONMENT": "development",
            "NXTLAB_MAX_DURATION_S": str(max(120.0, args.duration_s)),
        }
        server_log = (workdir / "server.log").open("w")
        agents_log = (workdir / "agents.log").open("w")
        server = start_server(port, env, server_log)
        agents = None
        try:
            base = f"http://127.0.0.1:{port}"
            wait_for_server(server, base, 30)
            stations_file = workdir / "stations.json"
            stations_file.write_text(
                json.dumps(
                    [{"token": t, "name": f"D{i + 1:02d}"} for i, t in enumerate(lab["stations"])]
                )
            )
            agents = _start_agents(port, stations_file, agents_log)
            _wait_online(base, lab["staff"], args.stations)
            started = time.monotonic()
            plan = schedule(args, rng)
            shown = asyncio.run(submit_all(base, lab["students"], plan, args.duration_s))
            expected_s = args.runs * (args.duration_s + 0.5) / args.stations
            runs = wait_until_done(base, lab["staff"], len(plan), timeout_s=3 * expected_s + 60)
            wall_s = time.monotonic() - started
        except Exception:
            for log in (server_log, agents_log):
                log.flush()
                print(Path(log.name).read_text()[-3000:], file=sys.stderr)
            raise
        finally:
            if agents is not None:
                stop_process(agents)
            stop_process(server)
            server_log.close()
            agents_log.close()
    print(
        f"{args.stations} stations, {args.students} students ({args.students // 2} teams), "
        f"{len(plan)} runs of {args.duration_s:g} s, {wall_s:.0f} s wall"
    )
    if args.save:
        Path(args.save).write_text(json.dumps({"runs": runs, "shown": shown}))
    print(
        report(
            timed_runs(runs, shown),
            n_stations=args.stations,
            submitted=len(plan),
            min_wait_s=args.min_wait_s,
        )
    )
    return 0


def _start_agents(port: int, stations_file: Path, log: Any) -> Any:
    import subprocess

    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "app.cli",
            "agent",
            "--server",
            f"ws://127.0.0.1:{port}",
            "--stations-file",
            str(stations_file),
        ],
        cwd=ROOT,
        env=dict(os.environ),
        stdout=log,
        stderr=subprocess.STDOUT,
    )


def _wait_online(base: str, staff: str, n: int, timeout_s: float = 30) -> None:
    headers = {"Authorization": f"Bearer {staff}"}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = httpx.get(f"{base}/api/v1/stations", headers=headers).json()
        if sum(s["status"] == "idle" for s in found) >= n:
            return
        time.sleep(0.3)
    raise TimeoutError(f"fewer than {n} stations came online")


if __name__ == "__main__":
    sys.exit(main())
