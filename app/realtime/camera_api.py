"""``GET …/video/frame``: one current picture of a run's or a station's camera (JPEG); ``GET
/api/v1/runs/{id}/video`` a recorded run's video, ``…/video/info`` whether it is kept.

The same access as the websockets (``app.realtime.camera_ws``): a run's picture for those who
may see the run while it runs on a station, a station's for staff only. The picture is the
next one the station's camera takes (its agent is asked to capture if nobody watched); 404 when
none comes within a few seconds (no camera, camera lost, station offline).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from fastapi import APIRouter, Response
from fastapi.responses import FileResponse
from pydantic import BaseModel
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from app.core.deps import CurrentUser, SessionDep, StaffUser
from app.core.errors import NotFound
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses.models import Team
from app.realtime import camera_policy
from app.runs import service as runs
from app.runs.models import FINISHED
from app.services import Services, ServicesDep
from app.users.models import User
from hardware.station.camera_frames import HEADER_SIZE

router = APIRouter(tags=["video"])
JPEG: dict[int | str, dict[str, Any]] = {
    200: {"content": {"image/jpeg": {}}, "description": "The picture, as a JPEG."},
}


def _jpeg(frame: bytes | None, what: str) -> Response:
    if frame is None:
        raise NotFound(f"no picture from {what} (no camera, camera lost, or station offline)")
    return Response(
        frame[HEADER_SIZE:], media_type="image/jpeg", headers={"Cache-Control": "no-store"}
    )


@router.get("/api/v1/runs/{run_id}/video/frame", responses=JPEG)
async def read_run_picture(
    run_id: Id, db: SessionDep, user: CurrentUser, services: ServicesDep
) -> Response:
    """A current picture of the run's station, while the run runs there (team and staff)."""
    run = await run_in_threadpool(runs.get_visible, db, user=user, run_id=run_id)
    station_id, running = run.station_id, run.status not in FINISHED
    if station_id is None or run.twin_of_station_id is not None or not running:
        raise NotFound(f"run {run_id} is not running on a station: no picture")
    frame = await services.camera.snapshot(station_id, run_id)
    return _jpeg(frame, f"the camera of run {run_id}")


AVI: dict[int | str, dict[str, Any]] = {
    200: {"content": {"video/x-msvideo": {}}, "description": "The recording (MJPEG in AVI)."},
}


async def _recording(run_id: int, db: Session, user: User, services: Services) -> Path | None:
    """The run's recording if it is kept now (the run visible to ``user``, else NotFound)."""
    run = await run_in_threadpool(runs.get_visible, db, user=user, run_id=run_id)
    team = await run_in_threadpool(db.get, Team, run.team_id) if run.team_id else None
    recorder = services.camera.recorder
    if team is None or recorder is None:
        return None
    policy = await run_in_threadpool(camera_policy.policy_of, db, team.course_id)
    await run_in_threadpool(recorder.purge, team.course_id, policy.retention_days)
    path = recorder.path_of(team.course_id, run_id)
    return path if path.is_file() else None


@router.get("/api/v1/runs/{run_id}/video", responses=AVI)
async def read_run_video(
    run_id: Id, db: SessionDep, user: CurrentUser, services: ServicesDep
) -> FileResponse:
    """The run's recorded video (courses that record; kept for their retention days)."""
    path = await _recording(run_id, db, user, services)
    if path is None:
        raise NotFound(f"run {run_id} has no recorded video (not recorded, or past retention)")
    name = f"nxtlab-run-{run_id}.avi"
    return FileResponse(path, media_type="video/x-msvideo", filename=name)


class RecordingInfo(BaseModel):
    """Whether a run's video is kept (the pages offer its download only then)."""

    recorded: bool
    size_bytes: int | None = None


@router.get("/api/v1/runs/{run_id}/video/info", response_model=RecordingInfo)
async def read_run_video_info(
    run_id: Id, db: SessionDep, user: CurrentUser, services: ServicesDep
) -> RecordingInfo:
    """Whether the run has a recorded video to download now, and its size (team and staff)."""
    path = await _recording(run_id, db, user, services)
    if path is None:
        return RecordingInfo(recorded=False)
    return RecordingInfo(recorded=True, size_bytes=path.stat().st_size)


@router.get("/api/v1/stations/{station_id}/video/frame", responses={**JPEG, **errors(403)})
async def read_station_picture(
    station_id: Id, _staff: StaffUser, services: ServicesDep
) -> Response:
    """A current picture of the station's camera, idle or not: staff only."""
    frame = await services.camera.snapshot(station_id, None)
    return _jpeg(frame, f"station {station_id}'s camera")
