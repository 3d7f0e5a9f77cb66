"""The virtual brick on a pseudo-terminal, driven through the production serial path.

``open_transport(pty.device_path)`` is pyserial's ``serial_for_url`` on ``/dev/pts/N``, the same
code that opens ``/dev/rfcomm0`` for a paired brick.
"""

from __future__ import annotations

import asyncio
import os
import re
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.control.references import Pulse, Step
from hardware.control.spec import LtiController, RunSpec
from hardware.nxt import errors
from hardware.nxt.brick import Brick
from hardware.nxt.device import NxtDevice
from hardware.nxt.runner.protocol import Reason
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_link import LinkProfile
from hardware.sim.vbrick_pty import PtyUnavailableError, VirtualBrickPty
from hardware.sim.vbrick_server import VirtualBrickServer
from hardware.station.device import RunResult
from hardware.transports.base import LENGTH_PREFIX, Transport, frame, open_transport
from tests.hardware.vbrick_helpers import run_runner
from tests.support.patience import patient

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="no pseudo-terminals on Windows")

SEED = 7
KEEPALIVE, KEEPALIVE_REPLY = bytes.fromhex("00 0d"), bytes.fromhex("02 0d 00 c0 27 09 00")
PULSE = RunSpec(ts_ms=10, duration_s=1.5, reference=Pulse(20.0, 0.4, 0.8))


def _p_controller(kp: float) -> LtiController:
    """u = kp·(r − y): no state, D = [kp, −kp]."""
    return LtiController(
        np.zeros((0, 0)),
        np.zeros((0, 2)),
        np.zeros((1, 0)),
        np.array([[kp, -kp]]),
        np.zeros((0, 1)),
        np.zeros(0),
    )


P_STEP = RunSpec(ts_ms=10, duration_s=1.5, reference=Step(90.0), controller=_p_controller(0.8))


def _no_vbrick_threads() -> bool:
    return not any(t.name.startswith("vbrick") for t in threading.enumerate())


