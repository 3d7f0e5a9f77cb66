"""One run of the on-brick runner, driven over LCP from a worker thread (blocking I/O).

:class:`RunnerSession` is the PC side of hardware/nxt/runner/PROTOCOL.md for one run: start the
runner, upload the parameter sets with acknowledgement and retry, send ``G``, keep the heartbeat
going, forward the live batches, watch the status outbox for the end (sending ``X`` on cancel),
then download and check the log file, which is the authoritative result. Every method blocks;
:class:`hardware.nxt.device.NxtDevice` calls :meth:`RunnerSession.execute` in a worker thread.
LCP and transport errors propagate (as :class:`~hardware.nxt.errors.NxtError`); a protocol
violation by the runner raises :class:`RunnerSessionError`.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final

import numpy as np

from hardware.control.runtime import Outcome
from hardware.control.spec import RunSpec
from hardware.nxt.brick import Brick
from hardware.nxt.errors import NoActiveProgramError
from hardware.nxt.runner import protocol as rp
from hardware.nxt.runner import upload
from hardware.nxt.runner.protocol import Reason, State
from hardware.nxt.runner.replies import RunnerLog, Status, parse_ack, parse_batch, parse_log
from hardware.nxt.runner.replies import parse_status as _parse_status
from hardware.station.device import RunResult, SampleBatch

POLL_S: Final = 0.02
"""Pause between polls of the outboxes while a run goes [s]."""
ACK_TIMEOUT_S: Final = 1.0
"""How long to wait for a set's acknowledgement (or a status reply) before re-sending [s]."""
MAX_ATTEMPTS: Final = 5
"""Sends of one parameter set (or status query) before the run fails."""
READY_TIMEOUT_S: Final = 5.0
"""How long the runner may take to announce itself after STARTPROGRAM [s]."""
END_MARGIN_S: Final = 10.0
"""Time beyond the run's duration to wait for the final status before giving up [s]."""
MAX_LIVE_READS: Final = 6
"""Live-outbox reads per poll (the queue is 5 deep)."""


class RunnerSessionError(RuntimeError):
    """The runner did not follow its protocol (no ack, no status, a bad log); says why."""


@dataclass(frozen=True)
class _End:
    """The final status and, when we asked for it, whether the end was our abort."""

    status: Status
    cancelled: bool


