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

from fanout_setup import Window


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
