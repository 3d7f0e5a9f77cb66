"""The resource-link launch: the id token a platform posts, checked as LTI 1.3 and the 1EdTech
Security Framework require before anything is created.

In order: the one-time ``state`` (known, unused, not expired, and the browser's own), the
token's header (RS256 and a key id), its signature against the platform's published key, the
issuer, audience (and ``azp``), expiry and issue time, the ``nonce`` issued with the state, then
the LTI claims: version, message type, deployment id, target link, resource link, roles,
context and subject.
"""

from __future__ import annotations

import hmac
import logging
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

import jwt
from sqlalchemy import select, update
from sqlalchemy.orm import Session

from app.core.db import utcnow
from app.core.security import hash_token
from app.lti import claims, platform_keys, platforms
from app.lti.login import LOGIN_TTL
from app.lti.models import LtiLogin, LtiPlatform
from app.lti.refusal import LaunchRefused

log = logging.getLogger(__name__)
LEEWAY = timedelta(seconds=60)
"""Clock difference allowed between the platform and nxtlab for ``exp`` and ``iat``."""
REQUIRED = ["iss", "aud", "exp", "iat", "sub", "nonce"]
CHECK_TOOL_FORM = "Check the tool's registration on nxtlab's LTI page against the LMS's tool form."


@dataclass(frozen=True)
class Launch:
    """A launch that passed every check: its platform and its claims."""

    platform: LtiPlatform
    claims: dict[str, Any]

    @property
    def issuer(self) -> str:
        """The platform's issuer."""
        return self.platform.issuer

    @property
    def deep_linking(self) -> dict[str, Any] | None:
        """The deep-linking settings of a deep-linking request (None for a resource link)."""
        if self.claims[claims.MESSAGE_TYPE] != claims.DEEP_LINKING_REQUEST:
            return None
        settings: dict[str, Any] = self.claims[claims.DEEP_LINKING_SETTINGS]
        return settings

    @property
    def subject(self) -> str:
        """The LMS's id of the user."""
        return str(self.claims["sub"])


def use_login(db: Session, *, state: str) -> LtiLogin:
    """Mark the login of ``state`` used (at most one launch gets it, even in parallel) and
    return it; ``LaunchRefused`` for an unknown, used or expired state. The caller commits
    this at once, before the rest of the launch: a replay is refused even if this launch is."""
    digest = hash_token(state)
    since = utcnow() - LOGIN_TTL
    claimed = db.execute(
        update(LtiLogin)
        .where(
            LtiLogin.state_hash == digest,
            LtiLogin.used_at.is_(None),
            LtiLogin.created_at > since,
        )
        .values(used_at=utcnow())
        .execution_options(synchronize_session=False)
    )
    login = db.scalars(select(LtiLogin).where(LtiLogin.state_hash == digest)).first()
    if claimed.rowcount == 1 and login is not None:  # type: ignore[attr-defined]
        return login
    if login is None:
        raise LaunchRefused(
            "nxtlab did not start this launch (its state is unknown).",
            "Launch the tool again from the LMS. If it keeps happening, check that the LMS's "
            "Redirection URI is nxtlab's launch URL and its Initiate login URL nxtlab's login "
            "URL.",
            detail="unknown state",
        )
    if login.used_at is not None:
        raise LaunchRefused(
            "This launch was already used once; a launch may be used only once.",
            "Launch the tool again from the LMS (reloading or going back does not work).",
            detail=f"state of login {login.id} already used at {login.used_at}",
        )
    raise LaunchRefused(
        "This launch took too long: it expired before it arrived.",
        "Launch the tool again from the LMS.",
        detail=f"login {login.id} started at {login.created_at}",
    )


def check_browser(
    *, state: str, cookie: str | None, others: bool, login: LtiLogin, retry_url: str
) -> None:
    """The browser that posts the launch must be the one that started the login: it carries
    the state in that login's cookie. ``LaunchRefused`` otherwise: another login's cookies
    only (``others``: a launch started elsewhere, e.g. login CSRF), or none at all (a browser
    that blocks the cookies of a site in another's frame: offered a new window)."""
    if cookie is not None and hmac.compare_digest(cookie, state):
        return
    if others:
        raise LaunchRefused(
            "This launch was started in another browser window or by another site.",
            "Launch the tool again from the LMS.",
            detail=f"no state cookie of login {login.id}, only other logins'",
        )
    raise LaunchRefused(
        "Your browser did not send nxtlab's cookie back inside the LMS's page.",
        "Open nxtlab in a new window with the button below. (LMS administrators: configure "
        "the tool to open in a new window, or serve nxtlab over HTTPS.)",
        detail=f"no state cookie for login {login.id}",
        retry_in_window=retry_url,
    )


