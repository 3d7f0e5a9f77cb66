"""Devices for tests that need a station's hardware to lack something."""

from __future__ import annotations

import asyncio

from hardware.control.spec import RunSpec
from hardware.station.device import BatchCallback, DeviceInfo, RunResult
from hardware.station.sim_device import SimDevice


class WithoutIdentify:
    """A simulated station without the optional ``identify()`` (as a third-party device)."""

    def __init__(self, *, realtime: bool = False) -> None:
        self._sim = SimDevice(name="plain", realtime=realtime)

    def info(self) -> DeviceInfo:
        """The simulated device's info."""
        return self._sim.info()

    async def run(
        self, spec: RunSpec, run_id: int, on_batch: BatchCallback, cancel_event: asyncio.Event
    ) -> RunResult:
        """Run on the simulated motor."""
        return await self._sim.run(spec, run_id, on_batch, cancel_event)

    async def safe_stop(self) -> None:
        """Stop the simulated motor."""
        await self._sim.safe_stop()
