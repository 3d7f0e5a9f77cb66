"""The universal controller runtime: the single definition of an experiment's semantics.

Every Ts (architecture §2)::

    r = reference(t)            v = [r, y]
    u_cmd = C·x + D·v
    u = clamp(round(u_cmd), −u_max, u_max)      # round half away from zero, an int
    x ← A·x + B·v + E·u                         # E sees the saturated u actually applied
    log (t, r, y, u)

Two conditions end a run early, both with outcome ``stopped`` and a reason, after logging the
sample at which they were detected with ``u = 0``: |y| above ``limits.max_angle_deg``, and a
non-finite ``u_cmd`` (an unstable controller whose state overflowed). Otherwise the run completes
after ``spec.n_samples`` samples.

The arithmetic is plain Python floats on lists: for n ≤ 8 states this is several times faster
per step than numpy, which matters at 1 kHz on a lab PC running many simulated stations. Sums
are accumulated left to right from 0.0 (:func:`dot`), never with ``sum()``, whose rounding
changed in Python 3.12, so that every path computes the same doubles. :meth:`run_loop` runs
whole experiments through kernels specialised for the controller's order
(hardware/control/runtime_kernels.py), bit-identical to :meth:`step` and several times faster.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hardware.control.reference_tables import tabulate
from hardware.control.runtime_kernels import Kernel, Law, Respond, kernel_for
from hardware.control.spec import FloatArray, RunSpec

Outcome = Literal["completed", "failed", "stopped", "interrupted"]
"""``interrupted``: the run was cut short by a fault (e.g. a lost link) and its log is partial."""
N_LOG_COLUMNS = 4
KERNEL_CHUNK = 4096  # samples per batch of tabulated references in run_loop


@dataclass(frozen=True, slots=True)
class Sample:
    """One logged sample: time [s] since the run start, reference, angle [deg], power [-]."""

    t_s: float
    r: float
    y_deg: float
    u: int


def round_half_away(value: float) -> int:
    """Round a finite ``value`` to the nearest integer, halves away from zero (−2.5 → −3)."""
    magnitude = abs(value)
    whole = math.floor(magnitude)
    if magnitude - whole >= 0.5:
        whole += 1
    return int(whole) if value >= 0 else -int(whole)


def dot(coefficients: Sequence[float], values: Sequence[float]) -> float:
    """Σ cᵢ·vᵢ of two equally long sequences, accumulated left to right from 0.0."""
    total = 0.0
    for c, v in zip(coefficients, values, strict=True):
        total += c * v
    return total


def saturate(u_cmd: float, u_max: int) -> int:
    """Integer motor power for a finite command: ``clamp(round(u_cmd), −u_max, u_max)``."""
    # Clamping first is equivalent (the bounds are integers) and keeps huge commands cheap.
    return round_half_away(min(max(u_cmd, -float(u_max)), float(u_max)))


class ControllerRuntime:
    """Executes one :class:`RunSpec`, one sample at a time.

    Call :meth:`step` at ``t_s = k·Ts`` for k = 0, 1, … with the measured angle; stop when
    :attr:`done` is true. :attr:`outcome` and :attr:`reason` then say why. Off the clock,
    :meth:`run_loop` does the same for a whole run against a plant, much faster.
    """

    def __init__(self, spec: RunSpec) -> None:
        """Prepare the controller state ``x = x0`` from ``spec`` (already validated)."""
        self.spec = spec
        self._law = Law.from_spec(spec)
        self._kernel: Kernel | None = kernel_for(self._law)
        self._x: list[float] = spec.controller.x0.astype(float).tolist()
        self._n_total = spec.n_samples
        # The log: t and r of samples [0, m) in lists, and of samples [m, N) in the arrays that
        # kernels tabulated (``_tail``, in order); y and u of all N samples in lists.
        self._log_t: list[float] = []
        self._log_r: list[float] = []
        self._tail: list[tuple[FloatArray, FloatArray]] = []
        self._log_y: list[float] = []
        self._log_u: list[int] = []
        self._samples: list[Sample] = []
        self._pending: list[float] = []  # the references a running kernel iterates over
        self.outcome: Outcome | None = None
        self.reason: str | None = None
        if self._n_total <= 0:
            self.outcome = "failed"
            self.reason = "duration_s is shorter than one sample period"

    @property
    def ts_s(self) -> float:
        """Sample period [s]."""
        return self.spec.ts_ms / 1000.0

    @property
    def n_samples(self) -> int:
        """Number of samples a run that is not stopped early logs."""
        return self._n_total

    @property
    def done(self) -> bool:
        """True once the run has completed or was stopped."""
        return self.outcome is not None

    @property
    def state(self) -> list[float]:
        """A copy of the controller state ``x`` (n values)."""
        return list(self._x)

    @property
    def samples(self) -> list[Sample]:
        """The logged samples, oldest first; one list that grows with the run (do not modify).

        After :meth:`run_loop` the Sample objects are built on first access.
        """
        self._flush_tail()
        built, n = self._samples, len(self._samples)
        if n < len(self._log_u):
            columns = (self._log_t, self._log_r, self._log_y, self._log_u)
            built.extend(map(Sample, *(column[n:] for column in columns)))
        return built

    def columns(self) -> FloatArray:
        """The log as a (4, N) float64 array ``t_s, r, y_deg, u``: ``samples_to_columns``."""
        table = np.empty((N_LOG_COLUMNS, len(self._log_u)), dtype=np.float64)
        head_t, head_r = np.array(self._log_t, np.float64), np.array(self._log_r, np.float64)
        table[0] = np.concatenate([head_t, *(t for t, _ in self._tail)])
        table[1] = np.concatenate([head_r, *(r for _, r in self._tail)])
        table[2], table[3] = self._log_y, self._log_u
        return table

    def _flush_tail(self) -> None:
        for times, refs in self._tail:
            self._log_t.extend(times.tolist())
            self._log_r.extend(refs.tolist())
        self._tail.clear()

    def time_of(self, index: int) -> float:
        """Time [s] of sample ``index`` relative to the run start: ``index·Ts``."""
        return index * self.spec.ts_ms / 1000.0

    def stop(self, reason: str) -> None:
        """End the run now with outcome ``stopped`` (e.g. cancelled by the operator)."""
        if self.outcome is None:
            self.outcome = "stopped"
            self.reason = reason
            self._pending.clear()  # ends a kernel running in run_loop after this sample

    def step(self, t_s: float, y_deg: float) -> Sample:
        """Run one period at time ``t_s`` [s] with the measured angle ``y_deg`` [deg].

        Returns the logged sample; its ``u`` is the power to apply (held) until the next step.
        Raises ``RuntimeError`` when called after the run is done.
        """
        if self.outcome is not None:
            raise RuntimeError("the run is already over")
        r = self.spec.reference.value(t_s)
        u = self._control(r, y_deg)
        sample = Sample(t_s, r, y_deg, u)
        if self._tail:
            self._flush_tail()
        if len(self._samples) == len(self._log_u):
            self._samples.append(sample)
        self._log_t.append(t_s)
        self._log_r.append(r)
        self._log_y.append(y_deg)
        self._log_u.append(u)
        if self.outcome is None and len(self._log_u) >= self._n_total:
            self.outcome = "completed"
        return sample

    def run_loop(self, y_deg: float, respond: Respond) -> None:
        """Run to the end against a plant, from the measured angle ``y_deg`` [deg].

        ``respond(u)`` holds the power ``u`` for one Ts and returns the next measured angle
        [deg]. Exactly equivalent (same log, state and outcome, bit for bit) to::

            while not self.done:
                u = self.step(self.time_of(len(self.samples)), y_deg).u
                if not self.done:
                    y_deg = respond(u)

        but samples that do not stop the run go through a kernel for the controller's order
        (runtime_kernels.py), several times faster. ``respond`` may call :meth:`stop`; an
        exception from it propagates with the log and the state consistent.
        """
        while self.outcome is None:
            start = len(self._log_u)
            end = min(start + KERNEL_CHUNK, self._n_total)
            if self._kernel is not None:
                y_deg = self._run_kernel(self._kernel, start, end, y_deg, respond)
                if len(self._log_u) == end or self.outcome is not None:
                    continue
            u = self.step(self.time_of(len(self._log_u)), y_deg).u
            if self.outcome is None:
                y_deg = respond(u)

    def _run_kernel(
        self, kernel: Kernel, start: int, end: int, y_deg: float, respond: Respond
    ) -> float:
        """Samples ``start``…``end − 1`` (or fewer) through ``kernel``; the next sample's y."""
        times = np.arange(start, end) * self.spec.ts_ms / 1000.0
        try:
            refs = tabulate(self.spec.reference, times)
        except (ArithmeticError, ValueError):
            self._kernel = None  # step() raises it again, at the sample that causes it
            return y_deg
        law, x, log_y, log_u = self._law, self._x, self._log_y, self._log_u
        self._pending = pending = refs.tolist()
        final = end == self._n_total
        last = pending.pop() if final else 0.0  # taken below, without a response
        try:
            y_deg = kernel(law, x, pending, refs, y_deg, respond, log_y, log_u)
            if final and len(log_u) == end - 1 and self.outcome is None:
                self._pending = [last]
                y_deg = kernel(law, x, self._pending, refs[-1:], y_deg, _no_response, log_y, log_u)
                if len(log_u) == end:
                    self.outcome = "completed"
            return y_deg
        finally:
            self._pending = []
            taken = len(log_u) - start
            if taken:
                self._tail.append((times[:taken], refs[:taken]))

    def _control(self, r: float, y: float) -> int:
        law = self._law
        if abs(y) > law.max_angle_deg:
            self.stop(f"|angle| {abs(y):g} deg exceeded the limit of {law.max_angle_deg:g} deg")
            return 0
        x = self._x
        u_cmd = law.d_r * r + law.d_y * y + dot(law.c, x)
        if not math.isfinite(u_cmd):
            self.stop("controller output is not finite (unstable controller state)")
            return 0
        u = saturate(u_cmd, law.u_max)
        if x:
            self._x = [
                dot(row, x) + b[0] * r + b[1] * y + e * u
                for row, b, e in zip(law.a, law.b, law.e, strict=True)
            ]
        return u


