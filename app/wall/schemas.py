"""Lab wall shapes: the status snapshot sent on ``/ws/lab`` and by ``GET /api/v1/wall``."""

from __future__ import annotations

from datetime import datetime

from pydantic import BaseModel

from app.stations.schemas import StationStatus


class WallRun(BaseModel):
    """The run a station holds: who runs what, and since when (``started_at`` None while
    assigned). ``controller`` is the controller's kind (``open_loop``: r is a power, not an
    angle)."""

    id: int
    status: str
    label: str
    team: str | None
    controller: str
    ts_ms: int
    duration_s: float
    started_at: datetime | None


class WallStation(BaseModel):
    """One tile: the station's derived status, its battery, its run and its own queue."""

    id: int
    name: str
    kind: str
    simulated: bool
    status: StationStatus
    status_reason: str | None
    battery_mv: int | None
    run: WallRun | None
    queued: int
    """Queued runs that asked for this station."""


class WallQueue(BaseModel):
    """Queued runs: all of them, and those that take any station."""

    total: int
    any_station: int


class SessionTeam(BaseModel):
    """A team assigned to a session on now: its station, whether it has run something in the
    session and whether it has handed in the lab's worksheet."""

    id: int
    name: str
    station_id: int
    station: str
    ran: bool
    submitted: bool


class SessionOnNow(BaseModel):
    """A lab session on now (see ``app.wall.sessions``): which course, group and lab, until
    when (``minutes_left``, rounded up), its teams and how many have run and handed in, and
    the runs queued for its stations."""

    id: int
    course: str
    group: str
    lab: int
    title: str | None
    starts_at: datetime
    ends_at: datetime
    minutes_left: int
    teams: list[SessionTeam]
    teams_ran: int
    teams_submitted: int
    queued: int


class SessionProgress(BaseModel):
    """How far the lab has got: today's totals and the lab sessions on now (``sessions``,
    empty when none is on; the wall then shows the totals).

    ``title`` names the span counted (e.g. "Today"); runs finished in it by outcome; runs active
    and queued now; teams that started a run in it.
    """

    title: str
    since: datetime
    runs_completed: int
    runs_failed: int
    runs_active: int
    runs_queued: int
    teams_started: int
    sessions: list[SessionOnNow] = []


class WallSnapshot(BaseModel):
    """Every station, the queue and the session's progress, at ``server_time``."""

    server_time: datetime
    stations: list[WallStation]
    queue: WallQueue
    progress: SessionProgress
