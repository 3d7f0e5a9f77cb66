"""NxtDevice against the virtual brick over TCP: identify, upload, runs, cancel, link loss."""

from __future__ import annotations

import asyncio
import itertools
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_array_equal

from hardware.control.references import Chirp, Pulse, Step
from hardware.control.spec import RunSpec
from hardware.nxt import replies
from hardware.nxt.device import IDENTIFY_TONE, NxtDevice, NxtDeviceError
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner.build import SOURCE_PATH, runner_image
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant
from hardware.sim.vbrick import VirtualBrick
from hardware.sim.vbrick_server import VirtualBrickServer
from hardware.station.device import RunResult, SampleBatch

SEED = 11
PULSE = RunSpec(ts_ms=10, duration_s=1.5, reference=Pulse(20.0, 0.4, 0.8))
LONG = RunSpec(ts_ms=10, duration_s=20.0, reference=Step(25.0))
TWO_HEIGHTS = RunSpec(ts_ms=10, duration_s=1.6, reference=Pulse(20.0, 0.2, 0.4, 0.1, 0.0, 12.0))
CHIRP = RunSpec(ts_ms=5, duration_s=2.0, reference=Chirp(40.0, 0.5, 6.0, 1.5, 0.2, 5.0))


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One nbc build of the runner for the whole session."""
    path = tmp_path_factory.mktemp("runner")
    runner_image(path)
    return path


@pytest.fixture
def vbrick() -> VirtualBrick:
    """A virtual brick with a seeded plant."""
    return VirtualBrick(NxtPlant.from_seed(SEED))


@pytest.fixture
def server(vbrick: VirtualBrick) -> Iterator[VirtualBrickServer]:
    """The brick served in real time on a free local port; all threads joined afterwards."""
    with VirtualBrickServer(vbrick, realtime=True) as served:
        yield served
    assert not [t for t in threading.enumerate() if t.name.startswith(("vbrick", "asyncio"))]


@pytest.fixture
def device(server: VirtualBrickServer, cache_dir: Path) -> NxtDevice:
    """A device for the served brick (each test closes it inside its event loop)."""
    return NxtDevice(server.url, cache_dir=cache_dir, timeout_s=5.0)


@dataclass
class Outcome:
    """What a run produced: the result and every live batch, in arrival order."""

    result: RunResult
    batches: list[SampleBatch] = field(default_factory=list)


def _run(
    device: NxtDevice,
    spec: RunSpec,
    *,
    on_first_batch: Callable[[asyncio.Event], None] | None = None,
    close: bool = True,
) -> Outcome:
    """Run ``spec`` in a fresh event loop; ``on_first_batch`` gets the cancel event."""

    async def main() -> Outcome:
        cancel = asyncio.Event()
        batches: list[SampleBatch] = []

        def on_batch(batch: SampleBatch) -> None:
            batches.append(batch)
            if len(batches) == 1 and on_first_batch is not None:
                on_first_batch(cancel)

        try:
            result = await device.run(spec, 1, on_batch, cancel)
        finally:
            if close:
                await device.close()
        return Outcome(result, batches)

    return asyncio.run(main())


def _power(vbrick: VirtualBrick, port: int = 0) -> int:
    reply = vbrick.handle(bytes((0x00, 0x06, port)))
    assert reply is not None
    return replies.parse_output_state(reply).power_pct


def test_identify(device: NxtDevice, server: VirtualBrickServer) -> None:
    """info(): kind nxt, not simulated, the brick's name, firmware x.yy, battery, capabilities."""
    before = device.info()
    assert (before.kind, before.simulated, before.name, before.firmware) == (
        "nxt",
        False,
        server.url,
        None,
    )

    async def main() -> None:
        await device.connect()
        await device.close()

    asyncio.run(main())
    info = device.info()
    assert (info.kind, info.simulated, info.name) == ("nxt", False, "NXT")
    assert (info.firmware, info.battery_mv) == ("1.29", 7500)
    assert (info.capabilities.max_order, info.capabilities.min_ts_ms) == (8, 1)
    assert info.capabilities.max_log_samples == 20_000  # the runner's log, declared in the hello
    assert info.capabilities.to_dict()["max_log_samples"] == 20_000
    assert NxtDevice(server.url, name="bench 3").info().name == "bench 3"


