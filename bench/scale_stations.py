"""The ``stations`` role of ``bench/scale.py --failover``: the project's own station agents.

Real agents (``hardware.station.agent.run_agents``: reconnection with backoff, results kept
until acknowledged and sent again after a reconnect, a run that outlives its connection resumed)
on simulated motors paced in real time, so a server process killed mid-run is met the way a lab
would meet it. Each device records every execution it starts: a run executed twice (assigned
again while, or after, it ran) shows up as two executions of one run id; a resumed run does not,
since the agent goes on with the same execution.

Commands on stdin: ``stop``. At the end it writes the executions to ``cfg["out"]`` (JSON) and
emits ``done``.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import time
from pathlib import Path
from typing import Any

from fanout_load import emit, next_command, read_stdin

from hardware.control.spec import RunSpec
from hardware.station.agent import StationConfig, run_agents
from hardware.station.device import BatchCallback, DeviceInfo, RunResult
from hardware.station.sim_device import SimDevice


class RecordingDevice:
    """A :class:`SimDevice` that notes each run it executes: (station, run, start, end, outcome)."""

    def __init__(self, station: int, executions: list[dict[str, Any]]) -> None:
        self.inner = SimDevice(name=f"F{station:03d}", seed=station)
        self.station, self.executions = station, executions

    def info(self) -> DeviceInfo:
        """The simulated motor's identity."""
        return self.inner.info()

    async def run(
        self, spec: RunSpec, run_id: int, on_batch: BatchCallback, cancel_event: asyncio.Event
    ) -> RunResult:
        """Execute on the simulator, noting the execution (also one cut short by the stop)."""
        record: dict[str, Any] = {"station": self.station, "run_id": run_id}
        record |= {"started_at": time.time(), "ended_at": None, "outcome": None}
        self.executions.append(record)
        result = await self.inner.run(spec, run_id, on_batch, cancel_event)
        record |= {"ended_at": time.time(), "outcome": result.outcome}
        return result

    async def safe_stop(self) -> None:
        """Motor at power 0."""
        await self.inner.safe_stop()


async def run_stations(cfg: dict[str, Any]) -> None:
    """The stations role: ``started`` at once, then agents until ``stop``."""
    logging.basicConfig(level=logging.INFO, format="stations %(levelname)s %(name)s: %(message)s")
    commands = await read_stdin()
    stop = asyncio.Event()
    executions: list[dict[str, Any]] = []

    def device(index: int) -> Any:
        return lambda: RecordingDevice(index, executions)

    stations = [
        StationConfig(token=token, name=f"F{i:03d}", device_factory=device(i))
        for i, token in enumerate(cfg["tokens"])
    ]
    task = asyncio.create_task(run_agents(cfg["ws_url"], stations, stop=stop))
    emit("started", stations=len(stations))
    while await next_command(commands) != "stop":
        pass
    stop.set()
    with contextlib.suppress(TimeoutError):
        await asyncio.wait_for(task, 30)
    _save(Path(cfg["out"]), executions)
    emit("done", executions=len(executions))


def _save(path: Path, executions: list[dict[str, Any]]) -> None:
    path.write_text(json.dumps(executions))
