"""Registered platforms (LMSs) and their deployments."""

from __future__ import annotations

from sqlalchemy import delete, select
from sqlalchemy.orm import Session

from app.core.errors import Conflict, NotFound
from app.lti.models import LtiDeployment, LtiPlatform
from app.lti.schemas import PlatformRead, PlatformWrite


def deployment_ids(db: Session, *, platform: LtiPlatform) -> list[str]:
    """The platform's deployment ids, in the order they were added."""
    query = (
        select(LtiDeployment.deployment_id)
        .where(LtiDeployment.platform_id == platform.id)
        .order_by(LtiDeployment.id)
    )
    return list(db.scalars(query))


def read(db: Session, *, platform: LtiPlatform) -> PlatformRead:
    """The API view of ``platform``."""
    return PlatformRead(
        id=platform.id,
        name=platform.name,
        issuer=platform.issuer,
        client_id=platform.client_id,
        auth_login_url=platform.auth_login_url,
        auth_token_url=platform.auth_token_url,
        jwks_url=platform.jwks_url,
        deployment_ids=deployment_ids(db, platform=platform),
        created_at=platform.created_at,
    )


def list_platforms(db: Session) -> list[LtiPlatform]:
    """Every registered platform, by name."""
    return list(db.scalars(select(LtiPlatform).order_by(LtiPlatform.name, LtiPlatform.id)))


def get(db: Session, *, platform_id: int) -> LtiPlatform:
    """The platform ``platform_id``; ``NotFound`` otherwise."""
    platform = db.get(LtiPlatform, platform_id)
    if platform is None:
        raise NotFound(f"no platform {platform_id}")
    return platform


def _check_unique(db: Session, *, body: PlatformWrite, platform_id: int | None) -> None:
    query = select(LtiPlatform.id).where(
        LtiPlatform.issuer == body.issuer, LtiPlatform.client_id == body.client_id
    )
    other = db.scalar(query)
    if other is not None and other != platform_id:
        raise Conflict(
            f"the platform {body.issuer} with client id {body.client_id} is already registered",
            field="client_id",
        )


def _set_deployments(db: Session, *, platform: LtiPlatform, ids: list[str]) -> None:
    db.execute(delete(LtiDeployment).where(LtiDeployment.platform_id == platform.id))
    for deployment_id in dict.fromkeys(ids):  # in order, once each
        db.add(LtiDeployment(platform_id=platform.id, deployment_id=deployment_id))
    db.flush()


def create(db: Session, *, body: PlatformWrite) -> LtiPlatform:
    """Register a platform; ``Conflict`` (field ``client_id``) when its issuer and client id
    are already registered."""
    _check_unique(db, body=body, platform_id=None)
    values = body.model_dump(exclude={"deployment_ids"})
    platform = LtiPlatform(**values)
    db.add(platform)
    db.flush()
    _set_deployments(db, platform=platform, ids=body.deployment_ids)
    return platform


def update(db: Session, *, platform: LtiPlatform, body: PlatformWrite) -> LtiPlatform:
    """Change a registration (its deployments become exactly ``body.deployment_ids``)."""
    _check_unique(db, body=body, platform_id=platform.id)
    for name, value in body.model_dump(exclude={"deployment_ids"}).items():
        setattr(platform, name, value)
    _set_deployments(db, platform=platform, ids=body.deployment_ids)
    return platform


def remove(db: Session, *, platform: LtiPlatform) -> None:
    """Unregister a platform: its launches stop; the users and courses it made stay."""
    db.delete(platform)
    db.flush()


def find(db: Session, *, issuer: str, client_id: str) -> LtiPlatform | None:
    """The platform registered with this issuer and client id, or None."""
    query = select(LtiPlatform).where(
        LtiPlatform.issuer == issuer, LtiPlatform.client_id == client_id
    )
    return db.scalars(query).first()


def has_deployment(db: Session, *, platform: LtiPlatform, deployment_id: str) -> bool:
    """True when ``deployment_id`` is one of the platform's deployments."""
    query = select(LtiDeployment.id).where(
        LtiDeployment.platform_id == platform.id, LtiDeployment.deployment_id == deployment_id
    )
    return db.scalar(query) is not None
