"""*Notes on the paper* (``/worksheets/paper-notes``): every figure recomputed independently
(python-control, scipy, the station simulator), shown as written, and the page for course staff
only."""

from __future__ import annotations

import math
from collections.abc import Callable
from functools import cache

import control
import numpy as np
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient
from scipy.optimize import brentq
from sqlalchemy import select

from app.courses.models import Course, CourseStaff, StaffRole
from app.labs.compile import compile_design, compile_pid
from app.labs.estimator import design_estimator
from app.labs.fit import fit_model
from app.labs.pid import PidGains
from app.labs.plant import PlantModel
from app.labs.statespace import PoleSpec, design_discrete
from app.services import services_of
from app.users import service as users
from app.web.paper_notes import OBSERVATIONS, SLIPS, Figure, PaperNote
from hardware.control.references import Pulse, Ramp, Step
from hardware.control.spec import RunSpec
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant, PlantParams, spread_params
from tests.support.forms import log_in

K, ZETA, WN = 8.34, 1.0, 40.0
PLANT = control.tf([K * WN**2], [1.0, 2 * ZETA * WN, WN**2, 0.0])
DESIGN_POLES = np.roots(np.polymul([1.0, 60.0], [1.0, 40.0, 1600.0]))  # ζ̄ 0.5, ω̄n 40, p 60
NOTES: tuple[PaperNote, ...] = (*SLIPS, *OBSERVATIONS)
Matrices = tuple[np.ndarray, np.ndarray, np.ndarray]

# ---------------------------------------------------------------- an independent computation


def _canonical(k: float, ts_s: float | None) -> Matrices:
    """(F, G, H) of eq. 1 (continuous), or (Φ, Γ, H) of G(z) with zoh (eq. 6's conventions)."""
    if ts_s is None:
        f = np.array([[-2 * ZETA * WN, -(WN**2), 0.0], [1, 0, 0], [0, 1, 0]])
        return f, np.array([[1.0], [0], [0]]), np.array([[0.0, 0.0, k * WN**2]])
    discrete = control.c2d(control.tf([k * WN**2], [1.0, 2 * ZETA * WN, WN**2, 0.0]), ts_s)
    den = np.asarray(discrete.den[0][0], dtype=float)
    num = np.asarray(discrete.num[0][0], dtype=float) / den[0]
    den = den / den[0]
    b = np.zeros(3)
    b[3 - len(num) :] = num
    phi = np.array([[-den[1], -den[2], -den[3]], [1, 0, 0], [0, 1, 0]])
    return phi, np.array([[1.0], [0], [0]]), b.reshape(1, 3)


def _loop_at_y(
    gamma: float, ts_s: float | None, *, k_model: float = K, no_k: bool = False
) -> control.StateSpace:
    """The loop cut at y: the design (state feedback K, kp, prediction estimator γ times faster)
    on a model of gain ``k_model``, in series with the paper's plant."""
    a, b, h = _canonical(k_model, ts_s)
    if ts_s is None:
        total = np.atleast_2d(control.acker(a, b, DESIGN_POLES))
        kp = 1.0 / (h @ np.linalg.solve(b @ total - a, b)).item()
        gain = np.atleast_2d(control.acker(a.T, h.T, gamma * DESIGN_POLES)).T
    else:
        z_poles = np.exp(DESIGN_POLES * ts_s)
        total = np.atleast_2d(control.acker(a, b, z_poles))
        kp = float(np.sum(np.real(np.poly(z_poles)))) / float(np.sum(h))
        gain = np.atleast_2d(control.acker(a.T, h.T, np.exp(gamma * DESIGN_POLES * ts_s))).T
    feedback = np.zeros_like(total) if no_k else total - kp * h
    dt = 0 if ts_s is None else ts_s
    controller = control.ss(
        a - b @ feedback - gain @ h, gain - b * kp, feedback, np.array([[kp]]), dt
    )
    plant = control.ss(*_canonical(K, ts_s), np.zeros((1, 1)), dt)
    return control.series(controller, plant)


