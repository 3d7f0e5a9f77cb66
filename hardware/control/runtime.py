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
per step than numpy, which matters at 1 kHz on a lab PC running many simulated stations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from hardware.control.spec import FloatArray, RunSpec

Outcome = Literal["completed", "failed", "stopped"]
N_LOG_COLUMNS = 4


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


def saturate(u_cmd: float, u_max: int) -> int:
    """Integer motor power for a finite command: ``clamp(round(u_cmd), −u_max, u_max)``."""
    # Clamping first is equivalent (the bounds are integers) and keeps huge commands cheap.
    return round_half_away(min(max(u_cmd, -float(u_max)), float(u_max)))


class ControllerRuntime:
    """Executes one :class:`RunSpec`, one sample at a time.

    Call :meth:`step` at ``t_s = k·Ts`` for k = 0, 1, … with the measured angle; stop when
    :attr:`done` is true. :attr:`outcome` and :attr:`reason` then say why.
    """

    def __init__(self, spec: RunSpec) -> None:
        """Prepare the controller state ``x = x0`` from ``spec`` (already validated)."""
        ctl = spec.controller
        self.spec = spec
        self._n = ctl.order
        self._a = ctl.A.tolist()
        self._b = ctl.B.tolist()
        self._c = ctl.C[0].tolist()
        self._d_r, self._d_y = (float(v) for v in ctl.D[0])
        self._e = ctl.E[:, 0].tolist()
        self._x: list[float] = ctl.x0.astype(float).tolist()
        self._u_max = spec.limits.u_max
        self._max_angle = spec.limits.max_angle_deg
        self._n_total = spec.n_samples
        self.samples: list[Sample] = []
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

    def time_of(self, index: int) -> float:
        """Time [s] of sample ``index`` relative to the run start: ``index·Ts``."""
        return index * self.spec.ts_ms / 1000.0

    def stop(self, reason: str) -> None:
        """End the run now with outcome ``stopped`` (e.g. cancelled by the operator)."""
        if self.outcome is None:
            self.outcome = "stopped"
            self.reason = reason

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
        self.samples.append(sample)
        if self.outcome is None and len(self.samples) >= self._n_total:
            self.outcome = "completed"
        return sample

    def _control(self, r: float, y: float) -> int:
        if abs(y) > self._max_angle:
            self.stop(f"|angle| {abs(y):g} deg exceeded the limit of {self._max_angle:g} deg")
            return 0
        x = self._x
        u_cmd = (
            self._d_r * r + self._d_y * y + sum(c * xi for c, xi in zip(self._c, x, strict=True))
        )
        if not math.isfinite(u_cmd):
            self.stop("controller output is not finite (unstable controller state)")
            return 0
        u = saturate(u_cmd, self._u_max)
        if self._n:
            self._x = [
                sum(a * xj for a, xj in zip(row, x, strict=True)) + b[0] * r + b[1] * y + e * u
                for row, b, e in zip(self._a, self._b, self._e, strict=True)
            ]
        return u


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
