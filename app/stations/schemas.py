"""Station API shapes."""

from __future__ import annotations

from datetime import datetime
from typing import Literal

from pydantic import BaseModel, Field

StationStatus = Literal["offline", "idle", "busy", "maintenance", "faulted"]


class StationCreate(BaseModel):
    """An instructor registers a station; its agent token is returned once."""

    name: str = Field(min_length=1, max_length=64)
    kind: Literal["sim", "nxt"] = "sim"


class StationRead(BaseModel):
    """A station with its derived status."""

    id: int
    name: str
    kind: str
    simulated: bool
    status: StationStatus
    fault_reason: str | None
    battery_mv: int | None
    firmware: str | None
    last_seen_at: datetime | None
    current_run_id: int | None


class StationCreated(StationRead):
    """The new station and its agent token (shown only now)."""

    token: str
