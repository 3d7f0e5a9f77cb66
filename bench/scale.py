"""Scale benchmark: nginx in front of N server processes on one PostgreSQL and one Redis.

Run from the repository root::

    .venv/bin/python bench/scale.py --processes 1 --stations 15 --rate-hz 1000 --viewers 150
    .venv/bin/python bench/scale.py --processes 3 --stations 15 --viewers 150
    .venv/bin/python bench/scale.py --processes 3 --stations 200 --viewers 2000 --frames-per-s 10
    .venv/bin/python bench/scale.py --processes 3 --failover

A fresh PostgreSQL database (dropped after), a Redis key prefix of the run's own (its keys
deleted after), N ``python -m app.cli serve`` processes each on its own port, and nginx with
``deploy/nginx/nxtlab.conf`` in front of them. Agents and viewers connect through nginx, in
their own processes, and land on whichever process nginx picks. The streaming scenario measures
submission → assignment for idle stations, then frames, latency, CPU and RSS per process and
the cost per frame, each beside a bare ``websockets`` broadcast measured in the same run;
``--failover`` kills the dispatcher's leader mid-backlog. See ``bench/README.md``. Missed
targets never fail the exit code; only a benchmark that could not run does (exit 1, with the
end of the logs).
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import tempfile
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

BENCH = Path(__file__).resolve().parent
for _path in (str(BENCH.parent), str(BENCH)):
    if _path not in sys.path:
        sys.path.insert(0, _path)

POSTGRES = "postgresql+psycopg://postgres@127.0.0.1:5432/postgres"
REDIS = "redis://127.0.0.1:6379/0"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add = parser.add_argument
    add("--processes", type=int, default=3, help="server processes behind nginx")
    add("--stations", type=int, default=15, help="fake agents, one streaming run each")
    add("--viewers", type=int, default=150, help="viewers, viewer i on run i mod stations")
    add("--rate-hz", type=float, default=1000.0, help="samples/s per station")
    add("--frames-per-s", type=float, default=50.0, help="live frames/s per station")
    add("--seconds", type=float, default=20.0, help="the window with viewers")
    add("--in-s", type=float, default=10.0, help="the agents-only window (no viewer)")
    add("--idle-s", type=float, default=3.0, help="the idle window (agents connected, no run)")
    add("--warmup-s", type=float, default=3.0, help="settling before a window")
    add("--probes", type=int, default=40, help="submissions timed one at a time to the assign")
    add("--ref-s", type=float, default=10.0, help="each reference window (0: no reference)")
    add("--seed", type=int, default=1, help="order of the viewers' connections and the probes")
    add("--failover", action="store_true", help="kill the dispatcher's leader mid-backlog")
    add("--backlog", type=int, default=0, help="--failover: runs submitted (default 4/station)")
    add("--run-s", type=float, default=3.0, help="--failover: length of each run")
    add("--kill-after", type=float, default=0.3, help="--failover: share of runs done first")
    add("--postgres-url", default=POSTGRES, help="an admin URL (a database is made and dropped)")
    add("--redis-url", default=REDIS, help="the Redis the processes share")
    add("--save", type=Path, help="keep the raw records and logs in this folder")
    args = parser.parse_args(argv)
    _check(parser, args)
    return args


def _check(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    if not 1 <= args.processes <= 8:
        parser.error("use 1..8 processes")
    if not 1 <= args.stations <= 500 or not 1 <= args.viewers <= 5000:
        parser.error("use 1..500 stations and 1..5000 viewers")
    if not 1 <= args.rate_hz <= 1000 or not 1 <= args.frames_per_s <= args.rate_hz:
        parser.error("use 1..1000 Hz and 1..rate-hz frames/s (at least a sample per frame)")
    if not 1 <= args.seconds <= 300 or not 1 <= args.in_s <= 300 or not 1 <= args.idle_s <= 60:
        parser.error("use 1..300 s windows (idle: 1..60 s)")
    if not 0 <= args.ref_s <= 300 or not 0 <= args.probes <= 1000:
        parser.error("use 0..300 s reference windows and 0..1000 probes")
    if args.failover and args.processes < 2:
        parser.error("--failover needs at least 2 processes")
    if not 0.05 <= args.kill_after <= 0.9 or not 0.5 <= args.run_s <= 60:
        parser.error("use --kill-after 0.05..0.9 and --run-s 0.5..60")


@dataclass
class Lab:
    """What a scenario gets: the work folder, servers, nginx, the lab's rows, the sampler."""

    work: Path
    servers: list[Any]
    nginx: Any
    password: str
    stations: list[tuple[int, str]]
    database_url: str
    redis_prefix: str
    reference_upstream: int  # where the reference will listen, behind nginx's second server

    @property
    def base_url(self) -> str:
        """The API through nginx."""
        return f"http://127.0.0.1:{self.nginx.port}"

    @property
    def ws_url(self) -> str:
        """The websockets through nginx."""
        return f"ws://127.0.0.1:{self.nginx.port}"


def benchmark(args: argparse.Namespace, work: Path) -> str:
    """Set up the lab, run the scenario, tear everything down; the report."""
    from fanout_setup import free_port, make_lab
    from scale_setup import (
        fresh_database,
        redis_prefix,
        server_env,
        start_nginx,
        start_servers,
        stop_servers,
    )

    logs: list[Any] = []
    with (
        fresh_database(args.postgres_url) as database_url,
        redis_prefix(args.redis_url) as prefix,
        contextlib.ExitStack() as stack,
    ):
        made = make_lab(database_url, args.stations)  # migrates with app.core.migrate first
        env = server_env(database_url, args.redis_url, prefix, work)
        env |= {"NXTLAB_MAX_DURATION_S": "3600"}
        stack.callback(_close, logs)
        servers: list[Any] = []
        stack.callback(stop_servers, servers)
        servers += start_servers(args.processes, env, work, logs)
        clients = args.stations + args.viewers + 64
        reference_upstream = free_port()
        nginx = start_nginx(work, [s.port for s in servers], reference_upstream, clients)
        stack.callback(nginx.stop)
        lab = Lab(
            work,
            servers,
            nginx,
            made.password,
            made.stations,
            database_url,
            prefix,
            reference_upstream,
        )
        if args.failover:
            from scale_failover import run_failover

            return run_failover(args, lab)
        from scale_stream import run_stream

        return run_stream(args, lab)


def _close(logs: list[Any]) -> None:
    for log in logs:
        log.close()


def _tail(path: Path, lines: int = 25) -> str:
    if not path.exists():
        return ""
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def _terminated(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def _keep(work: Path, folder: Path) -> None:
    import shutil

    folder.mkdir(parents=True, exist_ok=True)
    for path in work.iterdir():
        if path.is_file() and path.suffix in (".npz", ".json", ".log"):
            shutil.copy(path, folder / path.name)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; 0 once it ran (targets met or not), 1 when it could not run."""
    args = parse_args(argv)
    # SIGTERM unwinds like Ctrl-C, so servers, nginx, database and keys are cleaned up.
    signal.signal(signal.SIGTERM, _terminated)
    with tempfile.TemporaryDirectory(prefix="nxtlab-scale-") as tmp:
        work = Path(tmp)
        try:
            report = benchmark(args, work)
        except Exception:
            traceback.print_exc()
            names = sorted(p.name for p in work.glob("*.log"))
            for name in names:
                print(f"--- last lines of {name} ---\n{_tail(work / name)}", file=sys.stderr)
            return 1
        finally:
            if args.save is not None:
                _keep(work, args.save)
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
