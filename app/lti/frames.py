"""Inside the LMS's frame: after a launch, the browser session may be framed by its LMS and its
cookie sent in that frame.

A launch records the LMS's origins in the session (``lti_frame``). For such a session's
responses this middleware (outside ``SecurityHeaders`` and the session middleware) widens
``frame-ancestors 'none'`` to those origins, drops ``X-Frame-Options: DENY``, and, behind HTTPS,
sends the session cookie as ``SameSite=None; Secure; Partitioned`` (the browser would not send
a ``Lax`` one in another site's frame). Every other session keeps the strict defaults.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from urllib.parse import urlsplit

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

SESSION_KEY = "lti_frame"
SESSION_COOKIE = "nxtlab_session"
_ORIGIN = re.compile(r"https?://[A-Za-z0-9.\-]+(:\d{1,5})?")
PARTITIONED = "; partitioned"
"""CHIPS: a browser that blocks third-party cookies still keeps one for the tool in this LMS's
frame (a jar of that LMS's own)."""
_LAX = re.compile(r";\s*samesite=lax", re.IGNORECASE)


def frame_origins(urls: Iterable[str]) -> list[str]:
    """The distinct origins (``scheme://host[:port]``) of ``urls``, in order; others dropped."""
    origins: dict[str, None] = {}
    for url in urls:
        parts = urlsplit(url)
        origin = f"{parts.scheme}://{parts.netloc}"
        if _ORIGIN.fullmatch(origin):
            origins[origin] = None
    return list(origins)


class LtiFrames:
    """See the module; ``https_only`` as the session cookie's (``NXTLAB_SECURE_COOKIES``)."""

    def __init__(self, app: ASGIApp, *, https_only: bool) -> None:
        self.app = app
        self.https_only = https_only

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return

        async def send_framed(message: Message) -> None:
            origins = scope.get("session", {}).get(SESSION_KEY)
            if message["type"] == "http.response.start" and isinstance(origins, list) and origins:
                self._widen(MutableHeaders(scope=message), [str(o) for o in origins])
            await send(message)

        await self.app(scope, receive, send_framed)

    def _widen(self, headers: MutableHeaders, origins: list[str]) -> None:
        allowed = " ".join(o for o in origins if _ORIGIN.fullmatch(o))
        policy = headers.get("Content-Security-Policy")
        if policy and allowed:
            headers["Content-Security-Policy"] = policy.replace(
                "frame-ancestors 'none'", f"frame-ancestors 'self' {allowed}"
            )
            if "X-Frame-Options" in headers:
                del headers["X-Frame-Options"]
        if not self.https_only:
            return  # SameSite=None needs Secure: over plain HTTP the new window is the way
        cookies = headers.getlist("Set-Cookie")
        if not any(c.startswith(f"{SESSION_COOKIE}=") for c in cookies):
            return
        del headers["Set-Cookie"]
        for cookie in cookies:
            if cookie.startswith(f"{SESSION_COOKIE}="):
                cookie = _LAX.sub("; samesite=none", cookie) + PARTITIONED
            headers.append("Set-Cookie", cookie)
