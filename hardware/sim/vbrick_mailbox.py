"""The virtual brick's mailboxes: 10 incoming and 10 outgoing queues, 5 messages deep each.

LCP numbers 0–9 are the brick's inboxes (MESSAGEWRITE puts into them, a program takes from
them); 10–19 are its outgoing queues (a program's ``SendResponseString(q)`` fills 10 + q, the PC
takes with MESSAGEREAD). A message is stored as sent, trailing NUL included (1..59 bytes). A full
queue drops its oldest message.
"""

from __future__ import annotations

from collections import deque
from typing import Final

QUEUE_COUNT: Final = 20
QUEUE_DEPTH: Final = 5
MAX_MESSAGE_BYTES: Final = 59
"""58 characters and the trailing NUL."""


class Mailboxes:
    """The 20 queues of a brick."""

    def __init__(self) -> None:
        """All queues empty."""
        self._queues = [deque[bytes](maxlen=QUEUE_DEPTH) for _ in range(QUEUE_COUNT)]

    def put(self, queue: int, message: bytes) -> None:
        """Append ``message`` (1..59 bytes, NUL included) to ``queue`` 0–19; oldest dropped."""
        self._queues[queue].append(message)

    def put_text(self, queue: int, text: str) -> None:
        """Append ``text`` (≤ 58 ASCII characters) with its NUL, as a program sends it."""
        self.put(queue, text.encode("ascii")[: MAX_MESSAGE_BYTES - 1] + b"\0")

    def take(self, queue: int, *, remove: bool = True) -> bytes | None:
        """The oldest message of ``queue`` (removed if ``remove``), or None when it is empty."""
        found = self._queues[queue]
        if not found:
            return None
        return found.popleft() if remove else found[0]

    def take_text(self, queue: int) -> str | None:
        """The oldest message of ``queue`` as text without its NUL (removed), or None."""
        message = self.take(queue)
        return None if message is None else message.split(b"\0", 1)[0].decode("latin-1")

    def depth(self, queue: int) -> int:
        """Number of messages waiting in ``queue``."""
        return len(self._queues[queue])

    def clear(self) -> None:
        """Empty every queue (a program starts or stops)."""
        for found in self._queues:
            found.clear()
