"""Parametric reference signals r(t), simple enough for the brick to generate itself.

Every reference is a frozen dataclass with ``kind``, ``value(t_s)`` and ``to_dict()``; times in
seconds relative to the run start. ``r`` is in the unit of the loop's reference: NXT power units
in open loop, degrees in closed loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import MISSING, asdict, dataclass, fields
from typing import Any, ClassVar

from hardware.control.errors import SpecError

MAX_MAGNITUDE = 1e6


@dataclass(frozen=True)
class Step:
    """``offset`` before ``delay_s``, ``offset + amplitude`` from then on."""

    kind: ClassVar[str] = "step"
    amplitude: float
    delay_s: float = 0.0
    offset: float = 0.0

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        return self.offset + (self.amplitude if t_s >= self.delay_s else 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included."""
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class Pulse:
    """Pulse train: ``amplitude`` for ``width_s`` at the start of every ``period_s``.

    The paper's Lab 1 input is amplitude 20, width 2.5 s, period 5 s. With ``amplitude2`` the
    train has two heights: period n = ⌊(t − delay_s)/period_s⌋ (counted with the same 1e-9 s
    tolerance as the edges) is ``amplitude`` high when n is even and ``amplitude2`` high when n
    is odd; a response at two heights separates a dead zone from the gain. ``None``: one
    height, the classic train.
    """

    kind: ClassVar[str] = "pulse"
    amplitude: float
    width_s: float
    period_s: float
    delay_s: float = 0.0
    offset: float = 0.0
    amplitude2: float | None = None

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        if t_s < self.delay_s:
            return self.offset
        since = t_s - self.delay_s
        phase = math.fmod(since, self.period_s)
        started = phase > self.period_s - 1e-9  # fmod lands just below a period's start
        height = self.amplitude
        if self.amplitude2 is not None and _odd_period(since, phase, self.period_s, started):
            height = self.amplitude2
        if started:
            phase = 0.0
        # Sample instants land on k·Ts exactly in decimal but not in binary floating point.
        on = phase < self.width_s - 1e-9
        return self.offset + (height if on else 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included; no ``amplitude2`` for a one-height train."""
        data = {"kind": self.kind, **asdict(self)}
        if self.amplitude2 is None:
            del data["amplitude2"]
        return data


def _odd_period(since_s: float, phase_s: float, period_s: float, started: bool) -> bool:
    """Whether the period that ``since_s`` [s] after the train's start lies in is odd.

    ``phase_s = fmod(since_s, period_s)`` is exact, so ``since_s − phase_s`` is a whole number
    of periods (up to rounding); ``started``: the phase lay within 1e-9 s below a period's
    start, which then counts as begun, as for the edges. Counts from 2**53 on are even. The
    array form in runtime_kernels.py repeats these float operations.
    """
    periods = float(round(min((since_s - phase_s) / period_s, 2.0**53)))
    if started:
        periods += 1.0
    return math.fmod(periods, 2.0) == 1.0


@dataclass(frozen=True)
class Ramp:
    """``offset`` until ``delay_s``, then rising at ``slope_per_s``."""

    kind: ClassVar[str] = "ramp"
    slope_per_s: float
    delay_s: float = 0.0
    offset: float = 0.0

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        return self.offset + self.slope_per_s * max(0.0, t_s - self.delay_s)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included."""
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude·sin(2π·freq_hz·t + phase_rad)``."""

    kind: ClassVar[str] = "sine"
    amplitude: float
    freq_hz: float
    phase_rad: float = 0.0
    offset: float = 0.0

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        angle = 2 * math.pi * self.freq_hz * t_s + self.phase_rad
        return self.offset + self.amplitude * math.sin(angle)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included."""
        return {"kind": self.kind, **asdict(self)}


@dataclass(frozen=True)
class Chirp:
    """Linear frequency sweep from ``f0_hz`` to ``f1_hz`` over ``sweep_s``, from ``delay_s``.

    With τ = t − delay_s: ``offset`` for τ < 0, then
    ``offset + amplitude·sin(2π(f0·τ + (f1 − f0)·τ²/(2·sweep_s)))`` while τ ≤ sweep_s (the
    instantaneous frequency rises linearly from f0 at τ = 0 to f1 at τ = sweep_s), and
    ``offset`` again after the sweep.
    """

    kind: ClassVar[str] = "chirp"
    amplitude: float
    f0_hz: float
    f1_hz: float
    sweep_s: float
    delay_s: float = 0.0
    offset: float = 0.0

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        tau = t_s - self.delay_s
        if tau < 0.0 or tau > self.sweep_s:
            return self.offset
        cycles = self.f0_hz * tau + (self.f1_hz - self.f0_hz) * tau * tau / (2.0 * self.sweep_s)
        return self.offset + self.amplitude * math.sin(2 * math.pi * cycles)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included."""
        return {"kind": self.kind, **asdict(self)}


Reference = Step | Pulse | Ramp | Sine | Chirp
_KINDS: dict[str, type[Reference]] = {cls.kind: cls for cls in (Step, Pulse, Ramp, Sine, Chirp)}
_POSITIVE = {"width_s", "period_s", "freq_hz", "f1_hz", "sweep_s"}
_NON_NEGATIVE = {"delay_s", "f0_hz"}


def _number(field: str, raw: object) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        raise SpecError(field, "must be a number")
    value = float(raw)
    if not math.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise SpecError(field, f"must be finite and at most {MAX_MAGNITUDE:g} in magnitude")
    return value


def _checked(field: str, name: str, value: float) -> float:
    checks: list[tuple[set[str], Callable[[float], bool], str]] = [
        (_POSITIVE, lambda v: v > 0, "must be greater than 0"),
        (_NON_NEGATIVE, lambda v: v >= 0, "must not be negative"),
    ]
    for names, ok, reason in checks:
        if name in names and not ok(value):
            raise SpecError(field, reason)
    return value


def reference_from_dict(data: dict[str, Any]) -> Reference:
    """Build a reference from ``{"kind": ..., params}``; raises ``SpecError`` naming the field."""
    if not isinstance(data, dict):
        raise SpecError("reference", "must be an object with a 'kind'")
    kind = data.get("kind")
    cls = _KINDS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise SpecError("reference.kind", f"must be one of {sorted(_KINDS)}")
    params = {f.name: f for f in fields(cls)}
    unknown = set(data) - set(params) - {"kind"}
    if unknown:
        raise SpecError(f"reference.{sorted(unknown)[0]}", f"is not a parameter of {kind}")
    values: dict[str, float] = {}
    for name, spec_field in params.items():
        path = f"reference.{name}"
        given = data.get(name)
        if given is None and spec_field.default is MISSING:
            raise SpecError(path, "is required")
        if given is not None or (name in data and spec_field.default is not None):
            values[name] = _checked(path, name, _number(path, given))
    reference = cls(**values)
    if isinstance(reference, Pulse) and reference.width_s > reference.period_s:
        raise SpecError("reference.width_s", "must not exceed period_s")
    return reference
