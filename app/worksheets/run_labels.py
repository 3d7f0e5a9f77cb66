"""A run in words, for the evidence pickers and the review page: its input, its controller and
its length ("pulse 20 (2.5 s on, period 5 s) · open loop · 10 s at Ts 10 ms")."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.runs.models import Run
from app.stations.models import Station


def _g(value: Any) -> str:
    return f"{float(value):g}" if isinstance(value, int | float) else "?"


def reference_text(ref: dict[str, Any]) -> str:
    """The reference r(t) with its key parameters."""
    kind = str(ref.get("kind", ""))
    if kind == "pulse":
        second = f"/{_g(ref['amplitude2'])}" if ref.get("amplitude2") is not None else ""
        timing = f"{_g(ref.get('width_s'))} s on, period {_g(ref.get('period_s'))} s"
        return f"pulse {_g(ref.get('amplitude'))}{second} ({timing})"
    if kind == "step":
        return f"step {_g(ref.get('amplitude'))}"
    if kind == "ramp":
        return f"ramp {_g(ref.get('slope_per_s'))}/s"
    if kind == "sine":
        return f"sine {_g(ref.get('amplitude'))} at {_g(ref.get('freq_hz'))} Hz"
    if kind == "chirp":
        sweep = f"{_g(ref.get('f0_hz'))}→{_g(ref.get('f1_hz'))} Hz"
        return f"chirp {_g(ref.get('amplitude'))}, {sweep}"
    return kind or "unknown input"


def controller_text(controller: dict[str, Any]) -> str:
    """The controller with its key parameters."""
    kind = str(controller.get("kind", ""))
    if kind == "open_loop":
        return "open loop"
    if kind == "pid":
        gains = ", ".join(f"{k} {_g(controller.get(k, 0.0))}" for k in ("kp", "ki", "kd"))
        return f"PID {gains}"
    if kind == "state_space":
        if controller.get("output_feedback_only"):
            return "output feedback (K = 0)"
        return f"state feedback γ {_g(controller.get('gamma'))}"
    if kind == "lti":
        return "LTI controller"
    return kind or "unknown controller"


def summary(run: Run) -> str:
    """Input, controller and length of ``run`` in words."""
    reference = run.spec.get("reference") or run.request.get("reference") or {}
    controller = run.request.get("controller") or {}
    length = f"{_g(run.duration_s)} s at Ts {run.ts_ms} ms"
    return f"{reference_text(reference)} · {controller_text(controller)} · {length}"


def station_names(db: Session, runs: Iterable[Run]) -> dict[int, str]:
    """Run id → the station it ran on ("S03", or "twin of S03" for a simulated twin's run)."""
    rows = list(runs)
    ids = {r.station_id for r in rows} | {r.twin_of_station_id for r in rows}
    ids.discard(None)
    if not ids:
        return {}
    names = dict(db.execute(select(Station.id, Station.name).where(Station.id.in_(ids))).all())
    out = {}
    for r in rows:
        if r.twin_of_station_id in names:
            out[r.id] = f"twin of {names[r.twin_of_station_id]}"
        elif r.station_id in names:
            out[r.id] = str(names[r.station_id])
    return out
