"""Faults mid-run on the real path (NxtDevice ⇄ LCP over TCP ⇄ virtual brick running the runner):
the link lost for longer than the watchdog, a short link blip, a Bluetooth-like stall, the motor
unplugged and stalled. The motor always ends stopped; what the brick logged is never lost."""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Iterator

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.control.references import Pulse, Step
from hardware.control.spec import RunSpec
from hardware.nxt.device import NxtDevice
from hardware.nxt.runner.build import runner_image
from hardware.sim.loop import simulate
from hardware.sim.plant import Fault, NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import VirtualBrickServer
from hardware.station.device import RunResult, SampleBatch
from tests.hardware.link_proxy import LinkProxy

SEED = 7
WATCHDOG_MS = 500
STEP = RunSpec(ts_ms=10, duration_s=4.0, reference=Step(30.0))


@pytest.fixture(scope="module")
def image(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    """The compiled runner (nbc), once for the module."""
    return runner_image(tmp_path_factory.mktemp("runner"))


@pytest.fixture
def vbrick() -> VirtualBrick:
    """A brick with a seeded motor."""
    return VirtualBrick(NxtPlant.from_seed(SEED))


@pytest.fixture
def proxy(vbrick: VirtualBrick) -> Iterator[LinkProxy]:
    """The brick in real time, reached through a link that can be cut."""
    with VirtualBrickServer(vbrick, realtime=True) as server, LinkProxy(server.url) as link:
        yield link


def _device(url: str, image: bytes, watchdog_ms: int = WATCHDOG_MS) -> NxtDevice:
    return NxtDevice(url, image=image, timeout_s=1.0, watchdog_ms=watchdog_ms, recover_s=3.0)


def _run(
    device: NxtDevice, spec: RunSpec, on_batch: Callable[[SampleBatch], None]
) -> tuple[RunResult, list[SampleBatch]]:
    async def main() -> tuple[RunResult, list[SampleBatch]]:
        batches: list[SampleBatch] = []

        def record(batch: SampleBatch) -> None:
            batches.append(batch)
            on_batch(batch)

        try:
            return await device.run(spec, 1, record, asyncio.Event()), batches
        finally:
            await device.close()

    return asyncio.run(main())


def _cut_once_after(t_s: float, proxy: LinkProxy, seconds: float) -> Callable[[SampleBatch], None]:
    def on_batch(batch: SampleBatch) -> None:
        if proxy.cuts == 0 and batch.columns[0, -1] >= t_s:
            proxy.cut(seconds)

    return on_batch


def test_link_lost_beyond_the_watchdog_interrupts_the_run_with_the_brick_log(
    proxy: LinkProxy, vbrick: VirtualBrick, image: bytes
) -> None:
    """Out of range for 2 s at t ≈ 1 s: the brick's watchdog stops the motor, and once the link
    is back the partial log is downloaded: outcome interrupted, the reason, the samples."""
    device = _device(proxy.url, image)
    result, batches = _run(device, STEP, _cut_once_after(1.0, proxy, 2.0))
    assert result.outcome == "interrupted"
    assert result.reason is not None
    assert "link to the brick was lost" in result.reason and "watchdog" in result.reason
    n = result.n_samples
    assert 100 <= n < 100 + WATCHDOG_MS // 10 + 30  # ran on until the watchdog bound, no longer
    expected = simulate(STEP, NxtPlant.from_seed(SEED)).columns[:, :n]
    assert_array_equal(result.columns[:, : n - 1], expected[:, : n - 1])
    live = np.hstack([b.columns for b in batches])
    assert live.shape[1] < n  # the log holds samples the live stream never delivered
    assert vbrick.plant.power == 0


def test_a_short_blip_is_ridden_out_and_the_run_completes(
    proxy: LinkProxy, vbrick: VirtualBrick, image: bytes
) -> None:
    """A 0.2 s cut (well within the default 2 s watchdog): the device reconnects and the run
    completes with the whole log, identical to the simulation of the same motor."""
    device = _device(proxy.url, image, watchdog_ms=2000)
    result, _ = _run(device, STEP, _cut_once_after(1.0, proxy, 0.2))
    assert (result.outcome, result.reason) == ("completed", None)
    assert_array_equal(result.columns, simulate(STEP, NxtPlant.from_seed(SEED)).columns)
    assert proxy.cuts == 1
    assert vbrick.plant.power == 0


def test_link_that_never_comes_back_fails_the_run_without_hanging(
    proxy: LinkProxy, vbrick: VirtualBrick, image: bytes
) -> None:
    """Gone for good: the run fails with the reason after the recovery window; the brick's
    watchdog has stopped the motor on its own."""
    device = _device(proxy.url, image)
    result, _ = _run(device, STEP, _cut_once_after(0.5, proxy, 3600.0))
    assert result.outcome == "failed"
    assert result.reason is not None and "link to the brick" in result.reason
    assert vbrick.plant.power == 0


@pytest.mark.parametrize("fault", [Fault.UNPLUGGED, Fault.STALL])
def test_motor_fault_mid_run_keeps_the_run_and_stops_the_motor(
    vbrick: VirtualBrick, image: bytes, fault: Fault
) -> None:
    """The motor unplugged or blocked at t ≈ 0.5 s while the brick answers: the run completes
    (the brick cannot tell), the log shows the angle frozen from then on, the motor ends at 0."""
    spec = RunSpec(ts_ms=10, duration_s=1.5, reference=Pulse(40.0, 1.5, 3.0))
    with VirtualBrickServer(vbrick, realtime=True) as server:
        device = _device(server.url, image)

        def on_batch(batch: SampleBatch) -> None:
            if batch.columns[0, -1] >= 0.5 and vbrick.plant.fault is Fault.NONE:
                vbrick.plant.set_fault(fault)

        result, _ = _run(device, spec, on_batch)
    assert result.outcome == "completed"
    y = result.columns[2]
    assert y[40] > 20.0  # it was turning before the fault
    frozen = y[-30:]
    assert np.ptp(frozen) <= 3.0  # no motion after it (backlash and encoder aside)
    assert vbrick.plant.power == 0


def test_runner_left_running_by_a_crashed_driver_is_taken_over(
    vbrick: VirtualBrick, image: bytes
) -> None:
    """A driver that vanished mid-run leaves the runner going; the next device stops it and runs
    its own spec cleanly."""
    spec = RunSpec(ts_ms=10, duration_s=0.8, reference=Pulse(20.0, 0.4, 0.8))
    with VirtualBrickServer(vbrick, realtime=True) as server, LinkProxy(server.url) as link:
        first = _device(link.url, image)
        first.recover_s = 0.0
        _run(first, STEP, _cut_once_after(0.3, link, 3600.0))
        second = _device(server.url, image)
        result, _ = _run(second, spec, lambda batch: None)
    assert result.outcome == "completed"
    assert_array_equal(result.columns, simulate(spec, NxtPlant.from_seed(SEED)).columns)
