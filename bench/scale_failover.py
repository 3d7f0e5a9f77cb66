"""``bench/scale.py --failover``: the dispatcher's leader killed with SIGKILL mid-backlog.

Real station agents (``scale_stations.py``) connect through nginx; a backlog of short runs for
any station is submitted at once; once ``--kill-after`` of them have completed, the process whose
``GET /healthz`` says ``dispatcher: true`` is killed. Measured: the time from the kill until
another process's ``/healthz`` says ``dispatcher: true``; by the end (every run final, or a
deadline), the runs not completed (lost), the runs executed twice (two executions of one run
id on the devices), and the stations' states.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from dataclasses import dataclass
from typing import Any, TextIO

import httpx
from fanout_api import log_in, run_states, submit_runs
from fanout_setup import INSTRUCTOR, Child, deadline_s
from scale_setup import health

FINAL = {"completed", "failed", "cancelled", "interrupted"}
TAKEOVER_TARGET_S = 2.0
TAKEOVER_LIMIT_S = 30.0  # how long the bench waits for a new leader


@dataclass
class Failover:
    """What happened: the leaders seen, the kill, the takeover, the runs and the devices."""

    leaders_before: list[int]  # indices of the processes saying dispatcher: true
    killed: int | None
    killed_after: int  # runs completed at the kill
    kill_at: float
    takeover_s: float | None  # None: no other process took over within TAKEOVER_LIMIT_S
    already: list[int]  # survivors that said dispatcher: true just before the kill
    submitted_at: float
    finished_at: float
    runs: list[dict[str, Any]]
    executions: list[dict[str, Any]]
    stations_end: Counter[str]


def _spec(args: argparse.Namespace) -> dict[str, Any]:
    return {
        "label": "bench/scale.py failover",
        "ts_ms": 10,
        "duration_s": args.run_s,
        "reference": {"kind": "sine", "amplitude": 20.0, "freq_hz": 0.5},
        "controller": {"kind": "open_loop"},
    }


def _stations(lab: Any, token: str) -> Counter[str]:
    got = httpx.get(
        f"{lab.base_url}/api/v1/stations", headers={"Authorization": f"Bearer {token}"}, timeout=30
    )
    got.raise_for_status()
    return Counter(str(s["status"]) for s in got.json())


def _wait_online(lab: Any, token: str, n: int, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while (seen := _stations(lab, token))["idle"] < n:
        if time.monotonic() > deadline:
            raise TimeoutError(f"stations not all idle after {timeout_s:g} s: {dict(seen)}")
        time.sleep(0.3)


def _leaders(servers: list[Any], skip: int | None = None) -> list[int]:
    found = []
    for i, server in enumerate(servers):
        if i != skip and (h := health(server, timeout_s=1.0)) and h.get("dispatcher"):
            found.append(i)
    return found


def _wait_takeover(servers: list[Any], killed: int) -> float | None:
    """Seconds from now until a survivor says ``dispatcher: true`` (polled every 50 ms)."""
    start = time.monotonic()
    while (elapsed := time.monotonic() - start) < TAKEOVER_LIMIT_S:
        if _leaders(servers, skip=killed):
            return elapsed
        time.sleep(0.05)
    return None


def _wait_completed(lab: Any, token: str, run_ids: list[int], count: int, limit_s: float) -> int:
    deadline = time.monotonic() + limit_s
    while True:
        done = sum(s == "completed" for s in run_states(lab.base_url, token, run_ids).values())
        if done >= count or time.monotonic() > deadline:
            return done
        time.sleep(0.2)


def _read_runs(lab: Any, token: str, run_ids: list[int]) -> list[dict[str, Any]]:
    headers = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=lab.base_url, headers=headers, timeout=30) as http:
        return [http.get(f"/api/v1/runs/{rid}").json() for rid in run_ids]


def run_failover(args: argparse.Namespace, lab: Any) -> str:
    """The failover scenario; returns its report."""
    from scale_failover_report import render

    with (lab.work / "load.log").open("w") as log:
        found = _measure(args, lab, log)
    return render(args, lab, found)


def _measure(args: argparse.Namespace, lab: Any, log: TextIO) -> Failover:
    n, servers = args.stations, lab.servers
    backlog = args.backlog or 4 * n
    expected_s = backlog * args.run_s / n  # the backlog's length with every station busy
    out = lab.work / "executions.json"
    tokens = [t for _, t in lab.stations]
    stations = Child(
        "stations", {"ws_url": lab.ws_url, "tokens": tokens, "out": str(out)}, lab.work, log
    )
    try:
        stations.expect("started", timeout_s=30)
        token = log_in(lab.base_url, INSTRUCTOR, lab.password, "scale-failover")
        _wait_online(lab, token, n, deadline_s(30, 0.2, n))
        leaders = _leaders(servers)
        print(
            f"scale: {n} stations idle; {backlog} runs of {args.run_s:g} s submitted…", flush=True
        )
        submitted_at = time.time()
        run_ids = submit_runs(lab.base_url, token, [_spec(args) for _ in range(backlog)])
        kill_when = max(1, round(args.kill_after * backlog))
        done = _wait_completed(lab, token, run_ids, kill_when, deadline_s(30, 3, round(expected_s)))
        killed, already, takeover_s, kill_at = None, [], None, time.time()
        if leaders:
            killed = leaders[0]
            already = _leaders(servers, skip=killed)
            kill_at = time.time()
            servers[killed].process.kill()
            print(f"scale: {done} completed; {servers[killed].name} killed (SIGKILL)…", flush=True)
            takeover_s = _wait_takeover(servers, killed)
        limit_s = deadline_s(60, 3.0, round(expected_s))
        _wait_final(lab, token, run_ids, limit_s)
        finished_at = time.time()
        runs = _read_runs(lab, token, run_ids)
        stations_end = _stations(lab, token)
        stations.send("stop")
        stations.expect("done", timeout_s=60)
    finally:
        stations.stop()
    executions = json.loads(out.read_text()) if out.exists() else []
    return Failover(
        leaders, killed, done, kill_at, takeover_s, already, submitted_at, finished_at, runs,
        executions, stations_end,
    )  # fmt: skip


def _wait_final(lab: Any, token: str, run_ids: list[int], limit_s: float) -> None:
    deadline = time.monotonic() + limit_s
    while time.monotonic() < deadline:
        states = run_states(lab.base_url, token, run_ids)
        if all(s in FINAL for s in states.values()):
            return
        time.sleep(0.5)