def verify(db: Session, *, id_token: str, login: LtiLogin) -> Launch:
    """Every check of the id token (see the module); ``LaunchRefused`` at the first failure."""
    platform = db.get(LtiPlatform, login.platform_id)
    if platform is None:
        raise LaunchRefused(
            "This LMS was removed from nxtlab while the launch was on its way.",
            "Register the LMS again on nxtlab's LTI page.",
            detail=f"platform {login.platform_id} is gone",
            status=403,
        )
    header = _header(id_token)
    key = platform_keys.signing_key(platform.jwks_url, header["kid"])
    values = _decode(id_token, key=key, platform=platform)
    _check_azp(values, platform=platform)
    if not hmac.compare_digest(str(values["nonce"]), login.nonce):
        raise LaunchRefused(
            "The LMS's launch does not carry the nonce nxtlab gave it for this login (a replayed "
            "launch).",
            "Launch the tool again from the LMS.",
            detail=f"nonce mismatch for login {login.id}",
        )
    _check_lti_claims(db, values, platform=platform)
    return Launch(platform=platform, claims=values)


def _header(id_token: str) -> dict[str, Any]:
    try:
        header = jwt.get_unverified_header(id_token)
    except jwt.DecodeError as err:
        raise LaunchRefused(
            "The LMS sent a launch that is not a signed JSON Web Token.",
            "Check that the tool is configured as LTI 1.3 (not LTI 1.1) in the LMS.",
            detail=f"id_token header: {err}",
        ) from err
    if header.get("alg") != "RS256":
        raise LaunchRefused(
            "The LMS signed the launch with an algorithm LTI 1.3 does not allow.",
            "LTI 1.3 launches are signed with RS256; check the LMS's LTI 1.3 settings.",
            detail=f"alg {header.get('alg')!r}",
        )
    if not isinstance(header.get("kid"), str) or not header["kid"]:
        raise LaunchRefused(
            "The LMS's launch does not say which of its keys signed it (no key id).",
            "LTI 1.3 requires a 'kid' in the launch's header; check the LMS's LTI 1.3 settings.",
            detail="no kid in the id_token header",
        )
    return header


def _decode(id_token: str, *, key: jwt.PyJWK, platform: LtiPlatform) -> dict[str, Any]:
    try:
        values: dict[str, Any] = jwt.decode(
            id_token,
            key=key,
            algorithms=["RS256"],
            audience=platform.client_id,
            issuer=platform.issuer,
            leeway=LEEWAY,
            options={"require": REQUIRED},
        )
    except jwt.InvalidSignatureError as err:
        raise _refused(
            "The launch's signature does not match the LMS's public key: it was not signed by "
            "this LMS, or changed on the way.",
            f"Check the platform's JWKS URL (Moodle: Public keyset URL). {CHECK_TOOL_FORM}",
            err,
        ) from err
    except jwt.ExpiredSignatureError as err:
        raise _refused(
            "The launch has expired.",
            "Launch the tool again from the LMS; if it keeps happening, the LMS's clock or "
            "nxtlab's is wrong.",
            err,
        ) from err
    except (jwt.ImmatureSignatureError, jwt.InvalidIssuedAtError) as err:
        raise _refused(
            "The launch says it was issued in the future.",
            "The LMS's clock or nxtlab's server's clock is wrong: set both by NTP.",
            err,
        ) from err
    except jwt.InvalidIssuerError as err:
        raise _refused(
            f"The launch comes from another issuer than the LMS registered as {platform.issuer}.",
            f"Set the platform's issuer (Moodle: Platform ID) exactly. {CHECK_TOOL_FORM}",
            err,
        ) from err
    except jwt.InvalidAudienceError as err:
        raise _refused(
            f"The launch is addressed to another client id than {platform.client_id}.",
            f"Set the platform's client id to the one the LMS shows for the tool. "
            f"{CHECK_TOOL_FORM}",
            err,
        ) from err
    except jwt.MissingRequiredClaimError as err:
        raise _refused(
            f"The launch lacks the {err.claim!r} claim LTI 1.3 requires.",
            "Check the LMS's LTI 1.3 settings (and, for 'sub', that it does not launch "
            "anonymously: nxtlab needs to know who the user is).",
            err,
        ) from err
    except jwt.PyJWTError as err:
        raise _refused(
            "The LMS sent a launch nxtlab cannot read.",
            "Check that the tool is configured as LTI 1.3 in the LMS.",
            err,
        ) from err
    return values


