"""The printed report of ``bench/scale.py``'s streaming scenario: one table per scenario."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from fanout_cost import Cost, compare, cpu_rate, per_frame_cost
from fanout_report import Delivery
from scale_stream import Probe, StreamResult

ASSIGN_P99_MS = 100.0


@dataclass(frozen=True)
class Targets:
    """The issue's targets for this scenario (None: not a target of this row of its table)."""

    name: str
    p99_ms: float
    cpu_pct: float | None = None
    rss_mb: float | None = None


def targets_for(r: StreamResult) -> Targets:
    """The issue's row for this configuration. One process: today's ``make bench`` row;
    several: 25 ms up to 1000 frames/s in (the 15-station row), 250 ms beyond (the 200-station
    row)."""
    a = r.args
    if a.processes == 1:
        return Targets("one process, 15 stations × 1 kHz, 150 viewers", 15.0, 15.0, 200.0)
    if a.stations * a.frames_per_s <= 1000:
        return Targets("3 processes, 15 stations, 150 viewers spread over them", 25.0)
    return Targets("3–4 processes, 200 stations × 2,000 viewers at 10 frames/s", 250.0)


def _names(r: StreamResult) -> list[str]:
    return [s.name for s in r.servers]


def _all(r: StreamResult) -> list[int]:
    return list(range(r.joined.viewer_run.size))


def places(r: StreamResult) -> dict[str, list[int]]:
    """Viewer indices by where nginx put them: with their run's agent, elsewhere, unknown."""
    agent_of = {run: r.agent_upstreams[a] for run, a in zip(r.run_ids, r.run_agents, strict=True)}
    groups: dict[str, list[int]] = {"same": [], "other": [], "unknown": []}
    for v, run in enumerate(r.joined.viewer_run):
        mine = r.viewer_upstreams[v] if v < len(r.viewer_upstreams) else ""
        theirs = agent_of.get(int(run), "")
        key = "unknown" if not (mine and theirs) else ("same" if mine == theirs else "other")
        groups[key].append(v)
    return groups


def _trio(values: tuple[float, float, float]) -> str:
    if math.isnan(values[0]):
        return "–"
    return " / ".join(f"{x:.1f}" for x in values)


def _pcts(values: list[float]) -> tuple[float, float, float]:
    if not values:
        return (math.nan,) * 3
    arr = 1000.0 * np.asarray(values)
    return float(np.percentile(arr, 50)), float(np.percentile(arr, 99)), float(arr.max())


def _cost(r: StreamResult) -> tuple[Cost, Cost | None]:
    idle, inbound, outbound = r.windows
    ours = per_frame_cost(idle, r.joined.traffic(inbound), r.joined.traffic(outbound), _names(r))
    ref, rj = r.reference, r.ref_joined
    if ref is None or rj is None:
        return ours, None
    theirs = per_frame_cost(ref.idle, rj.traffic(ref.inbound), rj.traffic(ref.outbound), ["server"])
    return ours, theirs


def render(r: StreamResult) -> str:
    """Header, the table beside the reference, per process, by place, probes, notes, targets."""
    lines = [*_header(r), "", *_main(r), "", *_per_process(r), ""]
    lines += [*_by_place(r), "", *_probes(r), ""]
    notes = _notes(r)
    if notes:
        lines += ["notes:", *notes, ""]
    return "\n".join([*lines, *_targets(r)])


def _header(r: StreamResult) -> list[str]:
    a = r.args
    n = max(1, round(a.rate_hz / a.frames_per_s))
    per_s = a.stations * a.rate_hz / n
    return [
        f"nxtlab scale benchmark: {a.processes} process(es), {a.stations} stations,"
        f" {a.viewers} viewers (targets of the issue's row: {targets_for(r).name})",
        f"  {a.processes} server process(es) behind nginx (1 worker, round robin), PostgreSQL,"
        f" Redis; {a.stations} stations × {a.rate_hz:g} Hz in frames of {n} samples"
        f" ({a.frames_per_s:g} frames/s each): {per_s:g} frames/s expected in;"
        f" PostgreSQL max_connections {r.pg_max_connections} (shared with other work)",
        f"  {a.viewers} viewers (viewer i on run i mod {a.stations}), connected through nginx:"
        " each on whichever process nginx picked",
        f"  windows: idle {a.idle_s:g} s, agents only {a.in_s:g} s, with viewers {a.seconds:g} s"
        f" (after {a.warmup_s:g} s warm-up); reference {a.ref_s:g} s each; {r.cpus} CPUs",
        "  latency: agent's send of a frame → viewer's receipt (time.time() in both processes)",
    ]


