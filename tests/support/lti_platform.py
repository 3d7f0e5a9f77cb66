"""A test LMS: the platform's side of LTI 1.3 over real HTTP.

It has RSA keys of its own and serves their JWKS, and an OIDC authorization endpoint that
checks the tool's authentication request as an LMS does (client id, registered redirect URI,
response type, scope, prompt, state and nonce present, a known login hint) and answers with the
auto-submitting form of a signed id token. What a test changes in the next id token (a claim, a
missing claim, the signing key, the key id) is set on :attr:`TestPlatform.forge`; everything
the endpoints received is recorded in :attr:`TestPlatform.received`.
"""

from __future__ import annotations

import html
import json
import re
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any
from urllib.parse import parse_qs, urlencode, urlsplit

import jwt
from cryptography.hazmat.primitives.asymmetric import rsa
from jwt.algorithms import RSAAlgorithm

from tests.support.live import free_port
from tests.support.lti_services import (
    AGS,
    AGS_LINEITEM_SCOPE,
    AGS_SCORE_SCOPE,
    NRPS,
    PlatformServices,
)

LTI = "https://purl.imsglobal.org/spec/lti/claim/"
DEEP_LINKING_SETTINGS = "https://purl.imsglobal.org/spec/lti-dl/claim/deep_linking_settings"
MEMBERSHIP = "http://purl.imsglobal.org/vocab/lis/v2/membership#"
ROLES = {
    "learner": [MEMBERSHIP + "Learner"],
    "instructor": [MEMBERSHIP + "Instructor"],
    "assistant": [
        MEMBERSHIP + "Instructor",
        "http://purl.imsglobal.org/vocab/lis/v2/membership/Instructor#TeachingAssistant",
    ],
}
FORM_FIELD = re.compile(r'name="(\w+)" value="([^"]*)"')
FORM_ACTION = re.compile(r'<form[^>]* action="([^"]+)"')


@dataclass
class SigningKey:
    """An RSA key of the platform's and its key id."""

    kid: str
    private: rsa.RSAPrivateKey = field(
        default_factory=lambda: rsa.generate_private_key(public_exponent=65537, key_size=2048)
    )

    def jwk(self) -> dict[str, Any]:
        """The public half as a JWK."""
        values: dict[str, Any] = json.loads(RSAAlgorithm.to_jwk(self.private.public_key()))
        return {**values, "kid": self.kid, "alg": "RS256", "use": "sig"}


@dataclass
class LmsUser:
    """A user of the test LMS, in its one course."""

    sub: str
    name: str
    email: str
    roles: list[str]


@dataclass
class Forgery:
    """What the next id token gets wrong: claims replaced (``claims``), claims left out
    (``drop``), another key (``key``) or key id (``kid``), another header (``headers``)."""

    claims: dict[str, Any] = field(default_factory=dict)
    drop: tuple[str, ...] = ()
    key: SigningKey | None = None
    kid: str | None = None
    headers: dict[str, Any] = field(default_factory=dict)


@dataclass
class Authorization:
    """The platform's answer to an authentication request: the form it posts to the tool."""

    action: str
    id_token: str
    state: str

    @property
    def form(self) -> dict[str, str]:
        """The form fields, as the browser posts them."""
        return {"id_token": self.id_token, "state": self.state}

    def claims(self) -> dict[str, Any]:
        """The id token's claims (unverified: the test signed them)."""
        values: dict[str, Any] = jwt.decode(self.id_token, options={"verify_signature": False})
        return values


