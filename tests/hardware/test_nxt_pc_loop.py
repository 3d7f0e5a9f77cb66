"""NxtDevice with the loop on the PC, and the idle keep-alive, against the virtual brick."""

from __future__ import annotations

import asyncio
import itertools
import threading
from collections.abc import Iterator

import numpy as np
import pytest

from hardware.control.references import Step
from hardware.control.runtime import saturate
from hardware.control.spec import RunSpec, spec_from_dict
from hardware.nxt.brick import Brick
from hardware.nxt.device import NxtDevice
from hardware.nxt.pc_loop import FLOOR_MS, PcLoopSession
from hardware.nxt.runner import protocol as rp
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import LinkProfile, VirtualBrickServer
from hardware.station.device import RunResult, SampleBatch
from hardware.transports.base import open_transport

KP = 0.4
P_STEP = spec_from_dict(  # Ts 50 ms: well above what loopback needs, even on a busy machine
    {
        "ts_ms": 50,
        "duration_s": 3.0,
        "reference": {"kind": "step", "amplitude": 90},
        "controller": {"D": [[KP, -KP]]},
    }
)


@pytest.fixture
def vbrick() -> VirtualBrick:
    """A stock brick: nothing uploaded."""
    return VirtualBrick(NxtPlant.from_seed(5))


@pytest.fixture
def server(vbrick: VirtualBrick) -> Iterator[VirtualBrickServer]:
    """The brick in real time on a free port."""
    with VirtualBrickServer(vbrick, realtime=True) as served:
        yield served


def _run(device: NxtDevice, spec: RunSpec) -> tuple[RunResult, list[SampleBatch]]:
    async def main() -> tuple[RunResult, list[SampleBatch]]:
        batches: list[SampleBatch] = []
        try:
            return await device.run(spec, 1, batches.append, asyncio.Event()), batches
        finally:
            await device.close()

    return asyncio.run(main())


class LockStep(threading.Event):
    """The loop's clock and cancel event on the brick's simulated time: waiting ``t`` advances
    the (not real-time) brick by ``t``, and nothing else moves time, so a busy machine can make
    no sample late."""

    def __init__(self, brick: VirtualBrick) -> None:
        super().__init__()
        self.brick = brick
        self.now_ms = 0

    def clock(self) -> float:
        """The virtual time [s]."""
        return self.now_ms / 1000.0

    def wait(self, timeout: float | None = None) -> bool:
        """Advance the brick by ``timeout`` [s] (rounded to its 1 ms step) instead of sleeping."""
        step_ms = round((timeout or 0.0) * 1000.0)
        self.brick.advance_ms(step_ms)
        self.now_ms += step_ms
        return self.is_set()


def test_pc_loop_runs_a_closed_loop_without_uploading_anything(vbrick: VirtualBrick) -> None:
    """The PC loop on a stock brick: no runner, no program; the log obeys u = sat(kp·(r − y)),
    the live batches add up to it, and the motor ends at rest near the reference."""
    lockstep = LockStep(vbrick)
    batches: list[SampleBatch] = []
    with VirtualBrickServer(vbrick) as server:
        transport = open_transport(server.url)
        try:
            brick = Brick(transport, timeout_s=5.0)
            session = PcLoopSession(
                brick,
                P_STEP,
                port=0,
                emit=batches.append,
                cancel=lockstep,
                clock=lockstep.clock,
            )
            result = session.execute()
            power = brick.get_output_state(0).power_pct  # after the loop's last, reply-less set
        finally:
            transport.close()
    assert (result.outcome, result.reason) == ("completed", None)
    assert result.n_samples == P_STEP.n_samples == 60
    t, r, y, u = result.columns
    np.testing.assert_allclose(t, np.arange(60) * 0.05, atol=1e-12)
    expected_u = [saturate(KP * (ri - yi), 100) for ri, yi in zip(r, y, strict=True)]
    np.testing.assert_array_equal(u, expected_u)
    assert abs(y[-1] - 90.0) <= 25.0  # P control: it gets there, short of the friction band
    assert y[-1] > 40.0
    assert vbrick.fs.content(rp.RUNNER_FILENAME) is None
    assert vbrick.program is None
    assert power == 0
    live = np.hstack([b.columns for b in batches])
    np.testing.assert_array_equal(live, result.columns)
    for before, after in itertools.pairwise(batches):
        assert after.first_index == before.first_index + before.n_samples


