"""The LTI routes a platform and its users' browsers reach without an nxtlab login: the tool's
JWKS, the OIDC login initiation and the launch. A refused login or launch is a page saying
what to change (and a log line with the details); nothing of a refused launch stays."""

from __future__ import annotations

import logging
from typing import Annotated
from urllib.parse import urlsplit

from fastapi import APIRouter, BackgroundTasks, Form, Request
from fastapi.responses import HTMLResponse, JSONResponse, RedirectResponse, Response
from sqlalchemy.orm import Session

from app.core.deps import SessionDep, SettingsDep
from app.core.security import new_csrf_token
from app.core.settings import Settings
from app.lti import claims, deep_links, keys, launch, login, roster
from app.lti.claims import CourseRole
from app.lti.frames import SESSION_KEY, frame_origins
from app.lti.provision import Provisioned, provision
from app.lti.refusal import LaunchRefused
from app.services import services_of
from app.users import browser_sessions

log = logging.getLogger(__name__)
router = APIRouter(prefix="/lti", include_in_schema=False)
LOGIN_PATH, LAUNCH_PATH, JWKS_PATH = "/lti/login", "/lti/launch", "/lti/jwks"


def base_url(request: Request) -> str:
    """This server's address as the browser reached it, without a trailing slash."""
    return str(request.base_url).rstrip("/")


@router.get(JWKS_PATH.removeprefix("/lti"))
def tool_jwks(db: SessionDep) -> JSONResponse:
    """The tool's public keys, for platforms to check what the tool signs."""
    key_set = keys.jwks(db)
    db.commit()  # a key made on first use
    return JSONResponse(key_set, headers={"Cache-Control": "public, max-age=3600"})


def refused_page(request: Request, err: LaunchRefused) -> HTMLResponse:
    """The page of a refused login or launch (its status is the refusal's)."""
    log.warning("LTI launch refused: %s (%s)", err.problem, err.detail)
    templates = services_of(request.app).templates
    values = {"user": None, "csrf_token": "", "refusal": err}
    response: HTMLResponse = templates.TemplateResponse(request, "lti_refused.html", values)
    response.status_code = err.status
    return response


def _state_cookie(response: Response, state: str, *, secure: bool) -> None:
    """The state for this browser: ``SameSite=None; Secure; Partitioned`` behind HTTPS, so it
    comes back in the LMS's frame too (written out: Python's cookie module before 3.14 has no
    ``Partitioned``); ``Lax`` over plain HTTP (a platform on the same site only)."""
    max_age = int(login.LOGIN_TTL.total_seconds())
    flags = "SameSite=None; Secure; Partitioned" if secure else "SameSite=Lax"
    name = login.state_cookie_name(state)
    response.headers.append(
        "Set-Cookie", f"{name}={state}; Max-Age={max_age}; Path=/lti; HttpOnly; {flags}"
    )


LoginField = Annotated[str, Form()]


@router.get(LOGIN_PATH.removeprefix("/lti"))
def login_by_get(request: Request, db: SessionDep, settings: SettingsDep) -> Response:
    """OIDC third-party login initiation as a GET: see :func:`login_by_post`."""
    return _initiate(request, db, settings, dict(request.query_params))


@router.post(LOGIN_PATH.removeprefix("/lti"))
def login_by_post(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    iss: LoginField = "",
    login_hint: LoginField = "",
    target_link_uri: LoginField = "",
    lti_message_hint: LoginField = "",
    client_id: LoginField = "",
    lti_deployment_id: LoginField = "",
) -> Response:
    """OIDC third-party login initiation: on to the platform's authentication endpoint, with
    the state in a cookie of this browser."""
    given = {
        "iss": iss,
        "login_hint": login_hint,
        "target_link_uri": target_link_uri,
        "lti_message_hint": lti_message_hint,
        "client_id": client_id,
        "lti_deployment_id": lti_deployment_id,
    }
    return _initiate(request, db, settings, {k: v for k, v in given.items() if v})


def _initiate(
    request: Request, db: Session, settings: Settings, params: dict[str, str]
) -> Response:
    try:
        url, state = login.start(db, params=params, redirect_url=base_url(request) + LAUNCH_PATH)
    except LaunchRefused as err:
        db.rollback()
        return refused_page(request, err)
    db.commit()
    response = RedirectResponse(url, status_code=302)
    _state_cookie(response, state, secure=settings.secure_cookies)
    return response


