"""References tabulated for a chunk of samples, bit for bit as ``Reference.value``.

:func:`tabulate` computes ``reference.value(t)`` for many ``t`` at once with array operations
that are the same IEEE-754 operations in the same order as ``value`` (tests/hardware/
test_sim_fastpath.py compares them); the kernels of ``runtime_kernels`` take their references
from it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine, Step
from hardware.control.spec import FloatArray


def tabulate(reference: Reference, times: FloatArray) -> FloatArray:
    """``reference.value(t)`` for every ``t`` in ``times`` [s], bit for bit.

    Step, Pulse, Ramp, Sine and Chirp are computed with array operations that are the same
    IEEE-754 operations in the same order as ``value`` (math.sin stays math.sin, and the chirp
    takes it only where ``value`` does); anything else, and any input on which math.fmod or a
    division would raise, goes through ``value`` element by element. Raises what ``value``
    raises.
    """
    table = _TABLES.get(type(reference))
    if table is not None:
        with np.errstate(all="ignore"):
            values = table(reference, times)
        if values is not None:
            return values
    return np.array([reference.value(t) for t in times.tolist()], dtype=np.float64)


def _step(ref: Step, t: FloatArray) -> FloatArray:
    return ref.offset + np.where(t >= ref.delay_s, ref.amplitude, 0.0)


def _pulse(ref: Pulse, t: FloatArray) -> FloatArray | None:
    since = t - ref.delay_s
    if ref.period_s == 0.0 or not np.isfinite(since).all():
        return None  # math.fmod raises on these; let value() do it
    phase = np.fmod(since, ref.period_s)
    started = phase > ref.period_s - 1e-9
    height: FloatArray | float = ref.amplitude
    if ref.amplitude2 is not None:
        # _odd_period of references.py, element by element
        periods = np.rint(np.minimum((since - phase) / ref.period_s, 2.0**53))
        periods = np.where(started, periods + 1.0, periods)
        height = np.where(np.fmod(periods, 2.0) == 1.0, ref.amplitude2, ref.amplitude)
    phase = np.where(started, 0.0, phase)
    value = ref.offset + np.where(phase < ref.width_s - 1e-9, height, 0.0)
    return np.where(t < ref.delay_s, ref.offset, value)


def _ramp(ref: Ramp, t: FloatArray) -> FloatArray:
    since = t - ref.delay_s
    return ref.offset + ref.slope_per_s * np.where(since > 0.0, since, 0.0)  # max(0.0, since)


def _sine(ref: Sine, t: FloatArray) -> FloatArray:
    angle = 2 * math.pi * ref.freq_hz * t + ref.phase_rad
    sines = np.array(list(map(math.sin, angle.tolist())), dtype=np.float64)
    return ref.offset + ref.amplitude * sines


def _chirp(ref: Chirp, t: FloatArray) -> FloatArray | None:
    if ref.sweep_s == 0.0:
        return None  # value() divides by zero at τ = 0
    tau = t - ref.delay_s
    on = ~((tau < 0.0) | (tau > ref.sweep_s))  # NaN counts as on, as in value()
    tau = tau[on]
    cycles = ref.f0_hz * tau + (ref.f1_hz - ref.f0_hz) * tau * tau / (2.0 * ref.sweep_s)
    angle = 2 * math.pi * cycles
    sines = np.array(list(map(math.sin, angle.tolist())), dtype=np.float64)
    values = np.full(t.shape, ref.offset, dtype=np.float64)
    values[on] = ref.offset + ref.amplitude * sines
    return values


_TABLES: dict[type, Callable[[Any, FloatArray], FloatArray | None]] = {
    Step: _step,
    Pulse: _pulse,
    Ramp: _ramp,
    Sine: _sine,
    Chirp: _chirp,
}


# The kernels repeat two blocks inline, for speed. ``abs(y) > limit`` is written
# ``y > limit or y < low`` with ``low = -limit``. ``u = saturate(u_cmd, u_max)`` (runtime.py:
# clamp to ±u_max, then round half away from zero) is written per sign of u_cmd, which is the
# sign of the clamped value when u_max > 0 (kernel_for), and it breaks on ±inf and NaN, where
# ``step`` stops the run because u_cmd is not finite.