def _at(loop: control.StateSpace, omega: float) -> complex:
    a, b, c, d = (np.asarray(m) for m in (loop.A, loop.B, loop.C, loop.D))
    s = np.exp(1j * omega * loop.dt) if loop.dt else 1j * omega
    return complex((c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b) + d).item())


def _margins_at_the_input() -> tuple[float, float]:
    """Eq. 4's continuous design cut at the plant input, the full state fed back (no estimator,
    so no γ): (gain margin, phase margin)."""
    f, g, _ = _canonical(K, None)
    total = np.atleast_2d(control.acker(f, g, DESIGN_POLES))
    return _margins(control.ss(f, g, total, np.zeros((1, 1))))


def _margins(loop: control.StateSpace) -> tuple[float, float]:
    """(gain margin nearest above 1, inf if none; phase margin [deg]) from a dense frequency
    sweep refined with brentq; the loop's closed loop must be stable."""
    top = math.pi / loop.dt * (1 - 1e-9) if loop.dt else 1e5
    omegas = np.logspace(-2, math.log10(top), 4_000)
    values = np.array([_at(loop, w) for w in omegas])
    gains, phases = [], []
    for i in range(len(omegas) - 1):
        lo, hi = omegas[i], omegas[i + 1]
        if (abs(values[i]) - 1) * (abs(values[i + 1]) - 1) < 0:
            w = brentq(lambda x: abs(_at(loop, x)) - 1, lo, hi)
            phases.append(180 + math.degrees(np.angle(_at(loop, w))))
        if values[i].imag * values[i + 1].imag < 0 and values[i].real < 0:
            w = brentq(lambda x: _at(loop, x).imag, lo, hi)
            if _at(loop, w).real < 0:
                gains.append(-1 / _at(loop, w).real)
    if loop.dt and _at(loop, math.pi / loop.dt).real < 0:
        gains.append(-1 / _at(loop, math.pi / loop.dt).real)
    return min((g for g in gains if g > 1), default=math.inf), min(phases, key=abs)


def _kp_critical(ts_s: float | None) -> float:
    """The largest stable proportional gain, by bisection on the closed loop's poles."""
    plant = PLANT if ts_s is None else control.c2d(PLANT, ts_s, "zoh")
    lo, hi = 0.0, 20.0
    for _ in range(60):
        mid = (lo + hi) / 2
        poles = control.feedback(mid * plant, 1).poles()
        stable = max(abs(poles)) < 1 if ts_s else max(poles.real) < 0
        lo, hi = (mid, hi) if stable else (lo, mid)
    return lo


def _speed_crossing(level: float) -> float:
    """ωn·t where the critically damped speed response 1 − (1 + x)·e^(−x) reaches ``level``."""
    return float(brentq(lambda x: 1 - (1 + x) * math.exp(-x) - level, 1e-9, 50))


def _encoder_rms(ts_ms: int) -> float:
    spec = RunSpec(ts_ms, 5.0, Ramp(90.0), controller=compile_pid(PidGains(0.5), ts_ms))
    t, _, y, _ = simulate(spec, NxtPlant(PlantParams.linear())).columns
    _, continuous = control.forced_response(control.feedback(0.5 * PLANT, 1), t, 90.0 * t)
    return float(np.sqrt(np.mean((y - continuous) ** 2)))


@cache
def _linear_fits() -> tuple[float, float]:
    """(lowest ζ, largest |ωn error| [%]) of the linear eq. 1 fit on the 15 demo stations."""
    run = RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20.0, 2.5, 5.0))
    zetas, errors = [], []
    for seed in range(1, 16):
        _, _, y, u = simulate(run, NxtPlant.from_seed(seed)).columns
        fit = fit_model(u=u, y_deg=y, ts_ms=10, friction=False)
        zetas.append(fit.model.zeta)
        errors.append(abs(fit.model.wn_rad_s / spread_params(seed).wn_rad_s - 1) * 100)
    return min(zetas), max(errors)