def _refused(problem: str, advice: str, err: Exception) -> LaunchRefused:
    return LaunchRefused(problem, advice, detail=f"{type(err).__name__}: {err}")


def _check_azp(values: dict[str, Any], *, platform: LtiPlatform) -> None:
    audience = values["aud"]
    several = isinstance(audience, list) and len(audience) > 1
    azp = values.get("azp")
    if (several and azp is None) or (azp is not None and azp != platform.client_id):
        raise LaunchRefused(
            f"The launch is not authorised for client id {platform.client_id} (its 'azp').",
            f"Set the platform's client id to the one the LMS shows for the tool. "
            f"{CHECK_TOOL_FORM}",
            detail=f"aud {audience!r}, azp {azp!r}",
        )


def _missing(claim: str, why: str) -> LaunchRefused:
    return LaunchRefused(
        f"The launch lacks {why}.",
        "Check the LMS's LTI 1.3 settings; nxtlab is a tool placed in a course, launched by "
        "a resource link.",
        detail=f"claim {claim} missing or malformed",
    )


def _check_lti_claims(db: Session, values: dict[str, Any], *, platform: LtiPlatform) -> None:
    if values.get(claims.VERSION) != claims.LTI_VERSION:
        raise LaunchRefused(
            f"The launch is LTI version {values.get(claims.VERSION)!r}; nxtlab speaks LTI 1.3.0.",
            "Configure the tool as LTI 1.3 in the LMS.",
            detail=f"version {values.get(claims.VERSION)!r}",
        )
    message_type = values.get(claims.MESSAGE_TYPE)
    if message_type not in (claims.RESOURCE_LINK_REQUEST, claims.DEEP_LINKING_REQUEST):
        raise LaunchRefused(
            f"The LMS sent a message nxtlab does not handle ({message_type!r}).",
            "Add nxtlab in the LMS as a resource link (an activity or external tool link), or "
            "pick a lab through its content selection (deep linking).",
            detail=f"message_type {message_type!r}",
        )
    deployment_id = values.get(claims.DEPLOYMENT_ID)
    if not isinstance(deployment_id, str) or not deployment_id:
        raise _missing(claims.DEPLOYMENT_ID, "its deployment id")
    if not platforms.has_deployment(db, platform=platform, deployment_id=deployment_id):
        raise LaunchRefused(
            f"The LMS launched from deployment {deployment_id!r}, which is not registered in "
            "nxtlab.",
            f"Add the deployment id {deployment_id!r} to the platform on nxtlab's LTI page "
            "(Moodle shows it in the tool's details; Canvas in the developer key's deployments).",
            detail=f"deployment {deployment_id!r} not among platform {platform.id}'s",
            status=403,
        )
    if not isinstance(values.get(claims.TARGET_LINK_URI), str):
        raise _missing(claims.TARGET_LINK_URI, "the page to open (its target link URI)")
    if message_type == claims.DEEP_LINKING_REQUEST:
        _check_deep_linking(values)
    else:
        link = values.get(claims.RESOURCE_LINK)
        if not isinstance(link, dict) or not isinstance(link.get("id"), str) or not link["id"]:
            raise _missing(
                claims.RESOURCE_LINK, "the link it was launched from (its resource link)"
            )
    roles = values.get(claims.ROLES)
    if not isinstance(roles, list) or not all(isinstance(r, str) for r in roles):
        raise _missing(claims.ROLES, "the user's roles")
    context = values.get(claims.CONTEXT)
    if not isinstance(context, dict) or not isinstance(context.get("id"), str) or not context["id"]:
        raise _missing(claims.CONTEXT, "the course it was launched from (its context)")
    if not isinstance(values["sub"], str) or not values["sub"]:
        raise _missing("sub", "the user's id (sub)")


def _check_deep_linking(values: dict[str, Any]) -> None:
    settings = values.get(claims.DEEP_LINKING_SETTINGS)
    if not isinstance(settings, dict) or not isinstance(settings.get("deep_link_return_url"), str):
        raise _missing(claims.DEEP_LINKING_SETTINGS, "where to send the chosen lab back to")
    accepted = settings.get("accept_types")
    if not isinstance(accepted, list) or "ltiResourceLink" not in accepted:
        raise LaunchRefused(
            "The LMS's content selection does not accept links (ltiResourceLink), and a lab is "
            "one.",
            "Add nxtlab through the LMS's content selection for external tool links (Moodle: "
            "Select content; Canvas: the Link Selection placement).",
            detail=f"accept_types {accepted!r}",
        )
