"""SimDevice: a station whose motor is simulated in the agent's process.

The motor is the faithful simulator (:class:`~hardware.sim.plant.NxtPlant`: friction, backlash,
battery sag, 1° encoder). The universal runtime samples and actuates on the Ts grid while the
plant integrates exactly over each period with the power held, as on the brick, so an unpaced
run's log equals :func:`hardware.sim.loop.simulate` of the same spec and plant. Runs are paced
in real time against a monotonic clock: the batch whose last sample is k is computed at
``run_start + k·Ts`` (absolute deadlines, so sleep overshoot never accumulates; a late batch is
computed at once to catch up).
``realtime=False`` runs as fast as possible, for tests and predictions.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable

from hardware.control.runtime import ControllerRuntime, samples_to_columns
from hardware.control.spec import RunSpec
from hardware.sim.plant import NxtPlant
from hardware.station.device import BatchCallback, DeviceInfo, RunResult, SampleBatch

BATCH_MS = 20


class SimDevice:
    """A simulated station implementing :class:`~hardware.station.device.Device`."""

    def __init__(
        self,
        *,
        name: str = "sim",
        plant: NxtPlant | None = None,
        seed: int | None = None,
        realtime: bool = True,
        batch_ms: int = BATCH_MS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Create the device.

        ``plant`` defaults to the nominal station motor, or to one with per-station parameter
        spread drawn from ``seed``. ``batch_ms`` [ms] is the run time covered by one live batch;
        ``clock`` returns monotonic seconds and must match the event loop's clock.
        """
        if plant is None:
            plant = NxtPlant.from_seed(seed) if seed is not None else NxtPlant()
        self.plant = plant
        self.name = name
        self.realtime = realtime
        self.batch_ms = batch_ms
        self._clock = clock
        self.identify_requests = 0
        """How many times :meth:`identify` was asked (there is no speaker to beep)."""

    def info(self) -> DeviceInfo:
        """A simulated device: kind ``sim``, no firmware, no battery reading."""
        return DeviceInfo(kind="sim", simulated=True, name=self.name)

    async def identify(self) -> str:
        """Count the request: a simulated station has no speaker; returns a detail saying so."""
        self.identify_requests += 1
        return "simulated station: nothing to hear (identify request recorded)"

    async def safe_stop(self) -> None:
        """Set the simulated motor's power to 0."""
        self.plant.stop()

    async def run(
        self,
        spec: RunSpec,
        run_id: int,
        on_batch: BatchCallback,
        cancel_event: asyncio.Event,
    ) -> RunResult:
        """Execute ``spec`` on the simulated plant (reset to rest at 0° first).

        ``on_batch`` receives every sample once, in batches of about ``batch_ms`` of run time
        (at least one sample each). Cancelling ends the run with outcome ``stopped``, reason
        ``cancelled``. The motor is at power 0 afterwards, whatever happens.
        """
        runtime = ControllerRuntime(spec)
        self.plant.reset()
        try:
            await self._loop(runtime, on_batch, cancel_event)
        finally:
            await self.safe_stop()
        outcome = runtime.outcome or "stopped"
        return RunResult(outcome, runtime.reason, samples_to_columns(runtime.samples))

    async def _loop(
        self, runtime: ControllerRuntime, on_batch: BatchCallback, cancel_event: asyncio.Event
    ) -> None:
        per_batch = max(1, self.batch_ms // runtime.spec.ts_ms)
        start = self._clock()
        index = 0
        while not runtime.done:
            end = min(index + per_batch, runtime.n_samples)
            if await self._wait_until(start + runtime.time_of(end - 1), cancel_event):
                runtime.stop("cancelled")
                break
            self._advance(runtime, end)
            on_batch(SampleBatch(index, samples_to_columns(runtime.samples[index:])))
            index = len(runtime.samples)

    def _advance(self, runtime: ControllerRuntime, end: int) -> None:
        """Take samples up to index ``end`` (exclusive), integrating the plant between them."""
        ts_ms = runtime.spec.ts_ms
        plant = self.plant
        while len(runtime.samples) < end and not runtime.done:
            k = len(runtime.samples)
            u = runtime.step(runtime.time_of(k), float(plant.angle_deg)).u
            if runtime.done:
                break
            plant.advance(u, ts_ms)

    async def _wait_until(self, deadline: float, cancel_event: asyncio.Event) -> bool:
        """Sleep until ``deadline`` (clock seconds) unless cancelled; True when cancelled."""
        delay = deadline - self._clock() if self.realtime else 0.0
        if delay <= 0:
            await asyncio.sleep(0)  # let the loop breathe, also while catching up
            return cancel_event.is_set()
        try:
            await asyncio.wait_for(cancel_event.wait(), delay)
        except TimeoutError:
            return cancel_event.is_set()
        return True
