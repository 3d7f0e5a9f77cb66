"""SimDevice: the runtime against the faithful simulated motor, on the Ts grid, paced or not."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hardware.control.spec import spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.station.device import Device, RunResult, SampleBatch
from hardware.station.sim_device import SimDevice

PULSE = {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0}


def _spec(ts_ms: int, duration_s: float, **extra: Any) -> Any:
    return spec_from_dict({"ts_ms": ts_ms, "duration_s": duration_s, "reference": PULSE, **extra})


def _run(
    device: SimDevice, spec: Any, cancel: asyncio.Event | None = None
) -> tuple[RunResult, list[SampleBatch]]:
    batches: list[SampleBatch] = []

    async def main() -> RunResult:
        return await device.run(spec, 1, batches.append, cancel or asyncio.Event())

    return asyncio.run(main()), batches


def test_sim_device_is_a_device() -> None:
    """SimDevice satisfies the Device protocol and reports itself as simulated."""
    device: Device = SimDevice(name="bench-3")
    info = device.info()
    assert (info.kind, info.simulated, info.name, info.battery_mv) == ("sim", True, "bench-3", None)


def test_paper_pulse_gives_the_same_log_as_the_simulation_of_the_same_motor() -> None:
    """Lab 1 (two pulses of 20 for 2.5 s, Ts = 10 ms) on the device equals ``simulate``."""
    spec = _spec(10, 10.0)
    result, _ = _run(SimDevice(realtime=False, seed=4), spec)
    expected = simulate(spec, NxtPlant.from_seed(4))
    t, r, y, u = result.columns
    assert result.outcome == "completed"
    assert result.n_samples == 1000
    assert_allclose(t, np.arange(1000) * 0.01, atol=1e-12)
    assert_allclose(u, r)
    np.testing.assert_array_equal(result.columns, expected.columns)
    assert np.all(y == np.floor(y))
    assert y[-1] == pytest.approx(2 * y[499], rel=0.05)  # each pulse gains the same angle
    assert np.all(np.diff(y[270:499]) <= 1.0)  # coasts to rest between the pulses


def test_1_khz_run_logs_10000_samples_in_20_ms_batches() -> None:
    """Ts = 1 ms for 10 s gives 10000 samples, sent as contiguous 20-sample batches."""
    spec = _spec(1, 10.0)
    result, batches = _run(SimDevice(realtime=False), spec)
    assert result.n_samples == 10000
    assert [b.first_index for b in batches] == list(range(0, 10000, 20))
    assert all(b.n_samples == 20 for b in batches)
    np.testing.assert_array_equal(np.hstack([b.columns for b in batches]), result.columns)
    np.testing.assert_array_equal(result.columns, simulate(spec, NxtPlant()).columns)


def test_slow_sampling_sends_every_sample() -> None:
    """For Ts ≥ 20 ms each batch holds one sample."""
    result, batches = _run(SimDevice(realtime=False), _spec(50, 1.0))
    assert result.n_samples == 20
    assert [b.n_samples for b in batches] == [1] * 20


def test_proportional_loop_converges_to_a_step() -> None:
    """u = 2·(r − y) brings the motor to a 90° step and holds it there."""
    spec = spec_from_dict(
        {
            "ts_ms": 10,
            "duration_s": 2.0,
            "reference": {"kind": "step", "amplitude": 90},
            "controller": {"D": [[2.0, -2.0]]},
        }
    )
    result, _ = _run(SimDevice(realtime=False), spec)
    y, u = result.columns[2], result.columns[3]
    assert np.all(np.abs(y[-100:] - 90.0) <= 1.0)
    assert np.all(np.abs(u[-100:]) <= 2)
    assert np.max(y) < 90.0 * 1.2


def test_angle_limit_stops_an_open_loop_run() -> None:
    """Past max_angle_deg the run stops with a reason and the motor unpowered."""
    device = SimDevice(realtime=False)
    result, _ = _run(device, _spec(10, 10.0, limits={"max_angle_deg": 100.0}))
    assert result.outcome == "stopped"
    assert result.reason is not None
    assert "limit" in result.reason
    assert result.columns[2, -1] > 100.0
    assert result.columns[3, -1] == 0.0
    assert device.plant.power == 0


def test_cancel_stops_the_run_and_the_motor() -> None:
    """Setting the cancel event ends a paced run as stopped/cancelled with power 0."""
    device = SimDevice(realtime=True)
    cancel = asyncio.Event()
    batches: list[SampleBatch] = []

    def on_batch(batch: SampleBatch) -> None:
        batches.append(batch)
        if len(batches) == 3:
            cancel.set()

    async def main() -> RunResult:
        return await device.run(_spec(10, 30.0), 1, on_batch, cancel)

    result = asyncio.run(main())
    assert (result.outcome, result.reason) == ("stopped", "cancelled")
    assert result.n_samples == 6
    assert device.plant.power == 0


def test_realtime_run_never_gets_ahead_of_the_clock() -> None:
    """Each batch is produced no earlier than the time of its last sample."""
    device = SimDevice(realtime=True)
    start = time.monotonic()
    emitted: list[tuple[float, float]] = []

    def on_batch(batch: SampleBatch) -> None:
        emitted.append((time.monotonic() - start, float(batch.columns[0, -1])))

    async def main() -> RunResult:
        return await device.run(_spec(10, 0.3), 1, on_batch, asyncio.Event())

    result = asyncio.run(main())
    assert result.n_samples == 30
    assert all(wall >= t_s - 0.002 for wall, t_s in emitted)
    assert emitted[-1][0] >= 0.29 - 0.002


def test_a_late_run_catches_up_without_losing_samples() -> None:
    """When the clock jumps ahead, the overdue samples are all taken at once."""
    calls = iter([0.0])

    def clock() -> float:
        return next(calls, 1e6)  # after the start every deadline is long past

    device = SimDevice(realtime=True, clock=clock)
    result, batches = _run(device, _spec(10, 10.0))
    assert result.n_samples == 1000
    assert sum(b.n_samples for b in batches) == 1000


def test_motor_is_stopped_when_the_callback_fails() -> None:
    """An exception escaping the run still leaves the motor at power 0."""
    device = SimDevice(realtime=False)

    def on_batch(batch: SampleBatch) -> None:
        raise RuntimeError("viewer went away")

    async def main() -> RunResult:
        return await device.run(_spec(10, 10.0), 1, on_batch, asyncio.Event())

    with pytest.raises(RuntimeError):
        asyncio.run(main())
    assert device.plant.power == 0


def test_seeded_stations_differ_but_are_reproducible() -> None:
    """Two devices with one seed agree; another seed gives another motor."""
    runs = [_run(SimDevice(realtime=False, seed=s), _spec(10, 3.0))[0] for s in (1, 1, 2)]
    assert_allclose(runs[0].columns, runs[1].columns)
    assert runs[0].columns[2, -1] != runs[2].columns[2, -1]
