"""The LTI API for lab staff: platform registrations, the tool's configuration values and
the rotation of its signing key."""

from __future__ import annotations

from fastapi import APIRouter, Request, Response, status

from app.core.deps import SessionDep, StaffUser
from app.core.inputs import Id
from app.core.openapi_errors import errors
from app.lti import keys, platforms
from app.lti.router import JWKS_PATH, LAUNCH_PATH, LOGIN_PATH, base_url
from app.lti.schemas import KeyRotated, PlatformRead, PlatformWrite, ToolConfig

router = APIRouter(prefix="/api/v1/lti", tags=["lti"])
STAFF_ONLY = errors(403)


def tool_config(request: Request, *, key_id: str) -> ToolConfig:
    """The values to paste into the LMS's tool form, for this server's address."""
    base = base_url(request)
    return ToolConfig(
        tool_url=base + "/",
        login_url=base + LOGIN_PATH,
        redirect_url=base + LAUNCH_PATH,
        jwks_url=base + JWKS_PATH,
        deep_linking_url=base + LAUNCH_PATH,
        key_id=key_id,
    )


@router.get("/tool", response_model=ToolConfig, responses=STAFF_ONLY)
def read_tool(request: Request, db: SessionDep, _user: StaffUser) -> ToolConfig:
    """The tool's URLs for the LMS's form (Moodle: Tool URL, Initiate login URL, Redirection
    URI(s), Public keyset URL; Canvas: Target Link URI, OpenID Connect Initiation URL, Redirect
    URIs, Public JWK URL) and its signing key's id (made on first use)."""
    key = keys.current_key(db)
    db.commit()
    return tool_config(request, key_id=key.kid)


@router.post("/keys/rotate", response_model=KeyRotated, responses=STAFF_ONLY)
def rotate_key(db: SessionDep, _user: StaffUser) -> KeyRotated:
    """Sign with a new key pair from now on; the old public key stays published for 7 days."""
    key = keys.rotate(db)
    published = [jwk["kid"] for jwk in keys.jwks(db)["keys"]]
    db.commit()
    return KeyRotated(key_id=key.kid, published_kids=published)


@router.get("/platforms", response_model=list[PlatformRead], responses=STAFF_ONLY)
def list_platforms(db: SessionDep, _user: StaffUser) -> list[PlatformRead]:
    """Every registered platform (LMS), by name."""
    return [platforms.read(db, platform=p) for p in platforms.list_platforms(db)]


@router.post(
    "/platforms",
    response_model=PlatformRead,
    status_code=status.HTTP_201_CREATED,
    responses=errors(403, 409),
)
def create_platform(body: PlatformWrite, db: SessionDep, _user: StaffUser) -> PlatformRead:
    """Register an LMS with the values of its tool registration; 409 when its issuer and
    client id are registered already."""
    platform = platforms.create(db, body=body)
    db.commit()
    return platforms.read(db, platform=platform)


@router.get("/platforms/{platform_id}", response_model=PlatformRead, responses=STAFF_ONLY)
def read_platform(platform_id: Id, db: SessionDep, _user: StaffUser) -> PlatformRead:
    """One registered platform."""
    return platforms.read(db, platform=platforms.get(db, platform_id=platform_id))


@router.put("/platforms/{platform_id}", response_model=PlatformRead, responses=errors(403, 409))
def update_platform(
    platform_id: Id, body: PlatformWrite, db: SessionDep, _user: StaffUser
) -> PlatformRead:
    """Change a registration (the deployment ids become exactly the ones sent)."""
    platform = platforms.update(db, platform=platforms.get(db, platform_id=platform_id), body=body)
    db.commit()
    return platforms.read(db, platform=platform)


@router.delete(
    "/platforms/{platform_id}", status_code=status.HTTP_204_NO_CONTENT, responses=STAFF_ONLY
)
def delete_platform(platform_id: Id, db: SessionDep, _user: StaffUser) -> Response:
    """Unregister a platform: its launches are refused from now on; the users and courses its
    launches made stay."""
    platforms.remove(db, platform=platforms.get(db, platform_id=platform_id))
    db.commit()
    return Response(status_code=status.HTTP_204_NO_CONTENT)
