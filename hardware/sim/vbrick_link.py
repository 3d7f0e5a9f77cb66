"""What every link to the virtual brick shares: framing, link faults and the real-time clock.

A link (:mod:`hardware.sim.vbrick_server` on TCP, :mod:`hardware.sim.vbrick_pty` on a
pseudo-terminal) only moves bytes; :class:`BrickLink` does the rest as a brick's Bluetooth module
would. :class:`TelegramStream` cuts the ``[len_lo][len_hi]`` + telegram frames out of the
received bytes; an impossible length (0 or more than 126) throws away what has arrived, as a
brick that lost sync would. Telegrams are answered in order, after a per-telegram latency drawn
from a :class:`LinkProfile`, and the link is dropped after ``drop_after`` telegrams or an armed
count. :class:`RealTimeClock` drives the brick's time from the wall clock.
"""

from __future__ import annotations

import contextlib
import math
import random
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Final

from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.transports.base import BT_MAX_TELEGRAM, LENGTH_PREFIX, frame

POLL_S: Final = 0.02
"""How often [s] a link's thread looks at its stop flag, the brick's sleep and a gone client."""
SEND_TIMEOUT_S: Final = 5.0
"""How long [s] a reply may wait for a client that does not read before the link is dropped."""

SendFn = Callable[[bytes], bool]
"""Writes a framed reply to the client; False when that failed (the link is then dropped)."""


@dataclass(frozen=True)
class LinkProfile:
    """Latency and failures of the emulated link; all zero/None: instant and reliable.

    ``median_s`` [s] and ``sigma`` (of the log) set the lognormal per-telegram latency;
    ``stall_probability`` adds a stall of ``stall_min_s``..``stall_max_s`` [s];
    ``drop_after`` closes each connection after that many telegrams; ``seed`` makes it all
    repeatable.
    """

    median_s: float = 0.0
    sigma: float = 0.4
    stall_probability: float = 0.0
    stall_min_s: float = 0.5
    stall_max_s: float = 3.0
    drop_after: int | None = None
    seed: int = 0


BLUETOOTH: Final = LinkProfile(median_s=0.03, sigma=0.4, stall_probability=0.01)
"""nxt-hardware.md §6: 30–150 ms round trips with occasional stalls of 0.5–3 s."""


class LatencyModel:
    """Per-telegram delays [s] drawn from a :class:`LinkProfile`, repeatable for its seed."""

    def __init__(self, profile: LinkProfile) -> None:
        """Draw from ``profile`` with its own random generator."""
        self.profile = profile
        self._rng = random.Random(profile.seed)  # noqa: S311 (a simulation, not cryptography)

    def next_delay_s(self) -> float:
        """The next delay [s] (0 for an instant link)."""
        p, rng = self.profile, self._rng
        delay = rng.lognormvariate(math.log(p.median_s), p.sigma) if p.median_s > 0 else 0.0
        if p.stall_probability > 0 and rng.random() < p.stall_probability:
            delay += rng.uniform(p.stall_min_s, p.stall_max_s)
        return delay


