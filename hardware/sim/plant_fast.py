"""Sampled stepping of an :class:`~hardware.sim.plant.NxtPlant`, bit-identical to ``advance``.

:func:`sampling` gives ``respond(u)``, which does exactly ``plant.advance(u, ts_ms)`` and
returns ``float(plant.angle_deg)``, without the per-call overhead: while the context is open the
plant's state lives in the local variables of a generator, and it is written back to the plant
when the context exits. Do not use the plant in any other way meanwhile.

Each integration chunk (the whole period; with battery sag, the part of it up to the next
10 ms voltage update, as ``NxtPlant._advance_sagging`` splits it) is first tried inline as one
event-free segment, with the exponentials cached per chunk length: the closed form of the
linear core when nothing can happen (the paper's linear plant has a loop of its own); with
friction or backlash, a moving segment in which the speed does not reach zero and the motor
stays in its friction sector, or a stuck segment in which the drive stays below the breakaway
level. Those are the expressions of ``NxtPlant._evolve`` and ``_segment``, operand for operand.
One event is common enough to be taken inline too: a motor that reaches the boundary of its
friction sector with the speed keeping its sign (a slow ramp crosses one every few samples).
:func:`_cross_sector` then runs the two segments ``_integrate`` runs, with ``crossing_time``
itself, and gives up (changing nothing) when the rest of the chunk holds another event. Any
other chunk goes to ``NxtPlant._integrate`` itself, with the state synchronised around the
call, so that the other events (speed zeros, breakaway, sticking) have a single definition.
The battery sag update is ``battery.terminal_v``, ``motor_current_a`` and ``gain_factor``
inline, operand for operand. A plant with a fault injected takes the plain path, ``advance``
then ``angle_deg``. tests/hardware/test_sim_fastpath.py compares all of it byte for byte.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Generator, Iterator
from contextlib import contextmanager
from functools import partial

from hardware.control.runtime_kernels import Respond
from hardware.sim.battery import NOMINAL_V, STALL_A_PER_UNIT
from hardware.sim.friction import TIME_TOL_S, FrictionMap, crossing_time, speed_zero_time
from hardware.sim.plant import POWER_MAX, SAG_PERIOD_MS, TICK_S, Fault, NxtPlant


@contextmanager
def sampling(plant: NxtPlant, ts_ms: int) -> Iterator[Respond]:
    """``respond(u)``: hold the integer power ``u`` for ``ts_ms`` [ms], return the encoder
    reading [deg] as a float; the plant's state is current again once the context exits.

    Raises ``ValueError`` for a negative ``ts_ms``, like ``advance``.
    """
    if ts_ms < 0:
        raise ValueError("n_ms must be >= 0")
    exact_offset = float(plant._enc_offset) == plant._enc_offset
    if plant.fault is not Fault.NONE or not exact_offset or ts_ms == 0:
        yield partial(_advance_and_read, plant, ts_ms)  # faults: the plain path
        return
    linear = not plant._events and not plant._battery.internal_ohm > 0.0
    loop = _linear_loop(plant, ts_ms) if linear else _loop(plant, ts_ms)
    next(loop)
    try:
        yield loop.send
    finally:
        loop.close()


def _advance_and_read(plant: NxtPlant, ts_ms: int, u_power: int) -> float:
    plant.advance(u_power, ts_ms)
    return float(plant.angle_deg)


def _chunk_constants(p: float, n_ms: int) -> tuple[float, float, float, float]:
    """``dt`` [s] of an ``n_ms`` chunk and the terms of ``_evolve`` that depend only on it."""
    dt = n_ms * TICK_S
    decay = math.exp(-p * dt)
    rise = -math.expm1(-p * dt)
    return dt, decay, rise, rise - p * dt * decay


Chunk = tuple[bool, float, float, float, float, bool]
"""(sag update first, dt [s], decay, rise, c1, first chunk of a sample): see :func:`_schedule`."""


def _schedule(plant: NxtPlant, ts_ms: int) -> list[Chunk]:
    """The chunks of ``advance(u, ts_ms)`` calls from the plant's time on, over one period.

    Mirrors ``NxtPlant._advance_sagging``: with sag, a chunk ends on the 10 ms grid, where the
    voltage is updated first; the pattern repeats every lcm(Ts, 10 ms). Without sag, one chunk.
    """
    constants = partial(_chunk_constants, plant._p)
    if not plant._battery.internal_ohm > 0.0:  # as NxtPlant.advance decides
        return [(False, *constants(ts_ms), True)]
    chunks: list[Chunk] = []
    t_ms = plant._t_ms
    for _ in range(math.lcm(ts_ms, SAG_PERIOD_MS) // ts_ms):
        n_ms, first = ts_ms, True
        while n_ms > 0:
            phase = t_ms % SAG_PERIOD_MS
            chunk = min(n_ms, SAG_PERIOD_MS - phase)
            chunks.append((phase == 0, *constants(chunk), first))
            t_ms, n_ms, first = t_ms + chunk, n_ms - chunk, False
    return chunks


def _levels(fr: FrictionMap, direction: int, sector: int) -> tuple[float, float]:
    """Coulomb term ``f`` [power units] and the angle [deg] where a motor moving ``direction``
    leaves its friction sector (±inf when the levels do not depend on the angle)."""
    f = direction * fr.coulomb(sector) if fr.enabled and direction else 0.0
    if fr.rippled and direction:
        return f, fr.boundary(sector, direction)
    return f, math.inf if direction > 0 else -math.inf


def _linear_loop(plant: NxtPlant, ts_ms: int) -> Generator[float, int, None]:
    """No friction, no backlash, no sag: one closed-form ``_evolve(v, 0.0, Ts)`` per sample.

    Receives ``u``, yields the reading; ``floor(th) + offset`` is the exact double of
    ``float(floor(th) + enc_offset)``, both operands being exact.
    """
    p, k, gain, offset = plant._p, plant._k, plant._gain, float(plant._enc_offset)
    pk, (dt, decay, rise, c1) = p * k, _chunk_constants(p, ts_ms)
    th, w, a, t_ms, u = plant._th, plant._w, plant._a, plant._t_ms, plant._power
    floor = math.floor
    try:
        while True:
            u = yield floor(th) + offset
            u = POWER_MAX if u > POWER_MAX else -POWER_MAX if u < -POWER_MAX else u
            v = u * gain
            e0 = a - v
            w_ss = k * v  # k·(v − 0.0): v − 0.0 is v for every double
            w0 = w - w_ss
            th = th + w_ss * dt + w0 * rise / p + k * e0 * c1 / p
            w = w_ss + (w0 + pk * e0 * dt) * decay
            a = v + e0 * decay
            t_ms += ts_ms
    finally:
        plant._th, plant._w, plant._a, plant._t_ms, plant._power = th, w, a, t_ms, u


def _loop(plant: NxtPlant, ts_ms: int) -> Generator[float, int, None]:
    """Friction and backlash (events), battery sag, or both: receives ``u``, yields the reading
    before the first chunk of each sample."""
    p, k, fr, battery = plant._p, plant._k, plant._fr, plant._battery
    pk, inv_p, offset = p * k, 1.0 / p, float(plant._enc_offset)
    smooth, enabled, backlash = not plant._events, fr.enabled, plant.params.backlash_deg
    ocv, ohm, rippled = battery.open_circuit_v, battery.internal_ohm, fr.rippled
    full_scale = 1.089 * NOMINAL_V - 0.625  # gain_factor's denominator, the same double
    th, w, a, out = plant._th, plant._w, plant._a, plant._out
    direction, sector, u = plant._dir, plant._sector, plant._power
    t_ms, vb, gain = plant._t_ms, plant._vb, plant._gain
    f, boundary = _levels(fr, direction, sector)
    stuck_at, hi, lo = math.nan, 0.0, 0.0  # breakaway levels [power units] at angle stuck_at
    floor, log = math.floor, math.log
    try:
        for update, dt, decay, rise, c1, first in itertools.cycle(_schedule(plant, ts_ms)):
            if first:
                u = yield floor(th) + offset
                u = POWER_MAX if u > POWER_MAX else -POWER_MAX if u < -POWER_MAX else u
                t_ms += ts_ms
            if update:  # terminal_v(motor_current_a(u, a, w, k)), gain_factor(vb); max(0.0, x)
                vb = ocv - ohm * (abs(u) / 100.0 * abs(a - w / k) * STALL_A_PER_UNIT)
                vb = vb if vb > 0.0 else 0.0
                gain = 1.089 * vb - 0.625
                gain = (gain if gain > 0.0 else 0.0) / full_scale
            v = u * gain
            if direction:  # _moving: _evolve(v, f, dt), then look for events
                e0 = a - v
                w_ss = k * (v - f)
                w0 = w - w_ss
                ke = k * e0
                th1 = th + w_ss * dt + w0 * rise / p + ke * c1 / p
                w1 = w_ss + (w0 + pk * e0 * dt) * decay
                c = p * ke  # none of speed_zero_time's zeros:
                if ((w1 >= 0.0) if direction > 0 else (w1 <= 0.0)) and (
                    c == 0.0
                    or not 0.0 < inv_p - w0 / c < dt
                    or speed_zero_time(p, direction, w_ss, w0, ke, dt, w1) is None
                ):
                    if th1 < boundary if direction > 0 else th1 > boundary:  # in the sector
                        th, w, a = th1, w1, v + e0 * decay
                        dragged = th - backlash  # NxtPlant._update_output
                        if out < dragged:
                            out = dragged
                        elif out > th + backlash:
                            out = th + backlash
                        continue
                    if rippled:
                        moved = (th, w_ss, w0, e0, th1, out)
                        crossed = _cross_sector(plant, v, dt, direction, sector, boundary, moved)
                        if crossed is not None:
                            th, w, a, out, sector, f, boundary = crossed
                            continue
            elif enabled:  # stuck: FrictionMap.breakaway_time(th, a, v, p) >= dt?
                if th != stuck_at:
                    stuck_at = th
                    hi, lo = fr.static(fr.sector(th, 1)), -fr.static(fr.sector(th, -1))
                level = hi if v > hi else lo if v < lo else None
                if lo <= a <= hi and (level is None or not log((a - v) / (level - v)) / p < dt):
                    a = v + (a - v) * decay
                    continue
            elif smooth:  # _integrate without events: _evolve(v, 0.0, dt)
                e0 = a - v
                w_ss = k * v  # k·(v − 0.0): v − 0.0 is v for every double
                w0 = w - w_ss
                th = th + w_ss * dt + w0 * rise / p + k * e0 * c1 / p
                w = w_ss + (w0 + pk * e0 * dt) * decay
                a = v + e0 * decay
                continue
            plant._th, plant._w, plant._a, plant._out = th, w, a, out
            plant._dir, plant._sector = direction, sector
            plant._integrate(v, dt)
            th, w, a, out = plant._th, plant._w, plant._a, plant._out
            direction, sector = plant._dir, plant._sector
            f, boundary = _levels(fr, direction, sector)
    finally:
        plant._th, plant._w, plant._a, plant._out = th, w, a, out
        plant._dir, plant._sector, plant._power = direction, sector, u
        plant._t_ms, plant._vb, plant._gain = t_ms, vb, gain


Moved = tuple[float, float, float, float, float, float]
"""Of a moving chunk's first segment: θ at its start, w_ss and w0 [°/s], e0 [power units], θ at
its end, the output angle [deg] (the names of ``_loop``)."""
Crossed = tuple[float, float, float, float, int, float, float]
"""θ, ω, a, output angle, sector and its :func:`_levels` after a chunk that crossed into it."""


def _cross_sector(
    plant: NxtPlant, v: float, dt: float, s: int, sector: int, b: float, moved: Moved
) -> Crossed | None:
    """``NxtPlant._integrate(v, dt)`` for a motor moving in direction ``s`` whose speed keeps
    its sign over the chunk (no ``speed_zero_time``) while θ reaches the boundary ``b`` of
    ``sector``: ``_moving`` to ``b`` (``crossing_time``, then ``_evolve`` there), the next
    sector, and one more ``_moving`` segment over the rest of the chunk, with the same loop
    arithmetic as ``_integrate``. None, with nothing changed, when that rest holds an event.
    """
    p, k, fr, backlash = plant._p, plant._k, plant._fr, plant.params.backlash_deg
    th, w_ss, w0, e0, th1, out = moved
    if not s * (th1 - b) >= 0.0:
        return None  # NaN: _moving does not see a crossing
    t_b = crossing_time(p, s, th, w_ss, w0, k * e0, b, dt, th1)
    decay = math.exp(-p * t_b)  # _evolve(v, f, t_b) but θ, which becomes b
    w = w_ss + (w0 + p * k * e0 * t_b) * decay
    a = v + e0 * decay
    out, sector = _play(out, b, backlash), sector + s
    f, boundary = _levels(fr, s, sector)
    t = 0.0 + t_b  # _integrate: t = 0.0; t += _segment(...)
    if not dt - t > TIME_TOL_S:
        return b, w, a, out, sector, f, boundary
    rest = dt - t  # _moving(v, rest) in the new sector
    decay, rise = math.exp(-p * rest), -math.expm1(-p * rest)
    e0 = a - v
    w_ss = k * (v - f)
    w0 = w - w_ss
    th = b + w_ss * rest + w0 * rise / p + k * e0 * (rise - p * rest * decay) / p
    w = w_ss + (w0 + p * k * e0 * rest) * decay
    if speed_zero_time(p, s, w_ss, w0, k * e0, rest, w) is not None:
        return None
    if s * (th - boundary) >= 0.0 or dt - (t + rest) > TIME_TOL_S:
        return None
    return th, w, v + e0 * decay, _play(out, th, backlash), sector, f, boundary


def _play(out: float, th: float, backlash: float) -> float:
    """``NxtPlant._update_output``: the output angle [deg] after the motor side moved to θ."""
    return th - backlash if out < th - backlash else th + backlash if out > th + backlash else out
