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

    The paper's Lab 1 input is amplitude 20, width 2.5 s, period 5 s.
    """

    kind: ClassVar[str] = "pulse"
    amplitude: float
    width_s: float
    period_s: float
    delay_s: float = 0.0
    offset: float = 0.0

    def value(self, t_s: float) -> float:
        """Reference at time ``t_s`` [s]."""
        if t_s < self.delay_s:
            return self.offset
        phase = math.fmod(t_s - self.delay_s, self.period_s)
        if phase > self.period_s - 1e-9:  # fmod lands just below a period's start
            phase = 0.0
        # Sample instants land on k·Ts exactly in decimal but not in binary floating point.
        on = phase < self.width_s - 1e-9
        return self.offset + (self.amplitude if on else 0.0)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form, ``kind`` included."""
        return {"kind": self.kind, **asdict(self)}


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


Reference = Step | Pulse | Ramp | Sine
_KINDS: dict[str, type[Step] | type[Pulse] | type[Ramp] | type[Sine]] = {
    cls.kind: cls for cls in (Step, Pulse, Ramp, Sine)
}
_POSITIVE = {"width_s", "period_s", "freq_hz"}
_NON_NEGATIVE = {"delay_s"}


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
        if name in data:
            path = f"reference.{name}"
            values[name] = _checked(path, name, _number(path, data[name]))
        elif spec_field.default is MISSING:
            raise SpecError(f"reference.{name}", "is required")
    reference = cls(**values)
    if isinstance(reference, Pulse) and reference.width_s > reference.period_s:
        raise SpecError("reference.width_s", "must not exceed period_s")
    return reference