def _wait_until(condition: Callable[[], bool], what: str, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + patient(timeout_s)
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting until {what}"
        time.sleep(0.005)


class RawPty:
    """The device opened with ``os.open`` and no terminal set-up: only the server's raw mode
    stands between these bytes and the line discipline."""

    def __init__(self, path: str) -> None:
        self.fd = os.open(path, os.O_RDWR | os.O_NOCTTY)

    def send(self, data: bytes) -> None:
        """Write raw bytes (no framing added)."""
        os.write(self.fd, data)

    def recv(self, timeout_s: float = 10.0) -> bytes:
        """The next framed telegram; TimeoutError if it does not arrive within ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        (length,) = LENGTH_PREFIX.unpack(self._exactly(LENGTH_PREFIX.size, deadline))
        return self._exactly(length, deadline)

    def resync(self, telegram: bytes, attempts: int = 20) -> bytes:
        """Send ``telegram`` until a reply comes: input that arrived with garbage is flushed."""
        for _ in range(attempts):
            self.send(frame(telegram))
            try:
                return self.recv(timeout_s=0.5)
            except TimeoutError:
                continue
        raise AssertionError(f"no reply after {attempts} attempts")

    def close(self) -> None:
        """Close the device (once)."""
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1

    def _exactly(self, n: int, deadline: float) -> bytes:
        data = b""
        while len(data) < n:
            ready, _, _ = select.select([self.fd], [], [], max(deadline - time.monotonic(), 0))
            if not ready:
                raise TimeoutError(f"{len(data)} of {n} bytes")
            data += os.read(self.fd, n - len(data))
        return data


@pytest.fixture
def vbrick() -> VirtualBrick:
    """A virtual brick on a manual clock with a seeded plant."""
    return VirtualBrick(NxtPlant.from_seed(SEED))


@pytest.fixture
def pty(vbrick: VirtualBrick) -> Iterator[VirtualBrickPty]:
    """The brick served on a new pseudo-terminal; its threads are joined afterwards."""
    with VirtualBrickPty(vbrick) as served:
        yield served
    assert _no_vbrick_threads()


@pytest.fixture
def brick(pty: VirtualBrickPty) -> Iterator[Brick]:
    """The production driver over the pty's serial device."""
    with open_transport(pty.device_path) as transport:
        yield Brick(transport, timeout_s=10.0)


@pytest.fixture
def raw(pty: VirtualBrickPty) -> Iterator[RawPty]:
    """The device opened without any terminal set-up."""
    link = RawPty(pty.device_path)
    yield link
    link.close()


def _reopen(pty: VirtualBrickPty, brick_timeout_s: float = 10.0) -> tuple[Transport, Brick]:
    """Once the server has seen the device closed, open it again with the driver."""
    _wait_until(lambda: not pty.connected, "the server sees the device closed")
    transport = open_transport(pty.device_path)
    return transport, Brick(transport, timeout_s=brick_timeout_s)


# ---------------------------------------------------------------- the driver over the pty


def test_device_path_is_a_terminal(pty: VirtualBrickPty) -> None:
    """The device is a character device that a serial tool can open."""
    assert pty.device_path.startswith("/dev/")
    fd = os.open(pty.device_path, os.O_RDWR | os.O_NOCTTY)
    try:
        assert os.isatty(fd)
    finally:
        os.close(fd)


def test_identity_battery_and_keep_alive(brick: Brick, vbrick: VirtualBrick) -> None:
    """Firmware 1.29 / protocol 1.124, device info, battery from the plant, 10 min sleep."""
    version = brick.get_firmware_version()
    assert (version.protocol, version.firmware) == ("1.124", "1.29")
    info = brick.get_device_info()
    assert (info.name, info.bt_address) == ("NXT", "00:16:53:0A:0B:0C")
    assert info.free_flash_bytes == vbrick.fs.free_bytes
    assert brick.get_battery_level_mv() == 7500
    vbrick.set_battery_v(6.2)
    assert brick.get_battery_level_mv() == 6200
    assert brick.keep_alive() == 600_000


SCRIPT: list[str | int] = [
    "01 88",
    "01 9b",
    "00 0b",
    "00 0d",
    "00 06 00",
    "80 04 00 4b 05 01 00 20 00 00 00 00",  # no reply
    "00 06 00",  # its reply says the command before has been handled
    300,  # ms of brick time
    "00 06 00",
    "00 04 00 9c 01 00 00 20 00 00 00 00",
    200,
    "00 06 00",
    "00 0a 00 01",
    "00 06 00",
    "00 01",
    "00 11",
    "00 13 0a 00 01",
    "81 88",  # no reply
    "00 30",
    "01 06 00",
]
"""Requests (hex) and brick-time advances (ms) run through both links."""


def _run_script(transport: Transport, vbrick: VirtualBrick) -> list[bytes]:
    replies = []
    for step in SCRIPT:
        if isinstance(step, int):
            vbrick.advance_ms(step)
            continue
        telegram = bytes.fromhex(step)
        transport.send_telegram(telegram)
        if telegram[0] & 0x80 == 0:
            replies.append(transport.recv_telegram(10.0))
    return replies


def test_direct_commands_byte_for_byte_as_over_tcp(pty: VirtualBrickPty) -> None:
    """The same requests to identically seeded bricks get the same replies over pty and TCP."""
    tcp_brick = VirtualBrick(NxtPlant.from_seed(SEED))
    with VirtualBrickServer(tcp_brick) as server, open_transport(server.url) as transport:
        over_tcp = _run_script(transport, tcp_brick)
    with open_transport(pty.device_path) as transport:
        over_pty = _run_script(transport, pty.brick)
    assert over_pty == over_tcp
    assert over_pty[0] == bytes.fromhex("02 88 00 7c 01 1d 01")
    assert over_pty[3] == KEEPALIVE_REPLY
    moved = over_pty[6]
    assert moved[:13] == bytes.fromhex("02 06 00 00 4b 05 01 00 20 00 00 00 00")
    assert int.from_bytes(moved[13:17], "little", signed=True) > 0  # the motor turned
    assert over_pty[-2:] == [bytes.fromhex("02 30 be"), bytes.fromhex("02 06 be")]


def test_every_byte_value_passes_unchanged(brick: Brick) -> None:
    """A file of all 256 byte values goes up and comes back intact (CR, LF, XON, XOFF, ^C…)."""
    data = bytes(range(256)) * 3
    brick.upload("bytes.bin", data)
    assert brick.download("bytes.bin") == data


def test_raw_mode_without_any_port_setup(raw: RawPty) -> None:
    """Opened with no termios calls, control bytes both ways pass untouched (no echo, CR/LF
    translation or flow control), and pipelined requests are answered in order."""
    requests = [KEEPALIVE, bytes.fromhex("00 11"), bytes.fromhex("00 13 0a 00 01")]
    raw.send(b"".join(frame(r) for r in requests))  # 0d = CR, 11 = XON, 13 = XOFF, 0a = LF
    assert [raw.recv() for _ in requests] == [
        KEEPALIVE_REPLY,
        bytes.fromhex("02 11 ec") + bytes(20),
        bytes.fromhex("02 13 ec") + bytes(61),
    ]
    with pytest.raises(TimeoutError):
        raw.recv(timeout_s=0.2)  # nothing echoed back, nothing extra


def test_a_lying_length_is_flushed_and_the_link_resyncs(pty: VirtualBrickPty, raw: RawPty) -> None:
    """Impossible lengths and junk telegrams are thrown away; the link answers again."""
    raw.send(b"\xff\xff garbage \x00\x00" + frame(b"\x37") + frame(b"\x00\x6f\x01"))
    assert raw.resync(KEEPALIVE) == KEEPALIVE_REPLY
    raw.send(b"\x00\x00" + frame(KEEPALIVE))  # a zero length throws away what follows it
    assert raw.resync(KEEPALIVE) == KEEPALIVE_REPLY
    raw.close()
    transport, driver = _reopen(pty)
    with transport:
        assert driver.get_firmware_version().firmware == "1.29"


def test_a_client_that_closes_frees_the_device_for_the_next(pty: VirtualBrickPty) -> None:
    """A client gone with half a frame sent: the next opener starts clean; each counts."""
    raw = RawPty(pty.device_path)
    raw.send(frame(KEEPALIVE))
    assert raw.recv() == KEEPALIVE_REPLY
    raw.send(b"\x05\x00\x00")  # half a frame, then gone
    raw.close()
    for _ in range(2):
        transport, driver = _reopen(pty)
        with transport:
            assert driver.keep_alive() == 600_000
    assert pty.connections == 3


@pytest.mark.parametrize("how", ["armed", "profile"])
def test_a_dropped_link_goes_dead_until_the_device_is_reopened(
    vbrick: VirtualBrick, how: str
) -> None:
    """Fault injection: after the count nothing is answered; closing and reopening revives it."""
    link = LinkProfile(drop_after=2) if how == "profile" else None
    with VirtualBrickPty(vbrick, link=link) as pty:
        if how == "armed":
            pty.drop_connection_after(2)
        with open_transport(pty.device_path) as transport:
            driver = Brick(transport, timeout_s=0.5)
            driver.keep_alive()
            driver.keep_alive()
            with pytest.raises(errors.ReplyTimeoutError):
                driver.keep_alive()
        transport, driver = _reopen(pty)
        with transport:
            assert driver.keep_alive() == 600_000
    assert _no_vbrick_threads()


def test_a_sleeping_brick_is_silent_until_woken_and_reopened(
    pty: VirtualBrickPty, vbrick: VirtualBrick
) -> None:
    """10 min without KEEPALIVE: the link is dead, and stays so after wake() until a reopen."""
    with open_transport(pty.device_path) as transport:
        driver = Brick(transport, timeout_s=1.0)
        vbrick.advance_ms(600_000)
        assert vbrick.asleep
        with pytest.raises(errors.ReplyTimeoutError):
            driver.get_battery_level_mv()
        vbrick.wake()
        with pytest.raises(errors.ReplyTimeoutError):
            driver.get_battery_level_mv()
    transport, driver = _reopen(pty)
    with transport:
        assert driver.keep_alive() == 600_000


def test_latency_keeps_the_answers_in_order(vbrick: VirtualBrick) -> None:
    """With a seeded per-telegram latency, pipelined requests are still answered in order."""
    with VirtualBrickPty(vbrick, link=LinkProfile(median_s=0.002, seed=3)) as pty:
        raw = RawPty(pty.device_path)
        try:
            requests = [KEEPALIVE, bytes.fromhex("01 88"), bytes.fromhex("00 0b")] * 3
            raw.send(b"".join(frame(r) for r in requests))
            answered = [raw.recv()[1] for _ in requests]
        finally:
            raw.close()
    assert answered == [r[1] for r in requests]


def test_closing_the_pty_fails_the_client(vbrick: VirtualBrick) -> None:
    """The brick vanishing is a TransportError for the driver, not a hang."""
    pty = VirtualBrickPty(vbrick).start()
    with open_transport(pty.device_path) as transport:
        driver = Brick(transport, timeout_s=2.0)
        assert driver.keep_alive() == 600_000
        pty.close()
        pty.close()  # idempotent
        with pytest.raises(errors.TransportError):
            driver.keep_alive()
    assert _no_vbrick_threads()


def test_no_pseudo_terminals_is_a_clear_error(
    vbrick: VirtualBrick, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where os.openpty does not exist (Windows) the error says what to use instead."""
    monkeypatch.delattr(os, "openpty")
    with pytest.raises(PtyUnavailableError, match=r"Windows.*--listen"):
        VirtualBrickPty(vbrick)


# ---------------------------------------------------------------- runs


def test_runner_closed_loop_over_the_pty_equals_simulate(
    brick: Brick, vbrick: VirtualBrick
) -> None:
    """A P run through the runner protocol on the manual clock: the log is simulate()'s."""
    session = run_runner(brick, vbrick, P_STEP)
    assert session.log.reason == Reason.COMPLETED
    expected = simulate(P_STEP, NxtPlant.from_seed(SEED))
    assert_array_equal(session.log.columns(), expected.columns)


def _device_run(device: NxtDevice, spec: RunSpec) -> RunResult:
    async def main() -> RunResult:
        try:
            return await device.run(spec, 1, lambda _batch: None, asyncio.Event())
        finally:
            await device.close()

    return asyncio.run(main())


@pytest.mark.parametrize("spec", [PULSE, P_STEP], ids=["open-loop-pulse", "closed-loop-p"])
def test_nxt_device_over_the_pty_equals_simulate(spec: RunSpec) -> None:
    """NxtDevice on the serial device, real-time brick: identified, and each run's downloaded
    log is simulate() of the same spec on an identically seeded plant."""
    vbrick = VirtualBrick(NxtPlant.from_seed(SEED))
    with VirtualBrickPty(vbrick, realtime=True) as pty:
        device = NxtDevice(pty.device_path, image=b"emulated runner", timeout_s=5.0)
        result = _device_run(device, spec)
    assert (device.info().name, device.info().firmware) == ("NXT", "1.29")
    assert (result.outcome, result.reason, result.n_samples) == ("completed", None, 150)
    assert_array_equal(result.columns, simulate(spec, NxtPlant.from_seed(SEED)).columns)
    assert _no_vbrick_threads()


# ---------------------------------------------------------------- the command line


def _first_line(proc: subprocess.Popen[str], timeout_s: float = 30.0) -> str:
    assert proc.stdout is not None
    ready, _, _ = select.select([proc.stdout], [], [], timeout_s)
    assert ready, "vbrick --pty printed nothing"
    return proc.stdout.readline()


def test_vbrick_pty_command_serves_the_driver_and_exits_cleanly() -> None:
    """``nxtlab vbrick --pty`` prints its device; the driver talks to it; SIGTERM ends it
    with status 0."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "vbrick", "--pty", "--seed", str(SEED)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = _first_line(proc)
        match = re.fullmatch(r"virtual NXT brick on (/dev/\S+) \(Bluetooth framing\)\n", line)
        assert match, line
        with open_transport(match.group(1)) as transport:
            driver = Brick(transport, timeout_s=10.0)
            assert driver.get_firmware_version().firmware == "1.29"
            assert driver.get_battery_level_mv() > 0
    finally:
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=20)
    assert proc.returncode == 0, err
    assert "Traceback" not in err