def _delivery(r: StreamResult, viewers: list[int]) -> Delivery:
    return r.joined.delivery(r.windows[2], viewers)


def _main(r: StreamResult) -> list[str]:
    out = r.windows[2]
    d = _delivery(r, _all(r))
    ours, theirs = _cost(r)
    ref, rj = r.reference, r.ref_joined
    nan = math.nan
    rd = rj.delivery(ref.outbound, list(range(rj.viewer_run.size))) if ref and rj else None
    ref_w = (ref.idle, ref.inbound, ref.outbound) if ref else None
    probe = _pcts([p.latency_s for p in r.probes if p.latency_s is not None])
    ref_probe = _pcts(ref.probe_s) if ref else (nan,) * 3
    rss = max(r.peak_rss.values(), default=nan)

    def both(f: Any) -> tuple[float, float]:
        return f(r.windows, _names(r)), f(ref_w, ["server"]) if ref_w else nan

    rows: list[tuple[str, float, float, str]] = [
        ("frames/s in (sent by the agents)", r.joined.sent_in(out) / out.seconds,
         rj.sent_in(ref.outbound) / ref.outbound.seconds if ref and rj else nan, ".1f"),
        ("frames/s delivered to viewers", d.delivered / out.seconds,
         rd.delivered / ref.outbound.seconds if rd and ref else nan, ".1f"),
        ("delivered / expected [%]", _pct(d), _pct(rd) if rd else nan, ".3f"),
        ("latency p50 [ms]", d.pct(50), rd.pct(50) if rd else nan, ".2f"),
        ("latency p99 [ms]", d.pct(99), rd.pct(99) if rd else nan, ".2f"),
        ("latency max [ms]", d.max_ms, rd.max_ms if rd else nan, ".2f"),
        ("servers' CPU, idle [% of one core]", *both(lambda w, n: 100 * cpu_rate(w[0], n)), ".1f"),
        ("servers' CPU, agents only", *both(lambda w, n: 100 * cpu_rate(w[1], n)), ".1f"),
        ("servers' CPU, with viewers", *both(lambda w, n: 100 * cpu_rate(w[2], n)), ".1f"),
        ("cost per frame in [µs]", ours.in_us, theirs.in_us if theirs else nan, ".1f"),
        ("cost per frame out [µs]", ours.out_us, theirs.out_us if theirs else nan, ".2f"),
        ("nginx CPU, with viewers [% of one core]", out.cpu_pct("nginx"),
         ref.outbound.cpu_pct("nginx") if ref else nan, ".1f"),
        ("largest server peak RSS [MB]", rss, ref.peak_rss_mb if ref else nan, ".1f"),
        ("submission → assignment p50 [ms]", probe[0], ref_probe[0], ".1f"),
        ("submission → assignment p99 [ms]", probe[1], ref_probe[1], ".1f"),
        ("whole machine busy, with viewers [% of a core]", out.cpu_pct("machine"),
         ref.outbound.cpu_pct("machine") if ref else nan, ".0f"),
        ("viewers subscribed in [s]", r.subscribe_s, ref.subscribe_s if ref else nan, ".1f"),
        ("viewers not subscribed", r.viewers_failed, ref.viewers_failed if ref else nan, ".0f"),
        ("viewers disconnected before the end", r.joined.lost_during(out) - r.viewers_failed,
         rj.lost_during(ref.outbound) - ref.viewers_failed if ref and rj else nan, ".0f"),
        ("agents dropped by the server before the end", _dropped(r.agents_lost_at, out),
         _dropped(r.ref_agents_lost_at, ref.outbound) if ref else nan, ".0f"),
    ]  # fmt: skip
    head = [
        "figures beside the bare websockets reference (bench/fanout_reference.py) behind the same"
        " nginx, same agents, frames, viewers and probes, measured after the servers stopped;"
        " servers' CPU adds up every server process:"
    ]
    if r.reference_error is not None:
        head.append(f"  (the reference could not run: {r.reference_error}; no ratios)")
    elif ref is None:
        head.append("  (--ref-s 0: no reference, no ratios)")
    return [*head, *compare(rows)]


def _pct(d: Delivery) -> float:
    return 100 * d.ratio if d.expected else math.nan


