"""Helpers for the virtual brick tests: a raw framed socket and a runner session driver."""

from __future__ import annotations

import socket
from dataclasses import dataclass

from hardware.control.spec import RunSpec
from hardware.nxt.brick import Brick
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner import upload
from hardware.nxt.runner.replies import RunnerLog, Status, parse_ack, parse_log, parse_status
from hardware.sim.vbrick import VirtualBrick
from hardware.transports.base import LENGTH_PREFIX, frame

HEARTBEAT_EVERY_MS = 200


class RawLink:
    """A bare TCP socket to the server, for bytes no driver would send."""

    def __init__(self, url: str) -> None:
        host, port = url.removeprefix("tcp://").rsplit(":", 1)
        self.sock = socket.create_connection((host, int(port)), timeout=10.0)

    def send(self, data: bytes) -> None:
        """Send raw bytes (no framing added)."""
        self.sock.sendall(data)

    def request(self, telegram: bytes) -> bytes:
        """Send ``telegram`` framed and return the next framed reply."""
        self.send(frame(telegram))
        return self.recv()

    def resync(self, telegram: bytes, attempts: int = 20) -> bytes:
        """Send ``telegram`` until a reply comes: input that arrived with garbage is flushed."""
        for _ in range(attempts):
            self.send(frame(telegram))
            self.sock.settimeout(0.5)
            try:
                return self.recv()
            except TimeoutError:
                continue
            finally:
                self.sock.settimeout(10.0)
        raise AssertionError(f"no reply after {attempts} attempts")

    def recv(self) -> bytes:
        """The next framed telegram."""
        (length,) = LENGTH_PREFIX.unpack(self._exactly(2))
        return self._exactly(length)

    def closed_by_peer(self) -> bool:
        """True when the server has closed the connection."""
        try:
            return self.sock.recv(1) == b""
        except ConnectionResetError:
            return True

    def _exactly(self, n: int) -> bytes:
        data = b""
        while len(data) < n:
            chunk = self.sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("closed")
            data += chunk
        return data

    def close(self) -> None:
        """Close the socket."""
        self.sock.close()


@dataclass
class RunnerSession:
    """What a runner session produced: every status message read and the log file."""

    statuses: list[Status]
    log: RunnerLog
    live: list[str]


def upload_spec(brick: Brick, spec: RunSpec, *, watchdog_ms: int = rp.DEFAULT_WATCHDOG_MS) -> int:
    """Send every parameter set and check its ack; returns the number of sets."""
    sets = upload.parameter_sets(spec, watchdog_ms=watchdog_ms)
    for parameter_set in sets:
        for message in parameter_set.messages:
            brick.message_write(rp.PARAM_INBOX, message)
        reply = brick.message_read(rp.STATUS_OUTBOX)
        assert reply is not None
        ack = parse_ack(reply)
        assert ack.ok and ack.set_index == parameter_set.index
        assert ack.checksum == parameter_set.checksum
    return len(sets)


def run_runner(
    brick: Brick, vbrick: VirtualBrick, spec: RunSpec, *, heartbeat: bool = True
) -> RunnerSession:
    """Start the runner, upload ``spec``, go, advance brick time with heartbeats until the run
    ends, and download the log."""
    brick.upload(rp.RUNNER_FILENAME, b"emulated runner")
    brick.start_program(rp.RUNNER_FILENAME)
    statuses = [parse_status(_read(brick, rp.STATUS_OUTBOX))]
    brick.message_write(rp.PARAM_INBOX, upload.go_message(upload_spec(brick, spec)))
    statuses.append(parse_status(_read(brick, rp.STATUS_OUTBOX)))
    live: list[str] = []
    for _ in range(spec.n_samples * spec.ts_ms // HEARTBEAT_EVERY_MS + 20):
        vbrick.advance_ms(HEARTBEAT_EVERY_MS)
        if heartbeat:
            brick.message_write(rp.CONTROL_INBOX, rp.HEARTBEAT)
        while (batch := brick.message_read(rp.LIVE_OUTBOX)) is not None:
            live.append(batch)
        if (message := brick.message_read(rp.STATUS_OUTBOX)) is not None:
            statuses.append(parse_status(message))
            break
    return RunnerSession(statuses, parse_log(brick.download(rp.LOG_FILENAME)), live)


def _read(brick: Brick, queue: int) -> str:
    message = brick.message_read(queue)
    assert message is not None, f"queue {queue} is empty"
    return message
