"""The PC-side loop: the universal controller runs on the PC, one LCP round trip per sample.

For bricks without the runner (stock firmware, nothing uploaded) and slow sample periods. Every
Ts the PC reads the rotation counter (GETOUTPUTSTATE, one round trip), steps
:class:`~hardware.control.runtime.ControllerRuntime` and sends the power (SETOUTPUTSTATE
without a reply, pipelined). The semantics are the runner's (architecture §2): sample k belongs
to ``t = k·Ts`` and the power is held until the next sample; but the hold is only as exact as the
link is punctual, so:

- before the run, the link is probed (:data:`PROBES` round trips) and a Ts below
  :func:`min_ts_ms_for` of the measured p99 round trip is refused with the figures;
- during the run, a sample that is later than half a period ends the run ``stopped`` with the
  reason (``link too slow``): its data would no longer mean what the log says.

Bluetooth round trips are 30–150 ms with stalls of seconds (nxt-hardware.md §6), so over
Bluetooth this mode suits Ts of a few hundred ms; over USB or the virtual brick, tens of ms.
The motor is set to power 0 in ``finally``, whatever happens.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Final

from hardware.control.runtime import ControllerRuntime, RunResult, samples_to_columns
from hardware.control.spec import RunSpec
from hardware.nxt.brick import Brick
from hardware.station.device import SampleBatch

PROBES: Final = 10
"""Round trips measured before a run to decide whether the link can keep up."""
SAFETY_FACTOR: Final = 3.0
"""Ts must be at least this many p99 round trips (read + scheduling margin)."""
FLOOR_MS: Final = 5
"""The shortest Ts this mode ever accepts [ms]: below it, use the on-brick runner."""
MAX_LATE_FRACTION: Final = 0.5
"""A sample later than this fraction of Ts ends the run."""
BATCH_S: Final = 0.02
"""Live batches cover about this much run time (one sample each when Ts is longer) [s]."""
SETTLE_POLL_S: Final = 0.05
SETTLE_TIMEOUT_S: Final = 2.0


class LinkTooSlowError(ValueError):
    """Ts is below what the link can do in PC-loop mode; the message gives the figures."""


def min_ts_ms_for(p99_round_trip_s: float) -> int:
    """The shortest Ts [ms] for a link whose p99 round trip is ``p99_round_trip_s`` [s]."""
    return max(FLOOR_MS, math.ceil(SAFETY_FACTOR * p99_round_trip_s * 1000.0))


def probe_link(brick: Brick, port: int) -> float:
    """Measure :data:`PROBES` GETOUTPUTSTATE round trips; return their maximum [s]."""
    worst = 0.0
    for _ in range(PROBES):
        started = time.monotonic()
        brick.get_output_state(port)
        worst = max(worst, time.monotonic() - started)
    return worst


def check_link(spec: RunSpec, worst_round_trip_s: float) -> None:
    """Raise :class:`LinkTooSlowError` when ``spec.ts_ms`` is too short for the link."""
    needed = min_ts_ms_for(worst_round_trip_s)
    if spec.ts_ms < needed:
        raise LinkTooSlowError(
            f"Ts {spec.ts_ms} ms is below what this link can do with the loop on the PC: "
            f"round trips up to {worst_round_trip_s * 1000.0:.1f} ms need Ts >= {needed} ms; "
            "use the on-brick runner for faster sampling"
        )


class PcLoopSession:
    """One run of ``spec`` with the controller on the PC, driving ``brick``'s ``port``.

    ``emit`` receives the live batches (in this worker thread); ``cancel`` aborts the run.
    ``clock``/``sleep`` are monotonic seconds and a sleep (tests may pass others).
    """

    def __init__(
        self,
        brick: Brick,
        spec: RunSpec,
        *,
        port: int,
        emit: Callable[[SampleBatch], None],
        cancel: threading.Event,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Remember the parts; nothing is sent until :meth:`execute`."""
        self.brick, self.spec, self.port = brick, spec, port
        self._emit, self._cancel, self._clock = emit, cancel, clock

    def execute(self) -> RunResult:
        """Probe the link, zero the counter at rest, run the loop; the motor ends at power 0.

        Raises :class:`LinkTooSlowError` before anything moves when Ts is too short, and
        :class:`~hardware.nxt.errors.NxtError` when the link fails (the motor is stopped
        first, if the link still allows it).
        """
        check_link(self.spec, probe_link(self.brick, self.port))
        runtime = ControllerRuntime(self.spec)
        try:
            self._zero_at_rest()
            self._loop(runtime)
        finally:
            self.brick.set_output_state(self.port, 0)
        return RunResult(
            runtime.outcome or "stopped", runtime.reason, samples_to_columns(runtime.samples)
        )

    def _zero_at_rest(self) -> None:
        """Power 0, wait until the counter stops changing (bounded), then reset it."""
        brick, port = self.brick, self.port
        brick.set_output_state(port, 0)
        last = brick.get_output_state(port).rotation_count_deg
        deadline = self._clock() + SETTLE_TIMEOUT_S
        while self._clock() < deadline and not self._cancel.wait(SETTLE_POLL_S):
            now = brick.get_output_state(port).rotation_count_deg
            if now == last:
                break
            last = now
        brick.reset_motor_position(port, relative=False)

    def _loop(self, runtime: ControllerRuntime) -> None:
        ts_s = self.spec.ts_ms / 1000.0
        per_batch = max(1, round(BATCH_S / ts_s))
        start, sent = self._clock(), 0
        for k in range(runtime.n_samples if not runtime.done else 0):
            due = start + k * ts_s
            if self._cancel.wait(max(0.0, due - self._clock())):
                runtime.stop("cancelled")
                break
            y = self.brick.get_output_state(self.port).rotation_count_deg
            late_s = self._clock() - due
            if late_s > MAX_LATE_FRACTION * ts_s:
                runtime.stop(
                    f"link too slow: sample {k} was {late_s * 1000.0:.0f} ms late "
                    f"(Ts {self.spec.ts_ms} ms)"
                )
                break
            u = runtime.step(runtime.time_of(k), float(y)).u
            self.brick.set_output_state(self.port, u)
            if len(runtime.samples) - sent >= per_batch or runtime.done:
                self._emit(SampleBatch(sent, samples_to_columns(runtime.samples[sent:])))
                sent = len(runtime.samples)
            if runtime.done:
                break
        if len(runtime.samples) > sent:
            self._emit(SampleBatch(sent, samples_to_columns(runtime.samples[sent:])))