def test_runner_uploaded_once(
    server: VirtualBrickServer, vbrick: VirtualBrick, cache_dir: Path
) -> None:
    """A missing runner is compiled and uploaded; the next connection finds it and skips it."""
    assert vbrick.fs.content(rp.RUNNER_FILENAME) is None
    first, second = (NxtDevice(server.url, cache_dir=cache_dir) for _ in range(2))

    async def main() -> None:
        for device in (first, second):
            await device.connect()
            await device.close()

    asyncio.run(main())
    assert (first.uploads, second.uploads) == (1, 0)
    assert vbrick.fs.content(rp.RUNNER_FILENAME) == (cache_dir / rp.RUNNER_FILENAME).read_bytes()


def test_an_older_runner_is_replaced_and_other_programs_are_kept(
    server: VirtualBrickServer, vbrick: VirtualBrick, cache_dir: Path
) -> None:
    """A brick with an older runner (another digest) and a student's own program: the current
    runner is uploaded, the old one deleted, the other program left alone."""
    for name in ("nxr1_000000.rxe", "mybot.rxe"):
        _, handle = vbrick.fs.open_write(name, 3)
        vbrick.fs.write(handle, b"rxe")
        vbrick.fs.close(handle)
    device = NxtDevice(server.url, cache_dir=cache_dir)

    async def main() -> None:
        await device.connect()
        await device.close()

    asyncio.run(main())
    assert device.uploads == 1
    assert set(vbrick.fs.names()) >= {rp.RUNNER_FILENAME, "mybot.rxe"}
    assert "nxr1_000000.rxe" not in vbrick.fs.names()


def test_the_runner_name_changes_with_its_source() -> None:
    """The file name carries the source's digest: an edited runner.nxc is a new program."""
    source = SOURCE_PATH.read_bytes()
    assert rp.runner_filename(source) == rp.RUNNER_FILENAME
    edited = rp.runner_filename(source + b"\n// edited\n")
    assert edited != rp.RUNNER_FILENAME and edited.startswith(rp.RUNNER_PREFIX)
    stem, ext = edited.split(".")
    assert len(stem) <= 15 and ext == "rxe"


def test_open_loop_pulse_equals_simulate(device: NxtDevice, vbrick: VirtualBrick) -> None:
    """The downloaded log is simulate() on an identically seeded plant; live batches match it."""
    outcome = _run(device, PULSE)
    result = outcome.result
    assert (result.outcome, result.reason, result.n_samples) == ("completed", None, 150)
    expected = simulate(PULSE, NxtPlant.from_seed(SEED))
    assert_array_equal(result.columns, expected.columns)
    batches = outcome.batches
    assert len(batches) > 1
    assert batches[0].first_index == 0
    for before, after in itertools.pairwise(batches):
        assert after.first_index == before.first_index + before.n_samples
    live = np.hstack([b.columns for b in batches])
    assert_array_equal(live, result.columns[:, : live.shape[1]])
    assert _power(vbrick) == 0


def test_open_loop_two_height_pulse_equals_simulate(
    device: NxtDevice, vbrick: VirtualBrick
) -> None:
    """The Lab 1 dead-zone input: pulses of 20 and 12 in turn; the log is simulate()'s."""
    result = _run(device, TWO_HEIGHTS).result
    assert (result.outcome, result.reason, result.n_samples) == ("completed", None, 160)
    expected = simulate(TWO_HEIGHTS, NxtPlant.from_seed(SEED))
    assert_array_equal(result.columns, expected.columns)
    assert set(result.columns[1]) == {0.0, 20.0, 12.0}
    assert _power(vbrick) == 0


def test_open_loop_chirp_equals_simulate(device: NxtDevice, vbrick: VirtualBrick) -> None:
    """A chirp on the brick: t, y and u of the log are simulate()'s, and r is its float32 (the
    log file holds r in float32); the live view has the float64 r."""
    outcome = _run(device, CHIRP)
    result = outcome.result
    assert (result.outcome, result.reason, result.n_samples) == ("completed", None, 400)
    expected = simulate(CHIRP, NxtPlant.from_seed(SEED)).columns
    assert_array_equal(result.columns[[0, 2, 3]], expected[[0, 2, 3]])
    assert_array_equal(result.columns[1], expected[1].astype(np.float32))
    assert outcome.batches
    for batch in outcome.batches:
        span = slice(batch.first_index, batch.first_index + batch.n_samples)
        assert_array_equal(batch.columns, expected[:, span])
    assert len(set(result.columns[3])) > 40  # the power swept through many values
    assert _power(vbrick) == 0


