"""An honest student on each demo station: the paper's experiments run on the simulator as the
worksheets' instructions say, and each answer read from the data and from what the pages show.

Station ``seed`` is ``NxtPlant.from_seed(seed)`` (S01–S15), calibrated the way the system does
(the calibration request of app/stations/calibration.py, fitted by ``health.fit_pulse_test``
with friction, the baseline ``calibration.lab1_model_of`` gives the worksheet's truths).
The student's Lab 1 model is the Lab 1 page's default fit of their pulse run (``auto``: the
friction model for a stored run), saved as the team's model; Labs 2 and 3 design for it with
the API's own functions (``design_pid``, ``design_state_space``, ``compile_controller``) and run
the designs on the same simulated motor. Lab 3 uses the Lab 3 page's defaults as the page
renders them (:class:`Lab3Page`): the 10° pulse, γ = 10 and 0.84, the γ experiment's factor.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from html.parser import HTMLParser
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from app.core.settings import Settings
from app.labs.controller_schemas import PlantIn, StateSpaceControllerIn
from app.labs.controllers import compile_controller
from app.labs.fit import FitResult, fit_run
from app.labs.identify import area_estimate
from app.labs.model_sim import simulate_integrator, simulate_model
from app.labs.pid_design import design_pid
from app.labs.plant import PlantModel
from app.labs.run_data import LabRun, lab_run
from app.labs.schemas import PidDesignIn, PidDesignOut, StateSpaceDesignIn, StateSpaceDesignOut
from app.labs.ss_design import design_state_space
from app.runs.models import RunPurpose
from app.stations import health
from app.stations.calibration import REQUESTS
from app.users.models import User
from hardware.control.references import Pulse, Ramp
from hardware.control.spec import RunSpec, spec_from_dict
from hardware.sim.loop import simulate
from hardware.sim.plant import NxtPlant

Answers = dict[str, list[Any]]
"""Every honest reading of each question (all of them must be accepted)."""

PULSE_RUN = RunSpec(ts_ms=10, duration_s=10.0, reference=Pulse(20.0, 2.5, 5.0))
"""Lab 1's instruction: 20 for 2.5 s, then 0 for 2.5 s, 10 s at Ts = 10 ms."""
RAMP_S, SLOPE = 5.0, 90.0  # the Lab 2 page's default ramp: 90 °/s for 5 s
AGREE_DEG = 10.0  # a motor run "agrees" with its prediction within this much everywhere


@dataclass(frozen=True)
class Station:
    """A demo station: its calibrated baseline, the student's pulse run and Lab 1 fit."""

    seed: int
    baseline: PlantModel
    run: LabRun
    fit: FitResult

    @property
    def model(self) -> PlantModel:
        """The team's saved model (the fit)."""
        return self.fit.model


def columns(spec: RunSpec, seed: int) -> tuple[np.ndarray, ...]:
    """``spec`` run on station ``seed``'s motor: t_s, r, y_deg, u."""
    t, r, y, u = simulate(spec, NxtPlant.from_seed(seed)).columns
    return t, r, y, u


def station(seed: int) -> Station:
    """Calibrate station ``seed`` as the system does; run and fit the student's pulse run."""
    calibration = spec_from_dict(dict(REQUESTS[RunPurpose.CALIBRATION]))
    _, _, y_cal, u_cal = columns(calibration, seed)
    # the calibration's Lab 1 baseline (calibration.lab1_model_of): the friction fit
    baseline = health.fit_pulse_test(u_cal, y_cal, calibration.ts_ms, friction=True).model
    _, _, y, u = columns(PULSE_RUN, seed)
    run = lab_run(u=u, y_deg=y, ts_ms=PULSE_RUN.ts_ms)
    return Station(seed, baseline, run, fit_run(run, friction=True))


