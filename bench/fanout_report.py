"""Joining what the agents sent with what the viewers received, and the printed report."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from fanout_cost import Cost, Traffic, against_reference, per_frame_cost
from fanout_setup import Window
from fanout_viewers import STALLED_RCVBUF

if TYPE_CHECKING:
    from fanout_reference import ReferenceRun

TARGET_P99_MS = 15.0
TARGET_CPU_PCT = 15.0
TARGET_RSS_MB = 200.0
Ints = npt.NDArray[np.int64]
Floats = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Delivery:
    """Frames sent in a window and their receipts by a group of viewers."""

    sent: int  # frames the agents of the group's runs sent in the window
    expected: int  # Σ over the group's viewers of the frames sent for their run
    delivered: int  # (viewer, frame) pairs received, frames sent in the window
    latency_ms: Floats

    @property
    def ratio(self) -> float:
        """Delivered / expected (1.0 when nothing was expected)."""
        return self.delivered / self.expected if self.expected else 1.0

    def pct(self, q: float) -> float:
        """A latency percentile [ms] (NaN without receipts)."""
        return float(np.percentile(self.latency_ms, q)) if self.latency_ms.size else float("nan")

    @property
    def max_ms(self) -> float:
        """The largest latency [ms]."""
        return float(self.latency_ms.max()) if self.latency_ms.size else float("nan")


class Joined:
    """Send times by (run, seq) from the agents; receipts by viewer from the viewers."""

    def __init__(self, agents: Any, viewers: Any) -> None:
        self.sent_at: dict[int, Floats] = {}
        self.lag_s: dict[int, Floats] = {}
        for run_id in np.unique(agents["run_id"]):
            mine = agents["run_id"] == run_id
            seqs = agents["seq"][mine]
            at = np.full(int(seqs.max()) + 1, np.nan)
            at[seqs] = agents["sent_at"][mine]
            lag = np.full(at.size, np.nan)
            lag[seqs] = agents["lag_s"][mine]
            self.sent_at[int(run_id)], self.lag_s[int(run_id)] = at, lag
        self.viewer_run: Ints = viewers["healthy_run"]
        self.lost_at: Floats = viewers["healthy_lost_at"]
        order = np.argsort(viewers["healthy_viewer"], kind="stable")
        ids = viewers["healthy_viewer"][order]
        cuts = np.searchsorted(ids, np.arange(1, self.viewer_run.size))
        self.seqs: list[Ints] = np.split(viewers["healthy_seq"][order], cuts)
        self.times: list[Floats] = np.split(viewers["healthy_at"][order], cuts)
        self.viewers = viewers

    def in_window(self, run_id: int, window: Window) -> npt.NDArray[np.bool_]:
        """Mask over the run's seqs: sent inside ``window``."""
        at = self.sent_at.get(run_id, np.empty(0))
        with np.errstate(invalid="ignore"):
            return (at >= window.started_at) & (at < window.ended_at)

    def delivery(self, window: Window, viewers: list[int]) -> Delivery:
        """What ``viewers`` (indices of healthy viewers) got of the frames sent in ``window``."""
        runs = sorted({int(self.viewer_run[v]) for v in viewers})
        sent = sum(int(self.in_window(r, window).sum()) for r in runs)
        expected = delivered = 0
        latencies = []
        for v in viewers:
            run_id = int(self.viewer_run[v])
            mask, at = self.in_window(run_id, window), self.sent_at.get(run_id, np.empty(0))
            expected += int(mask.sum())
            seqs, first = np.unique(self.seqs[v], return_index=True)  # first receipt of each
            known = seqs < mask.size
            seqs, received = seqs[known], self.times[v][first[known]]
            keep = mask[seqs]
            delivered += int(keep.sum())
            latencies.append((received[keep] - at[seqs[keep]]) * 1000.0)
        return Delivery(sent, expected, delivered, np.concatenate(latencies or [np.empty(0)]))

    def sent_in(self, window: Window) -> int:
        """Frames the agents sent in ``window``, all runs."""
        return sum(int(self.in_window(r, window).sum()) for r in self.sent_at)

    def traffic(self, window: Window) -> Traffic:
        """The window's frames in (sent by the agents) and out (receipts by every viewer)."""
        delivered = self.delivery(window, list(range(self.viewer_run.size))).delivered
        return Traffic(window, self.sent_in(window), delivered)

    def lag_p99_ms(self, window: Window) -> float:
        """Agents' send lag behind their schedule in the window, p99 [ms]."""
        lags = [self.lag_s[r][self.in_window(r, window)] for r in self.sent_at]
        both = np.concatenate(lags or [np.empty(0)])
        return float(np.percentile(both, 99) * 1000) if both.size else float("nan")

    def lost_during(self, window: Window) -> int:
        """Healthy viewers whose connection ended before the window's end."""
        return int(((self.lost_at > 0) & (self.lost_at < window.ended_at)).sum())


