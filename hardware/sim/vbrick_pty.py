"""The virtual brick on a pseudo-terminal: a serial device, as a paired brick's Bluetooth port is.

:class:`VirtualBrickPty` opens a POSIX pseudo-terminal and serves the brick on its master side;
the slave side, :attr:`VirtualBrickPty.device_path` (``/dev/pts/5`` on Linux), is a serial port
like ``/dev/rfcomm0``: the production driver opens it with ``open_transport(path)`` (pyserial),
and so can any serial tool. The slave is switched to raw mode, so bytes pass unchanged (no echo,
no CR/LF translation, no XON/XOFF, no signal characters) even for a program that does not set
the port up itself. The bytes are those of a Bluetooth link, ``[len_lo][len_hi]`` + telegram both
ways, with the TCP server's semantics (:mod:`hardware.sim.vbrick_link`): answers in order, an
impossible length flushes what has arrived, per-telegram latency from a :class:`LinkProfile`.

A serial port has no connections, so "the client" is whoever holds the device open. When the
last program closes it (Linux reports a hang-up on the master) the server forgets any partial
frame and unread replies and waits, polling every 20 ms, for the next program to open it. A
dropped link (the profile's ``drop_after``, :meth:`VirtualBrickPty.drop_connection_after`) and a
sleeping brick cannot close the client's file, so the link goes dead instead, as a lost Bluetooth
link does: nothing is answered until the device is closed and opened again (after
:meth:`~hardware.sim.vbrick.VirtualBrick.wake`, for a sleeping brick). Like a real serial port
it does not stop two programs from opening it at once; they would garble each other's frames.

Operator's use: ``nxtlab vbrick --pty`` prints the device path; give it to a station as
``--port /dev/pts/N``. Linux and macOS only: Windows has no pseudo-terminals (use
``nxtlab vbrick --listen`` and ``tcp://``, or a com0com pair).
"""

from __future__ import annotations

import errno
import os
import select
import sys
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Self

from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_link import (
    POLL_S,
    SEND_TIMEOUT_S,
    BrickLink,
    LinkProfile,
    RealTimeClock,
    new_brick,
    wait_until_stopped,
)

if sys.platform != "win32":  # Windows has no pseudo-terminals: open_raw_pty says so
    import termios

READ_CHUNK = 4096


class PtyUnavailableError(OSError):
    """No pseudo-terminal could be opened: not a POSIX system, or none left."""


def open_raw_pty() -> tuple[int, str]:
    """A new pseudo-terminal: ``(master fd, slave path)``, the slave in raw mode.

    The master is non-blocking and the slave closed (the settings stay with the terminal).
    Raises :class:`PtyUnavailableError` on Windows or when the system has no free pty.
    """
    if not hasattr(os, "openpty"):
        raise PtyUnavailableError(
            "pseudo-terminals need Linux or macOS; on Windows run `nxtlab vbrick --listen` "
            "and use tcp://HOST:PORT"
        )
    try:
        master, slave = os.openpty()
    except OSError as err:
        raise PtyUnavailableError(f"cannot open a pseudo-terminal: {err}") from err
    try:
        path = os.ttyname(slave)
        make_raw(slave)
        os.set_blocking(master, False)
    except BaseException:
        os.close(master)
        raise
    finally:
        os.close(slave)
    return master, path


def make_raw(fd: int) -> None:
    """Put the terminal ``fd`` in raw mode: 8-bit bytes unchanged both ways, no echo, no
    CR/LF translation, no software flow control, no signal or line-editing characters."""
    iflag, oflag, cflag, lflag, ispeed, ospeed, cc = termios.tcgetattr(fd)
    iflag &= ~(termios.IGNBRK | termios.BRKINT | termios.PARMRK | termios.ISTRIP | termios.INPCK)
    iflag &= ~(termios.INLCR | termios.IGNCR | termios.ICRNL)
    iflag &= ~(termios.IXON | termios.IXOFF | termios.IXANY)
    oflag &= ~termios.OPOST
    cflag = (cflag & ~(termios.CSIZE | termios.PARENB)) | termios.CS8 | termios.CREAD
    lflag &= ~(termios.ECHO | termios.ECHONL | termios.ICANON | termios.ISIG | termios.IEXTEN)
    cc[termios.VMIN], cc[termios.VTIME] = 1, 0
    attrs = [iflag, oflag, cflag, lflag, ispeed, ospeed, cc]
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


