"""Page routes: login, the three lab pages, the instructor's stations page."""

from __future__ import annotations

from typing import Annotated, Any
from urllib.parse import quote

from fastapi import APIRouter, Form, HTTPException, Request
from fastapi.responses import HTMLResponse, RedirectResponse, Response

from app.core.deps import SessionDep, SettingsDep
from app.core.security import csrf_matches, new_csrf_token
from app.courses import access
from app.services import services_of
from app.users import browser_sessions
from app.users import service as users
from app.users.login import TooManyFailedLogins, log_in
from app.users.models import User
from app.web import paper_notes

router = APIRouter(include_in_schema=False)


def _csrf(request: Request) -> str:
    token = request.session.get("csrf")
    if not isinstance(token, str):
        token = new_csrf_token()
        request.session["csrf"] = token
    return token


def _page(request: Request, name: str, user: User | None, **context: Any) -> HTMLResponse:
    templates = services_of(request.app).templates
    values = {"user": user, "csrf_token": _csrf(request), **context}
    response: HTMLResponse = templates.TemplateResponse(request, name, values)
    return response


def _session_user(request: Request, db: SessionDep) -> User | None:
    return users.session_user(db, session=request.session)


def _to_login(request: Request) -> RedirectResponse:
    return RedirectResponse(f"/login?next={quote(request.url.path)}", status_code=303)


def _home_for(user: User) -> str:
    return "/instructor" if user.is_staff else "/lab"


def _safe_next(target: str | None, user: User) -> str:
    if target and target.startswith("/") and not target.startswith("//"):
        return target
    return _home_for(user)


@router.get("/")
def home(request: Request, db: SessionDep) -> Response:
    """Students go to their lab page, instructors to the stations; others log in."""
    user = _session_user(request, db)
    return RedirectResponse(_home_for(user), 303) if user else _to_login(request)


@router.get("/login", response_class=HTMLResponse)
def login_form(request: Request, db: SessionDep, next: str = "") -> HTMLResponse:
    """The login form."""
    return _page(request, "login.html", _session_user(request, db), next=next, error=None)


@router.post("/login", response_model=None)
def login(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    username: Annotated[str, Form()],
    password: Annotated[str, Form()],
    csrf_token: Annotated[str, Form()] = "",
    next: Annotated[str, Form()] = "",
) -> Response:
    """Check the credentials; on success start a session (new CSRF token) and redirect; 401 for
    wrong ones, 429 (with ``Retry-After``) after too many failures."""
    if not csrf_matches(request.session.get("csrf"), csrf_token):
        return _page(
            request, "login.html", None, next=next, error="Your form expired: please try again."
        )
    client = request.client.host if request.client else None
    try:
        user = log_in(db, username=username, password=password, client=client, settings=settings)
    except TooManyFailedLogins as err:
        return _login_refused(
            request, next, err.message, 429, {"Retry-After": str(err.retry_after_s)}
        )
    if user is None:
        db.commit()  # the failure counts
        return _login_refused(request, next, "Wrong username or password.", 401)
    _end_session(request, db)
    session_id = browser_sessions.start(db, user=user, max_age_s=settings.session_max_age_s)
    db.commit()  # the session, and an initial password's rehash
    request.session.update(sid=session_id, csrf=new_csrf_token())
    return RedirectResponse(_safe_next(next, user), status_code=303)


def _login_refused(
    request: Request, next: str, error: str, status: int, headers: dict[str, str] | None = None
) -> HTMLResponse:
    response = _page(request, "login.html", None, next=next, error=error)
    response.status_code = status
    response.headers.update(headers or {})
    return response


def _end_session(request: Request, db: SessionDep) -> None:
    session_id = request.session.get("sid")
    if isinstance(session_id, str):
        browser_sessions.end(db, session_id=session_id)
    request.session.clear()


@router.post("/logout")
def logout(
    request: Request, db: SessionDep, csrf_token: Annotated[str, Form()] = ""
) -> RedirectResponse:
    """End the session, on the server too: a copy of the cookie stops working (CSRF-checked,
    so another site cannot log you out)."""
    if csrf_matches(request.session.get("csrf"), csrf_token):
        _end_session(request, db)
        db.commit()
    return RedirectResponse("/login", status_code=303)


