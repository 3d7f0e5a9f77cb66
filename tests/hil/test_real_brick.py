"""Opt-in tests on a real NXT brick: ``pytest tests/hil/test_real_brick.py
--run-hardware=serial:/dev/rfcomm0`` (or ``serial:COM5``, ``usb``). Skipped without the option.

Set-up: a brick with the LEGO firmware (1.28+), switched on, one motor on port A free to turn
(nothing attached to the hub, or a light wheel), nothing on B and C. The tests move the motor a
few turns at low power and always leave it stopped. ``tcp://HOST:PORT`` runs them against
``nxtlab vbrick`` to try them out without a brick.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator

import numpy as np
import pytest

from hardware.control.references import Pulse
from hardware.control.spec import RunSpec, spec_from_dict
from hardware.nxt.brick import Brick
from hardware.nxt.device import NxtDevice
from hardware.station.device import RunResult, SampleBatch
from hardware.transports.base import open_transport


@pytest.fixture
def url(hardware_link: str | None) -> str:
    """The brick's URL for ``open_transport``; skips unless ``--run-hardware`` was given."""
    if hardware_link is None:
        pytest.skip("real-brick tests are opt-in: --run-hardware=serial:/dev/rfcomm0 (or usb)")
    return hardware_link.removeprefix("serial:")


@pytest.fixture
def brick(url: str) -> Iterator[Brick]:
    """An open LCP link; the motor on A is stopped afterwards whatever happened."""
    transport = open_transport(url)
    brick = Brick(transport)
    try:
        yield brick
    finally:
        brick.set_output_state(0, 0)
        transport.close()


def _run(device: NxtDevice, spec: RunSpec) -> tuple[RunResult, list[SampleBatch]]:
    async def main() -> tuple[RunResult, list[SampleBatch]]:
        batches: list[SampleBatch] = []
        try:
            return await device.run(spec, 1, batches.append, asyncio.Event()), batches
        finally:
            await device.close()

    return asyncio.run(main())


def test_brick_identifies_itself(brick: Brick) -> None:
    """Firmware 1.28 or later, a name, a plausible battery, answers within a second."""
    version = brick.get_firmware_version()
    assert (version.firmware_major, version.firmware_minor) >= (1, 28)
    assert brick.get_device_info().name
    assert 5_000 < brick.get_battery_level_mv() < 10_000
    for _ in range(20):
        brick.keep_alive()
    latency = brick.latency.summary()
    print(f"\nLCP round trips: p50 {latency.p50_s * 1e3:.1f} ms, p99 {latency.p99_s * 1e3:.1f} ms")
    assert latency.timeouts == 0


def test_open_loop_pulse_on_the_runner_moves_the_motor_and_stops_it(url: str) -> None:
    """A 1 s pulse of 30 on the runner: the motor turns, every sample is logged, it ends at 0."""
    device = NxtDevice(url)
    spec = RunSpec(ts_ms=10, duration_s=2.0, reference=Pulse(30.0, 1.0, 2.0))
    result, batches = _run(device, spec)
    assert (result.outcome, result.n_samples) == ("completed", 200), result.reason
    y = result.columns[2]
    assert y[100] > 100.0  # about 8 °/s per unit: ≈ 250° after 1 s at 30
    assert np.all(np.abs(np.diff(y[150:])) <= 2.0)  # at rest again
    assert batches, "no live batches arrived"
    with open_transport(url) as transport:
        assert Brick(transport).get_output_state(0).power_pct == 0


def test_closed_loop_p_control_reaches_the_step(url: str) -> None:
    """u = 0.5·(r − y) on the runner brings the motor to within 15° of a 90° step."""
    device = NxtDevice(url)
    spec = spec_from_dict(
        {
            "ts_ms": 10,
            "duration_s": 2.0,
            "reference": {"kind": "step", "amplitude": 90},
            "controller": {"D": [[0.5, -0.5]]},
        }
    )
    result, _ = _run(device, spec)
    assert result.outcome == "completed", result.reason
    assert abs(result.columns[2, -1] - 90.0) < 15.0


def test_pc_loop_at_a_slow_sample_period(url: str) -> None:
    """The loop on the PC at Ts = 200 ms (fine over Bluetooth): it completes or refuses clearly."""
    device = NxtDevice(url, loop="pc")
    spec = spec_from_dict(
        {
            "ts_ms": 200,
            "duration_s": 3.0,
            "reference": {"kind": "step", "amplitude": 90},
            "controller": {"D": [[0.3, -0.3]]},
        }
    )
    result, _ = _run(device, spec)
    if result.outcome == "failed":
        assert result.reason is not None and "below what this link can do" in result.reason
    else:
        assert result.n_samples == 15
        assert result.columns[2, -1] > 30.0
