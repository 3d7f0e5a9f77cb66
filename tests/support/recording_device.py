"""A simulated station that remembers which runs it executed (to tell a run done twice)."""

from __future__ import annotations

import asyncio

from hardware.control.spec import RunSpec
from hardware.station.agent import StationConfig
from hardware.station.device import BatchCallback, RunResult
from hardware.station.sim_device import SimDevice


class RecordingSim(SimDevice):
    """A :class:`SimDevice` that appends each run id it starts to ``executed`` and, once the
    run is over on the motor, to ``finished`` (lists that the test reads from its own thread;
    appending is atomic)."""

    def __init__(
        self, *, name: str, executed: list[int], finished: list[int], realtime: bool = True
    ) -> None:
        super().__init__(name=name, realtime=realtime)
        self.executed, self.finished = executed, finished

    async def run(
        self, spec: RunSpec, run_id: int, on_batch: BatchCallback, cancel_event: asyncio.Event
    ) -> RunResult:
        """Record ``run_id``, run on the simulated motor, record that it is over."""
        self.executed.append(run_id)
        try:
            return await super().run(spec, run_id, on_batch, cancel_event)
        finally:
            self.finished.append(run_id)


def recording_station(
    token: str,
    name: str,
    executed: list[int],
    finished: list[int] | None = None,
    *,
    backoff_initial_s: float = 0.5,
    backoff_max_s: float = 10.0,
) -> tuple[StationConfig, RecordingSim]:
    """A real-time simulated station whose runs are recorded in ``executed`` (and ``finished``,
    see :class:`RecordingSim`), and its device; the agent retries a lost connection after
    ``backoff_initial_s`` … ``backoff_max_s`` [s]."""
    finished = [] if finished is None else finished
    device = RecordingSim(name=name, executed=executed, finished=finished)

    def factory() -> SimDevice:
        return device

    config = StationConfig(
        token=token,
        name=name,
        device_factory=factory,
        backoff_initial_s=backoff_initial_s,
        backoff_max_s=backoff_max_s,
    )
    return config, device
