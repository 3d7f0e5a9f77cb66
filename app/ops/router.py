"""``GET /healthz``: whether this process can serve, for load balancers and operators.

200 while the database answers (``status`` "ok", or "degraded" when the event bus's Redis does
not: the process serves pages and the API, and live data from other processes pauses until
Redis is back); 503 when the database does not answer. No login: a load balancer probes it, and
it tells nothing about the lab's people or runs.
"""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse
from pydantic import BaseModel, Field
from sqlalchemy import text
from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session, sessionmaker

from app.services import ServicesDep

router = APIRouter(tags=["ops"])


class BusHealth(BaseModel):
    """The event bus: this process only, or Redis between processes."""

    kind: Literal["in-process", "redis"]
    ok: bool


class Health(BaseModel):
    """One process's view of what it depends on."""

    status: Literal["ok", "degraded", "down"] = Field(
        description="ok; degraded: Redis unreachable (no live data across processes); "
        "down: the database does not answer"
    )
    database: bool = Field(description="the database answered a query")
    bus: BusHealth
    dispatcher: bool = Field(
        description="this process leads the lab now: it runs the dispatcher, the watchdog, the "
        "twin runner and the health checks (exactly one process does)"
    )
    server_id: str = Field(description="this process's name (NXTLAB_SERVER_ID, else host-pid)")


def _database_answers(sessions: sessionmaker[Session]) -> bool:
    try:
        with sessions() as db:
            db.execute(text("SELECT 1"))
    except SQLAlchemyError:
        return False
    return True


@router.get(
    "/healthz",
    response_model=Health,
    responses={503: {"model": Health, "description": "The database does not answer."}},
)
async def read_health(services: ServicesDep) -> JSONResponse:
    """The database, the event bus and the dispatcher, as this process sees them."""
    database = await run_in_threadpool(_database_answers, services.sessions)
    kind = "in-process" if services.settings.redis_url is None else "redis"
    bus = BusHealth(kind=kind, ok=await services.bus.ping())
    status = "down" if not database else ("ok" if bus.ok else "degraded")
    leads = services.leadership.leading and services.dispatcher.running
    health = Health(
        status=status, database=database, bus=bus, dispatcher=leads, server_id=services.server_id
    )
    return JSONResponse(health.model_dump(), status_code=503 if status == "down" else 200)
