"""Live fan-out benchmark: N fake agents stream frames, V viewers watch, the server is measured.

Run from the repository root::

    .venv/bin/python bench/fanout.py [--viewers 150] [--stations 15] [--rate-hz 1000]
                                     [--batch-ms 20] [--seconds 20] [--stalled 1]

It migrates a fresh SQLite database in a temporary folder, creates an instructor and the
stations through the services, starts ``python -m app.cli serve`` on 127.0.0.1, submits one run
per station through ``POST /api/v1/runs``, and starts two load-generator processes: the fake
agents (protocol v1 on ``/ws/agent``) and the viewers (``/ws/runs/{id}``). Phase 1 measures with
every viewer healthy, phase 2 after adding ``--stalled`` viewers that stop reading their socket.
See ``bench/README.md`` for what each printed figure means. Missed targets never fail the exit
code; only a benchmark that could not run does.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import sys
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from fanout_setup import Window

BENCH = Path(__file__).resolve().parent
for _path in (str(BENCH.parent), str(BENCH)):
    if _path not in sys.path:
        sys.path.insert(0, _path)

RUN_MARGIN_S = 90.0  # connect, warm-up and drain time on top of the phases
ROLES = ["agents", "viewers", "reference", "stations"]  # stations: bench/scale.py --failover


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The command line (``--role`` and ``--config`` are for the load-generator children)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--viewers", type=int, default=150, help="healthy viewers, all runs")
    parser.add_argument("--stations", type=int, default=15, help="fake agents, one run each")
    parser.add_argument("--rate-hz", type=float, default=1000.0, help="samples/s per station")
    parser.add_argument("--batch-ms", type=float, default=20.0, help="samples per frame, in ms")
    parser.add_argument("--seconds", type=float, default=20.0, help="length of each phase")
    parser.add_argument("--stalled", type=int, default=1, help="stalled viewers in phase 2")
    parser.add_argument(
        "--stalled-mss",
        type=int,
        default=536,
        help="TCP MSS the stalled viewers announce (0: the kernel's); see bench/README.md",
    )
    parser.add_argument(
        "--wall", type=int, default=0, help="lab wall viewers (/ws/lab) connected in both phases"
    )
    parser.add_argument("--warmup-s", type=float, default=3.0, help="settling before a phase")
    parser.add_argument(
        "--idle-s", type=float, default=3.0, help="idle window: agents connected, no run"
    )
    parser.add_argument(
        "--in-s", type=float, default=10.0, help="agents-only window: streaming, no viewer"
    )
    parser.add_argument(
        "--ref-s",
        type=float,
        default=10.0,
        help="length of each window of the bare websockets reference (0: no reference)",
    )
    parser.add_argument(
        "--save", type=Path, help="folder to keep the raw records in (agents.npz, viewers.npz)"
    )
    parser.add_argument("--role", choices=ROLES, help=argparse.SUPPRESS)
    parser.add_argument("--config", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if not 1 <= args.stations <= 200 or not 1 <= args.viewers <= 2000:
        parser.error("use 1..200 stations and 1..2000 viewers")
    if not 0 <= args.stalled <= 50 or not 1 <= args.seconds <= 300:
        parser.error("use 0..50 stalled viewers and 1..300 s per phase")
    if not 0 <= args.wall <= 50:
        parser.error("use 0..50 lab wall viewers")
    if not 1 <= args.rate_hz <= 1000 or not 1 <= args.batch_ms <= 1000:
        parser.error("use 1..1000 Hz and 1..1000 ms batches")
    if not 1 <= args.idle_s <= 60 or not 1 <= args.in_s <= 300 or not 0 <= args.ref_s <= 300:
        parser.error("use 1..60 s idle, 1..300 s agents only and 0..300 s reference windows")
    return args


def run_spec(args: argparse.Namespace, station_id: int) -> dict[str, Any]:
    """A run that outlasts the benchmark, sampled at the benchmark's rate."""
    ts_ms = max(1, round(1000 / args.rate_hz))
    duration_s = 3 * args.warmup_s + args.in_s + 2 * args.seconds + RUN_MARGIN_S
    if duration_s * 1000 / ts_ms > 200_000:
        raise SystemExit("fanout: the runs would exceed 200 000 samples: use fewer --seconds")
    return {
        "station_id": station_id,
        "label": "bench/fanout.py",
        "ts_ms": ts_ms,
        "duration_s": duration_s,
        "reference": {"kind": "sine", "amplitude": 20.0, "freq_hz": 0.5},
        "controller": {"kind": "open_loop"},
    }