def test_pc_loop_device_runs_over_the_real_time_link(server: VirtualBrickServer) -> None:
    """NxtDevice(loop="pc") on a real-time brick: nothing uploaded, the measured link bound
    reported, and a run that ends with the motor stopped (completed, or stopped as too slow on
    a machine too busy to keep Ts; either way with every sample it took in the log)."""
    device = NxtDevice(server.url, loop="pc", timeout_s=5.0)
    result, batches = _run(device, P_STEP)
    assert device.uploads == 0
    assert device.info().capabilities.min_ts_ms >= FLOOR_MS
    assert result.outcome in {"completed", "stopped"}, result.reason
    if result.outcome == "stopped":
        assert result.reason is not None and result.reason.startswith("link too slow")
    assert result.n_samples > 0
    live = np.hstack([b.columns for b in batches])
    np.testing.assert_array_equal(live, result.columns)


def test_pc_loop_refuses_a_ts_the_link_cannot_keep(vbrick: VirtualBrick) -> None:
    """With 20 ms per telegram, Ts = 10 ms is refused before the motor moves, with the figures."""
    slow = LinkProfile(median_s=0.02, sigma=0.1)
    spec = RunSpec(ts_ms=10, duration_s=1.0, reference=Step(50.0))
    with VirtualBrickServer(vbrick, link=slow, realtime=True) as server:
        device = NxtDevice(server.url, loop="pc", timeout_s=5.0)
        result, batches = _run(device, spec)
    assert (result.outcome, result.n_samples, batches) == ("failed", 0, [])
    assert result.reason is not None
    assert "Ts 10 ms is below what this link can do" in result.reason
    assert "on-brick runner" in result.reason
    assert device.info().capabilities.min_ts_ms > 10
    assert vbrick.plant.angle_deg == 0


def test_a_sample_later_than_half_a_period_stops_the_run(vbrick: VirtualBrick) -> None:
    """The loop's clock jumps 1 s a few samples in: the run stops there, the motor at 0."""
    lockstep = LockStep(vbrick)

    def clock() -> float:  # the brick's time, but one second later from sample 40 on
        return lockstep.clock() + (1.0 if lockstep.now_ms > 40 * P_STEP.ts_ms else 0.0)

    with VirtualBrickServer(vbrick) as server:
        transport = open_transport(server.url)
        try:
            brick = Brick(transport, timeout_s=5.0)
            session = PcLoopSession(
                brick, P_STEP, port=0, emit=lambda b: None, cancel=lockstep, clock=clock
            )
            result = session.execute()
            power = brick.get_output_state(0).power_pct
        finally:
            transport.close()
    assert result.outcome == "stopped"
    assert result.reason is not None and result.reason.startswith("link too slow: sample")
    assert 0 < result.n_samples < P_STEP.n_samples
    assert power == 0


def test_idle_keep_alive_keeps_the_brick_awake() -> None:
    """A connected idle device sends KEEPALIVEs: a brick with a short sleep limit stays awake,
    and the same brick left alone falls asleep."""

    def idle_for(keepalive_s: float) -> tuple[bool, int]:
        brick = VirtualBrick(sleep_limit_ms=400)
        with VirtualBrickServer(brick, realtime=True) as server:
            device = NxtDevice(server.url, loop="pc", keepalive_s=keepalive_s, timeout_s=5.0)

            async def main() -> None:
                await device.connect()
                await asyncio.sleep(1.2)
                await device.close()

            asyncio.run(main())
            return brick.asleep, device.keepalives

    asleep, sent = idle_for(0.1)
    assert not asleep
    assert sent >= 3
    asleep, sent = idle_for(60.0)
    assert asleep
    assert sent == 0
