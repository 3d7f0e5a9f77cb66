"""uvicorn's sans-I/O websocket protocol plus a pre-framed send for the live fan-out.

A server→client websocket message is unmasked, so one live frame has the same bytes on the wire
for every viewer. The hub frames it once (``prepare``) and writes those bytes straight to each
viewer's transport through the ``nxtlab.prepared_send`` ASGI extension this protocol adds,
skipping per-viewer framing, the ASGI send layers and a task wake-up per frame. A viewer whose
transport is paused (its buffer above the high-water mark) falls back to its bounded
drop-oldest queue, drained through ordinary ASGI sends.

Run uvicorn with ``ws=PROTOCOL`` (``"app.realtime.wsproto:PreparedSendProtocol"``) and
per-message deflate off; without the extension (another server, the test client) the hub uses
ASGI sends only.
"""

from __future__ import annotations

import struct
from typing import Any

from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol

EXTENSION = "nxtlab.prepared_send"
PROTOCOL = "app.realtime.wsproto:PreparedSendProtocol"
PAUSE_AT = 8


_FIN_TEXT, _FIN_BINARY = 0x81, 0x82  # FIN bit + opcode (RFC 6455 §5.2)
_SHORT = struct.Struct("!BB").pack
_MEDIUM = struct.Struct("!BBH").pack
_LONG = struct.Struct("!BBQ").pack


def prepare(payload: bytes | str) -> bytes:
    """The wire bytes of one unfragmented, unmasked, uncompressed server→client message.

    The header is packed here (RFC 6455 §5.2: FIN + opcode, then the 7-bit, 16-bit or 64-bit
    length): the same bytes as ``websockets.frames.Frame(...).serialize(mask=False)``, about
    8× cheaper, since this runs once per live frame."""
    if isinstance(payload, str):
        first, data = _FIN_TEXT, payload.encode()
    else:
        first, data = _FIN_BINARY, payload
    n = len(data)
    if n < 126:
        return _SHORT(first, n) + data
    if n < 65536:
        return _MEDIUM(first, 126, n) + data
    return _LONG(first, 127, n) + data


class PreparedWriter:
    """Writes pre-framed messages to one connection while it is open and not backed up."""

    def __init__(self, protocol: WebSocketsSansIOProtocol) -> None:
        self._protocol = protocol
        self._plain = False
        """Handshake done without an extension: fixed for the connection once True."""

    def ready(self) -> bool:
        """True when a write goes straight out: open, handshake done, transport not paused.

        Never with a negotiated extension (per-message deflate): prepared frames are plain.
        """
        p = self._protocol
        if not self._plain:
            if not p.handshake_complete or p.conn.extensions:
                return False
            self._plain = True
        return (
            p.writable.is_set()
            and not p.close_sent
            and not p.disconnected
            and not p.transport.is_closing()
        )

    def write(self, wire: bytes) -> bool:
        """Write ``wire`` (from ``prepare``) if ``ready()``; False when it was not written."""
        if not self.ready():
            return False
        self._protocol.transport.write(wire)
        return True


class PreparedSendProtocol(WebSocketsSansIOProtocol):
    """``WebSocketsSansIOProtocol`` that offers ``PreparedWriter`` as an ASGI extension."""

    def send_receive_event_to_app(self) -> None:
        """Queue a received message for the app, pausing reads only once it falls behind.

        The parent pauses the transport after every message and resumes it on the app's next
        ``receive()``: two ``epoll_ctl`` calls per agent frame. Here reading pauses only when
        ``PAUSE_AT`` messages are waiting, which still bounds what a fast sender can queue.
        """
        if self.read_paused or self.queue.qsize() + 1 >= PAUSE_AT:
            super().send_receive_event_to_app()
            return
        self.read_paused = True  # so the parent does not pause; the transport keeps reading
        try:
            super().send_receive_event_to_app()
        finally:
            self.read_paused = False

    def handle_connect(self, event: Any) -> None:
        """Handle the handshake request as usual, then add the extension to the scope."""
        super().handle_connect(event)
        self.scope["extensions"][EXTENSION] = PreparedWriter(self)  # type: ignore[assignment]
