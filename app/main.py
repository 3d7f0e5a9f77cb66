"""``create_app(settings)``: the FastAPI application (no engine or settings at import time)."""

from __future__ import annotations

import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Depends, FastAPI
from fastapi.staticfiles import StaticFiles
from fastapi.templating import Jinja2Templates
from starlette.middleware.gzip import GZipMiddleware
from starlette.middleware.sessions import SessionMiddleware

from app.core import api_docs, openapi_errors
from app.core.db import make_engine, make_sessionmaker
from app.core.deps import get_current_user
from app.core.errors import install_error_handlers
from app.core.headers import SecurityHeaders
from app.core.limits import BodyCap, BodySizeLimit
from app.core.origins import WebSocketOriginCheck
from app.core.security import configure_password_hashing
from app.core.settings import Settings
from app.courses.import_router import router as course_import_router
from app.courses.people_router import router as people_router
from app.courses.router import router as courses_router
from app.courses.team_router import router as teams_router
from app.labs import fit_csv
from app.labs.router import router as labs_router
from app.lti import api as lti_api
from app.lti import deep_links as lti_deep_links
from app.lti import grades_api as lti_grades_api
from app.lti import links_api as lti_links_api
from app.lti import pages as lti_pages
from app.lti import roster_api as lti_roster_api
from app.lti import router as lti_router
from app.lti.frames import LtiFrames
from app.ops.router import router as ops_router
from app.realtime import agent_ws, camera_api, camera_policy, camera_ws, viewer_ws, wall_ws
from app.realtime.bus import EventBus, LocalBus
from app.runs.router import router as runs_router
from app.scheduling.planner_router import router as planner_router
from app.scheduling.router import router as sessions_router
from app.services import Services
from app.stations.router import router as stations_router
from app.users.router import public_router as auth_public_router
from app.users.router import router as users_router
from app.wall.router import router as wall_router
from app.web.calendar_pages import router as calendar_pages_router
from app.web.people_pages import router as people_pages_router
from app.web.router import router as web_router
from app.worksheets.router import router as worksheets_router
from app.worksheets.router_review import router as worksheets_review_router

FRONTEND = Path(__file__).resolve().parent.parent / "frontend"
MIB = 1024 * 1024
# Routes that take more than a JSON form (settings.max_body_bytes); every other one gets that.
BODY_CAPS = (
    BodyCap(r"/api/v1/courses/\d+/import", 2 * MIB),  # a 1 MB class list + multipart framing
    BodyCap(r"/api/v1/fits", 16 * MIB),  # 3 x 200 000 samples as JSON numbers
    BodyCap(r"/api/v1/fits/csv", fit_csv.MAX_BYTES),
    BodyCap(r"/api/v1/worksheets/\d+/answers", 4 * MIB),
    BodyCap(r"/api/v1/worksheet-templates/\d+", 4 * MIB),
)


def _api_router() -> APIRouter:
    authenticated = APIRouter(dependencies=[Depends(get_current_user)])
    for router in (users_router, stations_router, runs_router, labs_router, wall_router):
        authenticated.include_router(router)
    authenticated.include_router(camera_api.router)
    authenticated.include_router(camera_policy.router)
    for router in (courses_router, teams_router, course_import_router, people_router):
        authenticated.include_router(router)
    authenticated.include_router(sessions_router)
    authenticated.include_router(planner_router)
    authenticated.include_router(lti_api.router)
    authenticated.include_router(lti_roster_api.router)
    authenticated.include_router(lti_grades_api.router)
    authenticated.include_router(lti_links_api.router)
    for router in (worksheets_router, worksheets_review_router):
        authenticated.include_router(router)
    return authenticated


def _lifespan(services: Services) -> Any:
    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        await services.start()
        try:
            yield
        finally:
            await services.stop()

    return lifespan


def make_bus(settings: Settings) -> EventBus:
    """Redis at ``NXTLAB_REDIS_URL`` between processes, or this process's own bus."""
    if settings.redis_url is None:
        return LocalBus()
    from app.realtime.redis_bus import RedisBus  # only a lab of several processes needs redis

    return RedisBus(settings.redis_url, prefix=settings.redis_prefix, name=settings.process_name)


def create_app(settings: Settings) -> FastAPI:
    """Build the application for ``settings``: database, hub, dispatcher, routes, pages."""
    app = FastAPI(title="nxtlab", version="0.1.0", docs_url=None, redoc_url=None)
    configure_password_hashing(settings.password_hash_cost)
    engine = make_engine(
        settings.database_url,
        pool_size=settings.db_pool_size,
        max_overflow=settings.db_max_overflow,
    )
    services = Services.build(
        settings=settings,
        engine=engine,
        sessions=make_sessionmaker(engine),
        templates=Jinja2Templates(directory=FRONTEND / "templates"),
        bus=make_bus(settings),
    )
    app.state.services = services
    app.router.lifespan_context = _lifespan(services)
    app.add_middleware(
        SessionMiddleware,
        secret_key=settings.session_secret(),
        session_cookie="nxtlab_session",
        max_age=settings.session_max_age_s,
        same_site="lax",
        https_only=settings.secure_cookies,
    )
    # Pages, scripts and JSON series compress 3x (uPlot alone is 145 kB raw); websockets pass.
    app.add_middleware(GZipMiddleware, minimum_size=1000)
    app.add_middleware(WebSocketOriginCheck, allowed_origins=settings.allowed_origins)
    # An oversized body is refused before sessions, parsing or authentication see it.
    app.add_middleware(BodySizeLimit, default_bytes=settings.max_body_bytes, caps=BODY_CAPS)
    # Outside the size limit: its 413s get them too.
    app.add_middleware(SecurityHeaders, https_only=settings.secure_cookies)
    # Outside both: a session launched from an LMS may be framed by it (app/lti/frames.py).
    app.add_middleware(LtiFrames, https_only=settings.secure_cookies)
    install_error_handlers(app)
    app.include_router(api_docs.router)
    app.include_router(ops_router)
    app.include_router(auth_public_router)
    app.include_router(_api_router())
    app.include_router(agent_ws.router)
    app.include_router(viewer_ws.router)
    app.include_router(wall_ws.router)
    app.include_router(camera_ws.router)
    app.include_router(web_router)
    app.include_router(people_pages_router)
    app.include_router(calendar_pages_router)
    app.include_router(lti_router.router)
    app.include_router(lti_pages.router)
    app.include_router(lti_deep_links.router)
    app.mount("/static", StaticFiles(directory=FRONTEND / "static"), name="static")
    openapi_errors.install(app)
    return app
