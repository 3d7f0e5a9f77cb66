"""Page route for a course's calendar: the term planner, the week of sessions, the stations.

A shell like the other pages; its ES modules (``calendar*.js``) plan, import and edit through
the JSON API. The course's staff see it (its assistants read only); anyone else gets the 403
page.
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from app.core.deps import SessionDep
from app.web.people_pages import course_staff_page

router = APIRouter(include_in_schema=False)


@router.get("/courses/{course_id}/calendar", response_class=HTMLResponse, response_model=None)
def calendar_page(request: Request, db: SessionDep, course_id: int) -> Response:
    """The course's calendar: plan the term and import it, a week of sessions to create, edit,
    move and delete, and each session's stations (the course's staff; others get the 403 page)."""
    return course_staff_page(request, db, course_id, "calendar.html", active="courses")
