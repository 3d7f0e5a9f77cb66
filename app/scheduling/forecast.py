"""Queue positions and estimated start times: the queue policy simulated forward (pure).

Each in-service station becomes free when its current run is expected to end; at every such
moment :func:`policy.choose` picks what it would pick for real, and each picked run occupies
its station for ``start_latency_s + duration_s + end_latency_s``. A run's estimate is the moment
it would be assigned plus ``start_latency_s`` (the agent's start-up). Runs that no station in
service can ever take (a requested station that is offline, in maintenance or faulted) get no
start time and rank last, in the order the policy would serve them were every station of
``all_stations`` back in service.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime, timedelta

from app.scheduling import policy
from app.scheduling.policy import QueuedRun, Reservation


@dataclass(frozen=True)
class Latency:
    """What a station spends on a run besides its duration [s], as measured on recent runs."""

    start_s: float = 0.2
    """Assignment to the agent's ``run.started``."""
    end_s: float = 0.2
    """The run's end to its stored result (the station is free again)."""


@dataclass(frozen=True)
class Estimate:
    """A queued run's place: ``position`` 1 is served next; ``eta`` None when no station can."""

    position: int
    eta: datetime | None


def _events(reservations: Sequence[Reservation], now: datetime) -> list[datetime]:
    moments = {t for r in reservations for t in (r.starts_at, r.ends_at) if t > now}
    return sorted(moments)


def forecast(
    *,
    stations: Mapping[int, datetime],
    queued: Sequence[QueuedRun],
    reservations: Sequence[Reservation],
    served: Mapping[str, float],
    now: datetime,
    latency: Latency,
    all_stations: Sequence[int] = (),
) -> dict[int, Estimate]:
    """Run id → its estimate. ``stations``: in-service station id → when it is free (≤ now:
    idle); ``queued`` in submission order; ``served`` as for :func:`policy.choose`;
    ``all_stations``: every station, to rank the runs that no station in service can take."""
    starts, remaining, rotation = _simulate(stations, queued, reservations, served, now, latency)
    estimates = {run_id: Estimate(i + 1, eta) for i, (run_id, eta) in enumerate(starts)}
    if all_stations and remaining:
        every = dict.fromkeys(all_stations, now)
        ranked, rest, _ = _simulate(every, remaining, reservations, rotation, now, latency)
        order = [run_id for run_id, _ in ranked] + [r.id for r in policy.fair_order(rest, rotation)]
    else:
        order = [r.id for r in policy.fair_order(remaining, rotation)]
    for run_id in order:
        estimates[run_id] = Estimate(len(estimates) + 1, None)
    return estimates


def _simulate(
    stations: Mapping[int, datetime],
    queued: Sequence[QueuedRun],
    reservations: Sequence[Reservation],
    served: Mapping[str, float],
    now: datetime,
    latency: Latency,
) -> tuple[list[tuple[int, datetime]], list[QueuedRun], dict[str, float]]:
    """(run id and start of each run served, in order; the runs left; the rotation after)."""
    free_at = {sid: max(at, now) for sid, at in stations.items()}
    remaining, rotation = list(queued), dict(served)
    boundaries = _events(reservations, now)
    starts: list[tuple[int, datetime]] = []
    while remaining and free_at:
        moment = min(free_at.values())
        free = [sid for sid, at in free_at.items() if at <= moment]
        picks = policy.choose(
            free=free, queued=remaining, reservations=reservations, served=rotation, now=moment
        )
        for run, station in picks:
            starts.append((run.id, moment + timedelta(seconds=latency.start_s)))
            occupied = latency.start_s + run.duration_s + latency.end_s
            free_at[station] = moment + timedelta(seconds=occupied)
        taken = {run.id for run, _ in picks}
        remaining = [run for run in remaining if run.id not in taken]
        idle = set(free) - {station for _, station in picks}
        if idle and not _wait(free_at, idle, moment, boundaries):
            break
    return starts, remaining, rotation


def _wait(
    free_at: dict[int, datetime], idle: set[int], moment: datetime, boundaries: list[datetime]
) -> bool:
    """Idle stations with nothing to take wait for the next change (a busy station frees, a
    session starts or ends); False when nothing will ever change."""
    later = [at for at in free_at.values() if at > moment]
    later += [t for t in boundaries if t > moment]
    if not later:
        return False
    next_moment = min(later)
    for sid in idle:
        free_at[sid] = next_moment
    return True
