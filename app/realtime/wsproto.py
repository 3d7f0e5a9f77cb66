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

from typing import Any

from uvicorn.protocols.websockets.websockets_sansio_impl import WebSocketsSansIOProtocol
from websockets.frames import Frame, Opcode

EXTENSION = "nxtlab.prepared_send"
PROTOCOL = "app.realtime.wsproto:PreparedSendProtocol"
PAUSE_AT = 8


def prepare(payload: bytes | str) -> bytes:
    """The wire bytes of one unfragmented, unmasked, uncompressed server→client message."""
    if isinstance(payload, str):
        return Frame(Opcode.TEXT, payload.encode()).serialize(mask=False)
    return Frame(Opcode.BINARY, payload).serialize(mask=False)


class PreparedWriter:
    """Writes pre-framed messages to one connection while it is open and not backed up."""

    def __init__(self, protocol: WebSocketsSansIOProtocol) -> None:
        self._protocol = protocol

    def ready(self) -> bool:
        """True when a write goes straight out: open, handshake done, transport not paused.

        Never with a negotiated extension (per-message deflate): prepared frames are plain.
        """
        p = self._protocol
        return (
            p.handshake_complete
            and not p.conn.extensions
            and not p.close_sent
            and not p.disconnected
            and p.writable.is_set()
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