def benchmark(args: argparse.Namespace, work: Path) -> str:
    """Set up, measure nxtlab, then the bare websockets reference; return the report."""
    import numpy as np
    from fanout_report import Joined, Result, render
    from fanout_setup import HOST, free_port

    database_url = f"sqlite:///{work / 'bench.db'}"
    measured = measure_nxtlab(args, work, database_url)
    reference = None
    if args.ref_s > 0:
        from fanout_reference import ReferenceSpec, run_stage

        listen = free_port()
        spec = ReferenceSpec(
            tokens=measured.tokens,
            run_ids=measured.run_ids,
            viewer_runs=measured.viewer_runs,
            rate_hz=args.rate_hz,
            batch_ms=args.batch_ms,
            listen_port=listen,
            ws_url=f"ws://{HOST}:{listen}",
            connect_port=listen,
            idle_s=args.idle_s,
            seconds=args.ref_s,
            warmup_s=args.warmup_s,
        )
        print(f"fanout: the bare websockets reference ({args.ref_s:g} s windows)…")
        with (work / "load.log").open("a") as load_log:
            try:
                reference = run_stage(spec, work, load_log)
            except Exception as err:  # nxtlab's figures stand without their ratios
                measured.cfg["reference_error"] = f"{type(err).__name__}: {err}"
    if args.save is not None:
        _save(args.save, work, measured)
    with np.load(work / "agents.npz") as sent, np.load(work / "viewers.npz") as got:
        joined = Joined(dict(sent), dict(got))
    ref_joined = None
    if reference is not None:
        with np.load(reference.agents_npz) as sent, np.load(reference.viewers_npz) as got:
            ref_joined = Joined(dict(sent), dict(got))
    windows = measured.windows
    return render(Result(measured.cfg, joined, windows, measured.peak, reference, ref_joined))


def _save(folder: Path, work: Path, measured: Measured) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("agents.npz", "viewers.npz"):
        shutil.copy(work / name, folder / name)
    names = ("idle", "inbound", "phase1", "phase2")
    windows = {n: [w.started_at, w.ended_at] for n, w in zip(names, measured.windows, strict=True)}
    (folder / "windows.json").write_text(json.dumps({**windows, "cfg": measured.cfg}, default=str))


@dataclass(frozen=True)
class Measured:
    """What the nxtlab stage hands on: config, windows (idle, agents only, phase 1, phase 2),
    peak RSS while streaming, and the runs, tokens and viewer assignment the reference reuses."""

    cfg: dict[str, Any]
    windows: tuple[Window, Window, Window, Window]
    peak: float
    tokens: list[str]
    run_ids: list[int]
    viewer_runs: list[int]


