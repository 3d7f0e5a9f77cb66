"""``nxtlab vbrick`` serves a virtual brick that the real driver can talk to."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

from hardware.nxt.brick import Brick
from hardware.nxt.errors import TransportError
from hardware.transports.base import open_transport
from tests.support.live import free_port


def test_vbrick_command_answers_the_driver() -> None:
    """The command starts a brick on the given port; the driver reads its firmware version."""
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "app.cli", "vbrick", "--listen", f"127.0.0.1:{port}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20
        while True:
            try:
                transport = open_transport(f"tcp://127.0.0.1:{port}")
                break
            except TransportError:
                assert time.monotonic() < deadline, "vbrick did not start"
                time.sleep(0.1)
        with transport:
            version = Brick(transport).get_firmware_version()
    finally:
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    assert (version.firmware_major, version.firmware_minor) == (1, 29)
    assert f"tcp://127.0.0.1:{port}" in out
