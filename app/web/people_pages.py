"""Page routes for people: the account settings page, the course list and a course's page.

The pages are shells; their ES modules read and change everything through the JSON API, which
decides who may see what (a course the caller has no part in shows the API's 404).
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from app.core.deps import SessionDep
from app.courses import access
from app.web.router import forbidden, page, session_user, to_login

router = APIRouter(include_in_schema=False)


@router.get("/settings", response_class=HTMLResponse, response_model=None)
def settings_page(request: Request, db: SessionDep) -> Response:
    """Every user's settings: API tokens (create, copy once, revoke) and the password."""
    user = session_user(request, db)
    return page(request, "settings.html", user) if user else to_login(request)


@router.get("/courses", response_class=HTMLResponse, response_model=None)
def courses_page(request: Request, db: SessionDep) -> Response:
    """The courses the user teaches or takes; lab staff add courses here."""
    user = session_user(request, db)
    return page(request, "courses.html", user) if user else to_login(request)


@router.get("/courses/{course_id}", response_class=HTMLResponse, response_model=None)
def course_page(request: Request, db: SessionDep, course_id: int) -> Response:
    """One course: groups, teams and the class list; its instructors import a class list and
    reset passwords here."""
    user = session_user(request, db)
    if user is None:
        return to_login(request)
    return page(request, "course.html", user, course_id=course_id)


@router.get("/courses/{course_id}/worksheets", response_class=HTMLResponse, response_model=None)
def templates_page(request: Request, db: SessionDep, course_id: int) -> Response:
    """The course's three lab forms, edited by its instructors (its assistants may look; others
    get the 403 page)."""
    return course_staff_page(request, db, course_id, "worksheet-templates.html", active="review")


def course_staff_page(
    request: Request, db: SessionDep, course_id: int, template: str, *, active: str
) -> Response:
    """``template`` for the course's staff; the login page for nobody, the 403 page for others."""
    user = session_user(request, db)
    if user is None:
        return to_login(request)
    if access.staff_role(db, user=user, course_id=course_id) is None:
        return forbidden(request, user)
    return page(request, template, user, course_id=course_id, active=active)
