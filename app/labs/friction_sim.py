"""Lab 1's grey-box model with Coulomb friction: eq. 1 as a DC motor's two lags, friction between.

With ζ ≥ 1 the second-order part of eq. 1 is two real first-order lags, a drive stage (pole
p_d) and a mechanical stage (pole p_m), p_d·p_m = ωn² and p_d + p_m = 2ζωn. They are
parametrized by ``beta`` = ln(p_d/p_m), so ζ = cosh(β/2) ≥ 1 and β = 0 is ζ = 1 (the paper's
motor and the simulator's). Friction is a torque on the mechanical stage, in power units, as in
hardware/sim/plant.py::

    a' = p_d·(v − a)        ω' = p_m·(k·(a − f) − ω)        θ' = ω        (v: the held input)

While the shaft moves, f = c·sign(ω) (Coulomb level ``coulomb``); when ω reaches 0 the shaft
stops and stays stuck while |a| ≤ s (the breakaway level ``breakaway`` ≥ c), then moves off in
the direction of a. A held input v therefore gives the steady speed k·(v − c): c is the dead
zone the friction implies, and k is the linear core's gain, not the smaller k·(v − c)/v that
the area method measures at one power. What the model leaves out: friction that varies with
the angle, backlash (the encoder does not see it), battery sag.

Between events everything is in closed form (exponentials, with stable divided differences
when the poles nearly coincide): whole samples by a first-order recursion (``lfilter``) and a
cumulative sum, the breakaway and the stop at their exact instants inside a sample (the stop
by Newton's method, safeguarded by bisection). A run costs a few vector operations per
stick-slip episode.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.signal

from app.labs.validate import FloatArray

SMALL_X = 1e-4  # below this (p_d − p_m)·τ the divided differences use their series
FIRST_CHUNK = 1024  # samples of a moving stretch computed at once (doubled while it moves)
MAX_NEWTON = 60  # iterations for a stop instant (Newton, bisection as the safeguard)
TAU_TOL_S = 1e-13  # [s] a stop instant's tolerance


def poles(beta: float, wn_rad_s: float) -> tuple[float, float]:
    """(p_d, p_m) [rad/s] of the drive and mechanical lags: ωn·e^(±β/2)."""
    half = math.exp(0.5 * beta)
    return wn_rad_s * half, wn_rad_s / half


def zeta_of(beta: float) -> float:
    """ζ = cosh(β/2) [-] of the two lags."""
    return math.cosh(0.5 * beta)


def beta_of(zeta: float) -> float:
    """β ≥ 0 for ζ ≥ 1 (the drive lag taken as the faster one); ValueError for ζ < 1."""
    if zeta < 1.0:
        raise ValueError("the friction model has two real lags: ζ ≥ 1")
    return 2.0 * math.acosh(zeta)


@dataclass(frozen=True)
class _Terms:
    """Closed-form terms of one stretch of ``tau`` [s] at constant input and friction:
    e^(−p_m τ), h = (1 − e^(−p_m τ))/p_m, D = ∫₀^τ e^(−p_m(τ−σ))·e^(−p_d σ) dσ and G = ∫₀^τ D."""

    em: float
    h: float
    d: float
    g: float


def _speed_terms(p_d: float, p_m: float, tau: float) -> tuple[float, float]:
    """(e^(−p_m τ), D) of :class:`_Terms`, all that the speed needs."""
    em = math.exp(-p_m * tau)
    delta = p_d - p_m
    x = delta * tau
    if abs(x) > SMALL_X:
        return em, (em - math.exp(-p_d * tau)) / delta
    return em, em * tau * (1.0 - 0.5 * x)


def _terms(p_d: float, p_m: float, tau: float) -> _Terms:
    em = math.exp(-p_m * tau)
    h = -math.expm1(-p_m * tau) / p_m
    delta = p_d - p_m
    x = delta * tau
    if abs(x) > SMALL_X:
        d = (em - math.exp(-p_d * tau)) / delta
        g = (h + math.expm1(-p_d * tau) / p_d) / delta
    else:  # e^(−δσ) ≈ 1 − δσ: D ≈ e^(−p_m σ)(σ − δσ²/2), G its integral
        pt = p_m * tau
        i0 = -(math.expm1(-pt) + pt * em) / p_m**2
        i1 = (2.0 * -math.expm1(-pt) - em * pt * (2.0 + pt)) / p_m**3
        d = em * tau * (1.0 - 0.5 * x)
        g = i0 - 0.5 * delta * i1
    return _Terms(em, h, d, g)


@dataclass(frozen=True)
class _Motor:
    """The parameters with the derived constants of one whole sample."""

    k: float
    p_d: float
    p_m: float
    coulomb: float
    breakaway: float
    ts_s: float
    full: _Terms

    def speed(self, a0: float, w0: float, v: float, f: float, t: _Terms) -> float:
        """ω [°/s] after a stretch from drive ``a0`` and speed ``w0`` at input v, friction f."""
        k = self.k
        return t.em * w0 + k * (v - f) * (1.0 - t.em) + k * self.p_m * (a0 - v) * t.d

    def turn(self, a0: float, w0: float, v: float, f: float, tau: float, t: _Terms) -> float:
        """Angle gained [deg] over the same stretch of ``tau`` [s]."""
        k = self.k
        return w0 * t.h + k * (v - f) * (tau - t.h) + k * self.p_m * (a0 - v) * t.g

    def drive_at(self, a0: float, v: float, tau: float) -> float:
        """The drive ``tau`` [s] into a sample that started at ``a0`` with input v."""
        return v + (a0 - v) * math.exp(-self.p_d * tau)


def friction_response(
    u: FloatArray,
    ts_s: float,
    k: float,
    beta: float,
    wn_rad_s: float,
    coulomb: float,
    breakaway: float,
) -> FloatArray:
    """θ [deg] at every sample for the held input ``u`` [power units] from rest at 0°.

    Same sampling convention as :mod:`app.labs.model_sim` (``y[0] = 0``, ``y[n]`` after
    ``u[0..n−1]``). Parameters are unchecked (the fit's inner loop): k > 0, ωn > 0,
    0 ≤ ``coulomb`` ≤ ``breakaway`` [power units].
    """
    p_d, p_m = poles(beta, wn_rad_s)
    motor = _Motor(k, p_d, p_m, coulomb, breakaway, ts_s, _terms(p_d, p_m, ts_s))
    e_d = math.exp(-p_d * ts_s)
    drive = np.empty(len(u) + 1)
    drive[0] = 0.0
    drive[1:] = scipy.signal.lfilter([1.0 - e_d], [1.0, -e_d], u)
    return _Run(motor, np.asarray(u, dtype=np.float64), drive).angles()


class _Run:
    """One simulation: alternates stuck and moving stretches until the last sample."""

    def __init__(self, motor: _Motor, u: FloatArray, drive: FloatArray) -> None:
        self.m, self.u, self.a = motor, u, drive
        self.theta = np.zeros(len(u))

    def angles(self) -> FloatArray:
        """θ at every sample: stuck at rest from the start, then stretch after stretch."""
        j, tau, th = 0, 0.0, 0.0  # stuck from τ [s] into sample j, at θ = th
        while j < len(self.u):
            start = self._breakaway(j, tau)
            if start is None:
                self.theta[j + 1 :] = th
                break
            j_b, tau_b, a_b, direction = start
            self.theta[j + 1 : j_b + 1] = th
            stop = self._move(j_b, tau_b, a_b, direction, th)
            if stop is None:
                break
            j, tau, th = stop
        return self.theta

    def _breakaway(self, j: int, tau: float) -> tuple[int, float, float, int] | None:
        """Where the shaft stuck from τ into sample j moves off: (sample, τ into it, drive
        there, direction), or None if it stays stuck to the end."""
        m, u, a = self.m, self.u, self.a
        a0 = m.drive_at(a[j], u[j], tau)
        if abs(a0) > m.breakaway:
            return j, tau, a0, 1 if a0 > 0.0 else -1
        beyond = np.flatnonzero(np.abs(a[j + 1 :]) > m.breakaway)
        if not beyond.size:
            return None
        i = j + int(beyond[0])
        direction = 1 if a[i + 1] > 0.0 else -1
        target = direction * m.breakaway
        tau_b = math.log((a[i] - u[i]) / (target - u[i])) / m.p_d
        return i, min(max(tau_b, tau if i == j else 0.0), m.ts_s), target, direction

    def _move(
        self, j: int, tau: float, a0: float, direction: int, th: float
    ) -> tuple[int, float, float] | None:
        """Move off τ into sample j until the speed returns to 0: (sample, τ, θ) of the stop,
        or None when the run ends first. Fills ``theta`` from sample j + 1 on."""
        m, u, n = self.m, self.u, len(self.u)
        f = direction * m.coulomb
        rest = m.ts_s - tau
        part = _terms(m.p_d, m.p_m, rest)
        w = m.speed(a0, 0.0, u[j], f, part)
        th += m.turn(a0, 0.0, u[j], f, rest, part)
        if direction * w <= 0.0:  # a drive just past breakaway and falling: it barely moves
            return j + 1, 0.0, th
        i, chunk = j + 1, FIRST_CHUNK
        while i < n:
            last = min(n, i + chunk)
            speeds, angles = self._whole(i, last, w, th, f)
            crossed = np.flatnonzero(direction * speeds[1:] <= 0.0)
            if crossed.size:
                c = int(crossed[0])
                self.theta[i : i + c + 1] = angles[: c + 1]
                end = float(speeds[c + 1])
                return self._stop_in(i + c, float(speeds[c]), end, float(angles[c]), f)
            self.theta[i:last] = angles[:-1]
            i, w, th, chunk = last, float(speeds[-1]), float(angles[-1]), 2 * chunk
        return None

    def _whole(
        self, i: int, last: int, w0: float, th0: float, f: float
    ) -> tuple[FloatArray, FloatArray]:
        """Speeds and angles at samples i..last, moving through whole samples with friction
        f from speed ``w0`` and angle ``th0`` at sample i."""
        m, t = self.m, self.m.full
        v, a = self.u[i:last], self.a[i:last]
        k, p_m = m.k, m.p_m
        forced = k * (v - f) * (1.0 - t.em) + k * p_m * (a - v) * t.d
        speeds = np.empty(len(v) + 1)
        speeds[0] = w0
        speeds[1:] = scipy.signal.lfilter([1.0], [1.0, -t.em], forced, zi=[t.em * w0])[0]
        gains = speeds[:-1] * t.h + k * (v - f) * (m.ts_s - t.h) + k * p_m * (a - v) * t.g
        angles = np.empty(len(v) + 1)
        angles[0] = th0
        np.cumsum(gains, out=angles[1:])
        angles[1:] += th0
        return speeds, angles

    def _stop_in(
        self, i: int, w0: float, w_end: float, th0: float, f: float
    ) -> tuple[int, float, float]:
        """The instant in sample i (speed ``w0`` at its start, ``w_end`` of the other sign at
        its end, angle ``th0`` at its start) at which the speed reaches 0, and the angle there.

        Newton's method on ω(τ) with ω' = p_m·(k·(a(τ) − f) − ω), kept inside the bracket
        (bisection when a step leaves it), from the secant through the sample's ends."""
        m, v, a0 = self.m, self.u[i], self.a[i]
        lo, hi = 0.0, m.ts_s
        sign = 1.0 if w0 > 0.0 else -1.0
        tau = m.ts_s * w0 / (w0 - w_end) if w0 != w_end else 0.5 * m.ts_s
        k, p_d, p_m = m.k, m.p_d, m.p_m
        for _ in range(MAX_NEWTON):
            em, d = _speed_terms(p_d, p_m, tau)
            w = em * w0 + k * (v - f) * (1.0 - em) + k * p_m * (a0 - v) * d
            if sign * w > 0.0:
                lo = tau
            else:
                hi = tau
            slope = p_m * (k * (v + (a0 - v) * math.exp(-p_d * tau) - f) - w)
            step = w / slope if slope != 0.0 else 0.0
            moved = tau - step
            if not lo < moved < hi:
                moved = 0.5 * (lo + hi)
            if abs(moved - tau) <= TAU_TOL_S or hi - lo <= TAU_TOL_S:
                tau = moved
                break
            tau = moved
        return i, tau, th0 + m.turn(a0, w0, v, f, tau, _terms(m.p_d, m.p_m, tau))
