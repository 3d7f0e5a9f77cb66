"""Every model, imported so that ``Base.metadata`` is complete (Alembic, tests)."""

from app.core.db import Base
from app.courses.models import Course, CourseGroup, CourseStaff, Team, TeamMember
from app.labs.models import TeamModel
from app.runs.models import Run, RunData
from app.stations.models import Station, StationCalibration
from app.users.models import ApiToken, User

__all__ = [
    "ApiToken",
    "Base",
    "Course",
    "CourseGroup",
    "CourseStaff",
    "Run",
    "RunData",
    "Station",
    "StationCalibration",
    "Team",
    "TeamMember",
    "TeamModel",
    "User",
]