@router.post(LAUNCH_PATH.removeprefix("/lti"), response_model=None)
def resource_launch(
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    background: BackgroundTasks,
    id_token: Annotated[str, Form()] = "",
    state: Annotated[str, Form()] = "",
    error: Annotated[str, Form()] = "",
    error_description: Annotated[str, Form()] = "",
) -> Response:
    """The launch the platform's authentication response posts: checked, then the user signed
    in (made on their first launch), in the course of the LMS context, on the linked page."""
    try:
        landing, sync_course = _launch(
            request, db, settings.session_max_age_s, id_token, state, error, error_description
        )
    except LaunchRefused as err:
        db.rollback()
        return refused_page(request, err)
    if sync_course is not None:  # an instructor's launch: the class list follows the LMS's
        factory = services_of(request.app).sessions
        background.add_task(roster.sync_after_launch, factory, sync_course)
    return RedirectResponse(landing, status_code=303)


def _launch(
    request: Request,
    db: Session,
    max_age_s: int,
    id_token: str,
    state: str,
    error: str,
    error_description: str,
) -> tuple[str, int | None]:
    if error:
        raise LaunchRefused(
            f"The LMS refused to sign the user in: {error_description or error}.",
            "Check the tool's Redirection URI in the LMS: it must be nxtlab's launch URL.",
            detail=f"authentication error {error!r}: {error_description!r}",
        )
    if not id_token or not state:
        raise LaunchRefused(
            "The LMS posted a launch without its id_token or state.",
            "Check the tool's Redirection URI in the LMS: it must be nxtlab's launch URL, and "
            "the tool configured as LTI 1.3.",
            detail=f"id_token {'present' if id_token else 'missing'}, "
            f"state {'present' if state else 'missing'}",
        )
    found = launch.use_login(db, state=state)
    db.commit()  # used, whatever follows: a replay is refused
    retry = f"{LOGIN_PATH}?{found.initiation}"
    launch.check_browser(
        state=state,
        cookie=request.cookies.get(login.state_cookie_name(state)),
        others=any(name.startswith(login.STATE_COOKIE) for name in request.cookies),
        login=found,
        retry_url=retry,
    )
    verified = launch.verify(db, id_token=id_token, login=found)
    deep_linking = verified.deep_linking
    if deep_linking is not None:
        deep_links.refuse_students(verified)
    made = provision(db, verified)
    _sign_in(request, db, made, verified, max_age_s)
    db.commit()
    sync = made.role is CourseRole.INSTRUCTOR and bool(verified.claims.get(claims.NRPS))
    if deep_linking is not None:
        request.session[deep_links.SESSION_KEY] = deep_links.pending(verified, deep_linking)
        return deep_links.PICK_PATH, None
    log.info(
        "LTI launch: %s (%s) in %s as %s",
        made.user.username,
        verified.subject,
        made.course.code,
        made.role,
    )
    return _landing(verified, made), made.course.id if sync else None


def _sign_in(
    request: Request, db: Session, made: Provisioned, verified: launch.Launch, max_age_s: int
) -> None:
    old = request.session.get("sid")
    if isinstance(old, str):
        browser_sessions.end(db, session_id=old)
    request.session.clear()
    session_id = browser_sessions.start(db, user=made.user, max_age_s=max_age_s)
    presentation = verified.claims.get(claims.LTI + "launch_presentation") or {}
    return_url = presentation.get("return_url") if isinstance(presentation, dict) else None
    origins = frame_origins(
        [verified.platform.issuer, verified.platform.auth_login_url, str(return_url or "")]
    )
    request.session.update(sid=session_id, csrf=new_csrf_token(), **{SESSION_KEY: origins})


def _landing(verified: launch.Launch, made: Provisioned) -> str:
    """The path of the launch's target link on this server; the course's page for the tool's
    own URL (or a target elsewhere)."""
    parts = urlsplit(str(verified.claims[claims.TARGET_LINK_URI]))
    path = parts.path or "/"
    if not path.startswith("/") or path.startswith("//") or path in ("/", LAUNCH_PATH):
        return f"/courses/{made.course.id}"
    return path + (f"?{parts.query}" if parts.query else "")
