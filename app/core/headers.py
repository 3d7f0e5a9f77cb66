"""Security headers on every HTTP response: a strict Content-Security-Policy and its friends.

The pages load scripts, styles and images from this server only, open websockets to this host
only and may not be framed. Their one inline script, the base template's import map, carries
the per-response nonce ``request.state.csp_nonce``. A response that already has a
Content-Security-Policy (the API documentation's, see ``app.core.api_docs``) keeps it. Behind
HTTPS (``NXTLAB_SECURE_COOKIES=true``) every response also carries Strict-Transport-Security, so
a browser that has visited once never again sends a session cookie over plain HTTP.
"""

from __future__ import annotations

import re
import secrets

from starlette.datastructures import Headers, MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

NONCE_KEY = "csp_nonce"
HOST = re.compile(r"[A-Za-z0-9.\-]+(:\d{1,5})?|\[[0-9A-Fa-f:.]+\](:\d{1,5})?")
FIXED_HEADERS = {
    "X-Frame-Options": "DENY",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "same-origin",
}
HSTS = "max-age=31536000"  # one year; not includeSubDomains: the lab does not own its domain


def content_security_policy(*, nonce: str, host: str, inline_styles: bool = False) -> str:
    """The policy of a response to a request for ``host`` (its ``Host`` header).

    ``inline_styles`` lets a page's scripts add ``<style>`` elements (ReDoc's styled-components
    do); scripts stay restricted to this server and the nonce either way.
    """
    sockets = f" ws://{host} wss://{host}" if HOST.fullmatch(host) else ""
    directives = {
        "default-src": "'self'",
        "script-src": f"'self' 'nonce-{nonce}'",
        "style-src": "'self' 'unsafe-inline'" if inline_styles else f"'self' 'nonce-{nonce}'",
        "img-src": "'self' data: blob:",
        "font-src": "'self'",
        "connect-src": f"'self'{sockets}",
        "worker-src": "'self' blob:",
        "object-src": "'none'",
        "base-uri": "'self'",
        "form-action": "'self'",
        "frame-ancestors": "'none'",
    }
    return "; ".join(f"{name} {value}" for name, value in directives.items())


def csp_nonce(scope: Scope) -> str:
    """The nonce of this request's policy (set by ``SecurityHeaders``)."""
    nonce: str = scope.setdefault("state", {}).setdefault(NONCE_KEY, secrets.token_urlsafe(18))
    return nonce


class SecurityHeaders:
    """Add the policy and the fixed security headers to every HTTP response (and HSTS when
    ``https_only``: the server is reached over HTTPS only)."""

    def __init__(self, app: ASGIApp, *, https_only: bool = False) -> None:
        self.app = app
        self.fixed = {
            **FIXED_HEADERS,
            **({"Strict-Transport-Security": HSTS} if https_only else {}),
        }

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        nonce = csp_nonce(scope)
        host = Headers(scope=scope).get("host", "")

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                policy = content_security_policy(nonce=nonce, host=host)
                headers.setdefault("Content-Security-Policy", policy)
                for name, value in self.fixed.items():
                    headers.setdefault(name, value)
            await send(message)

        await self.app(scope, receive, send_with_headers)
