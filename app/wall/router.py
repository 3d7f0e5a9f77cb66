"""``GET /api/v1/wall``: the lab wall's snapshot for scripts (the page uses ``/ws/lab``)."""

from __future__ import annotations

from fastapi import APIRouter

from app.core.deps import SessionDep, SettingsDep, StaffUser
from app.core.openapi_errors import errors
from app.wall import service
from app.wall.schemas import WallSnapshot

router = APIRouter(prefix="/api/v1/wall", tags=["wall"])


@router.get("", response_model=WallSnapshot, responses=errors(403))
def read_wall(db: SessionDep, settings: SettingsDep, _staff: StaffUser) -> WallSnapshot:
    """Every station with its run and queue, the queue and the session's progress (staff)."""
    return service.snapshot(db, timeout_s=settings.agent_timeout_s)