def _no_response(u_power: int) -> float:
    """The ``respond`` after a run's last sample: the power is not applied."""
    return math.nan


def samples_to_columns(samples: Sequence[Sample]) -> FloatArray:
    """The (4, N) float64 array with columns ``t_s, r, y_deg, u`` (``messages.LOG_COLUMNS``)."""
    rows = [(s.t_s, s.r, s.y_deg, float(s.u)) for s in samples]
    table = np.array(rows, dtype=np.float64).reshape(len(rows), N_LOG_COLUMNS)
    return np.ascontiguousarray(table.T)


@dataclass(frozen=True)
class RunResult:
    """How a run ended and its complete log, columns ``t_s, r, y_deg, u`` (shape (C, N))."""

    outcome: Outcome
    reason: str | None
    columns: FloatArray

    @property
    def n_samples(self) -> int:
        """Number of logged samples."""
        return int(self.columns.shape[1])

    def summary(self) -> dict[str, Any]:
        """``outcome``, ``reason`` and ``n_samples``, as in the ``run.result`` message."""
        return {"outcome": self.outcome, "reason": self.reason, "n_samples": self.n_samples}

    @classmethod
    def failed(cls, reason: str) -> RunResult:
        """A run that could not execute at all: outcome ``failed``, no samples."""
        return cls("failed", reason, np.zeros((N_LOG_COLUMNS, 0)))