class VirtualBrickPty:
    """Serves ``brick`` on a new pseudo-terminal until :meth:`close`; see the module docstring.

    A context manager; ``realtime`` also runs a :class:`RealTimeClock` (otherwise the caller
    advances the brick's time). :attr:`device_path` is the serial device for ``open_transport``.
    """

    def __init__(
        self, brick: VirtualBrick, *, link: LinkProfile | None = None, realtime: bool = False
    ) -> None:
        """Open the pty now (:class:`PtyUnavailableError` if impossible); serve from
        :meth:`start`."""
        self.brick = brick
        self.link = link or LinkProfile()
        self._master, self._path = open_raw_pty()
        self._stop = threading.Event()
        self._link = BrickLink(brick, self.link, self._stop)
        self._clock = RealTimeClock(brick) if realtime else None
        self._thread: threading.Thread | None = None
        self._open = False
        self._dead = False
        self._closed = False
        self.connections = 0
        """How many times a program has opened the device (as polled, every 20 ms)."""

    @property
    def device_path(self) -> str:
        """The serial device to open, e.g. ``/dev/pts/5``."""
        return self._path

    @property
    def connected(self) -> bool:
        """True while some program holds the device open (as last polled)."""
        return self._open

    def start(self) -> Self:
        """Start serving (and the real-time clock) in background threads."""
        if self._thread is None:
            if self._clock is not None:
                self._clock.start()
            self._thread = threading.Thread(target=self._serve, name="vbrick-pty", daemon=True)
            self._thread.start()
        return self

    def drop_connection_after(self, n_telegrams: int) -> None:
        """Let the link go dead once ``n_telegrams`` more have arrived, until the device is
        closed and opened again."""
        self._link.drop_after(n_telegrams)

    def close(self) -> None:
        """Stop serving, join the threads and close the pty (its openers get EIO); idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._clock is not None:
            self._clock.stop()
        if not self._closed:
            self._closed = True
            os.close(self._master)

    def __enter__(self) -> Self:
        return self.start()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _serve(self) -> None:
        while not self._stop.is_set():
            readable, _, _ = select.select([self._master], [], [], POLL_S)
            data = self._read() if readable else b""
            if data is None:
                self._hang_up()
                self._stop.wait(POLL_S)  # a pty nobody holds stays readable (EIO): no spinning
                continue
            if not self._open:
                self._opened()
            if data and not self._dead and not self._link.receive(data, self._send):
                self._dead = True
            if self.brick.asleep:
                self._dead = True

    def _read(self) -> bytes | None:
        """What has arrived (maybe nothing); None when nobody holds the device open."""
        try:
            return os.read(self._master, READ_CHUNK) or None
        except BlockingIOError:
            return b""
        except OSError as err:
            if err.errno == errno.EIO:  # Linux: no slave open
                return None
            raise

    def _opened(self) -> None:
        self._open, self._dead = True, self.brick.asleep
        self.connections += 1
        self._link.connect()

    def _hang_up(self) -> None:
        """Nobody holds the device open: forget unread bytes both ways, wait for the next."""
        if self._open:
            self._open = False
            termios.tcflush(self._master, termios.TCIOFLUSH)

    def _send(self, data: bytes) -> bool:
        """Write ``data`` to the client; False if it cannot take it within SEND_TIMEOUT_S."""
        view = memoryview(data)
        deadline = time.monotonic() + SEND_TIMEOUT_S
        while view:
            try:
                view = view[os.write(self._master, view) :]
            except BlockingIOError:
                if time.monotonic() > deadline or self._stop.is_set():
                    return False
                select.select([], [self._master], [], POLL_S)
            except OSError:
                return False
        return True


def serve_pty(
    *,
    brick: VirtualBrick | None = None,
    seed: int | None = None,
    link: LinkProfile | None = None,
    realtime: bool = True,
) -> VirtualBrickPty:
    """A started pty for ``brick`` (default: a new brick whose plant is drawn from ``seed``, or
    the nominal plant); the caller closes it (or uses it as a context manager)."""
    brick = new_brick(seed) if brick is None else brick
    return VirtualBrickPty(brick, link=link, realtime=realtime).start()


def serve_pty_forever(
    *,
    seed: int | None = None,
    link: LinkProfile | None = None,
    stop: threading.Event | None = None,
    on_ready: Callable[[str], None] | None = None,
) -> None:
    """Serve a real-time virtual brick on a new pty until ``stop`` is set or KeyboardInterrupt
    (the CLI); ``on_ready`` gets the device path once it is served. PtyUnavailableError."""
    with serve_pty(seed=seed, link=link, realtime=True) as pty:
        if on_ready is not None:
            on_ready(pty.device_path)
        wait_until_stopped(stop)