def _pulse_angle(t_s: float) -> float:
    t = np.arange(0.0, 5.0 + 1e-9, 1e-4)
    _, y = control.forced_response(PLANT, t, np.where(t < 2.5, 20.0, 0.0))
    return float(np.interp(t_s, t, y))


def _eq4_overshoot() -> float:
    f, g, h = _canonical(K, None)
    total = np.atleast_2d(control.acker(f, g, DESIGN_POLES))
    kp = 96000 / (K * WN**2)
    step = control.ss(f - g @ total, g * kp, h, 0)
    t = np.linspace(0, 1, 100_001)
    _, y = control.step_response(step, t)
    return float((y.max() - 1) * 100)


def _kp_10ms() -> float:
    z_poles = np.exp(DESIGN_POLES * 0.01)
    return float(np.sum(np.real(np.poly(z_poles)))) / float(np.sum(_canonical(K, 0.01)[2]))


def _estimator_z(gamma: float) -> float:
    return float(max(abs(np.exp(gamma * DESIGN_POLES * 0.01))))


@cache
def _design_margins(
    gamma: float, ts_s: float | None, k_model: float = K, no_k: bool = False
) -> tuple[float, float]:
    return _margins(_loop_at_y(gamma, ts_s, k_model=k_model, no_k=no_k))


def _gm(gamma: float, ts_s: float | None, k_model: float = K) -> Callable[[], float]:
    return lambda: _design_margins(gamma, ts_s, k_model)[0]


def _pm(gamma: float, ts_s: float | None, k_model: float = K) -> Callable[[], float]:
    return lambda: _design_margins(gamma, ts_s, k_model)[1]


FIGURES: dict[tuple[str, int], Callable[[], float]] = {
    ("kp-eq4", 1): lambda: 96000 / (K * WN**2),
    ("settling-overshoot", 1): lambda: _speed_crossing(0.99),
    ("settling-overshoot", 2): lambda: _speed_crossing(0.9) - _speed_crossing(0.1),
    ("settling-overshoot", 3): lambda: 4.6 / (_speed_crossing(0.99) / WN),
    ("417-deg", 1): lambda: _pulse_angle(2.5),
    ("417-deg", 2): lambda: _pulse_angle(5.0),
    ("small-gamma", 1): lambda: _estimator_z(0.84),
    ("small-gamma", 2): _gm(10, 0.01),
    ("small-gamma", 3): _gm(0.84, 0.01),
    ("friction", 1): lambda: _linear_fits()[0],
    ("friction", 2): lambda: _linear_fits()[1],
    ("margins", 1): lambda: _margins_at_the_input()[1],
    ("margins", 2): _gm(10, None),
    ("margins", 3): _pm(10, None),
    ("margins", 4): _gm(0.84, None),
    ("margins", 5): _pm(0.84, None),
    ("margins", 6): _pm(10, 0.01),
    ("margins", 7): _pm(0.84, 0.01),
    ("margins", 8): _pm(0.84, 0.001),
    ("margins", 9): lambda: _design_margins(10, 0.01, no_k=True)[0],
    ("saturation", 1): lambda: 90 * _kp_10ms(),
    ("saturation", 2): lambda: 100 / _kp_10ms(),
    ("saturation", 3): _eq4_overshoot,
    ("gamma-mistuned", 1): _gm(10, 0.01, k_model=K / 2),
    ("gamma-mistuned", 2): _pm(10, 0.01, k_model=K / 2),
    ("gamma-mistuned", 3): _gm(0.84, 0.01, k_model=K / 2),
    ("gamma-mistuned", 4): _pm(0.84, 0.01, k_model=K / 2),
    ("limit-cycle", 1): lambda: _kp_critical(0.01),
    ("encoder", 1): lambda: _encoder_rms(1),
    ("encoder", 2): lambda: _encoder_rms(20),
    ("encoder", 3): lambda: _encoder_rms(50),
    ("encoder", 4): lambda: _kp_critical(0.05),
    ("encoder", 5): lambda: _kp_critical(None),
}
EVERY_FIGURE = [(n.key, i, f) for n in NOTES for i, f in enumerate(n.figures, start=1)]