LAB_PAGES = {1: "lab.html", 2: "lab2.html", 3: "lab3.html"}


@router.get("/lab", response_class=HTMLResponse, response_model=None)
def lab_page(request: Request, db: SessionDep) -> Response:
    """The student's home: Lab 1 (run the pulse, watch it live, fit and save the model)."""
    user = _session_user(request, db)
    return _page(request, "lab.html", user) if user else _to_login(request)


@router.get("/labs/{number}", response_class=HTMLResponse, response_model=None)
def labs_page(request: Request, db: SessionDep, number: int) -> Response:
    """Lab 1 (modelling), 2 (PID) or 3 (state space), for students and instructors alike."""
    user = _session_user(request, db)
    if user is None:
        return _to_login(request)
    template = LAB_PAGES.get(number)
    if template is None:
        raise HTTPException(status_code=404, detail=f"there is no lab {number}")
    return _page(request, template, user)


@router.get("/instructor", response_class=HTMLResponse, response_model=None)
def instructor_page(request: Request, db: SessionDep) -> Response:
    """The instructor's view of every station and its status."""
    return _staff_page(request, db, "instructor.html")


@router.get("/lab/wall", response_class=HTMLResponse, response_model=None)
def wall_page(request: Request, db: SessionDep) -> Response:
    """The instructor's lab wall: every station live on one page (staff only)."""
    return _staff_page(request, db, "wall.html")


def _staff_page(request: Request, db: SessionDep, template: str) -> Response:
    """``template`` for lab staff; the login page for nobody, the 403 page for anyone else."""
    user = _session_user(request, db)
    if user is None:
        return _to_login(request)
    if not user.is_staff:
        return _forbidden(request, user)
    return _page(request, template, user)


def _forbidden(request: Request, user: User) -> Response:
    response = _page(request, "forbidden.html", user)
    response.status_code = 403
    return response


@router.get("/labs/{number}/worksheet", response_class=HTMLResponse, response_model=None)
def worksheet_page(request: Request, db: SessionDep, number: int) -> Response:
    """The team's worksheet for lab ``number`` (autosaved as it is filled in)."""
    user = _session_user(request, db)
    if user is None:
        return _to_login(request)
    if number not in LAB_PAGES:
        raise HTTPException(status_code=404, detail=f"there is no lab {number}")
    return _page(request, "worksheet.html", user, lab=number)


@router.get("/worksheets/review", response_class=HTMLResponse, response_model=None)
def review_page(request: Request, db: SessionDep) -> Response:
    """Course staff (lab staff, and each course's instructors and assistants) review a lab's
    submissions, grade them and download exports (the API decides which courses they see);
    the 403 page for everyone else."""
    return _any_course_staff_page(request, db, "review.html")


@router.get("/worksheets/paper-notes", response_class=HTMLResponse, response_model=None)
def paper_notes_page(request: Request, db: SessionDep) -> Response:
    """*Notes on the paper* for course staff: the paper's slips and where the motor disagrees
    with it, each with how nxtlab treats it and its figures (app/web/paper_notes.py); the 403
    page for everyone else."""
    return _any_course_staff_page(
        request,
        db,
        "paper-notes.html",
        slips=paper_notes.SLIPS,
        observations=paper_notes.OBSERVATIONS,
    )


def _any_course_staff_page(
    request: Request, db: SessionDep, template: str, **context: Any
) -> Response:
    """``template`` for the staff of any course (lab staff too); the login page for nobody,
    the 403 page for anyone else."""
    user = _session_user(request, db)
    if user is None:
        return _to_login(request)
    if access.staffed_course_ids(db, user=user) == set():
        return _forbidden(request, user)
    return _page(request, template, user, active="review", **context)


# The page helpers, for the other page modules (app/web/people_pages.py).
page, session_user, to_login, forbidden = _page, _session_user, _to_login, _forbidden
