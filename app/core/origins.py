"""Websocket handshakes from other sites' pages are refused (cross-site websocket hijacking).

A browser sends the lab's session cookie with any page's websocket handshake, whatever site the
page came from, and the same-origin policy does not apply to websockets: only the ``Origin``
header tells the lab's own pages from another site's. ``WebSocketOriginCheck`` closes (HTTP 403)
every handshake whose ``Origin`` is neither the server's own host nor listed in
``NXTLAB_ALLOWED_ORIGINS``, before any endpoint runs. Handshakes without ``Origin`` (scripts,
the station agents) are not a browser's and pass; they authenticate with tokens or cookies they
hold themselves.
"""

from __future__ import annotations

from urllib.parse import urlsplit

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send
from starlette.websockets import WebSocketClose

CLOSE_POLICY = 1008


def parse_origins(text: str) -> set[str]:
    """The origins of a comma-separated list (``NXTLAB_ALLOWED_ORIGINS``), normalized."""
    return {normalized(o) for o in text.split(",") if o.strip()}


def normalized(origin: str) -> str:
    """``origin`` as browsers send it: lower case, no trailing slash."""
    return origin.strip().rstrip("/").lower()


def is_own_origin(origin: str, host: str) -> bool:
    """True when ``origin`` names the host the client connected to (``Host``, with its port).

    The scheme is not compared: behind a TLS proxy the server sees ``ws`` where the page was
    ``https``, and nobody else serves pages from this host and port.
    """
    parts = urlsplit(normalized(origin))
    return parts.scheme in {"http", "https"} and bool(host) and parts.netloc == host.lower()


class WebSocketOriginCheck:
    """Refuse (close 1008 before accepting: HTTP 403) websocket handshakes of foreign pages."""

    def __init__(self, app: ASGIApp, *, allowed_origins: str = "") -> None:
        self.app = app
        self.allowed = parse_origins(allowed_origins)

    def allows(self, origin: str | None, host: str) -> bool:
        """Whether a handshake with ``origin`` (None: no header) to ``host`` may proceed."""
        if origin is None:
            return True
        return normalized(origin) in self.allowed or is_own_origin(origin, host)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "websocket":
            headers = Headers(scope=scope)
            if not self.allows(headers.get("origin"), headers.get("host", "")):
                refuse = WebSocketClose(code=CLOSE_POLICY, reason="foreign origin")
                await refuse(scope, receive, send)
                return
        await self.app(scope, receive, send)