def _dropped(lost_at: list[float], window: Any) -> float:
    """Agents whose connection a server ended before ``window`` was over."""
    return float(sum(1 for t in lost_at if 0 < t < window.ended_at))


def _health(h: dict[str, Any] | None) -> str:
    if h is None:
        return "no answer"
    return "leader" if h.get("dispatcher") else "-"


def _per_process(r: StreamResult) -> list[str]:
    agents = {s.upstream: 0 for s in r.servers}
    viewers = dict(agents)
    for up in r.agent_upstreams:
        agents[up] = agents.get(up, 0) + 1
    for up in r.viewer_upstreams:
        viewers[up] = viewers.get(up, 0) + 1
    lines = [
        "per process (CPU in % of one core over each window; dispatcher from GET /healthz on"
        " the process's own port, before the probes → after the window with viewers):",
        f"  {'process':<32}{'agents':>7}{'viewers':>8}{'idle':>7}{'in':>7}{'out':>7}"
        f"{'peak RSS MB':>13}  dispatcher",
    ]
    for i, s in enumerate(r.servers):
        cpu = "".join(f"{w.cpu_pct(s.name):>7.1f}" for w in r.windows)
        disp = f"{_health(r.health['before'][i])} → {_health(r.health['after'][i])}"
        lines.append(
            f"  {s.name + ' :' + str(s.port):<32}{agents.get(s.upstream, 0):>7}"
            f"{viewers.get(s.upstream, 0):>8}{cpu}{r.peak_rss.get(s.name, 0.0):>13.1f}  {disp}"
        )
    for name, label in (
        ("nginx", "nginx (master + worker)"),
        ("redis", "redis-server (shared)"),
        ("postgres", "postgres, all backends (shared)"),
        ("agents", "load generator: agents"),
        ("viewers", "load generator: viewers"),
        ("machine", "whole machine"),
    ):
        cpu = "".join(
            f"{w.cpu_pct(name):>7.1f}" if name in w.cpu_s else f"{'–':>7}" for w in r.windows
        )
        lines.append(f"  {label:<32}{'':>15}{cpu}")
    return lines


def _by_place(r: StreamResult) -> list[str]:
    lines = [
        "viewers by where nginx put them (window with viewers):",
        f"  {'':<40}{'viewers':>8}{'expected':>10}{'delivered':>11}  p50 / p99 / max [ms]",
    ]
    labels = {
        "same": "on their run's agent's process",
        "other": "on another process",
        "unknown": "process not known (no X-Upstream)",
    }
    for key, group in places(r).items():
        if not group and key == "unknown":
            continue
        d = _delivery(r, group)
        trio = _trio((d.pct(50), d.pct(99), d.max_ms))
        ratio = f"{100 * d.ratio:.2f} %" if d.expected else "–"
        lines.append(f"  {labels[key]:<40}{len(group):>8}{d.expected:>10}{ratio:>11}  {trio}")
    return lines


def _probe_groups(r: StreamResult) -> dict[str, list[Probe]]:
    groups: dict[str, list[Probe]] = {"same": [], "other": []}
    for p in r.probes:
        groups["same" if p.post_upstream == p.agent_upstream else "other"].append(p)
    return groups


def _probes(r: StreamResult) -> list[str]:
    lines = [
        f"submission → assignment, {len(r.probes)} probes one at a time against idle stations"
        " (POST /api/v1/runs through nginx → the agent's receipt of run.assign):",
        f"  {'':<46}{'probes':>7}{'no assign':>10}  p50 / p99 / max [ms]",
    ]
    labels = {"same": "POST on the agent's process", "other": "POST on another process"}
    for key, group in _probe_groups(r).items():
        got = [p.latency_s for p in group if p.latency_s is not None]
        lines.append(
            f"  {labels[key]:<46}{len(group):>7}{len(group) - len(got):>10}  {_trio(_pcts(got))}"
        )
    if r.reference is not None:
        got = r.reference.probe_s
        label = "reference: GET /assign/i → the agent's receipt"
        lines.append(f"  {label:<46}{len(got):>7}{0:>10}  {_trio(_pcts(got))}")
    return lines


