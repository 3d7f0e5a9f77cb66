"""The device interface the agent drives: a simulated motor or a real NXT brick.

A device executes one :class:`~hardware.control.spec.RunSpec` at a time. While it runs it hands
batches of samples to a callback (the agent turns them into live frames); at the end it returns
a :class:`RunResult` holding the complete, authoritative log. A device with blocking I/O (a
serial port) does that I/O in a worker thread, never in the event loop.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

from hardware.control.references import Chirp, Pulse, Ramp, Sine, Step
from hardware.control.runtime import RunResult as RunResult
from hardware.control.spec import MAX_ORDER, FloatArray, RunSpec

DeviceKind = Literal["sim", "nxt"]
REFERENCE_KINDS = tuple(sorted(cls.kind for cls in (Chirp, Pulse, Ramp, Sine, Step)))


@dataclass(frozen=True)
class Capabilities:
    """What a device can execute: controller order, shortest Ts [ms], reference kinds, and the
    longest log it can keep (``max_log_samples``; None: no limit of its own)."""

    max_order: int = MAX_ORDER
    min_ts_ms: int = 1
    references: tuple[str, ...] = REFERENCE_KINDS
    max_log_samples: int | None = None

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form for the ``hello`` message."""
        declared: dict[str, Any] = {
            "max_order": self.max_order,
            "min_ts_ms": self.min_ts_ms,
            "references": list(self.references),
        }
        if self.max_log_samples is not None:
            declared["max_log_samples"] = self.max_log_samples
        return declared


@dataclass(frozen=True)
class DeviceInfo:
    """Identity and health of a device, as reported in ``hello`` and heartbeats.

    ``battery_mv`` is the brick's battery voltage [mV], or None when unknown (simulators).
    """

    kind: DeviceKind
    simulated: bool
    name: str
    firmware: str | None = None
    battery_mv: int | None = None
    capabilities: Capabilities = field(default_factory=Capabilities)

    def to_dict(self) -> dict[str, Any]:
        """The ``device`` object of the ``hello`` message."""
        return {
            "kind": self.kind,
            "simulated": self.simulated,
            "name": self.name,
            "firmware": self.firmware,
            "battery_mv": self.battery_mv,
        }


@dataclass(frozen=True)
class SampleBatch:
    """Consecutive samples of a run: ``columns`` (C, N) starting at sample ``first_index``."""

    first_index: int
    columns: FloatArray

    @property
    def n_samples(self) -> int:
        """Number of samples in the batch."""
        return int(self.columns.shape[1])


BatchCallback = Callable[[SampleBatch], None]


class Device(Protocol):
    """What the agent needs from a station's hardware (or its simulator)."""

    def info(self) -> DeviceInfo:
        """Identity, firmware and battery of the device (cheap; no I/O)."""
        ...

    async def run(
        self,
        spec: RunSpec,
        run_id: int,
        on_batch: BatchCallback,
        cancel_event: asyncio.Event,
    ) -> RunResult:
        """Execute ``spec`` and return its result; the motor is at power 0 afterwards.

        ``on_batch`` is called (synchronously, it must not block) with every batch of new
        samples, roughly every 20 ms of run time. Setting ``cancel_event`` ends the run with
        outcome ``stopped`` and reason ``cancelled``.
        """
        ...

    async def safe_stop(self) -> None:
        """Stop the motor now (power 0); safe to call at any time, also twice."""
        ...


@runtime_checkable
class Identifiable(Protocol):
    """A device that can make its station noticeable (optional: the agent checks for it)."""

    async def identify(self) -> str | None:
        """Make the station noticeable now (a brick beeps), also while a run is going; returns
        a detail for the operator. Raises ``RuntimeError`` or ``OSError`` when it cannot."""
        ...