def lab1(st: Station) -> Answers:
    """Lab 1 read off the pulse run and the Lab 1 page's fit of it."""
    run, model = st.run, st.model
    y = run.y_deg - run.y_deg[0]
    at = np.searchsorted(run.t_s, 2.5)
    pulse = (run.t_s >= 1.0) & (run.t_s <= 2.5)
    slope, intercept = np.polyfit(run.t_s[pulse], y[pulse], 1)
    straight = np.max(np.abs(y[pulse] - (slope * run.t_s[pulse] + intercept))) < 3.0
    area = area_estimate(run)
    window = (run.t_s >= 0.5) & (run.t_s <= 3.0)
    k_over_s = simulate_integrator(run.u, run.ts_s, area.k)
    gap = float(np.max(np.abs(y[window] - k_over_s[window])))
    return {
        "output_shape": ["ramp" if straight and slope > 0 else "settles"],
        "pulse_angle": [float(y[at])],
        "k": [area.k, float(y[at]) / (2.5 * 20.0)],
        "integrator_match": ["yes" if gap < 3.0 else "no"],
        "zeta": [model.zeta],
        "wn": [model.wn_rad_s],
        "lag": [2.0 * model.zeta / model.wn_rad_s],
        "formulas": [_formulas(model)],
    }


def _formulas(model: PlantModel) -> str:
    """ts = 4.6/(ζωn) applied to the model's 1 % settling of the speed: does it give its ωn?"""
    ts_s = 0.001
    speed = np.diff(simulate_model(np.full(2000, 20.0), ts_s, model)) / ts_s
    final = speed[-1]
    outside = np.flatnonzero(np.abs(speed - final) > 0.01 * abs(final))
    settling = (outside[-1] + 1) * ts_s
    wn_formula = 4.6 / (model.zeta * settling)
    return "yes" if abs(wn_formula / model.wn_rad_s - 1.0) < 0.1 else "no"


def _pid(db: Session, user: User, settings: Settings, st: Station, **body: Any) -> PidDesignOut:
    plant = PlantIn(**vars(st.model))
    request = PidDesignIn.model_validate(
        {
            "plant": plant.model_dump(),
            "reference": {"kind": "ramp", "slope_per_s": SLOPE},
            "duration_s": RAMP_S,
            "compare_continuous": True,
            "omit": ["root_locus", "bode"],
            **body,
        }
    )
    return design_pid(db, user=user, body=request, settings=settings)


def _rms(a: list[float], b: list[float]) -> float:
    n = min(len(a), len(b))
    return float(np.sqrt(np.mean((np.asarray(a[:n]) - np.asarray(b[:n])) ** 2)))


def lab2(db: Session, user: User, settings: Settings, st: Station) -> Answers:
    """Lab 2 read off the Lab 2 page's designs for the team's model, and the motor runs."""
    p01 = _pid(db, user, settings, st, kp=0.1)
    p05 = _pid(db, user, settings, st, kp=0.5)
    p10 = _pid(db, user, settings, st, kp=10.0)
    pi5 = _pid(db, user, settings, st, kp=0.5, ki=5.0)
    pi10 = _pid(db, user, settings, st, kp=0.5, ki=10.0)
    step = _pid(db, user, settings, st, kp=0.5, reference={"kind": "step", "amplitude": 90.0})
    assert p05.continuous is not None and step.continuous is not None
    step_error = step.continuous.prediction.r[-1] - step.continuous.prediction.y_deg[-1]
    by_ts = {}
    for ts_ms in (10, 1):
        design = _pid(db, user, settings, st, kp=0.5, ts_ms=ts_ms)
        assert design.continuous is not None
        by_ts[ts_ms] = _rms(design.prediction.y_deg, design.continuous.prediction.y_deg)
    closer = by_ts[1] < 0.9 * by_ts[10]
    further = by_ts[1] > 1.1 * by_ts[10]
    e5 = pi5.ramp_error_per_slope
    return {
        "why_ramp": ["type1" if abs(step_error) < 2.0 else "speed"],
        "ramp_error_01": [p01.ramp_error_per_slope],
        "ramp_error_05": [p05.ramp_error_per_slope],
        "kp10": ["stable" if p10.stable else "unstable"],
        "kp_critical": [p05.continuous.kp_critical],
        "kp_critical_discrete": [p05.kp_critical],
        "ki10": ["stable" if pi10.stable else "unstable"],
        "ki_error": ["zero" if e5 == 0 else "same" if e5 is not None else "grows"],
        "smaller_ts": ["closer" if closer else "further" if further else "same"],
        "agree": [_agree(db, user, settings, st)],
    }