def test_cancel_mid_run_stops_the_motor(device: NxtDevice, vbrick: VirtualBrick) -> None:
    """Cancelling sends X: outcome stopped, reason cancelled, a short log, power 0 after."""
    outcome = _run(device, LONG, on_first_batch=lambda cancel: cancel.set())
    result = outcome.result
    assert (result.outcome, result.reason) == ("stopped", "cancelled")
    assert 0 < result.n_samples < LONG.n_samples
    assert_array_equal(result.columns[0], np.arange(result.n_samples) * 0.01)
    assert _power(vbrick) == 0


def test_link_drop_mid_run_is_recovered_and_the_next_run_uses_the_new_link(
    device: NxtDevice, server: VirtualBrickServer, vbrick: VirtualBrick
) -> None:
    """A link dropped by the brick mid-run is re-opened at once and the run completes with its
    whole log; the next run goes over that same new link."""
    outcome = _run(
        device, PULSE, on_first_batch=lambda _: server.drop_connection_after(3), close=False
    )
    result = outcome.result
    assert (result.outcome, result.reason, result.n_samples) == ("completed", None, 150)
    assert_array_equal(result.columns, simulate(PULSE, NxtPlant.from_seed(SEED)).columns)
    assert device.connected
    again = _run(device, PULSE)
    assert again.result.outcome == "completed"
    assert again.result.n_samples == PULSE.n_samples
    assert server.connections == 2
    assert _power(vbrick) == 0


def test_closed_server_fails_the_run(device: NxtDevice, server: VirtualBrickServer) -> None:
    """The brick vanishing mid-run gives a failed result, not a hang."""
    device.recover_s = 0.5  # the recovery window itself: tests/hardware/test_nxt_faults.py
    outcome = _run(device, LONG, on_first_batch=lambda _: server.close())
    assert outcome.result.outcome == "failed"
    assert outcome.result.reason is not None


def test_unreachable_brick_fails_cleanly(cache_dir: Path) -> None:
    """Nothing listening: the run fails with the reason, safe_stop is a no-op."""
    device = NxtDevice("tcp://127.0.0.1:9", cache_dir=cache_dir)
    outcome = _run(device, PULSE)
    assert outcome.result.outcome == "failed"
    assert outcome.result.reason is not None and "cannot open" in outcome.result.reason


def test_identify_beeps_on_an_idle_brick(device: NxtDevice, vbrick: VirtualBrick) -> None:
    """identify() opens the link if needed and plays 880 Hz for 300 ms (acknowledged)."""

    async def main() -> str:
        try:
            return await device.identify()
        finally:
            await device.close()

    assert asyncio.run(main()) == "beeped"
    assert vbrick.tones == [IDENTIFY_TONE] == [(880, 300)]


def test_identify_during_a_run_beeps_and_leaves_the_run_alone(
    device: NxtDevice, vbrick: VirtualBrick
) -> None:
    """A beep in the middle of a run goes out beside the runner's traffic; the log is still
    exactly the simulation's."""

    async def main() -> tuple[str, RunResult]:
        first_batch = asyncio.Event()
        run = asyncio.create_task(
            device.run(PULSE, 1, lambda _: first_batch.set(), asyncio.Event())
        )
        try:
            await asyncio.wait_for(first_batch.wait(), 30)
            detail = await device.identify()
            return detail, await run
        finally:
            await device.close()

    detail, result = asyncio.run(main())
    assert detail == "beeped (a run is going)"
    assert vbrick.tones == [(880, 300)]
    assert (result.outcome, result.n_samples) == ("completed", 150)
    assert_array_equal(result.columns, simulate(PULSE, NxtPlant.from_seed(SEED)).columns)


def test_identify_on_an_unreachable_brick_says_why(cache_dir: Path) -> None:
    """Nothing listening: NxtDeviceError naming the brick, for the agent to report."""
    device = NxtDevice("tcp://127.0.0.1:9", cache_dir=cache_dir)
    with pytest.raises(NxtDeviceError, match=r"cannot open tcp://127\.0\.0\.1:9"):
        asyncio.run(device.identify())
