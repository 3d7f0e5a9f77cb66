"""The run specification that a station executes: reference, compiled controller, limits.

This is what the server sends in ``run.assign`` and what every runtime (the agent's simulated
device, the virtual brick, the on-brick runner, the server's prediction) executes. As a dict::

    {"ts_ms": 10, "duration_s": 10.0,
     "reference": {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5.0,
                   "delay_s": 0.0, "offset": 0.0},
     "controller": {"A": [[...]], "B": [[...]], "C": [[...]], "D": [[d_r, d_y]],
                    "E": [[...]], "x0": [...]},
     "limits": {"u_max": 100, "max_angle_deg": 100000.0}}

Controller matrices follow architecture §2 with ``n`` states: A (n×n), B (n×2) acting on
``v = [r, y]``, C (1×n), D (1×2), E (n×1) fed with the saturated ``u``. ``n`` may be 0 (open
loop: D = [[1, 0]]).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from hardware.control.errors import SpecError
from hardware.control.references import Reference, reference_from_dict

FloatArray = npt.NDArray[np.float64]
MAX_ORDER = 8
MAX_TS_MS = 1000


@dataclass(frozen=True)
class Limits:
    """Safety limits enforced by every runtime.

    ``u_max``: saturation of the integer motor power (1..100). ``max_angle_deg``: the run stops
    with outcome ``stopped`` when |y| exceeds it.
    """

    u_max: int = 100
    max_angle_deg: float = 100_000.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form for the wire."""
        return {"u_max": self.u_max, "max_angle_deg": self.max_angle_deg}


@dataclass(frozen=True)
class LtiController:
    """The universal controller's matrices (architecture §2); see the module docstring."""

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    E: FloatArray
    x0: FloatArray

    @property
    def order(self) -> int:
        """Number of controller states ``n``."""
        return int(self.A.shape[0])

    @classmethod
    def open_loop(cls) -> LtiController:
        """The Lab 1 controller: no state, ``u = r``."""
        empty = np.zeros((0, 0))
        return cls(
            empty,
            np.zeros((0, 2)),
            np.zeros((1, 0)),
            np.array([[1.0, 0.0]]),
            np.zeros((0, 1)),
            np.zeros(0),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form for the wire (nested lists)."""
        names = ("A", "B", "C", "D", "E", "x0")
        return {name: getattr(self, name).tolist() for name in names}


@dataclass(frozen=True)
class RunSpec:
    """One experiment: sample period, duration, reference, controller and limits."""

    ts_ms: int
    duration_s: float
    reference: Reference
    controller: LtiController = field(default_factory=LtiController.open_loop)
    limits: Limits = field(default_factory=Limits)

    @property
    def n_samples(self) -> int:
        """Number of samples the run logs: one per Ts over the duration."""
        return round(self.duration_s * 1000 / self.ts_ms)

    def to_dict(self) -> dict[str, Any]:
        """Plain-dict form for the wire."""
        return {
            "ts_ms": self.ts_ms,
            "duration_s": self.duration_s,
            "reference": self.reference.to_dict(),
            "controller": self.controller.to_dict(),
            "limits": self.limits.to_dict(),
        }


def _matrix(data: dict[str, Any], name: str, shape: tuple[int, int]) -> FloatArray:
    try:
        value = np.array(data.get(name, np.zeros(shape)), dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise SpecError(f"controller.{name}", "must be a matrix of numbers") from err
    if shape[0] * shape[1] == 0 and value.size == 0:
        value = value.reshape(shape)
    if value.shape != shape:
        raise SpecError(f"controller.{name}", f"must have shape {shape}, got {value.shape}")
    if not np.all(np.isfinite(value)):
        raise SpecError(f"controller.{name}", "must contain only finite numbers")
    return value


def controller_from_dict(data: dict[str, Any]) -> LtiController:
    """Parse and check a controller dict; raises ``SpecError`` naming the bad matrix.

    ``D`` is required (a missing one would silently mean u = 0) and only the matrices are
    accepted: an API-level ``{"kind": "open_loop"}`` must be compiled first.
    """
    unknown = set(data) - {"A", "B", "C", "D", "E", "x0"}
    if unknown:
        raise SpecError(f"controller.{sorted(unknown)[0]}", "is not a compiled controller field")
    if "D" not in data:
        raise SpecError("controller.D", "is required")
    try:
        a = np.array(data.get("A", []), dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise SpecError("controller.A", "must be a square matrix of numbers") from err
    n = 0 if a.size == 0 else len(np.atleast_1d(a))  # a scalar A then fails the shape check
    if n > MAX_ORDER:
        raise SpecError("controller.A", f"order {n} exceeds the maximum of {MAX_ORDER}")
    a = _matrix(data, "A", (n, n))
    x0 = _matrix({"x0": [data.get("x0", [0.0] * n)]}, "x0", (1, n))[0]
    return LtiController(
        a,
        _matrix(data, "B", (n, 2)),
        _matrix(data, "C", (1, n)),
        _matrix(data, "D", (1, 2)),
        _matrix(data, "E", (n, 1)),
        x0,
    )


def limits_from_dict(data: dict[str, Any]) -> Limits:
    """Parse and check limits; raises ``SpecError``."""
    u_max = data.get("u_max", 100)
    if not isinstance(u_max, int) or not 1 <= u_max <= 100:
        raise SpecError("limits.u_max", "must be an integer between 1 and 100")
    max_angle = float(data.get("max_angle_deg", 100_000.0))
    if not math.isfinite(max_angle) or max_angle <= 0:
        raise SpecError("limits.max_angle_deg", "must be a positive finite number")
    return Limits(u_max=u_max, max_angle_deg=max_angle)


def _controller_or_open_loop(data: Any) -> LtiController:
    # Same default as RunSpec: a missing controller is the open loop u = r, not u = 0.
    if data is None:
        return LtiController.open_loop()
    if not isinstance(data, dict):
        raise SpecError("controller", "must be an object of matrices")
    return controller_from_dict(data)


def spec_from_dict(data: dict[str, Any]) -> RunSpec:
    """Parse a run spec dict (as sent in ``run.assign``); raises ``SpecError``."""
    ts_ms = data.get("ts_ms")
    if not isinstance(ts_ms, int) or not 1 <= ts_ms <= MAX_TS_MS:
        raise SpecError("ts_ms", f"must be a whole number of milliseconds, 1..{MAX_TS_MS}")
    duration = float(data.get("duration_s", 0.0))
    if not math.isfinite(duration) or duration <= 0:
        raise SpecError("duration_s", "must be a positive finite number of seconds")
    return RunSpec(
        ts_ms=ts_ms,
        duration_s=duration,
        reference=reference_from_dict(data.get("reference", {})),
        controller=_controller_or_open_loop(data.get("controller")),
        limits=limits_from_dict(data.get("limits", {})),
    )