def _agree(db: Session, user: User, settings: Settings, st: Station) -> str:
    """The Fig. 7 runs (kp = 0.5, ki = 0, 2, 5) on the motor against their predictions."""
    for ki in (0.0, 2.0, 5.0):
        design = _pid(db, user, settings, st, kp=0.5, ki=ki)
        assert design.controller is not None
        controller = {k: v for k, v in design.controller.items() if k != "kind"}
        spec = spec_from_dict(
            {
                "ts_ms": 10,
                "duration_s": RAMP_S,
                "reference": Ramp(SLOPE).to_dict(),
                "controller": controller,
            }
        )
        _, _, y, _ = columns(spec, st.seed)
        predicted = np.asarray(design.prediction.y_deg[: len(y)])
        if np.max(np.abs(y[: len(predicted)] - predicted)) > AGREE_DEG:
            return "no"
    return "yes"


class _Inputs(HTMLParser):
    """Every ``<input id=… value=…>`` of a page."""

    def __init__(self) -> None:
        super().__init__()
        self.values: dict[str, str] = {}

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        found = dict(attrs)
        if tag == "input" and found.get("id") and found.get("value") is not None:
            self.values[str(found["id"])] = str(found["value"])


@dataclass(frozen=True)
class Lab3Page:
    """What the Lab 3 page proposes before the student types anything (its form's values): the
    poles, Ts, γ of experiment (a) and (b), the pulse, the duration, the γ experiment's factor."""

    poles: dict[str, float]
    ts_ms: int
    gamma: float
    gamma_b: float
    pulse: Pulse
    duration_s: float
    mistune: float

    @classmethod
    def of_html(cls, html: str) -> Lab3Page:
        """The defaults of the rendered page ``html``."""
        parser = _Inputs()
        parser.feed(html)
        v = {key: float(value) for key, value in parser.values.items() if _is_number(value)}
        return cls(
            poles={key: v[key] for key in ("zeta_cl", "wn_cl_rad_s", "p")},
            ts_ms=round(v["ts_ms"]),
            gamma=v["gamma"],
            gamma_b=v["exp-b-gamma"],
            pulse=Pulse(v["amplitude"], v["width_s"], v["period_s"]),
            duration_s=v["duration_s"],
            mistune=v["mistune"],
        )


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _ss_design(
    db: Session,
    user: User,
    settings: Settings,
    page: Lab3Page,
    model: PlantModel,
    *,
    ts_ms: int | None,
    gamma: float,
) -> StateSpaceDesignOut:
    """The Lab 3 page's design (``POST /designs/state-space``) for ``model``."""
    request = StateSpaceDesignIn.model_validate(
        {
            "plant": PlantIn(**vars(model)).model_dump(),
            "ts_ms": ts_ms,
            "gamma": gamma,
            "reference": page.pulse.to_dict(),
            "duration_s": page.duration_s,
            **page.poles,
        }
    )
    return design_state_space(db, user=user, body=request, settings=settings)


def _ss_run(
    st: Station, page: Lab3Page, model: PlantModel, *, gamma: float | None, output_only: bool
) -> np.ndarray:
    """A Lab 3 experiment designed for ``model`` run on the station's motor: the angle [deg]."""
    controller = StateSpaceControllerIn(
        kind="state_space",
        gamma=gamma,
        output_feedback_only=output_only,
        plant=PlantIn(**vars(model)),
        **page.poles,
    )
    compiled = compile_controller(controller, ts_ms=page.ts_ms, default_plant=st.model)
    _, _, y, _ = columns(RunSpec(page.ts_ms, page.duration_s, page.pulse, compiled), st.seed)
    return np.asarray(y)


SAME_DEG = 1.0
"""Two runs "look alike" when their overshoots differ by at most one encoder step (1°): the
honest student reads plots drawn at the encoder's resolution."""
SAME_RINGS_S = 0.05
"""… and they ring for the same time to 50 ms (5 samples at 10 ms)."""
SMALL_DEG = 2.0
"""The γ = 10 option's "a small overshoot, at most 2°"."""


