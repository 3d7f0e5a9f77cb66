"""The printed report of ``bench/scale.py --failover``."""

from __future__ import annotations

import argparse
from collections import Counter
from typing import Any

from scale_failover import TAKEOVER_LIMIT_S, TAKEOVER_TARGET_S, Failover


def doubled(found: Failover) -> list[int]:
    """Run ids some device executed more than once."""
    per_run = Counter(int(e["run_id"]) for e in found.executions)
    return sorted(run for run, times in per_run.items() if times > 1)


def _full_log(run: dict[str, Any]) -> bool:
    return int(run.get("n_samples") or 0) >= round(1000 * float(run["duration_s"]) / run["ts_ms"])


def render(args: argparse.Namespace, lab: Any, found: Failover) -> str:
    """Header, the measured figures beside their targets, the runs, then PASS/MISS."""
    servers = lab.servers
    n_runs = len(found.runs)
    states = Counter(str(r["status"]) for r in found.runs)
    lost = [r for r in found.runs if r["status"] != "completed"]
    twice = doubled(found)
    partial = [r["id"] for r in found.runs if r["status"] == "completed" and not _full_log(r)]
    ideal_s = n_runs * args.run_s / args.stations
    took_s = found.finished_at - found.submitted_at
    leaders = ", ".join(servers[i].name for i in found.leaders_before) or "none"
    lines = [
        f"nxtlab failover benchmark: {len(servers)} processes behind nginx, {args.stations}"
        f" stations (the real agent, simulated motors, through nginx), {n_runs} runs of"
        f" {args.run_s:g} s for any station, submitted at once",
        f"  processes saying dispatcher: true before the backlog: {leaders}",
        *_kill_lines(found, servers),
        "",
        f"  {'figure':<52}{'measured':>14}{'target':>10}{'ratio':>9}",
        _row("takeover: kill → a survivor's /healthz says dispatcher", _takeover(found),
             f"≤ {TAKEOVER_TARGET_S:g} s", _takeover_ratio(found)),
        _row("runs lost (not completed by the end)", str(len(lost)), "0", ""),
        _row("runs executed twice (two executions of one id)", str(len(twice)), "0", ""),
        _row("completed runs without their whole log", str(len(partial)), "0", ""),
        _row("backlog: first submission → every run final [s]", f"{took_s:.1f}",
             "", f"{took_s / ideal_s:.2f}×"),
        f"    (ratio against the backlog's length with every station busy all along:"
        f" {n_runs} × {args.run_s:g} s / {args.stations} = {ideal_s:.1f} s)",
        "",
        "  runs by final status: " + ", ".join(f"{k} {v}" for k, v in sorted(states.items())),
        f"  executions on the devices: {len(found.executions)} for {n_runs} runs;"
        f" {_in_flight(found)} of them were running at the kill",
        "  stations at the end: "
        + ", ".join(f"{k} {v}" for k, v in sorted(found.stations_end.items())),
        *_examples(lost, twice),
        "",
        *_notes(found, servers),
        "targets (from the issue); a miss is reported, never an exit code:",
        f"  {_takeover_verdict(found)}  leader failover ≤ {TAKEOVER_TARGET_S:g} s:"
        f" {_takeover(found)}",
        f"  {_verdict(not lost and not twice)}  0 runs lost or doubled: {len(lost)} lost,"
        f" {len(twice)} executed twice",
    ]  # fmt: skip
    return "\n".join(lines)


def _in_flight(found: Failover) -> int:
    """Executions that had started and not ended when the leader was killed."""
    if found.killed is None:
        return 0
    return sum(
        1
        for e in found.executions
        if e["started_at"] <= found.kill_at and (e["ended_at"] or float("inf")) > found.kill_at
    )


def _row(label: str, measured: str, target: str, ratio: str) -> str:
    return f"  {label:<52}{measured:>14}{target:>10}{ratio:>9}"


def _kill_lines(found: Failover, servers: list[Any]) -> list[str]:
    if found.killed is None:
        return ["  no process said dispatcher: true: there was no leader to kill"]
    already = ", ".join(servers[i].name for i in found.already) or "none"
    return [
        f"  killed {servers[found.killed].name} (:{servers[found.killed].port}) with SIGKILL"
        f" once {found.killed_after} runs had completed,"
        f" {found.kill_at - found.submitted_at:.1f} s after the submissions",
        f"  survivors already saying dispatcher: true just before the kill: {already}",
    ]


def _takeover(found: Failover) -> str:
    if found.killed is None:
        return "no leader"
    if found.takeover_s is None:
        return f"> {TAKEOVER_LIMIT_S:g} s"
    return f"{found.takeover_s:.2f} s"


def _takeover_ratio(found: Failover) -> str:
    if found.takeover_s is None:
        return ""
    return f"{found.takeover_s / TAKEOVER_TARGET_S:.2f}×"


def _takeover_verdict(found: Failover) -> str:
    if found.killed is None:
        return "----"
    if found.already:
        return "----"  # nothing was taken over: a survivor already ran a dispatcher
    return _verdict(found.takeover_s is not None and found.takeover_s <= TAKEOVER_TARGET_S)


def _examples(lost: list[dict[str, Any]], twice: list[int]) -> list[str]:
    lines = []
    for run in lost[:5]:
        lines.append(
            f"  not completed: run {run['id']} {run['status']} ({run.get('status_reason')})"
        )
    if twice:
        lines.append(f"  executed twice: runs {', '.join(map(str, twice[:10]))}")
    return lines


def _notes(found: Failover, servers: list[Any]) -> list[str]:
    if not found.already:
        return []
    return [
        "notes:",
        f"  {len(found.already)} survivor(s) already said dispatcher: true before the kill: every"
        " process runs its own dispatcher (no single leader yet), so the takeover time measures"
        " only how soon /healthz answered, not a takeover",
        "",
    ]


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"