class TestPlatform(PlatformServices):
    """The test LMS (see the module), serving at :attr:`base_url` while running."""

    __test__ = False  # not a test class, whatever its name

    def __init__(self, *, tool_redirect_url: str, tool_url: str) -> None:
        self.port = free_port()
        self.base_url = f"http://127.0.0.1:{self.port}"
        self.issuer = self.base_url
        self.client_id = "nxtlab-client-" + uuid.uuid4().hex[:8]
        self.deployment_id = "deployment-1"
        self.tool_redirect_url = tool_redirect_url
        self.tool_url = tool_url
        self.key = SigningKey(kid="platform-key-1")
        self.users: dict[str, LmsUser] = {}
        self.context = {"id": "course-42", "label": "CTRL301", "title": "Control Engineering 3"}
        self.forge: Forgery | None = None
        self.tool_jwks: dict[str, Any] = {"keys": []}
        """The tool's key set, for checking its deep-linking responses (the test sets it)."""
        self.deep_links: list[dict[str, Any]] = []
        self.access_tokens: dict[str, str] = {}
        """Access tokens the token endpoint issued, with their scopes."""
        self.down = False
        """True: the services (token, memberships) answer 503, as an LMS being upgraded."""
        self.statuses: dict[str, str] = {}
        """Members' NRPS status other than Active, by login hint."""
        self.page_size = 2
        self.line_items: list[dict[str, Any]] = []
        """The course's gradebook columns, as the tool made them."""
        self.scores: list[tuple[str, dict[str, Any]]] = []
        """Every score the tool posted: its line item's URL and the score."""
        """The verified claims of every deep-linking response the tool's browser posted."""
        self.received: list[tuple[str, str, dict[str, list[str]]]] = []
        self._server = ThreadingHTTPServer(("127.0.0.1", self.port), self._handler())
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    # --- what the tool's staff type into nxtlab ---------------------------------------------
    def registration(self, **changes: Any) -> dict[str, Any]:
        """The body of ``POST /api/v1/lti/platforms`` for this platform."""
        return {
            "name": "Test LMS",
            "issuer": self.issuer,
            "client_id": self.client_id,
            "auth_login_url": f"{self.base_url}/auth",
            "auth_token_url": f"{self.base_url}/token",
            "jwks_url": f"{self.base_url}/jwks",
            "deployment_ids": [self.deployment_id],
            **changes,
        }

    def add_user(self, login_hint: str, *, role: str, name: str = "", email: str = "") -> LmsUser:
        """A user of the course as ``role`` (learner, instructor, assistant)."""
        user = LmsUser(
            sub=f"sub-{login_hint}",
            name=name or login_hint.title(),
            email=email or f"{login_hint}@uni.example.edu",
            roles=ROLES[role],
        )
        self.users[login_hint] = user
        return user

    def initiation(
        self, login_hint: str, target: str = "", *, deep_linking: bool = False
    ) -> dict[str, str]:
        """The parameters of a third-party login initiation for ``login_hint`` (from a link,
        or from the course editor's content selection: ``deep_linking``)."""
        return {
            "iss": self.issuer,
            "login_hint": login_hint,
            "target_link_uri": target or self.tool_url,
            "lti_message_hint": f"{'deep-link' if deep_linking else 'link-1'}:{login_hint}",
            "client_id": self.client_id,
            "lti_deployment_id": self.deployment_id,
        }

    # --- the id token --------------------------------------------------------------------
    def claims_for(self, user: LmsUser, *, nonce: str, target: str) -> dict[str, Any]:
        """The claims of a correct resource-link launch of ``user``."""
        now = int(time.time())
        return {
            "iss": self.issuer,
            "aud": self.client_id,
            "azp": self.client_id,
            "sub": user.sub,
            "exp": now + 300,
            "iat": now,
            "nonce": nonce,
            "name": user.name,
            "email": user.email,
            LTI + "message_type": "LtiResourceLinkRequest",
            LTI + "version": "1.3.0",
            LTI + "deployment_id": self.deployment_id,
            LTI + "target_link_uri": target,
            LTI + "resource_link": {"id": "link-1", "title": "Lab 1"},
            LTI + "roles": user.roles,
            LTI + "context": dict(self.context),
            LTI + "launch_presentation": {"return_url": f"{self.base_url}/course/42"},
            AGS: {
                "scope": [AGS_LINEITEM_SCOPE, AGS_SCORE_SCOPE],
                "lineitems": f"{self.base_url}/lineitems",
            },
            NRPS: {
                "context_memberships_url": f"{self.base_url}/memberships",
                "service_versions": ["2.0"],
            },
        }

    def sign(self, claims: dict[str, Any], forgery: Forgery | None = None) -> str:
        """``claims`` as an id token, signed with the platform's key (or as ``forgery`` says)."""
        forgery = forgery or Forgery()
        values = {k: v for k, v in {**claims, **forgery.claims}.items() if k not in forgery.drop}
        key = forgery.key or self.key
        headers = {"kid": forgery.kid or key.kid, **forgery.headers}
        return jwt.encode(values, key.private, algorithm="RS256", headers=headers)

    # --- HTTP ----------------------------------------------------------------------------
    def _handler(self) -> type[BaseHTTPRequestHandler]:
        platform = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, format: str, *args: Any) -> None:
                """Quiet: the test reads :attr:`TestPlatform.received` instead."""

            def do_GET(self) -> None:
                parts = urlsplit(self.path)
                query = parse_qs(parts.query)
                platform.received.append(("GET", parts.path, query))
                routes: dict[str, Callable[[dict[str, list[str]]], tuple[int, str, str]]] = {
                    "/jwks": platform._jwks,
                    "/auth": platform._authorize,
                    "/memberships": lambda q: platform._memberships(q, dict(self.headers)),
                    "/lineitems": lambda q: platform._line_items(q, dict(self.headers)),
                    "/lms": platform._course_page,
                }
                route = routes.get(parts.path)
                status, kind, body = route(query) if route else (404, "text/plain", "no such page")
                data = body.encode()
                self.send_response(status)
                self.send_header("Content-Type", kind)
                if parts.path == "/memberships" and status == 200:
                    page = int(query.get("page", ["1"])[0])
                    if page * platform.page_size < len(platform.users):
                        link = f"<{platform.base_url}/memberships?page={page + 1}>"
                        self.send_header("Link", f'{link}; rel="next"')
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

            def do_POST(self) -> None:
                length = int(self.headers.get("Content-Length", "0"))
                form_raw = self.rfile.read(length).decode()
                form = parse_qs(form_raw)
                platform.received.append(("POST", self.path, form))
                if self.path == "/token":
                    status, body = platform._token(form)
                elif self.path.startswith("/lineitems"):
                    status, body = platform._ags_post(self.path, form_raw, dict(self.headers))
                else:
                    status, body = platform._deep_link_return(self.path, form)
                data = body.encode()
                self.send_response(status)
                kind = "text/plain" if self.path == "/deep-link-return" else "application/json"
                self.send_header("Content-Type", kind)
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        return Handler

    def _deep_link_return(self, path: str, form: dict[str, list[str]]) -> tuple[int, str]:
        """The deep-linking return URL: the tool's response, verified as an LMS does (the
        tool's key by its kid, issuer = our client id, audience = our issuer)."""
        if path != "/deep-link-return" or "JWT" not in form:
            return 400, "no JWT"
        try:
            values = self._verify_tool_jwt(
                form["JWT"][0], audience=self.issuer, issuer=self.client_id
            )
        except jwt.PyJWTError as err:
            return 400, f"refused: {err}"
        if "nonce" not in values:
            return 400, "no nonce"
        self.deep_links.append(values)
        return 200, "link added"

    def _course_page(self, query: dict[str, list[str]]) -> tuple[int, str, str]:
        """The LMS's course page: the tool's link launched in a frame, as Moodle and Canvas
        embed it (``?login_hint=…``)."""
        hint = query.get("login_hint", [""])[0]
        login = self.tool_redirect_url.removesuffix("/launch") + "/login"
        src = f"{login}?{urlencode(self.initiation(hint))}"
        page = (
            "<!doctype html><title>Control Engineering 3 · Test LMS</title>"
            "<h1>Control Engineering 3</h1>"
            f'<iframe title="nxtlab" src="{html.escape(src)}" width="1000" height="700"></iframe>'
        )
        return 200, "text/html", page

    def _jwks(self, _query: dict[str, list[str]]) -> tuple[int, str, str]:
        return 200, "application/json", json.dumps({"keys": [self.key.jwk()]})

    def _authorize(self, query: dict[str, list[str]]) -> tuple[int, str, str]:
        """The OIDC authorization endpoint (response_mode form_post)."""
        one = {k: v[0] for k, v in query.items()}
        expected = {
            "scope": "openid",
            "response_type": "id_token",
            "response_mode": "form_post",
            "prompt": "none",
            "client_id": self.client_id,
            "redirect_uri": self.tool_redirect_url,
        }
        wrong = [k for k, v in expected.items() if one.get(k) != v]
        wrong += [k for k in ("state", "nonce", "login_hint") if not one.get(k)]
        user = self.users.get(one.get("login_hint", ""))
        if wrong or user is None:
            return 400, "text/plain", f"bad authentication request: {wrong or 'login_hint'}"
        claims = self.claims_for(user, nonce=one["nonce"], target=self.tool_url)
        if one.get("lti_message_hint", "").startswith("deep-link:"):
            del claims[LTI + "resource_link"]
            claims[LTI + "message_type"] = "LtiDeepLinkingRequest"
            claims[DEEP_LINKING_SETTINGS] = {
                "deep_link_return_url": f"{self.base_url}/deep-link-return",
                "accept_types": ["ltiResourceLink"],
                "accept_presentation_document_targets": ["iframe", "window"],
                "data": "opaque-data-42",
            }
        token = self.sign(claims, self.forge)
        fields = {"id_token": token, "state": one["state"]}
        inputs = "".join(
            f'<input type="hidden" name="{k}" value="{html.escape(v)}">' for k, v in fields.items()
        )
        page = (
            f'<form method="post" action="{html.escape(one["redirect_uri"])}">{inputs}</form>'
            "<script>document.forms[0].submit()</script>"
        )
        return 200, "text/html", page

    @staticmethod
    def parse_form(page: str) -> Authorization:
        """The tool-bound form of an authorization answer."""
        action = FORM_ACTION.search(page)
        values = dict(FORM_FIELD.findall(page))
        assert action is not None and "id_token" in values, page
        return Authorization(html.unescape(action.group(1)), values["id_token"], values["state"])

    @contextmanager
    def running(self) -> Iterator[TestPlatform]:
        """Serve until the block ends."""
        self._thread.start()
        try:
            yield self
        finally:
            self._server.shutdown()
            self._server.server_close()
            self._thread.join(timeout=10)
