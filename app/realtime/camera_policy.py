"""``GET/PUT /api/v1/courses/{id}/video``: whether a course's runs' video is kept, how long.

Off by default. Anyone in the course may read it (students should know when they are recorded);
only its instructors (and lab staff) change it. Recording is done by ``camera_record``.
"""

from __future__ import annotations

import importlib.util

from fastapi import APIRouter
from pydantic import BaseModel, ConfigDict, Field
from sqlalchemy.orm import Session

from app.core.deps import CurrentUser, SessionDep
from app.core.errors import Conflict
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.courses import access
from app.realtime.camera_models import DEFAULT_RETENTION_DAYS, CourseVideo

router = APIRouter(prefix="/api/v1/courses", tags=["video"])


class VideoPolicy(BaseModel):
    """A course's video policy."""

    model_config = ConfigDict(extra="forbid")

    recording: bool = False
    """Keep each run's video with the run (a standard AVI file of MJPEG pictures)."""
    retention_days: int = Field(default=DEFAULT_RETENTION_DAYS, ge=1, le=365)
    """Days a recording is kept, from the run's end."""


def policy_of(db: Session, course_id: int) -> VideoPolicy:
    """The course's policy (the defaults when it never set one)."""
    row = db.get(CourseVideo, course_id)
    if row is None:
        return VideoPolicy()
    return VideoPolicy(recording=row.recording, retention_days=row.retention_days)


@router.get("/{course_id}/video", response_model=VideoPolicy)
def read_video_policy(course_id: Id, db: SessionDep, user: CurrentUser) -> VideoPolicy:
    """Whether the course's runs' video is kept, and for how many days."""
    access.require_course_member(db, user=user, course_id=course_id)
    return policy_of(db, course_id)


@router.put("/{course_id}/video", response_model=VideoPolicy, responses=errors(409))
def set_video_policy(
    course_id: Id, body: VideoPolicy, db: SessionDep, user: CurrentUser
) -> VideoPolicy:
    """Switch recording on or off, and set the retention (the course's instructors)."""
    access.require_course(db, user=user, course_id=course_id, manage=True)
    if body.recording and importlib.util.find_spec("av") is None:
        raise Conflict("this server cannot record video: pip install 'nxtlab[video]' (PyAV)")
    row = db.get(CourseVideo, course_id) or CourseVideo(course_id=course_id)
    row.recording, row.retention_days = body.recording, body.retention_days
    db.add(row)
    db.commit()
    return policy_of(db, course_id)
