"""The streaming scenario of ``bench/scale.py``: probes, then live fan-out through nginx.

1. The fake agents (``fanout_load.py``) connect through nginx; the idle window.
2. Probes: one run at a time for an idle station (``station_id``), timed from the POST to the
   agent's receipt of ``run.assign``; the agent completes it at once so the station is idle for
   the next probe. Each probe knows which process took the POST and which holds the agent.
3. One streaming run per station, submitted concurrently; each agent starts its run
   (``run.started``) and holds its frames.
4. The viewers subscribe through nginx, as students open their run's page when they submit;
   then the frames flow: the window with viewers.
5. The viewers leave: the agents-only window.
6. The servers are stopped, and the bare websockets reference measures the same agents, probes
   and viewers behind the same nginx, in the same order.

Why viewers first: a viewer joining a run late is first sent everything the run produced so far.
2000 viewers joining 20 s into their runs made the servers send 640 MB at once, which is not
what a lab does and not what the window with viewers should measure.
"""

from __future__ import annotations

import argparse
import random
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import httpx
import numpy as np
from fanout_api import log_in, submit_runs, wait_states
from fanout_reference import FLUSH_S, ReferenceRun, ReferenceSpec, run_stage
from fanout_report import Joined
from fanout_setup import INSTRUCTOR, Child, Sampler, Window, deadline_s
from scale_setup import (
    find_roots,
    health,
    log_findings,
    postgres_max_connections,
    stop_servers,
)

PROBE_WAIT_S = 15.0  # the probe's run.assign, then its ack (≤ 10 s more)


@dataclass(frozen=True)
class Probe:
    """One timed submission: the run, the latency POST → run.assign [s] (None: no assign within
    ``PROBE_WAIT_S``), the process that took the POST and the one holding the agent."""

    run_id: int
    latency_s: float | None
    post_upstream: str
    agent_upstream: str


@dataclass
class StreamResult:
    """What the report needs from the streaming scenario."""

    args: argparse.Namespace
    servers: list[Any]
    windows: tuple[Window, Window, Window]  # idle, agents only, with viewers
    joined: Joined
    run_ids: list[int]
    run_agents: list[int]  # per run, the index of the agent that streams it
    agent_upstreams: list[str]  # per agent ("" when it was never welcomed)
    refused: list[str]  # the first errors of the agents never welcomed
    viewer_upstreams: list[str]
    viewers_failed: int
    streaming: int
    probes: list[Probe]
    health: dict[str, list[dict[str, Any] | None]]  # "before" / "after": one per process
    peak_rss: dict[str, float]  # per process, from the agents-only window to the end
    reference: ReferenceRun | None
    ref_joined: Joined | None
    cpus: int
    run_end_at: float  # when the streaming runs' duration ran out (submission + duration)
    pg_max_connections: int
    log_findings: list[str]  # from the servers' logs
    subscribe_s: float  # how long the viewers took to subscribe
    agents_lost_at: list[float]  # per live agent: when a server dropped it (0: never)
    ref_agents_lost_at: list[float]
    reference_error: str | None


def stream_spec(args: argparse.Namespace, station_id: int) -> dict[str, Any]:
    """A run that outlasts the windows (at most the 200 000 samples a run may have)."""
    ts_ms = max(1, round(1000 / args.rate_hz))
    needed_s = 2 * args.warmup_s + args.in_s + args.seconds + 60
    needed_s += deadline_s(0, 0.1, args.viewers) + deadline_s(0, 0.3, args.stations)
    return {
        "station_id": station_id,
        "label": "bench/scale.py",
        "ts_ms": ts_ms,
        "duration_s": min(needed_s, 200_000 * ts_ms / 1000),
        "reference": {"kind": "sine", "amplitude": 20.0, "freq_hz": 0.5},
        "controller": {"kind": "open_loop"},
    }


def probe_spec(station_id: int) -> dict[str, Any]:
    """A 1 s run at 10 ms for one station (the fake agent completes it at once)."""
    return {
        "station_id": station_id,
        "label": "bench/scale.py probe",
        "ts_ms": 10,
        "duration_s": 1.0,
        "reference": {"kind": "sine", "amplitude": 20.0, "freq_hz": 0.5},
        "controller": {"kind": "open_loop"},
    }


def probe_order(count: int, stations: int, rng: random.Random) -> list[int]:
    """Station indices for ``count`` probes: every station once per round, in a random order.

    Not in turn: nginx's round robin would then put each POST at a fixed offset from its
    agent's process (all on the agent's process, or all elsewhere), whatever the lab does."""
    order: list[int] = []
    while len(order) < count:
        round_ = list(range(stations))
        rng.shuffle(round_)
        order += round_
    return order[:count]


