"""Margins from the loop's frequency response (issue 15), against an independent sweep.

The reference here is computed differently from :mod:`app.labs.frequency`: the loops are built
from the textbook equations with gains placed by scipy's ``place_poles`` (not the compiled
controller, not Ackermann), evaluated in pole-zero product form (poles from ``eigvals``, zeros
from the Rosenbrock pencil, no linear solve per frequency) on a uniform log grid of 100,001
points, and each crossing is interpolated linearly (no root finding). Each gain margin is also
checked on the closed loop itself: scaled by it, the loop has a pole on the stability boundary
at the gain-crossover frequency.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg
from numpy.testing import assert_allclose
from scipy.signal import place_poles

from app.labs.analysis import Margins, margins
from app.labs.pid import PidGains, loop_tf
from app.labs.plant import PlantModel
from app.labs.statespace import PoleSpec, design_continuous, design_discrete

PAPER = PlantModel.paper()
POLES = PoleSpec(0.5, 40.0, 60.0)
SWEEP_POINTS = 100_001


def _placed(a: np.ndarray, b: np.ndarray, poles: np.ndarray) -> np.ndarray:
    return np.asarray(place_poles(a, b, poles).gain_matrix, dtype=np.float64)


def _discrete_loop(ts_ms: int, gamma: float, form: str = "prediction") -> control.StateSpace:
    """L(z) = −C_y(z)·G(z) of eq. 6 from the textbook equations, cut at y (r = 0), with
    u = −Kx̂ + kp(r − y) and the prediction estimator x̂⁺ = Φx̂ + Γu + Lp(y − Hx̂) or the
    current one x̂ = x̄ + Lc(y − Hx̄), x̄⁺ = Φx̂ + Γu (Lc = Φ⁻¹Lp)."""
    plant = design_discrete(PAPER, POLES, ts_ms).plant
    z_poles = np.exp(POLES.s_poles() * plant.ts_s)
    beta = np.real(np.poly(z_poles))[1:]
    kp = (1.0 + beta.sum()) / plant.b.sum()
    k = _placed(plant.Phi, plant.Gamma, z_poles) - kp * plant.H
    lp = _placed(plant.Phi.T, plant.H.T, np.exp(POLES.s_poles() * gamma * plant.ts_s)).T
    phi, gam, h, dt = plant.Phi, plant.Gamma, plant.H, plant.ts_s
    if form == "prediction":
        controller = control.ss(phi - gam @ k - lp @ h, lp - gam * kp, -k, [[-kp]], dt)
    else:
        lc = np.linalg.solve(phi, lp)
        keep = np.eye(3) - lc @ h  # x̂ = keep·x̄ + Lc·y
        d = -(k @ lc + kp)
        controller = control.ss((phi - gam @ k) @ keep, phi @ lc + gam @ d, -k @ keep, d, dt)
    return -controller * control.ss(phi, gam, h, 0, dt)


def _continuous_loop(gamma: float) -> control.StateSpace:
    """Eq. 4's loop cut at y with a continuous estimator γ times faster, as the discrete one."""
    f, g, h = PAPER.realization()
    design = design_continuous(PAPER, POLES)
    k, kp = design.K, design.kp
    el = _placed(f.T, h.T, POLES.s_poles() * gamma).T
    controller = control.ss(f - g @ k - el @ h, el - g * kp, -k, [[-kp]])
    return -controller * control.ss(f, g, h, 0)


