"""The figures of ``bench/dispatch.py``, computed from the runs as the API reports them."""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from datetime import datetime
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Timed:
    """One finished run's times [s since the epoch] and where it ran."""

    station_id: int
    team_id: int
    created: float
    started: float
    finished: float
    eta_shown: float | None


def _t(value: str | None) -> float | None:
    return datetime.fromisoformat(value).timestamp() if value else None


def timed_runs(runs: list[dict[str, Any]], shown_eta: dict[int, str | None]) -> list[Timed]:
    """The completed runs with their start, end and the ETA shown at submission."""
    found = []
    for run in runs:
        started, finished = _t(run["started_at"]), _t(run["finished_at"])
        created = _t(run["created_at"])
        if run["status"] != "completed" or started is None or finished is None or created is None:
            continue
        eta = shown_eta.get(run["id"])
        found.append(Timed(run["station_id"], run["team_id"], created, started, finished, _t(eta)))
    return found


def utilization(runs: list[Timed], n_stations: int) -> tuple[float, float]:
    """(share of station time spent running, window length [s]) over the backlog window: from
    the moment every station has started its first run to the start of the last run (until
    then some run was always waiting)."""
    first = [
        min(r.started for r in runs if r.station_id == s) for s in {r.station_id for r in runs}
    ]
    if len(first) < n_stations:
        return 0.0, 0.0
    t0, t1 = max(first), max(r.started for r in runs)
    busy = sum(max(0.0, min(r.finished, t1) - max(r.started, t0)) for r in runs)
    return busy / (n_stations * (t1 - t0)), t1 - t0


def gaps_s(runs: list[Timed]) -> np.ndarray:
    """Per station, a run's end to the next run's start [s], when that run was already waiting."""
    gaps = []
    for station in {r.station_id for r in runs}:
        mine = sorted((r for r in runs if r.station_id == station), key=lambda r: r.started)
        for prev, nxt in itertools.pairwise(mine):
            if nxt.created < prev.finished:
                gaps.append(nxt.started - prev.finished)
    return np.array(gaps)


def behind_own_team(run: Timed, runs: list[Timed]) -> bool:
    """Whether, when ``run`` was submitted, its team already had a run waiting."""
    return any(
        o.team_id == run.team_id and o.created < run.created < o.started for o in runs if o != run
    )


def eta_errors(
    runs: list[Timed], min_wait_s: float, behind: bool | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """(|real start − shown ETA| [s], the same as % of the wait) for runs that waited at least
    ``min_wait_s`` and were shown an ETA; only those (not) queued behind their own team's
    runs when ``behind`` is given."""
    pairs = [
        (abs(r.started - r.eta_shown), r.started - r.created)
        for r in runs
        if r.eta_shown is not None and r.started - r.created >= min_wait_s
        if behind is None or behind_own_team(r, runs) == behind
    ]
    if not pairs:
        return np.array([]), np.array([])
    errors, waits = np.array(pairs).T
    return errors, 100.0 * errors / waits


def _pct(values: np.ndarray, q: float) -> float:
    return float(np.percentile(values, q)) if values.size else float("nan")


def _split(label: str, errors: np.ndarray, note: str) -> str:
    figures = f"p50 {_pct(errors, 50):.1f}  p90 {_pct(errors, 90):.1f}"
    return f"  {label:<28}{figures}  (n={errors.size}{note})"


def report(runs: list[Timed], *, n_stations: int, submitted: int, min_wait_s: float) -> str:
    """The printed summary, with the targets next to the figures."""
    util, window = utilization(runs, n_stations)
    gaps = gaps_s(runs) * 1000
    waits = np.array([r.started - r.created for r in runs])
    abs_err, rel_err = eta_errors(runs, min_wait_s)
    _, first_err = eta_errors(runs, min_wait_s, behind=False)
    _, later_err = eta_errors(runs, min_wait_s, behind=True)
    lines = [
        f"runs completed                {len(runs)} of {submitted}",
        f"station utilization           {100 * util:.1f} %  over a {window:.0f} s backlog"
        "  (target ≥ 97 %)",
        f"end → next start gap [ms]     p50 {_pct(gaps, 50):.0f}  p99 {_pct(gaps, 99):.0f}  "
        f"max {gaps.max() if gaps.size else float('nan'):.0f}  (n={gaps.size}; target p99 ≤ 100)",
        f"queue wait [s]                p50 {_pct(waits, 50):.1f}  p99 {_pct(waits, 99):.1f}",
        f"ETA error, % of the wait      p50 {_pct(rel_err, 50):.1f}  p90 {_pct(rel_err, 90):.1f}  "
        f"max {rel_err.max() if rel_err.size else float('nan'):.1f}  (n={rel_err.size}, waits ≥ "
        f"{min_wait_s:g} s; target within 10 %)",
        _split("team's only waiting run", first_err, ""),
        _split("behind its own team's runs", later_err, "; teams submitting later go first"),
        f"ETA error [s]                 p50 {_pct(abs_err, 50):.2f}  p90 {_pct(abs_err, 90):.2f}  "
        f"max {abs_err.max() if abs_err.size else float('nan'):.2f}",
    ]
    return "\n".join(lines)