@dataclass(frozen=True)
class Result:
    """Everything the report prints: windows idle, agents only, phase 1, phase 2."""

    cfg: dict[str, Any]
    joined: Joined
    windows: tuple[Window, Window, Window, Window]
    live_peak_rss_mb: float
    reference: ReferenceRun | None = None
    ref_joined: Joined | None = None

    def cost(self) -> Cost:
        """nxtlab's cost per frame, from the idle, agents-only and phase 1 windows."""
        idle, inbound, healthy, _ = self.windows
        inn, out = self.joined.traffic(inbound), self.joined.traffic(healthy)
        return per_frame_cost(idle, inn, out, ["server"])

    def ref_cost(self) -> Cost | None:
        """The reference's cost per frame, from its own three windows."""
        ref, joined = self.reference, self.ref_joined
        if ref is None or joined is None:
            return None
        inn, out = joined.traffic(ref.inbound), joined.traffic(ref.outbound)
        return per_frame_cost(ref.idle, inn, out, ["server"])


def _row(label: str, a: str, b: str, target: str = "") -> str:
    return f"  {label:<46}{a:>16}{b:>16}   {target}"


def _pct(x: float) -> str:
    return f"{100 * x:.3f} %"


def _ms(x: float) -> str:
    return f"{x:.2f}"


def render(result: Result) -> str:
    """The printed report: the table, the stalled viewer, then PASS/MISS per target."""
    cfg, joined = result.cfg, result.joined
    w1, w2 = result.windows[2:]
    all_viewers = list(range(joined.viewer_run.size))
    same = [v for v in all_viewers if joined.viewer_run[v] == cfg["stalled_run"]]
    others = [v for v in all_viewers if joined.viewer_run[v] != cfg["stalled_run"]]
    d1, d2 = joined.delivery(w1, all_viewers), joined.delivery(w2, all_viewers)
    s1, s2 = joined.delivery(w1, same), joined.delivery(w2, same)
    o1, o2 = joined.delivery(w1, others), joined.delivery(w2, others)
    lines = [*_header(cfg), ""]
    lines += _table(cfg, (w1, w2), (d1, d2), (s1, s2), (o1, o2), joined, result.live_peak_rss_mb)
    lines += ["", *_stalled(cfg, joined), *_protocol(cfg), ""]
    lines += [*against_reference(result, d1), ""]
    lines += _targets(cfg, (w1, w2), (d1, d2), (s1, s2), (o1, o2), result.live_peak_rss_mb)
    if cfg["stalled"] and _stalled_dropped(cfg, joined) == 0:
        lines.append(
            "  note: the server dropped nothing for the stalled viewer(s): their backpressure did"
            " not reach the hub, so the last check proves little (see --stalled-mss)"
        )
    return "\n".join(lines)


def _wall(cfg: dict[str, Any]) -> list[str]:
    if not cfg.get("wall"):
        return []
    got = cfg.get("wall_received") or {}
    return [
        f"  {cfg['wall']} lab wall viewer(s) on /ws/lab in both phases: received"
        f" {got.get('stations', 0)} status and {got.get('samples', 0)} samples messages,"
        f" {got.get('points', 0)} decimated samples in all"
    ]