@pytest.mark.parametrize(("key", "index", "figure"), EVERY_FIGURE, ids=lambda v: str(v))
def test_each_figure_is_what_an_independent_computation_gives(
    key: str, index: int, figure: Figure
) -> None:
    """The figure, at the digits the page shows, is the recomputed value."""
    computed = FIGURES[(key, index)]()
    shown = Figure(figure.label, computed, figure.unit, figure.digits)
    assert shown.text == figure.text, f"{key} #{index} {figure.label}: {computed!r}"


def test_the_saturated_90_degree_step_overshoots_2_to_8_percent_on_the_stations() -> None:
    """The saturation note's words: γ = 10 at 10 ms on a 90° step on the nominal station and
    S01–S05 saturates (|u| reaches 100) and overshoots between 2 and 8 %, below the linear
    design's 12.2 %; at the input the loop cut has no phase crossover (an infinite gain
    margin)."""
    design = design_discrete(PlantModel.paper(), PoleSpec(0.5, 40.0, 60.0), 10)
    controller = compile_design(design, design_estimator(design, gamma=10.0))
    spec = RunSpec(10, 2.0, Step(90.0), controller=controller)
    for plant in (NxtPlant(), *(NxtPlant.from_seed(seed) for seed in range(1, 6))):
        _, _, y, u = simulate(spec, plant).columns
        assert np.max(np.abs(u)) == 100
        assert 2.0 <= (y.max() - 90.0) / 90.0 * 100 <= 8.0
    assert _margins_at_the_input()[0] == math.inf


def test_every_figure_is_recomputed() -> None:
    """No figure goes to the page unchecked, and no check is left without its figure."""
    assert {(k, i) for k, i, _ in EVERY_FIGURE} == set(FIGURES)


# ---------------------------------------------------------------- the page


def _staff_client(app: FastAPI, client: TestClient, who: str) -> TestClient:
    if who == "assistant":
        with services_of(app).sessions() as db:
            course = db.scalars(select(Course).where(Course.code == "T")).one()
            ta = users.create(db, username="ta", password="pw-ta")
            db.add(CourseStaff(course_id=course.id, user_id=ta.id, role=StaffRole.ASSISTANT))
            db.commit()
        log_in(client, "ta", "pw-ta")
    else:
        log_in(client, "instructor", "instructor")
    return client


@pytest.mark.parametrize("who", ["instructor", "assistant"])
def test_course_staff_read_every_note_with_its_figures(
    app: FastAPI, client: TestClient, who: str
) -> None:
    """Lab staff and a course's assistant get the page: every note's title and each figure as
    written; the worksheet editor and the review page link to it."""
    staff = _staff_client(app, client, who)
    page = staff.get("/worksheets/paper-notes")
    assert page.status_code == 200
    html = page.text
    assert "<h1>Notes on the paper</h1>" in html
    for note in NOTES:
        assert f'id="note-{note.key}"' in html
        for i, figure in enumerate(note.figures, start=1):
            assert f'data-figure="{note.key}-{i}">{figure.text}</td>' in html
    for linking in ("/courses/1/worksheets", "/worksheets/review"):
        assert 'href="/worksheets/paper-notes"' in staff.get(linking).text


def test_students_get_the_403_page_and_strangers_the_login(client: TestClient) -> None:
    """A student sees the 403 page (not the notes); nobody logged in is sent to log in."""
    away = client.get("/worksheets/paper-notes", follow_redirects=False)
    assert away.status_code == 303
    assert away.headers["location"] == "/login?next=/worksheets/paper-notes"
    log_in(client, "alice", "pw-alice")
    refused = client.get("/worksheets/paper-notes")
    assert refused.status_code == 403
    assert "403 — Forbidden" in refused.text and "Notes on the paper</h1>" not in refused.text