class RealTimeClock:
    """Advances bricks' time with the wall clock on a 1 ms tick, in one background thread.

    ``brick`` is one brick or several (a fleet shares one thread: each advance integrates and
    runs every millisecond exactly, so a coarser ``tick_s`` only delays replies, never changes
    a log).
    """

    def __init__(
        self, brick: VirtualBrick | Sequence[VirtualBrick], *, tick_s: float = 0.001
    ) -> None:
        """Drive ``brick`` (or each of several); ``tick_s`` [s] is the sleep between advances."""
        self.bricks = [brick] if isinstance(brick, VirtualBrick) else list(brick)
        self.tick_s = tick_s
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        """Start the thread (once)."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="vbrick-clock", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop the thread and wait for it."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _run(self) -> None:
        start_s, done_ms = time.monotonic(), 0
        while not self._stop.wait(self.tick_s):
            due_ms = int((time.monotonic() - start_s) * 1000)
            if due_ms > done_ms:
                for brick in self.bricks:
                    brick.advance_ms(due_ms - done_ms)
                done_ms = due_ms


class TelegramStream:
    """The brick's receiving end of the Bluetooth framing: bytes in, whole telegrams out."""

    def __init__(self) -> None:
        """Start with nothing received."""
        self._buffer = bytearray()

    def feed(self, data: bytes) -> Iterator[bytes]:
        """Add ``data``; iterate the telegrams now complete, in order.

        Lazy: telegrams not taken stay buffered. An impossible length (0 or more than 126
        bytes) discards everything received so far and ends the iteration.
        """
        self._buffer += data
        return self._telegrams()

    def clear(self) -> None:
        """Forget a partial frame (a new client starts afresh)."""
        self._buffer.clear()

    def _telegrams(self) -> Iterator[bytes]:
        while len(self._buffer) >= LENGTH_PREFIX.size:
            (length,) = LENGTH_PREFIX.unpack_from(self._buffer)
            if not 0 < length <= BT_MAX_TELEGRAM:
                self._buffer.clear()  # lost sync: throw away what has arrived
                return
            end = LENGTH_PREFIX.size + length
            if len(self._buffer) < end:
                return
            telegram = bytes(self._buffer[LENGTH_PREFIX.size : end])
            del self._buffer[:end]
            yield telegram


class BrickLink:
    """The brick's end of a link, one client at a time: telegrams answered with the faults of
    ``profile``; ``stop`` cuts a latency wait short.

    The link calls :meth:`connect` for each new client and :meth:`receive` with the bytes it
    reads; :meth:`receive` returns False when the link must drop the client now.
    """

    def __init__(self, brick: VirtualBrick, profile: LinkProfile, stop: threading.Event) -> None:
        """Serve ``brick``; nothing received yet."""
        self.brick, self.profile = brick, profile
        self._stop = stop
        self._latency = LatencyModel(profile)
        self._stream = TelegramStream()
        self._count = self._conn_count = 0
        self._drop_at: int | None = None

    def connect(self) -> None:
        """A new client: no partial frame, its telegram count (for ``drop_after``) at 0."""
        self._stream.clear()
        self._conn_count = 0

    def drop_after(self, n_telegrams: int) -> None:
        """Drop the current (or next) client once ``n_telegrams`` more have arrived."""
        self._drop_at = self._count + n_telegrams

    def receive(self, data: bytes, send: SendFn) -> bool:
        """Answer every telegram ``data`` completes through ``send``, in order.

        False when the client must be dropped: ``send`` failed, the profile's ``drop_after``
        or the armed count was reached, or the link is stopping.
        """
        # all() stops at the first False: what follows a drop stays unanswered.
        return all(self._process(telegram, send) for telegram in self._stream.feed(data))

    def _process(self, telegram: bytes, send: SendFn) -> bool:
        self._count += 1
        self._conn_count += 1
        if self._stop.wait(self._latency.next_delay_s()):
            return False
        reply = self.brick.handle(telegram)
        if reply is not None and not send(frame(reply)):
            return False
        if self._count == self._drop_at or self._per_connection_drop():
            self._drop_at = None
            return False
        return True

    def _per_connection_drop(self) -> bool:
        limit = self.profile.drop_after
        return limit is not None and self._conn_count >= limit


def new_brick(seed: int | None) -> VirtualBrick:
    """A virtual brick whose plant is drawn from ``seed`` (None: the nominal plant)."""
    return VirtualBrick(NxtPlant.from_seed(seed) if seed is not None else None)


def wait_until_stopped(stop: threading.Event | None = None) -> None:
    """Block until ``stop`` is set or Ctrl-C (the KeyboardInterrupt is swallowed)."""
    stop = stop or threading.Event()
    with contextlib.suppress(KeyboardInterrupt):
        while not stop.wait(0.5):
            pass