def _header(cfg: dict[str, Any]) -> list[str]:
    n = max(1, round(cfg["rate_hz"] * cfg["batch_ms"] / 1000))
    frame_bytes = 20 + 4 * 4 * n
    per_s = cfg["stations"] * cfg["rate_hz"] / n
    per_run = cfg["viewers"] / cfg["stations"]
    return [
        "nxtlab live fan-out benchmark",
        f"  {cfg['stations']} stations × {cfg['rate_hz']:g} Hz in {cfg['batch_ms']:g} ms batches"
        f" ({n} samples, {frame_bytes} B per frame): {per_s:g} frames/s expected from the agents",
        f"  {cfg['viewers']} healthy viewers ({per_run:g} per run on average); phase 2 adds"
        f" {cfg['stalled']} stalled viewer(s) on run {cfg['stalled_run']}",
        *_wall(cfg),
        f"  {cfg['seconds']:g} s per phase after {cfg['warmup_s']:g} s warm-up; server pid"
        f" {cfg['server_pid']} on 127.0.0.1:{cfg['port']} (sansio + prepared fan-out, no deflate);"
        f" {cfg['cpus']} CPUs",
        "  latency: agent's send of a frame (its last sample exists then) → viewer's receipt,"
        " time.time() in both processes;",
        f"  batching adds up to {cfg['batch_ms']:g} ms more for the first sample of a batch.",
    ]


def _table(
    cfg: dict[str, Any],
    w: tuple[Window, Window],
    d: tuple[Delivery, Delivery],
    s: tuple[Delivery, Delivery],
    o: tuple[Delivery, Delivery],
    joined: Joined,
    peak_rss_mb: float,
) -> list[str]:
    stalled = f"+ {cfg['stalled']} stalled"
    n_same = sum(1 for r in joined.viewer_run if r == cfg["stalled_run"])
    return [
        _row("", "all healthy", stalled, "target"),
        _row(
            "frames/s sent by agents",
            *(f"{x.sent / ww.seconds:.1f}" for x, ww in zip(d, w, strict=True)),
        ),
        _row(
            "frames/s delivered to healthy viewers",
            *(f"{x.delivered / ww.seconds:.1f}" for x, ww in zip(d, w, strict=True)),
        ),
        _row("delivery ratio (expected = sent × viewers/run)", *map(_pct, (x.ratio for x in d)))
        + "100 %",
        _row("latency p50 [ms]", *(_ms(x.pct(50)) for x in d)),
        _row("latency p99 [ms]", *(_ms(x.pct(99)) for x in d), f"≤ {TARGET_P99_MS:g}"),
        _row("latency max [ms]", *(_ms(x.max_ms) for x in d)),
        _row("server CPU [% of one core]", *(f"{x.cpu_pct('server'):.1f}" for x in w))
        + f"≤ {TARGET_CPU_PCT:g}",
        _row(
            "  of which in the kernel (system time)", *(f"{x.cpu_pct('server_sys'):.1f}" for x in w)
        ),
        _row("server peak RSS [MB]", *(f"{x.peak_rss_mb:.1f}" for x in w), f"≤ {TARGET_RSS_MB:g}"),
        _row(
            "  idle / peak during set-up (login) [MB]",
            *(f"{cfg['rss_mb'][k]:.1f}" for k in ("idle", "setup")),
        ),
        _row("  peak from streaming start to the runs' end [MB]", "", f"{peak_rss_mb:.1f}"),
        f"  -- the {n_same} healthy viewers on run {cfg['stalled_run']} (the stalled viewer's run)",
        _row("delivery ratio", *map(_pct, (x.ratio for x in s))),
        _row("latency p50 / p99 / max [ms]", *(_trio(x) for x in s)),
        f"  -- the other {joined.viewer_run.size - n_same} healthy viewers",
        _row("delivery ratio", *map(_pct, (x.ratio for x in o))),
        _row("latency p50 / p99 / max [ms]", *(_trio(x) for x in o)),
        "  -- context",
        _row("healthy viewers disconnected", *(str(joined.lost_during(x)) for x in w)),
        _row("agents' send lag behind schedule p99 [ms]", *(_ms(joined.lag_p99_ms(x)) for x in w)),
        _row(
            "load generator CPU: agents [% of one core]", *(f"{x.cpu_pct('agents'):.1f}" for x in w)
        ),
        _row(
            "load generator CPU: viewers [% of one core]",
            *(f"{x.cpu_pct('viewers'):.1f}" for x in w),
        ),
        _row("whole machine busy [% of one core]", *(f"{x.cpu_pct('machine'):.1f}" for x in w))
        + f"of {100 * cfg['cpus']}",
    ]


def _trio(x: Delivery) -> str:
    return f"{x.pct(50):.1f}/{x.pct(99):.1f}/{x.max_ms:.1f}"


