"""Request-body size caps, enforced before anything reads, parses or authenticates a request.

``BodySizeLimit`` is the outermost pure-ASGI layer: a declared ``Content-Length`` over the
route's cap is answered 413 at once; a streamed (chunked) body is counted as it arrives and
refused as soon as it passes the cap, the application then seeing a client that went away. So
an anonymous client can make the server hold at most one cap's worth of a body, never 50 MB.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from dataclasses import dataclass

from starlette.types import ASGIApp, Message, Receive, Scope, Send

DEFAULT_MAX_BODY_BYTES = 1024 * 1024


@dataclass(frozen=True)
class BodyCap:
    """Requests whose path matches ``path`` (a regular expression, matched in full) may carry
    bodies of at most ``max_bytes``."""

    path: str
    max_bytes: int


class BodySizeLimit:
    """Answer 413 (JSON naming the limit) to any HTTP request whose body exceeds its cap."""

    def __init__(
        self, app: ASGIApp, *, default_bytes: int = DEFAULT_MAX_BODY_BYTES, caps: Sequence[BodyCap]
    ) -> None:
        self.app = app
        self.default_bytes = default_bytes
        self.caps = [(re.compile(cap.path), cap.max_bytes) for cap in caps]

    def max_bytes_for(self, path: str) -> int:
        """The cap for a request to ``path`` [bytes]."""
        return next((n for rx, n in self.caps if rx.fullmatch(path)), self.default_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_bytes_for(scope["path"])
        declared = _content_length(scope)
        if declared is not None and declared > limit:
            await _refuse(send, limit)
            return
        guard = _Guard(limit, receive, send)
        await self.app(scope, guard.receive, guard.send)


class _Guard:
    """One request: counts its body bytes; past the cap, answers 413 and hides the app's reply."""

    def __init__(self, limit: int, receive: Receive, send: Send) -> None:
        self.limit, self._receive, self._send = limit, receive, send
        self.received = 0
        self.started = self.refused = False

    async def receive(self) -> Message:
        if self.refused:
            return {"type": "http.disconnect"}
        message = await self._receive()
        if message["type"] == "http.request":
            self.received += len(message.get("body", b""))
            if self.received > self.limit:
                self.refused = True
                if not self.started:
                    await _refuse(self._send, self.limit)
                return {"type": "http.disconnect"}
        return message

    async def send(self, message: Message) -> None:
        if self.refused:
            return
        self.started = self.started or message["type"] == "http.response.start"
        await self._send(message)


def _content_length(scope: Scope) -> int | None:
    for name, value in scope["headers"]:
        if name == b"content-length" and value.isdigit():
            return int(value)
    return None


async def _refuse(send: Send, limit: int) -> None:
    body = json.dumps(
        {
            "detail": f"the request body is larger than {limit} bytes",
            "code": "body_too_large",
            "max_bytes": limit,
        }
    ).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", b"%d" % len(body))]
    await send({"type": "http.response.start", "status": 413, "headers": headers})
    await send({"type": "http.response.body", "body": body})