def measure_nxtlab(args: argparse.Namespace, work: Path, database_url: str) -> Measured:
    """The nxtlab stage: server, agents, idle window, runs, agents-only window, viewers,
    phase 1, stalled viewers, phase 2."""
    import psutil
    from fanout_api import log_in, submit_runs, wait_running
    from fanout_setup import (
        HOST,
        INSTRUCTOR,
        Child,
        Sampler,
        deadline_s,
        free_port,
        make_lab,
        start_server,
        stop_process,
        tcp_queues,
        wait_for_server,
    )

    lab = make_lab(database_url, args.stations)
    port = free_port()
    base_url, ws_url = f"http://{HOST}:{port}", f"ws://{HOST}:{port}"
    env = {
        "NXTLAB_DATABASE_URL": database_url,
        "NXTLAB_ENVIRONMENT": "development",
        "NXTLAB_VAR_DIR": str(work / "var"),
        "NXTLAB_MAX_DURATION_S": str(run_spec(args, 0)["duration_s"]),
        "NXTLAB_MAX_RUN_SAMPLES": "200000",
    }
    n = args.stations
    children: list[Child] = []
    sampler: Sampler | None = None
    with (work / "server.log").open("w") as server_log, (work / "load.log").open("w") as load_log:
        server = start_server(port, env, server_log)
        try:
            wait_for_server(server, base_url, timeout_s=30)
            sampler = Sampler(server.pid)
            sampler.start()
            common = {"ws_url": ws_url, "port": port, "rate_hz": args.rate_hz}
            tokens = [t for _, t in lab.stations]
            agents = Child(
                "agents",
                {
                    **common,
                    "batch_ms": args.batch_ms,
                    "tokens": tokens,
                    "n_agents": n,
                    "mode": "stream",
                    "connect_timeout_s": deadline_s(30, 0.2, n),
                    "ready_timeout_s": deadline_s(30, 0.2, n),
                    "out": str(work / "agents.npz"),
                },
                work,
                load_log,
            )
            children.append(agents)
            connected = agents.expect("connected", timeout_s=deadline_s(60, 0.2, n))
            if connected["welcomed"] < n:
                raise RuntimeError(f"{connected['welcomed']} of {n} agents welcomed: {connected}")
            # Runs submitted once every agent has its welcome, as when students submit to
            # stations that are online (see the report about run.assign before welcome).
            idle = sampler.measure(args.idle_s)
            token = log_in(base_url, INSTRUCTOR, lab.password, "fanout")
            run_ids = submit_runs(base_url, token, [run_spec(args, s) for s, _ in lab.stations])
            ready = agents.expect("ready", timeout_s=deadline_s(60, 0.2, n))
            live_since = time.time()
            if ready["streaming"] < n:
                raise RuntimeError(f"{ready['streaming']} of {n} agents streaming: {ready}")
            assign_first = int(ready["assign_first"])
            wait_running(base_url, token, run_ids, timeout_s=deadline_s(20, 0.1, n))
            print(f"fanout: {n} agents streaming; agents only ({args.in_s:g} s)…")
            time.sleep(args.warmup_s)
            inbound = sampler.measure(args.in_s)
            viewer_runs = [run_ids[i % len(run_ids)] for i in range(args.viewers)]
            viewers = Child(
                "viewers",
                {
                    **common,
                    "token": token,
                    "assign": viewer_runs,
                    "stalled": args.stalled,
                    "stalled_mss": args.stalled_mss,
                    "stalled_run": run_ids[0],
                    "wall": args.wall,
                    "ready_timeout_s": deadline_s(60, 0.1, args.viewers),
                    "out": str(work / "viewers.npz"),
                },
                work,
                load_log,
            )
            children.append(viewers)
            opened = viewers.expect("ready", timeout_s=deadline_s(90, 0.1, args.viewers))
            sampler.watch("agents", agents.pid)
            sampler.watch("viewers", viewers.pid)
            print(f"fanout: {opened['viewers']} viewers connected; phase 1 ({args.seconds:g} s)…")
            time.sleep(args.warmup_s)
            healthy = sampler.measure(args.seconds)
            viewers.send("stall")
            stall_ports = viewers.expect("stalled", timeout_s=30)["ports"]
            print(f"fanout: {args.stalled} stalled viewer(s) added; phase 2 ({args.seconds:g} s)…")
            time.sleep(args.warmup_s)
            stalled = sampler.measure(args.seconds)
            queues = tcp_queues(port, stall_ports)
            agents.send("stop")
            agents.expect("done", timeout_s=30)
            time.sleep(1.5)  # the server ends the runs and flushes the viewers
            viewers.send("stop")
            wall = viewers.expect("done", timeout_s=30).get("wall", {})
            peak = sampler.peak_rss_mb(since=live_since)
            rss = {"idle": sampler.first_rss_mb, "setup": sampler.peak_rss_mb(until=live_since)}
        finally:
            if sampler is not None:
                sampler.stop()
            for child in reversed(children):
                child.stop()
            stop_process(server)
    cfg = {
        **vars(args),
        "stalled_run": run_ids[0],
        "port": port,
        "server_pid": server.pid,
        "cpus": psutil.cpu_count() or os.cpu_count() or 1,
        "assign_first": assign_first,
        "stalled_queues": queues,
        "rss_mb": rss,
        "wall_received": wall,
        "viewers_failed": args.viewers - int(opened["viewers"]),
    }
    cfg.pop("config")
    cfg.pop("save")
    return Measured(
        cfg=cfg,
        windows=(idle, inbound, healthy, stalled),
        peak=peak,
        tokens=tokens,
        run_ids=run_ids,
        viewer_runs=viewer_runs,
    )


def _tail(path: Path, lines: int = 30) -> str:
    if not path.exists():
        return ""
    return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])


def _terminated(signum: int, _frame: object) -> None:
    raise SystemExit(128 + signum)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark, or a load-generator role when ``--role`` is given."""
    args = parse_args(argv)
    if args.role:
        from fanout_load import run_role

        return run_role(args.role, args.config)
    # SIGTERM unwinds like Ctrl-C, so the server and the children are stopped in ``finally``.
    signal.signal(signal.SIGTERM, _terminated)
    with tempfile.TemporaryDirectory(prefix="nxtlab-fanout-") as tmp:
        work = Path(tmp)
        try:
            report = benchmark(args, work)
        except Exception:
            traceback.print_exc()
            for name in ("server.log", "load.log"):
                print(f"--- last lines of {name} ---\n{_tail(work / name)}", file=sys.stderr)
            return 1
    print(report)
    return 0


if __name__ == "__main__":
    sys.exit(main())
