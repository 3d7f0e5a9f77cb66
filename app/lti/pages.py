"""The lab staff's LTI page: the values to paste into the LMS and the registered platforms."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import HTMLResponse, Response

from app.core.deps import SessionDep
from app.lti import keys
from app.lti.api import tool_config
from app.web.router import forbidden, page, session_user, to_login

router = APIRouter(include_in_schema=False)


@router.get("/lti", response_class=HTMLResponse, response_model=None)
def lti_page(request: Request, db: SessionDep) -> Response:
    """Lab staff: the tool's configuration values for Moodle and Canvas, and the platforms
    (LMSs) registered, added and removed through the API."""
    user = session_user(request, db)
    if user is None:
        return to_login(request)
    if not user.is_staff:
        return forbidden(request, user)
    config = tool_config(request, key_id=keys.current_key(db).kid)
    db.commit()
    return page(request, "lti.html", user, config=config, active="instructor")
