"""Deep linking: an instructor adding nxtlab in the LMS picks Lab 1, 2 or 3, and the tool
sends the LMS a signed link to that lab's page (its worksheet is one click away on it).

The launch (a verified ``LtiDeepLinkingRequest``) keeps where to answer in the browser session;
the pick page shows the three labs; the pick answers the LMS with an ``LtiDeepLinkingResponse``
signed with the tool's current key, posted by the browser to the LMS's return URL.
"""

from __future__ import annotations

import secrets
import time
from typing import Annotated, Any

import jwt
from fastapi import APIRouter, Form, Request
from fastapi.responses import HTMLResponse, Response
from sqlalchemy.orm import Session

from app.core.deps import SessionDep
from app.core.headers import content_security_policy, csp_nonce
from app.core.security import csrf_matches
from app.lti import claims, keys
from app.lti.claims import CourseRole
from app.lti.frames import frame_origins
from app.lti.launch import Launch
from app.lti.models import LtiPlatform
from app.lti.refusal import LaunchRefused
from app.web.router import page, session_user, to_login

SESSION_KEY = "lti_deep_link"
PICK_PATH = "/lti/deep-link"
RESPONSE_TTL_S = 300
LABS = {
    1: (
        "Lab 1 · Modelling",
        "Run the motor's pulse response, fit its model, fill in the worksheet.",
    ),
    2: ("Lab 2 · PID", "Design and run a PID speed controller, fill in the worksheet."),
    3: (
        "Lab 3 · State space",
        "Design and run a state-feedback controller, fill in the worksheet.",
    ),
}
router = APIRouter(include_in_schema=False)


def refuse_students(launch: Launch) -> None:
    """Only the course's teachers choose what the LMS links to."""
    if claims.course_role(launch.claims[claims.ROLES]) is CourseRole.STUDENT:
        raise LaunchRefused(
            "Only the course's instructors and assistants add nxtlab's labs to the LMS course.",
            "Ask an instructor of the course to add the lab.",
            detail="deep-linking request from a learner",
            status=403,
        )


def pending(launch: Launch, settings: dict[str, Any]) -> dict[str, Any]:
    """What the pick needs later, for the browser session: the platform, the deployment, the
    return URL and the LMS's opaque ``data`` (sent back unchanged)."""
    return {
        "platform_id": launch.platform.id,
        "deployment_id": launch.claims[claims.DEPLOYMENT_ID],
        "return_url": settings["deep_link_return_url"],
        "data": settings.get("data"),
    }


@router.get(PICK_PATH, response_class=HTMLResponse, response_model=None)
def pick_page(request: Request, db: SessionDep) -> Response:
    """The three labs to choose from (after a deep-linking launch only)."""
    user = session_user(request, db)
    if user is None:
        return to_login(request)
    if not isinstance(request.session.get(SESSION_KEY), dict):
        return _nothing_pending(request)
    return page(request, "lti_deep_link.html", user, labs=LABS)


@router.post(PICK_PATH, response_class=HTMLResponse, response_model=None)
def pick(
    request: Request,
    db: SessionDep,
    lab: Annotated[int, Form()],
    csrf_token: Annotated[str, Form()] = "",
) -> Response:
    """Answer the LMS with a link to ``lab``: a page whose form the browser posts to the LMS."""
    user = session_user(request, db)
    if user is None:
        return to_login(request)
    wanted = request.session.get(SESSION_KEY)
    if not isinstance(wanted, dict) or not csrf_matches(request.session.get("csrf"), csrf_token):
        return _nothing_pending(request)
    if lab not in LABS:
        return page(request, "lti_deep_link.html", user, labs=LABS, error=f"There is no lab {lab}.")
    platform = db.get(LtiPlatform, wanted["platform_id"])
    if platform is None:
        return _nothing_pending(request)
    base = str(request.base_url).rstrip("/")
    token = response_token(db, platform=platform, wanted=wanted, lab=lab, base_url=base)
    db.commit()  # a key made on first use
    del request.session[SESSION_KEY]
    return _post_back(request, return_url=str(wanted["return_url"]), token=token)


def response_token(
    db: Session, *, platform: LtiPlatform, wanted: dict[str, Any], lab: int, base_url: str
) -> str:
    """The signed ``LtiDeepLinkingResponse`` with one resource link, to lab ``lab``'s page."""
    title, text = LABS[lab]
    now = int(time.time())
    values: dict[str, Any] = {
        "iss": platform.client_id,
        "aud": platform.issuer,
        "iat": now,
        "exp": now + RESPONSE_TTL_S,
        "nonce": secrets.token_urlsafe(16),
        claims.DEPLOYMENT_ID: wanted["deployment_id"],
        claims.MESSAGE_TYPE: claims.DEEP_LINKING_RESPONSE,
        claims.VERSION: claims.LTI_VERSION,
        claims.CONTENT_ITEMS: [
            {
                "type": "ltiResourceLink",
                "title": title,
                "text": text,
                "url": f"{base_url}/labs/{lab}",
            }
        ],
    }
    if wanted.get("data") is not None:
        values[claims.DEEP_LINKING_DATA] = wanted["data"]
    key = keys.current_key(db)
    return jwt.encode(values, key.private_pem, algorithm="RS256", headers={"kid": key.kid})


def _post_back(request: Request, *, return_url: str, token: str) -> HTMLResponse:
    response = page(request, "lti_post_back.html", None, return_url=return_url, token=token)
    nonce = csp_nonce(request.scope)
    policy = content_security_policy(nonce=nonce, host=request.headers.get("host", ""))
    allowed = " ".join(frame_origins([return_url]))
    response.headers["Content-Security-Policy"] = policy.replace(
        "form-action 'self'", f"form-action 'self' {allowed}"
    )
    return response


def _nothing_pending(request: Request) -> HTMLResponse:
    err = LaunchRefused(
        "There is no lab choice to send back to the LMS (it was sent already, or this page was "
        "opened outside the LMS).",
        "Add the tool again from the LMS's content selection.",
        detail="deep-link pick without a pending deep-linking request",
    )
    from app.lti.router import refused_page  # the launch routes import this module

    return refused_page(request, err)