def _stalled(cfg: dict[str, Any], joined: Joined) -> list[str]:
    v = joined.viewers
    run_id = int(cfg["stalled_run"])
    total = int(np.isfinite(joined.sent_at.get(run_id, np.empty(0))).sum())
    if not cfg["stalled"]:
        return ["  no stalled viewers (--stalled 0): phase 2 repeats phase 1"]
    mss = f"MSS {cfg['stalled_mss']}" if cfg["stalled_mss"] else "the kernel's MSS"
    lines = [
        f"  stalled viewers: {STALLED_RCVBUF} B receive buffer, {mss}; they stop reading after"
        " the handshake and read again only after the agents stopped"
    ]
    for i in range(v["stalled_run"].size):
        got = np.unique(v["stalled_seq"][v["stalled_viewer"] == i])
        close = int(v["stalled_close"][i])
        closed = f"the server closed it with code {close}" if close else "no close frame seen"
        sendq, recvq = cfg["stalled_queues"][i]
        lines.append(
            f"  stalled viewer {i + 1}: at the end of phase 2 the server's kernel send queue held"
            f" {sendq / 1024:.0f} KiB, its own receive queue {recvq / 1024:.0f} KiB; it got"
            f" {got.size} of the {total} frames of run {run_id} in the end"
            f" ({total - got.size} dropped by the server's drop-oldest queue); {closed}"
        )
    return lines


def _stalled_dropped(cfg: dict[str, Any], joined: Joined) -> int:
    v = joined.viewers
    total = int(np.isfinite(joined.sent_at.get(int(cfg["stalled_run"]), np.empty(0))).sum())
    got = [
        np.unique(v["stalled_seq"][v["stalled_viewer"] == i]).size
        for i in range(v["stalled_run"].size)
    ]
    return sum(total - n for n in got)


def _protocol(cfg: dict[str, Any]) -> list[str]:
    if not cfg["assign_first"]:
        return []
    return [
        f"  protocol: on {cfg['assign_first']} of {cfg['stations']} agent connections the server"
        " sent run.assign before welcome (protocol v1 says welcome first)"
    ]


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def _targets(
    cfg: dict[str, Any],
    w: tuple[Window, Window],
    d: tuple[Delivery, Delivery],
    s: tuple[Delivery, Delivery],
    o: tuple[Delivery, Delivery],
    peak_rss_mb: float,
) -> list[str]:
    p99 = [x.pct(99) for x in d]
    cpu = [x.cpu_pct("server") for x in w]
    # Same phase, other runs: the machine's load is the same for both groups.
    allowed = max(o[1].pct(99) * 1.25, o[1].pct(99) + 2.0)
    unaffected = s[1].ratio == 1.0 and o[1].ratio == 1.0 and s[1].pct(99) <= allowed
    return [
        "targets (from the issue); a miss is reported, never an exit code:",
        f"  {_verdict(all(x.ratio == 1.0 for x in d))}  every frame delivered to every healthy"
        f" viewer: {_pct(d[0].ratio)} / {_pct(d[1].ratio)}"
        f" (missing {d[0].expected - d[0].delivered} / {d[1].expected - d[1].delivered})",
        f"  {_verdict(all(x <= TARGET_P99_MS for x in p99))}  latency p99 ≤ {TARGET_P99_MS:g} ms:"
        f" {p99[0]:.2f} / {p99[1]:.2f} ms",
        f"  {_verdict(all(x <= TARGET_CPU_PCT for x in cpu))}  server CPU ≤ {TARGET_CPU_PCT:g} %"
        f" of one core: {cpu[0]:.1f} / {cpu[1]:.1f} %",
        f"  {_verdict(peak_rss_mb <= TARGET_RSS_MB)}  server RSS ≤ {TARGET_RSS_MB:g} MB:"
        f" peak {peak_rss_mb:.1f} MB from streaming start to the runs' end"
        f" (set-up, with one password login: {cfg['rss_mb']['setup']:.1f} MB)",
        f"  {_verdict(unaffected) if cfg['stalled'] else '----'}  a stalled viewer delays nobody:"
        " its run's other viewers got"
        f" {_pct(s[1].ratio)}, p99 {s[1].pct(99):.2f} ms (phase 1: {s[0].pct(99):.2f} ms);"
        f" the other runs' viewers {_pct(o[1].ratio)}, p99 {o[1].pct(99):.2f} ms"
        f" (allowed ≤ {allowed:.2f} = max(1.25×, +2 ms) of it)",
        "  (a/b = phase 1 all healthy / phase 2 with the stalled viewer(s))",
    ]