def _notes(r: StreamResult) -> list[str]:
    notes = []
    other = places(r)["other"]
    if other and _delivery(r, other).delivered == 0:
        notes.append(
            f"  the {len(other)} viewers on a process other than their run's agent's received no"
            " frame: live data does not cross processes (yet)"
        )
    leaders = sum(1 for h in r.health["after"] if h and h.get("dispatcher"))
    if leaders > 1:
        notes.append(
            f"  {leaders} of {len(r.servers)} processes say dispatcher: true on /healthz: each"
            " runs its own dispatcher, there is no single leader (yet)"
        )
    notes += [f"  {line}" for line in r.log_findings]
    busy = r.windows[2].cpu_pct("machine")
    if busy >= 90 * r.cpus:
        notes.append(
            f"  the whole machine was {busy:.0f} % busy of {100 * r.cpus} in the window with"
            " viewers: latencies include waiting for a core and CPU figures are those of starved"
            " processes (fewer wake-ups, more frames each); read the ratios"
        )
    refused = r.args.stations - len(r.run_agents)
    if refused:
        notes.append(
            f"  {refused} of {r.args.stations} agents were refused when they connected (first:"
            f" {'; '.join(r.refused[:2])}); the others carried the load"
        )
    dropped = _dropped(r.agents_lost_at, r.windows[2])
    if dropped:
        first = min(t for t in r.agents_lost_at if t > 0)
        when = first - r.windows[2].ended_at
        notes.append(
            f"  the servers dropped {dropped:.0f} of {len(r.agents_lost_at)} streaming agents"
            f" before the end of the window with viewers (the first {-when:.0f} s before its"
            " end; their runs end interrupted, and their viewers with them)"
        )
    last = max(w.ended_at for w in r.windows)
    if last > r.run_end_at:
        notes.append(
            f"  the streaming runs' duration (at most 200 000 samples) ran out"
            f" {last - r.run_end_at:.0f} s before the last window ended: the servers may have"
            " ended them (fewer --seconds, or a lower --rate-hz)"
        )
    if r.streaming < r.args.stations:
        notes.append(f"  only {r.streaming} of {r.args.stations} agents got their run to stream")
    if r.viewers_failed:
        notes.append(f"  {r.viewers_failed} viewers could not subscribe (their frames: missing)")
    lag = r.joined.lag_p99_ms(r.windows[2])
    if lag > 20:
        notes.append(
            f"  the agents' process sent frames {lag:.0f} ms behind schedule (p99): the load"
            " generator, not only the servers, was short of CPU"
        )
    return notes


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def _targets(r: StreamResult) -> list[str]:
    t = targets_for(r)
    d = _delivery(r, _all(r))
    out = r.windows[2]
    dropped = _dropped(r.agents_lost_at, out)
    every = d.expected > 0 and d.ratio == 1.0 and not dropped
    why = f"; {dropped:.0f} agents dropped by the servers" if dropped else ""
    lines = [
        f"targets ({t.name}); a miss is reported, never an exit code:",
        f"  {_verdict(every)}  every frame to every viewer: "
        + (f"{100 * d.ratio:.3f} %" if d.expected else "no frame was sent")
        + f" (missing {d.expected - d.delivered} of {d.expected}{why})",
        f"  {_verdict(d.pct(99) <= t.p99_ms)}  latency p99 ≤ {t.p99_ms:g} ms: "
        + (f"{d.pct(99):.2f} ms" if d.delivered else "no frame delivered"),
    ]
    if t.cpu_pct is not None:
        cpu = 100 * cpu_rate(out, _names(r))
        lines.append(
            f"  {_verdict(cpu <= t.cpu_pct)}  server ≤ {t.cpu_pct:g} % of a core: {cpu:.1f} %"
        )
    if t.rss_mb is not None:
        rss = max(r.peak_rss.values(), default=math.nan)
        lines.append(f"  {_verdict(rss <= t.rss_mb)}  server ≤ {t.rss_mb:g} MB: peak {rss:.1f} MB")
    lines.append(_assign_target(r))
    return lines


def _assign_target(r: StreamResult) -> str:
    groups = _probe_groups(r)
    target = f"submission → assignment, idle station on another process, p99 ≤ {ASSIGN_P99_MS:g} ms"
    if not r.probes:
        return f"  ----  {target}: no probes (--probes 0)"
    probes = groups["other"] or groups["same"]
    got = [p.latency_s for p in probes if p.latency_s is not None]
    p99 = _pcts(got)[1]
    if not groups["other"]:
        return f"  ----  {target}: no such probe; on the same process p99 {p99:.1f} ms"
    ok = len(got) == len(probes) and p99 <= ASSIGN_P99_MS
    missing = f", {len(probes) - len(got)} never assigned" if len(got) < len(probes) else ""
    return f"  {_verdict(ok)}  {target}: {p99:.1f} ms over {len(got)} probes{missing}"