def _zpk_response(loop: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """L on ``omega`` in product form: L(x) = L(x0)·Π(x − zᵢ)/(x0 − zᵢ)·Π(x0 − pᵢ)/(x − pᵢ)."""
    a, b, c, d = (np.asarray(m, dtype=np.float64) for m in (loop.A, loop.B, loop.C, loop.D))
    n = a.shape[0]
    pencil = np.block([[a, b], [c, d]])
    mass = np.zeros_like(pencil)
    mass[:n, :n] = np.eye(n)
    zeros = scipy.linalg.eigvals(pencil, mass)
    zeros = zeros[np.isfinite(zeros)]
    poles = np.linalg.eigvals(a)
    dt = float(loop.dt) if loop.isdtime(strict=True) else 0.0
    x = np.exp(1j * omega * dt) if dt else 1j * omega
    x0 = complex(0.3, 1.7)
    l0 = complex((c @ np.linalg.solve(x0 * np.eye(n) - a, b))[0, 0] + d[0, 0])
    out = np.full(x.shape, l0, dtype=np.complex128)
    for zero in zeros:
        out *= (x - zero) / (x0 - zero)
    for pole in poles:
        out *= (x0 - pole) / (x - pole)
    return out


def _swept(loop: control.StateSpace, lo: float, hi: float) -> Margins:
    """Margins by linear interpolation of log|L| and the unwrapped phase on a log grid."""
    omega = np.logspace(math.log10(lo), math.log10(hi), SWEEP_POINTS)
    response = _zpk_response(loop, omega)
    log_mag = np.log(np.abs(response))
    phase = np.degrees(np.unwrap(np.angle(response)))
    factors, phases = [], []
    turns = (phase + 180.0) / 360.0  # an integer where the phase is −180° (mod 360°)
    for i in np.flatnonzero(np.floor(turns[:-1]) != np.floor(turns[1:])):
        level = max(np.floor(turns[i]), np.floor(turns[i + 1]))
        s = (level - turns[i]) / (turns[i + 1] - turns[i])
        w = omega[i] * (omega[i + 1] / omega[i]) ** s
        factors.append((math.exp(-(log_mag[i] + s * (log_mag[i + 1] - log_mag[i]))), w))
    for i in np.flatnonzero(np.sign(log_mag[:-1]) != np.sign(log_mag[1:])):
        s = -log_mag[i] / (log_mag[i + 1] - log_mag[i])
        pm = 180.0 + phase[i] + s * (phase[i + 1] - phase[i])
        phases.append(((pm + 180.0) % 360.0 - 180.0, omega[i] * (omega[i + 1] / omega[i]) ** s))
    gm = min((f for f in factors if f[0] > 1.0), default=(math.inf, math.nan))
    pm = min(phases, key=lambda p: abs(p[0]), default=(math.inf, math.nan))
    return Margins(gm[0], gm[1], pm[0], pm[1])


def _assert_agree(found: Margins, swept: Margins) -> None:
    assert found.stable
    assert_allclose(found.gain_margin, swept.gain_margin, rtol=1e-4)
    assert_allclose(found.gm_omega_rad_s, swept.gm_omega_rad_s, rtol=1e-4)
    assert_allclose(found.phase_margin_deg, swept.phase_margin_deg, atol=2e-3)
    assert_allclose(found.pm_omega_rad_s, swept.pm_omega_rad_s, rtol=1e-4)


def _boundary_pole_at(loop: control.StateSpace, factor: float, omega: float) -> None:
    """The loop scaled by ``factor`` has a closed-loop pole at jω (or e^(jωTs))."""
    poles = control.feedback(factor * loop, 1).poles()
    dt = float(loop.dt) if loop.isdtime(strict=True) else 0.0
    where = np.exp(1j * omega * dt) if dt else 1j * omega
    assert np.min(np.abs(poles - where)) < 1e-6 * max(1.0, abs(where))


def test_ts_1ms_slow_estimator_phase_margin_is_37_degrees() -> None:
    """Ts = 1 ms, γ = 0.84: PM 37.08° at 27.56 rad/s (the polynomial method said 1.25° at
    95 rad/s: the poles crowd near z = 1); GM 2.728 at 54.99 rad/s."""
    loop = _discrete_loop(1, 0.84)
    found = margins(loop)
    assert_allclose([found.phase_margin_deg, found.pm_omega_rad_s], [37.084, 27.562], atol=2e-3)
    assert_allclose([found.gain_margin, found.gm_omega_rad_s], [2.7285, 54.992], atol=1e-3)
    _assert_agree(found, _swept(loop, 0.1, math.pi / 0.001 * (1 - 1e-9)))
    _boundary_pole_at(loop, found.gain_margin, found.gm_omega_rad_s)


GOLDEN = [
    (1, 10.0, 11.0675, 52.189),
    (1, 0.84, 2.7285, 37.084),
    (5, 10.0, 5.5252, 48.518),
    (5, 0.84, 2.4949, 37.508),
    (10, 10.0, 2.9661, 44.924),
    (10, 0.84, 2.3028, 38.291),
    (20, 10.0, 2.1014, 46.725),
    (20, 0.84, 2.0913, 40.587),
]


@pytest.mark.parametrize(("ts_ms", "gamma", "gm", "pm"), GOLDEN)
def test_discrete_margins_match_an_independent_sweep(
    ts_ms: int, gamma: float, gm: float, pm: float
) -> None:
    """Lab 3 at Ts = 1, 5, 10, 20 ms with γ = 10 and 0.84 (the 10 ms pair: 2.97 and 2.30)."""
    loop = _discrete_loop(ts_ms, gamma)
    found = margins(loop)
    assert_allclose([found.gain_margin, found.phase_margin_deg], [gm, pm], atol=1e-3)
    _assert_agree(found, _swept(loop, 0.1, math.pi / (ts_ms / 1000) * (1 - 1e-9)))
    _boundary_pole_at(loop, found.gain_margin, found.gm_omega_rad_s)


@pytest.mark.parametrize(
    ("ts_ms", "gamma", "gm", "pm"), [(1, 0.84, 2.7208, 36.728), (10, 10.0, 5.0403, 47.985)]
)
def test_current_estimator_margins_match_an_independent_sweep(
    ts_ms: int, gamma: float, gm: float, pm: float
) -> None:
    """The current form at 1 ms, γ = 0.84: PM 36.73° (the polynomial method said 39.2°)."""
    loop = _discrete_loop(ts_ms, gamma, "current")
    found = margins(loop)
    assert_allclose([found.gain_margin, found.phase_margin_deg], [gm, pm], atol=1e-3)
    _assert_agree(found, _swept(loop, 0.1, math.pi / (ts_ms / 1000) * (1 - 1e-9)))
    _boundary_pole_at(loop, found.gain_margin, found.gm_omega_rad_s)


@pytest.mark.parametrize(("gamma", "gm", "pm"), [(10.0, 13.582, 53.012), (0.84, 2.8039, 37.007)])
def test_continuous_margins_cut_at_y_with_the_estimator(gamma: float, gm: float, pm: float) -> None:
    """Eq. 4 cut at y with the estimator: γ = 10 GM 13.6, PM 53.0°; γ = 0.84 GM 2.80, PM 37.0°
    (cut at the plant input with the state fed back, every γ gave GM ∞, PM 56.67°)."""
    loop = _continuous_loop(gamma)
    found = margins(loop)
    assert_allclose([found.gain_margin, found.phase_margin_deg], [gm, pm], atol=1e-3)
    _assert_agree(found, _swept(loop, 0.1, 1e5))
    _boundary_pole_at(loop, found.gain_margin, found.gm_omega_rad_s)


@pytest.mark.parametrize("gamma", [10.0, 0.84])
def test_discrete_margins_approach_the_continuous_ones_as_ts_shrinks(gamma: float) -> None:
    """Ts = 10 → 5 → 2 → 1 ms: both margins close in on the continuous loop's, the phase margin
    within the zero-order hold's half-sample delay ω·Ts/2 at the crossover; at 1 ms within 1°
    and the gain margin within 25 % (γ = 10 crosses −180° at 305 rad/s, where the delay of
    half a sample is still 8.7°)."""
    continuous = margins(_continuous_loop(gamma))
    pm_gaps, gm_gaps = [], []
    for ts_ms in (10, 5, 2, 1):
        found = margins(_discrete_loop(ts_ms, gamma))
        pm_gaps.append(abs(found.phase_margin_deg - continuous.phase_margin_deg))
        gm_gaps.append(abs(math.log(found.gain_margin / continuous.gain_margin)))
        assert pm_gaps[-1] < math.degrees(found.pm_omega_rad_s * ts_ms / 1000 / 2)
    assert pm_gaps == sorted(pm_gaps, reverse=True)
    assert gm_gaps == sorted(gm_gaps, reverse=True)
    assert pm_gaps[-1] < 1.0 and gm_gaps[-1] < math.log(1.25)


@pytest.mark.parametrize("ts_ms", [None, 10])
def test_an_unstable_pi_loop_has_no_margins(ts_ms: int | None) -> None:
    """kp = 0.1, ki = 5 is unstable: no margins (the polynomial method gave ∞ and 4.5e-8)."""
    found = margins(loop_tf(PAPER, PidGains(0.1, ki=5.0), ts_ms))
    assert found.stable is False
    assert all(math.isnan(v) for v in (found.gain_margin, found.phase_margin_deg))


@pytest.mark.parametrize(
    ("gains", "ts_ms", "gm", "pm"),
    [
        (PidGains(1.0), None, 9.5923, 67.331),
        (PidGains(1.0), 10, 6.9640, 65.040),
        (PidGains(0.5, ki=5.0), None, 9.5923, 15.174),
        (PidGains(0.5, ki=5.0), 10, 6.8163, 13.169),
        (PidGains(0.5, ki=5.0), 1, 9.2231, 14.972),  # two poles at z = 1, split by rounding
        (PidGains(2.0, kd=0.02), 10, 4.7499, 52.606),
    ],
)
def test_lab2_margins_match_an_independent_sweep(
    gains: PidGains, ts_ms: int | None, gm: float, pm: float
) -> None:
    """The PID loops of Lab 2, continuous, at 10 ms (P: GM = kp_crit) and the PI at 1 ms."""
    loop = control.ss(loop_tf(PAPER, gains, ts_ms))
    found = margins(loop)
    assert_allclose([found.gain_margin, found.phase_margin_deg], [gm, pm], atol=1e-3)
    hi = 1e5 if ts_ms is None else math.pi / (ts_ms / 1000) * (1 - 1e-9)
    _assert_agree(found, _swept(loop, 0.1, hi))
    assert math.isnan(found.lower_gain_margin)


def test_a_conditionally_stable_loop_reports_its_lower_gain_margin() -> None:
    """L = 2(s + 1)²/s³: stable for gains above 0.5, so it may shrink by 0.25 (at 1 rad/s);
    the phase never returns to −180° above that, so the upper gain margin is infinite."""
    found = margins(control.tf([2.0, 4.0, 2.0], [1.0, 0.0, 0.0, 0.0]))
    assert found.stable and found.gain_margin == math.inf
    assert_allclose([found.lower_gain_margin, found.lower_gm_omega_rad_s], [0.25, 1.0], rtol=1e-9)


def test_phase_crossovers_at_nyquist_and_at_zero_frequency() -> None:
    """0.1/(z + 0.5) reaches −180° exactly at Nyquist (GM 5: z = −1); −0.5/(s + 1) is −180° at
    ω = 0 (GM 2: a closed-loop pole at s = 0)."""
    at_nyquist = margins(control.tf([0.1], [1.0, 0.5], 0.01))
    assert_allclose([at_nyquist.gain_margin, at_nyquist.gm_omega_rad_s], [5.0, 100 * math.pi])
    at_zero = margins(control.tf([-0.5], [1.0, 1.0]))
    assert_allclose([at_zero.gain_margin, at_zero.gm_omega_rad_s], [2.0, 0.0])
    assert at_zero.phase_margin_deg == math.inf  # |L| < 1 everywhere