def run_probes(
    lab: Any, token: str, order: list[int], agents: Child, ups: list[str]
) -> list[Probe]:
    """A submission per index of ``order``, one at a time, to that station (idle by then)."""
    found = []
    headers = {"Authorization": f"Bearer {token}"}
    with httpx.Client(base_url=lab.base_url, headers=headers, timeout=30) as http:
        for index in order:
            sent_at = time.time()
            made = http.post("/api/v1/runs", json=probe_spec(lab.stations[index][0]))
            if made.status_code != 201:
                raise RuntimeError(f"probe refused: {made.status_code} {made.text[:300]}")
            run_id = int(made.json()["id"])
            try:
                got = agents.expect("probe", PROBE_WAIT_S, match={"run_id": run_id})
                latency: float | None = float(got["assigned_at"]) - sent_at
            except TimeoutError:
                latency = None
                http.post(f"/api/v1/runs/{run_id}/cancel")  # so it cannot meet the next probe
            found.append(Probe(run_id, latency, made.headers.get("X-Upstream", ""), ups[index]))
            time.sleep(0.1)
    return found


def _sampler(lab: Any) -> Sampler:
    sampler = Sampler()
    for server in lab.servers:
        sampler.watch(server.name, server.process.pid, rss=True)
    sampler.watch("nginx", lab.nginx.process.pid, children=True)
    for name, pids in (("redis", find_roots("redis-server")), ("postgres", find_roots("postgres"))):
        if pids:
            sampler.watch(name, pids[0], children=True)
    sampler.start()
    return sampler


def _agents_cfg(args: argparse.Namespace, lab: Any) -> dict[str, Any]:
    n = args.stations
    return {
        "ws_url": lab.ws_url,
        "rate_hz": args.rate_hz,
        "batch_ms": 1000 / args.frames_per_s,
        "tokens": [t for _, t in lab.stations],
        "n_agents": n,
        "mode": "probe",
        "hold": True,
        "connect_timeout_s": deadline_s(30, 0.2, n),
        "ready_timeout_s": deadline_s(30, 0.3, n),
        "out": str(lab.work / "agents.npz"),
    }


def _viewers_cfg(lab: Any, token: str, viewer_runs: list[int]) -> dict[str, Any]:
    return {
        "ws_url": lab.ws_url,
        "port": lab.nginx.port,
        "token": token,
        "assign": viewer_runs,
        "stalled": 0,
        "stalled_mss": 0,
        "stalled_run": viewer_runs[0],
        "wall": 0,
        "ready_timeout_s": deadline_s(60, 0.1, len(viewer_runs)),
        "out": str(lab.work / "viewers.npz"),
    }


def run_stream(args: argparse.Namespace, lab: Any) -> str:
    """The whole scenario; returns the report."""
    from scale_report import render

    with (lab.work / "load.log").open("w") as load_log:
        result = _measure(args, lab, load_log)
    return render(result)


