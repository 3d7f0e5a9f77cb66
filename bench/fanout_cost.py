"""Cost per frame, in (from an agent) and out (to a viewer), and the figures-beside-a-reference
table that the fan-out and scale benchmarks print.

The server's CPU over a window is modelled as ``base + c_in × frames in + c_out × frames out``,
where *base* is what it spends with every agent connected and heartbeating but nothing
streaming (the idle window). The agents-only window (streaming, no viewer) gives ``c_in``; the
window with viewers, from which ``base`` and ``c_in ×`` its own frames in are taken off, gives
``c_out`` per frame delivered. Rates, not counts, so windows of different lengths compare.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from fanout_setup import Window

if TYPE_CHECKING:
    from fanout_report import Delivery, Result


@dataclass(frozen=True)
class Traffic:
    """A window and the frames that crossed the server in it: received from the agents (sent in
    the window) and delivered to viewers (receipts of those frames)."""

    window: Window
    frames_in: int
    frames_out: int = 0

    @property
    def in_per_s(self) -> float:
        """Frames received per second."""
        return self.frames_in / self.window.seconds

    @property
    def out_per_s(self) -> float:
        """Frames delivered per second."""
        return self.frames_out / self.window.seconds


def cpu_rate(window: Window, names: Iterable[str]) -> float:
    """CPU seconds per second of the processes ``names``, added up, over ``window``."""
    return sum(window.cpu_s.get(name, 0.0) for name in names) / window.seconds


@dataclass(frozen=True)
class Cost:
    """Idle CPU [% of one core] and the server's CPU per frame in and out [µs]."""

    base_pct: float
    in_us: float
    out_us: float


def per_frame_cost(idle: Window, inbound: Traffic, outbound: Traffic, names: list[str]) -> Cost:
    """The cost per frame of the processes ``names`` (added up), from an idle window, an
    agents-only window and a window with viewers (see the module's docstring). NaN where a
    window had no frames to divide by."""
    base = cpu_rate(idle, names)
    c_in = _ratio(cpu_rate(inbound.window, names) - base, inbound.in_per_s)
    in_part = 0.0 if math.isnan(c_in) else c_in * outbound.in_per_s
    c_out = _ratio(cpu_rate(outbound.window, names) - base - in_part, outbound.out_per_s)
    return Cost(100.0 * base, 1e6 * c_in, 1e6 * c_out)


def _ratio(a: float, b: float) -> float:
    return a / b if b > 0 else float("nan")


def times(ours: float, reference: float) -> str:
    """``ours / reference`` as ``2.3×``; ``–`` when either is missing or the reference is 0."""
    if not (math.isfinite(ours) and math.isfinite(reference)) or reference <= 0:
        return "–"
    return f"{ours / reference:.2f}×"


def compare(rows: list[tuple[str, float, float, str]]) -> list[str]:
    """Rows of (label, nxtlab, reference, format) printed with the ratio nxtlab / reference."""
    lines = [f"  {'':<44}{'nxtlab':>12}{'reference':>12}{'ratio':>9}"]
    for label, ours, ref, fmt in rows:
        shown = [format(x, fmt) if math.isfinite(x) else "–" for x in (ours, ref)]
        lines.append(f"  {label:<44}{shown[0]:>12}{shown[1]:>12}{times(ours, ref):>9}")
    return lines


def against_reference(result: Result, d1: Delivery) -> list[str]:
    """Cost per frame, and nxtlab's figures beside the bare websockets broadcast's."""
    idle, inbound, healthy, _ = result.windows
    cost, ref, rj = result.cost(), result.reference, result.ref_joined
    lines = [
        "cost per frame (server CPU = idle + c_in × frames in + c_out × frames out; see README):",
        f"  idle {cost.base_pct:.1f} % of one core ({idle.seconds:.0f} s, agents connected);"
        f" agents only {inbound.cpu_pct('server'):.1f} % at"
        f" {result.joined.traffic(inbound).in_per_s:.0f} frames/s in ({inbound.seconds:.0f} s)",
        f"  c_in {cost.in_us:.1f} µs per frame from an agent, c_out {cost.out_us:.1f} µs per frame"
        " delivered to a viewer",
    ]
    if ref is None or rj is None:
        why = result.cfg.get("reference_error") or "--ref-s 0"
        return [*lines, f"  no reference measured ({why}): no ratios"]
    ref_cost = result.ref_cost()
    assert ref_cost is not None
    rd = rj.delivery(ref.outbound, list(range(rj.viewer_run.size)))
    return [
        *lines,
        "",
        "against a bare websockets broadcast of the same frames to the same viewers, measured"
        " after nxtlab in this run",
        "(bench/fanout_reference.py; nxtlab phase 1 beside the reference's window with viewers):",
        *compare(
            [
                (
                    "frames/s delivered",
                    d1.delivered / healthy.seconds,
                    rd.delivered / ref.outbound.seconds,
                    ".1f",
                ),
                ("delivery ratio [%]", 100 * d1.ratio, 100 * rd.ratio, ".3f"),
                ("latency p50 [ms]", d1.pct(50), rd.pct(50), ".2f"),
                ("latency p99 [ms]", d1.pct(99), rd.pct(99), ".2f"),
                ("latency max [ms]", d1.max_ms, rd.max_ms, ".2f"),
                ("server CPU, idle [% of one core]", cost.base_pct, ref_cost.base_pct, ".1f"),
                (
                    "server CPU, agents only [% of one core]",
                    inbound.cpu_pct("server"),
                    ref.inbound.cpu_pct("server"),
                    ".1f",
                ),
                (
                    "server CPU, with viewers [% of one core]",
                    healthy.cpu_pct("server"),
                    ref.outbound.cpu_pct("server"),
                    ".1f",
                ),
                ("cost per frame in [µs]", cost.in_us, ref_cost.in_us, ".1f"),
                ("cost per frame out [µs]", cost.out_us, ref_cost.out_us, ".2f"),
                (
                    "server peak RSS while streaming [MB]",
                    result.live_peak_rss_mb,
                    ref.peak_rss_mb,
                    ".1f",
                ),
                (
                    "whole machine busy [% of one core]",
                    healthy.cpu_pct("machine"),
                    ref.outbound.cpu_pct("machine"),
                    ".0f",
                ),
            ]
        ),
    ]