class RunnerSession:
    """The runner executing ``spec`` on ``brick``'s output ``port`` (0..2).

    ``emit`` receives each live :class:`SampleBatch` (from this worker thread); ``cancel`` is
    set by the owner to abort the run. ``clock`` is monotonic seconds, ``sleep`` pauses [s].
    """

    def __init__(
        self,
        brick: Brick,
        spec: RunSpec,
        *,
        port: int,
        emit: Callable[[SampleBatch], None],
        cancel: threading.Event,
        watchdog_ms: int = rp.DEFAULT_WATCHDOG_MS,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        """Prepare a session; nothing is sent before :meth:`execute`."""
        self.brick, self.spec, self.port = brick, spec, port
        self.emit, self.cancel = emit, cancel
        self.sets = upload.parameter_sets(spec, port=port, watchdog_ms=watchdog_ms)
        self.clock = clock
        self.clean = False
        """True once the runner reported the end of the run (it then idles in DONE)."""
        self.started = False
        """True once the runner confirmed the start: from then on its log file exists."""
        self.started_s: float | None = None
        """When the runner's t = 0 was on ``clock`` (the midpoint of the GO message's write),
        once it confirmed the start: what a camera beside the brick stamps its pictures from."""
        self._next_index = 0

    def execute(self) -> RunResult:
        """Run the whole protocol and return the log as the result (blocking)."""
        with contextlib.suppress(NoActiveProgramError):
            self.brick.stop_program()  # a runner left in DONE by an earlier run
        self.brick.start_program(rp.RUNNER_FILENAME)
        ready = self._status_until(lambda s: True, READY_TIMEOUT_S, query=False)
        if ready.version != rp.RUNNER_VERSION or ready.state != State.IDLE:
            raise RunnerSessionError(f"the runner announced {ready}, expected version 1, idle")
        for parameter_set in self.sets:
            self._upload(parameter_set)
        before = self.clock()
        self.brick.message_write(rp.PARAM_INBOX, upload.go_message(len(self.sets)))
        go_s = (before + self.clock()) / 2
        started = self._status_until(lambda s: s.state != State.IDLE or s.reason != 0)
        if started.state != State.RUNNING:
            self.clean = started.state == State.DONE
            return RunResult.failed(f"the runner refused the run: {_REASONS[started.reason]}")
        self.started, self.started_s = True, go_s
        return self._finish(self._follow())

    def resume(self, brick: Brick, lost: str) -> RunResult:
        """Carry on after the link was lost mid-run (``lost`` says how) on a new ``brick`` link.

        The runner kept going on its own until its watchdog stopped the motor: if it is still
        running, follow it to the end as usual; if it is done, take its log as it is. A run the
        watchdog ended becomes ``interrupted`` with the samples the brick logged. Raises like
        :meth:`execute`.
        """
        self.brick = brick
        while brick.message_read(rp.STATUS_OUTBOX) is not None:
            pass  # statuses queued before the loss are stale
        brick.message_write(rp.CONTROL_INBOX, rp.QUERY)
        status = self._status_until(lambda s: s.state != State.IDLE)
        if status.state == State.RUNNING:
            return self._finish(self._follow())
        result = self._finish(_End(status, self.cancel.is_set()))
        if status.reason == Reason.WATCHDOG:
            return RunResult(
                "interrupted",
                f"the link to the brick was lost mid-run ({lost}); the brick's watchdog "
                f"stopped the motor after {result.n_samples} samples, whose log was recovered",
                result.columns,
            )
        return result

    def _finish(self, end: _End) -> RunResult:
        """Download and check the log of the run that ended with ``end``."""
        self.clean = True
        self._drain_live()
        log = parse_log(self.brick.download(rp.LOG_FILENAME))
        self._check_log(log, end.status)
        outcome, reason = _outcome(log, end, self.spec)
        return RunResult(outcome, reason, log.columns())

    def _upload(self, parameter_set: upload.ParameterSet) -> None:
        for _ in range(MAX_ATTEMPTS):
            for message in parameter_set.messages:
                self.brick.message_write(rp.PARAM_INBOX, message)
            deadline = self.clock() + ACK_TIMEOUT_S
            while self.clock() < deadline:
                text = self.brick.message_read(rp.STATUS_OUTBOX)
                if text is None:
                    time.sleep(POLL_S)
                    continue
                if text[:1] not in ("A", "N"):
                    continue  # a status message: not for us now
                ack = parse_ack(text)
                if ack.set_index != parameter_set.index:
                    continue  # stale
                if ack.ok and ack.checksum == parameter_set.checksum:
                    return
                if not ack.ok:
                    break  # NAK: send the set again
        raise RunnerSessionError(
            f"parameter set {parameter_set.index} was not acknowledged after {MAX_ATTEMPTS} sends"
        )

    def _status_until(
        self,
        wanted: Callable[[Status], bool],
        timeout_s: float = ACK_TIMEOUT_S,
        *,
        query: bool = True,
    ) -> Status:
        """The next status that satisfies ``wanted``; asks with ``Q`` after each silence."""
        for _ in range(MAX_ATTEMPTS if query else 1):
            deadline = self.clock() + timeout_s
            while self.clock() < deadline:
                text = self.brick.message_read(rp.STATUS_OUTBOX)
                if text is None:
                    time.sleep(POLL_S)
                elif text.startswith("V") and wanted(status := _parse_status(text)):
                    return status
            if query:
                self.brick.message_write(rp.CONTROL_INBOX, rp.QUERY)
        raise RunnerSessionError("the runner sent no status message in time")

    def _follow(self) -> _End:
        """Heartbeat, live batches and the status outbox until the runner reports DONE."""
        period_s = rp.HEARTBEAT_PERIOD_MS / 1000.0
        next_beat = self.clock()
        aborted = False
        deadline = self.clock() + self.spec.n_samples * self.spec.ts_ms / 1000.0 + END_MARGIN_S
        while True:
            now = self.clock()
            if self.cancel.is_set() and not aborted:
                self.brick.message_write(rp.CONTROL_INBOX, rp.ABORT)
                aborted = True
            if now >= next_beat:
                self.brick.message_write(rp.CONTROL_INBOX, rp.HEARTBEAT)
                next_beat = max(next_beat + period_s, now)
            self._drain_live()
            text = self.brick.message_read(rp.STATUS_OUTBOX)
            if text is not None and text.startswith("V"):
                status = _parse_status(text)
                if status.state == State.DONE:
                    return _End(status, aborted)
            if now >= deadline:
                raise RunnerSessionError("the runner did not report the end of the run in time")
            time.sleep(POLL_S)

    def _drain_live(self) -> None:
        """Forward what the live outbox holds as batches (best effort: gaps are possible)."""
        ts_ms, reference = self.spec.ts_ms, self.spec.reference
        for _ in range(MAX_LIVE_READS):
            text = self.brick.message_read(rp.LIVE_OUTBOX)
            if text is None:
                return
            batch = parse_batch(text)
            skip = max(0, self._next_index - batch.first_index)  # already forwarded
            if skip >= len(batch.u):
                continue
            first = batch.first_index + skip
            t_s = np.arange(first, first + len(batch.u) - skip, dtype=np.float64) * ts_ms / 1000.0
            r = np.array([reference.value(float(t)) for t in t_s], dtype=np.float64)
            y = np.array(batch.y_deg[skip:], dtype=np.float64)
            u = np.array(batch.u[skip:], dtype=np.float64)
            self._next_index = first + len(u)
            self.emit(SampleBatch(first, np.vstack([t_s, r, y, u])))

    def _check_log(self, log: RunnerLog, status: Status) -> None:
        spec = self.spec
        if (log.version, log.ts_ms, log.planned_samples) != (
            rp.RUNNER_VERSION,
            spec.ts_ms,
            spec.n_samples,
        ):
            raise RunnerSessionError(
                f"the log is of another run (version {log.version}, Ts {log.ts_ms} ms, "
                f"{log.planned_samples} samples planned)"
            )
        if len(log.u) != status.samples or log.reason != status.reason:
            raise RunnerSessionError(
                f"the log holds {len(log.u)} samples ending with {log.reason.name}, the runner "
                f"reported {status.samples} ending with {status.reason.name}"
            )


_REASONS: Final = {
    Reason.NONE: "no reason",
    Reason.COMPLETED: "completed",
    Reason.MAX_ANGLE: "angle limit exceeded",
    Reason.NONFINITE: "controller output is not finite (unstable controller state)",
    Reason.WATCHDOG: "watchdog: the brick stopped the motor, no heartbeat arrived in time",
    Reason.ABORTED: "aborted",
    Reason.BAD_SPEC: "the runner refused the parameters (missing set or value out of range)",
    Reason.LOG_FILE: "the log file could not be created on the brick (flash full?)",
}


def _outcome(log: RunnerLog, end: _End, spec: RunSpec) -> tuple[Outcome, str | None]:
    """Outcome and reason of a finished run, worded as :mod:`hardware.control.runtime` does."""
    reason = end.status.reason
    if reason == Reason.COMPLETED:
        return "completed", None
    if reason == Reason.ABORTED:
        return "stopped", "cancelled" if end.cancelled else _REASONS[reason]
    if reason == Reason.MAX_ANGLE and len(log.y_deg):
        limit = spec.limits.max_angle_deg
        angle = abs(float(log.y_deg[-1]))
        return "stopped", f"|angle| {angle:g} deg exceeded the limit of {limit:g} deg"
    if reason == Reason.NONFINITE:
        return "stopped", _REASONS[reason]
    return "failed", _REASONS[reason]
