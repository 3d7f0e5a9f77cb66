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


class SessionProgress(BaseModel):
    """How far the lab has got (today, until lab sessions plug in: see ``session_progress``).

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


class WallSnapshot(BaseModel):
    """Every station, the queue and the session's progress, at ``server_time``."""

    server_time: datetime
    stations: list[WallStation]
    queue: WallQueue
    progress: SessionProgress