def _measure(args: argparse.Namespace, lab: Any, load_log: TextIO) -> StreamResult:
    n, work = args.stations, lab.work
    sampler = _sampler(lab)
    children: list[Child] = []
    try:
        agents = Child("agents", _agents_cfg(args, lab), work, load_log)
        children.append(agents)
        connected = agents.expect("connected", timeout_s=deadline_s(60, 0.2, n))
        # Agents refused by a server are reported, not fatal: the others carry the load.
        live = [i for i, ok in enumerate(connected["ok"]) if ok]
        if not live:
            raise RuntimeError(f"no agent was welcomed: {connected['errors']}")
        ups = list(connected["upstreams"])
        idle = sampler.measure(args.idle_s)
        before = [health(s) for s in lab.servers]
        token = log_in(lab.base_url, INSTRUCTOR, lab.password, "scale")
        print(f"scale: {n} agents connected; {args.probes} probes one at a time…", flush=True)
        rng = random.Random(args.seed)
        order = [live[j] for j in probe_order(args.probes, len(live), rng)]
        probes = run_probes(lab, token, order, agents, ups)
        agents.send("stream")
        specs = [stream_spec(args, lab.stations[i][0]) for i in live]
        submitted_at = time.time()
        run_ids = submit_runs(lab.base_url, token, specs)
        ready = agents.expect("ready", timeout_s=deadline_s(60, 0.3, n))
        if ready["streaming"] == 0:
            raise RuntimeError(f"no agent is streaming: {ready}")
        wait_states(lab.base_url, token, run_ids, {"running"}, deadline_s(20, 0.1, n))
        # Connected in a random order, for the same reason as the probes' (probe_order).
        viewer_runs = [run_ids[i % len(run_ids)] for i in range(args.viewers)]
        rng.shuffle(viewer_runs)
        viewers = Child("viewers", _viewers_cfg(lab, token, viewer_runs), work, load_log)
        children.append(viewers)
        print(
            f"scale: {ready['streaming']} of {n} runs started; the viewers subscribe…", flush=True
        )
        opened = viewers.expect("ready", timeout_s=deadline_s(90, 0.1, args.viewers))
        sampler.watch("agents", agents.pid)
        sampler.watch("viewers", viewers.pid)
        print(f"scale: {opened['viewers']} viewers subscribed; the frames flow…", flush=True)
        agents.send("go")
        going = float(agents.expect("going", timeout_s=30)["at"])
        time.sleep(args.warmup_s)
        outbound = sampler.measure(args.seconds)
        after = [health(s) for s in lab.servers]
        time.sleep(FLUSH_S)  # the window's last frames reach the viewers
        viewers.send("stop")
        viewers.expect("done", timeout_s=deadline_s(30, 0.01, args.viewers))
        time.sleep(args.warmup_s)
        inbound = sampler.measure(args.in_s)
        agents.send("stop")
        agents.expect("done", timeout_s=deadline_s(30, 0.05, n))
        peaks = {s.name: sampler.peak_rss_mb(going, name=s.name) for s in lab.servers}
    finally:
        sampler.stop()
        for child in reversed(children):
            child.stop()
    stop_servers(lab.servers)  # the machine to the reference alone
    tokens = [lab.stations[i][1] for i in live]
    reference, reference_error = None, None
    try:
        reference = _reference(args, lab, tokens, run_ids, viewer_runs, load_log)
    except Exception as err:  # the nxtlab figures stand without their ratios
        reference_error = f"{type(err).__name__}: {err}"
    return StreamResult(
        args=args,
        servers=lab.servers,
        windows=(idle, inbound, outbound),
        joined=_joined(work / "agents.npz", work / "viewers.npz"),
        run_ids=run_ids,
        run_agents=live,
        agent_upstreams=ups,
        refused=list(connected["errors"]),
        viewer_upstreams=list(opened["upstreams"]),
        viewers_failed=args.viewers - int(opened["viewers"]),
        streaming=int(ready["streaming"]),
        probes=probes,
        health={"before": before, "after": after},
        peak_rss=peaks,
        reference=reference,
        ref_joined=None
        if reference is None
        else _joined(reference.agents_npz, reference.viewers_npz),
        cpus=_cpus(),
        pg_max_connections=postgres_max_connections(lab.database_url),
        log_findings=log_findings(lab.servers),
        subscribe_s=float(opened["seconds"]),
        run_end_at=submitted_at + stream_spec(args, 0)["duration_s"],
        agents_lost_at=[_lost_at(work / "agents.npz")[i] for i in live],
        ref_agents_lost_at=_lost_at(reference.agents_npz) if reference else [],
        reference_error=reference_error,
    )


def _reference(
    args: argparse.Namespace,
    lab: Any,
    tokens: list[str],
    run_ids: list[int],
    viewer_runs: list[int],
    log: TextIO,
) -> ReferenceRun | None:
    """The same agents (those nxtlab welcomed), runs, viewers and probes on the reference."""
    if args.ref_s <= 0:
        return None
    print(f"scale: the bare websockets reference behind the same nginx ({args.ref_s:g} s)…")
    spec = ReferenceSpec(
        tokens=tokens,
        run_ids=run_ids,
        viewer_runs=viewer_runs,
        rate_hz=args.rate_hz,
        batch_ms=1000 / args.frames_per_s,
        listen_port=lab.reference_upstream,
        ws_url=f"ws://127.0.0.1:{lab.nginx.reference_port}",
        connect_port=lab.nginx.reference_port,
        idle_s=args.idle_s,
        seconds=args.ref_s,
        warmup_s=args.warmup_s,
        probes=args.probes,
        extra={"nginx": lab.nginx.process.pid},
        viewers_first=True,
    )
    return run_stage(spec, lab.work, log)


def _lost_at(agents: Path) -> list[float]:
    with np.load(agents) as sent:
        return [float(t) for t in sent["agent_lost_at"]]


def _joined(agents: Path, viewers: Path) -> Joined:
    with np.load(agents) as sent, np.load(viewers) as got:
        return Joined(dict(sent), dict(got))


def _cpus() -> int:
    import os

    return os.cpu_count() or 1
