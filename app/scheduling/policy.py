"""Which queued run goes to which free station: the queue policy, pure and unit-testable.

The dispatcher asks :func:`choose` on every pass; the queue forecast (``forecast``) asks it
again at each simulated moment, so the position and start time a student is shown follow the
very rules that will serve the run:

1. **Sessions.** While a lab session is on, each of its stations serves its assigned team first:
   the team's oldest queued run that may use the station (no station requested, or this one).
   Other teams' runs go to a session station only while its team has nothing queued that it
   could take (backfill), so the team waits at most for one run (≤ ``max_duration_s``). A session
   team's run whose own station is busy competes for the other stations like any run.
2. **Fairness.** The remaining free stations go round robin across teams. A team's turn comes at
   the later of when it was last served and when its oldest queued run was submitted; the
   earliest turn is served first (ties: the older run). Each pick sends its team to the back,
   so a team with ten queued runs cannot starve a team with one, and a newcomer joins at the
   end of the current round rather than jumping ahead of teams that were already waiting —
   which keeps the start times shown to waiting students steady.
3. **Requested stations.** A run for a chosen station waits for that station; its team's later
   runs may pass it meanwhile. A run for "any station" takes the lowest-numbered free station
   that no session reserves, and a session's station only as backfill.

Teams are fairness keys (:func:`team_key`): a run without a team (staff) counts as its creator's.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import datetime

NEVER = float("-inf")


def team_key(team_id: int | None, created_by_id: int) -> str:
    """The fairness key of a run: its team, or its creator for a run without a team."""
    return f"team:{team_id}" if team_id is not None else f"user:{created_by_id}"


@dataclass(frozen=True)
class QueuedRun:
    """A queued run as the policy sees it; ``station_id`` is the requested station or None,
    ``submitted`` its submission time (epoch seconds, or any number on the ``served`` scale)."""

    id: int
    team: str
    station_id: int | None
    duration_s: float
    submitted: float = 0.0


@dataclass(frozen=True)
class Reservation:
    """A station given to a team (``team_key``) for a session, ``starts_at`` ≤ t < ``ends_at``."""

    station_id: int
    team: str
    starts_at: datetime
    ends_at: datetime

    def active(self, at: datetime) -> bool:
        """Whether the session is on at ``at``."""
        return self.starts_at <= at < self.ends_at


def reserved_at(reservations: Iterable[Reservation], at: datetime) -> dict[int, str]:
    """Station id → the team it is reserved for at ``at``."""
    return {r.station_id: r.team for r in reservations if r.active(at)}


def _by_team(queued: Sequence[QueuedRun]) -> dict[str, list[QueuedRun]]:
    teams: dict[str, list[QueuedRun]] = {}
    for run in queued:
        teams.setdefault(run.team, []).append(run)
    return teams


def _station_for(run: QueuedRun, free: set[int], reserved: Mapping[int, str]) -> int | None:
    """The free station ``run`` would take: its requested one, else an open one, else backfill."""
    if run.station_id is not None:
        return run.station_id if run.station_id in free else None
    open_ = [s for s in free if s not in reserved]
    if open_:
        return min(open_)
    return min(free) if free else None


class _Round:
    """The rotation of teams: a team's turn is the later of its last service and its oldest
    queued run's submission; the earliest turn first, then the oldest run."""

    def __init__(self, served: dict[str, float], teams: dict[str, list[QueuedRun]]) -> None:
        self.served, self.teams = served, teams
        self._clock = max((v for v in served.values() if v != NEVER), default=0.0)

    def turn(self, team: str) -> tuple[float, int]:
        """When the team's turn is, and its oldest run (the tie-break)."""
        head = self.teams[team][0]
        return max(self.served.get(team, NEVER), head.submitted), head.id

    def order(self) -> list[str]:
        """Teams with queued runs, next to be served first."""
        return sorted((t for t, runs in self.teams.items() if runs), key=self.turn)

    def serve(self, run: QueuedRun, at: float) -> None:
        """Take ``run`` out of its team's queue and send the team to the back of the round."""
        self.teams[run.team].remove(run)
        self._clock = max(self._clock, at) + 1e-6
        self.served[run.team] = self._clock


def choose(
    *,
    free: Iterable[int],
    queued: Sequence[QueuedRun],
    reservations: Sequence[Reservation],
    served: dict[str, float],
    now: datetime,
) -> list[tuple[QueuedRun, int]]:
    """The (run, station) pairs to dispatch now, in order; at most one run per free station.

    ``queued`` is in submission order; ``served`` maps a team key to when it was last served
    (any increasing number, e.g. epoch seconds; missing = never) and is updated in place with
    the teams served here, so a caller simulating forward can call again.
    """
    stations = set(free)
    reserved = reserved_at(reservations, now)
    rotation = _Round(served, _by_team(queued))
    picks: list[tuple[QueuedRun, int]] = []

    def take(run: QueuedRun, station: int) -> None:
        stations.discard(station)
        rotation.serve(run, now.timestamp())
        picks.append((run, station))

    for station in sorted(stations & reserved.keys()):
        own = rotation.teams.get(reserved[station], [])
        run = next((r for r in own if r.station_id in (None, station)), None)
        if run is not None:
            take(run, station)
    while stations:
        pick = _next_pick(rotation, stations, reserved)
        if pick is None:
            break
        take(*pick)
    return picks


def _next_pick(
    rotation: _Round, stations: set[int], reserved: Mapping[int, str]
) -> tuple[QueuedRun, int] | None:
    for team in rotation.order():
        for run in rotation.teams[team]:
            station = _station_for(run, stations, reserved)
            if station is not None:
                return run, station
    return None


def fair_order(queued: Sequence[QueuedRun], served: Mapping[str, float]) -> list[QueuedRun]:
    """``queued`` in the order the rotation would serve it with every station open, one run at
    a time; used to rank runs that no station can serve at the moment."""
    rotation = _Round(dict(served), _by_team(queued))
    clock = max((r.submitted for r in queued), default=0.0)
    ordered: list[QueuedRun] = []
    while len(ordered) < len(queued):
        run = rotation.teams[rotation.order()[0]][0]
        rotation.serve(run, clock)
        ordered.append(run)
    return ordered
