"""The test LMS's LTI Advantage services (a mixin of :class:`TestPlatform`): the
client-credentials token endpoint (it checks the tool's signed assertion against the tool's
key set), names and roles (paged), line items and scores. Each records what it receives and
answers 503 while the platform is ``down``."""

from __future__ import annotations

import json
import uuid
from typing import Any

import jwt

NRPS = "https://purl.imsglobal.org/spec/lti-nrps/claim/namesroleservice"
NRPS_SCOPE = "https://purl.imsglobal.org/spec/lti-nrps/scope/contextmembership.readonly"
NRPS_MEDIA_TYPE = "application/vnd.ims.lti-nrps.v2.membershipcontainer+json"
AGS = "https://purl.imsglobal.org/spec/lti-ags/claim/endpoint"
AGS_LINEITEM_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/lineitem"
AGS_SCORE_SCOPE = "https://purl.imsglobal.org/spec/lti-ags/scope/score"


class PlatformServices:
    """The services; the platform sets the attributes below."""

    base_url: str
    client_id: str
    context: dict[str, str]
    users: dict[str, Any]
    tool_jwks: dict[str, Any]
    access_tokens: dict[str, str]
    down: bool
    statuses: dict[str, str]
    page_size: int
    line_items: list[dict[str, Any]]
    scores: list[tuple[str, dict[str, Any]]]

    def _verify_tool_jwt(self, token: str, *, audience: str, issuer: str) -> dict[str, Any]:
        """Claims of a JWT the tool signed, checked against its published key set."""
        kid = jwt.get_unverified_header(token).get("kid")
        jwks = [k for k in self.tool_jwks["keys"] if k["kid"] == kid]
        if not jwks:
            raise jwt.InvalidKeyError(f"unknown tool key {kid!r}")
        values: dict[str, Any] = jwt.decode(
            token,
            jwt.PyJWK(jwks[0]),
            algorithms=["RS256"],
            audience=audience,
            issuer=issuer,
            options={"require": ["exp", "iat"]},
        )
        return values

    def _token(self, form: dict[str, list[str]]) -> tuple[int, str]:
        """The client-credentials token endpoint (RFC 7523 client assertion)."""
        if self.down:
            return 503, json.dumps({"error": "temporarily_unavailable"})
        one = {k: v[0] for k, v in form.items()}
        if one.get("grant_type") != "client_credentials" or one.get("client_assertion_type") != (
            "urn:ietf:params:oauth:client-assertion-type:jwt-bearer"
        ):
            return 400, json.dumps({"error": "unsupported_grant_type"})
        try:
            values = self._verify_tool_jwt(
                one.get("client_assertion", ""),
                audience=f"{self.base_url}/token",
                issuer=self.client_id,
            )
        except jwt.PyJWTError as err:
            return 401, json.dumps({"error": "invalid_client", "error_description": str(err)})
        if values.get("sub") != self.client_id or "jti" not in values:
            return 401, json.dumps({"error": "invalid_client"})
        token = uuid.uuid4().hex
        self.access_tokens[token] = one.get("scope", "")
        reply = {"access_token": token, "token_type": "Bearer", "expires_in": 3600}
        return 200, json.dumps({**reply, "scope": one.get("scope", "")})

    def _authorized(self, headers: dict[str, str], scope: str) -> bool:
        bearer = headers.get("Authorization", "").removeprefix("Bearer ")
        return scope in self.access_tokens.get(bearer, "").split()

    def _line_items(
        self, query: dict[str, list[str]], headers: dict[str, str]
    ) -> tuple[int, str, str]:
        """The line items service: the course's columns (``resource_id`` filters)."""
        if self.down:
            return 503, "text/plain", "down for maintenance"
        if not self._authorized(headers, AGS_LINEITEM_SCOPE):
            return 401, "text/plain", "no valid access token for the line items scope"
        wanted = query.get("resource_id", [None])[0]
        found = [i for i in self.line_items if wanted is None or i["resourceId"] == wanted]
        return 200, "application/vnd.ims.lis.v2.lineitemcontainer+json", json.dumps(found)

    def _ags_post(self, path: str, body: str, headers: dict[str, str]) -> tuple[int, str]:
        """A new line item (``/lineitems``) or a score (``/lineitems/N/scores``)."""
        if self.down:
            return 503, json.dumps({"error": "down for maintenance"})
        kind = headers.get("Content-Type", "")
        if path == "/lineitems":
            if not self._authorized(headers, AGS_LINEITEM_SCOPE):
                return 401, json.dumps({"error": "line item scope"})
            if kind != "application/vnd.ims.lis.v2.lineitem+json":
                return 415, json.dumps({"error": kind})
            item = {
                **json.loads(body),
                "id": f"{self.base_url}/lineitems/{len(self.line_items) + 1}",
            }
            self.line_items.append(item)
            return 201, json.dumps(item)
        if not self._authorized(headers, AGS_SCORE_SCOPE):
            return 401, json.dumps({"error": "score scope"})
        if kind != "application/vnd.ims.lis.v1.score+json" or not path.endswith("/scores"):
            return 415, json.dumps({"error": kind})
        self.scores.append((f"{self.base_url}{path.removesuffix('/scores')}", json.loads(body)))
        return 200, json.dumps({})

    def _memberships(
        self, query: dict[str, list[str]], headers: dict[str, str]
    ) -> tuple[int, str, str]:
        """The names-and-roles service of the one course, ``page_size`` members a page."""
        if self.down:
            return 503, "text/plain", "down for maintenance"
        bearer = headers.get("Authorization", "").removeprefix("Bearer ")
        if NRPS_SCOPE not in self.access_tokens.get(bearer, "").split():
            return 401, "text/plain", "no valid access token for the memberships scope"
        if headers.get("Accept") != NRPS_MEDIA_TYPE:
            return 406, "text/plain", f"Accept {NRPS_MEDIA_TYPE}"
        page = int(query.get("page", ["1"])[0])
        everyone = [
            {
                "status": self.statuses.get(hint, "Active"),
                "name": user.name,
                "email": user.email,
                "user_id": user.sub,
                "roles": user.roles,
            }
            for hint, user in self.users.items()
        ]
        members = everyone[(page - 1) * self.page_size : page * self.page_size]
        body = {"id": f"{self.base_url}/memberships", "context": self.context, "members": members}
        return 200, NRPS_MEDIA_TYPE, json.dumps(body)