@dataclass(frozen=True)
class Reading:
    """A student's reading of a Lab 3 run's first pulse: the angle, how far it goes past the
    pulse [deg] (the page's pulseOvershoot × amplitude) and when it last leaves the 1° band
    around it [s] (how long it rings)."""

    y: np.ndarray
    r: np.ndarray
    over_deg: float
    rings_s: float

    @classmethod
    def of(cls, y: np.ndarray, page: Lab3Page) -> Reading:
        n = round(page.pulse.width_s * 1000 / page.ts_ms)
        on = y[:n]
        outside = np.flatnonzero(np.abs(on - page.pulse.amplitude) > SAME_DEG)
        rings = (outside[-1] + 1) * page.ts_ms / 1000 if len(outside) else 0.0
        r = np.array([page.pulse.value(i * page.ts_ms / 1000) for i in range(len(y))])
        return cls(y, r, float(np.max(on) - page.pulse.amplitude), float(rings))

    @property
    def error_deg(self) -> float:
        """The mean distance from the pulse over the whole run [deg]."""
        return float(np.mean(np.abs(self.y - self.r)))

    def alike(self, other: Reading) -> bool:
        """The two runs' plots look the same: the same overshoot to one encoder step and the
        same ringing time to ``SAME_RINGS_S`` (a student compares the plots' shapes; stick-slip
        friction can put single samples of two alike runs 2° apart)."""
        return (
            abs(self.over_deg - other.over_deg) <= SAME_DEG
            and abs(self.rings_s - other.rings_s) <= SAME_RINGS_S
        )

    def against(self, other: Reading) -> str:
        """``same`` (alike), ``worse`` (overshoots more and rings longer), ``better``
        (overshoots less) or ``mixed`` (no clear reading) than ``other``."""
        if self.alike(other):
            return "same"
        if self.over_deg > other.over_deg and self.rings_s > other.rings_s:
            return "worse"
        return "better" if self.over_deg < other.over_deg else "mixed"


GAMMA084 = {"same": "same", "worse": "degraded", "better": "better"}
"""Experiment (b) against (a), in the gamma084 question's words."""


def lab3(db: Session, user: User, settings: Settings, st: Station, page: Lab3Page) -> Answers:
    """Lab 3 read off the Lab 3 page's designs for the team's model (the page's default plant),
    the three experiments of Fig. 11 and the γ experiment, all with the page's defaults."""
    args = (db, user, settings, page)
    continuous = _ss_design(*args, st.model, ts_ms=None, gamma=page.gamma)
    fast = _ss_design(*args, st.model, ts_ms=page.ts_ms, gamma=page.gamma)
    slow = _ss_design(*args, st.model, ts_ms=page.ts_ms, gamma=page.gamma_b)
    a, b, c = (
        Reading.of(_ss_run(st, page, st.model, gamma=gamma, output_only=gamma is None), page)
        for gamma in (page.gamma, page.gamma_b, None)
    )
    if not np.all(np.isfinite(a.y)) or abs(a.over_deg) > 10 * page.pulse.amplitude:
        gamma10 = "unstable"
    else:
        gamma10 = "designed" if a.over_deg <= SMALL_DEG else "rings"
    # The γ experiment: both designs for the model with k × the page's factor, on the motor.
    wrong = replace(st.model, k=st.model.k * page.mistune)
    m1, m2 = (
        Reading.of(_ss_run(st, page, wrong, gamma=gamma, output_only=False), page)
        for gamma in (page.gamma, page.gamma_b)
    )
    slow_wrong = _ss_design(*args, wrong, ts_ms=page.ts_ms, gamma=page.gamma_b)
    assert slow_wrong.gain_margin is not None
    return {
        "kp_continuous": [continuous.kp],
        "k2_continuous": [continuous.K[0][1]],
        "kp_discrete": [fast.kp],
        "gamma10": [gamma10],
        "gamma084": [GAMMA084.get(b.against(a), "mixed")],
        "gm_gamma10": [fast.gain_margin],
        "gm_gamma084": [slow.gain_margin],
        "gamma_mistuned": [m2.against(m1)],
        # the page: "on the motor about GM × factor"
        "gm_left_gamma084": [slow_wrong.gain_margin * page.mistune],
        "output_only": ["missed" if c.against(a) == "worse" else "met"],
        "which_better": ["state" if a.error_deg < c.error_deg else "output"],
    }
