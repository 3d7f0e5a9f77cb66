"""Every model, imported so that ``Base.metadata`` is complete (Alembic, tests)."""

from app.core.db import Base
from app.courses.models import (
    Course,
    CourseGroup,
    CourseStaff,
    CourseStudent,
    Team,
    TeamMember,
)
from app.labs.models import TeamModel
from app.lti.models import (
    LtiContext,
    LtiDeployment,
    LtiLineItem,
    LtiLogin,
    LtiPlatform,
    LtiScore,
    LtiToolKey,
    LtiUser,
)
from app.realtime.camera_models import CourseVideo
from app.runs.models import Run, RunData
from app.scheduling.models import LabSession, SessionAssignment
from app.stations.models import Station, StationCalibration
from app.users.models import ApiToken, User
from app.worksheets.models import Worksheet, WorksheetAnswer, WorksheetTemplate

__all__ = [
    "ApiToken",
    "Base",
    "Course",
    "CourseGroup",
    "CourseStaff",
    "CourseStudent",
    "CourseVideo",
    "LabSession",
    "LtiContext",
    "LtiDeployment",
    "LtiLineItem",
    "LtiLogin",
    "LtiPlatform",
    "LtiScore",
    "LtiToolKey",
    "LtiUser",
    "Run",
    "RunData",
    "SessionAssignment",
    "Station",
    "StationCalibration",
    "Team",
    "TeamMember",
    "TeamModel",
    "User",
    "Worksheet",
    "WorksheetAnswer",
    "WorksheetTemplate",
]
