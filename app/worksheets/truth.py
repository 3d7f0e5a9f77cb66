"""What an answer should be, and the automatic check of numbers and choices against it.

The truth of a number is the question's ``expected`` value (the paper's nominal value, which
an instructor may override per question in the template), unless the question names a
``truth`` quantity and its model is known: a ``plant.*`` quantity comes from the calibrated
model of the station the team used (:func:`station_value`), a ``model.*`` quantity from the
team's saved model (:func:`team_value`: Lab 2 designs for the model the team identified, so the
honest answer is what the page computes for that model; Lab 3's K, kp and gain margins likewise,
app/worksheets/truth_lab3.py). :func:`quantity_value` is the value of
a quantity for a given model.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.labs import team_models
from app.labs.critical import critical_gain
from app.labs.model_sim import simulate_model
from app.labs.pid import PidGains
from app.labs.pid_response import ramp_error_per_slope
from app.labs.plant import PlantModel
from app.runs.models import Run, RunPurpose, RunStatus
from app.stations import calibration
from app.worksheets import truth_lab3
from app.worksheets.models import Worksheet
from app.worksheets.questions import ChoiceQuestion, NumberQuestion, Question, TruthSource


def station_value(db: Session, *, worksheet: Worksheet, quantity: TruthSource) -> float | None:
    """The calibrated value of ``quantity`` for the station the team used, or None.

    The station is the one of the team's newest completed experiment (a simulated twin's run
    counts for the station it is the twin of, whose baseline it ran); its current calibration
    baseline (app/stations/calibration.py) gives k, ωn, ζ or the lag 2ζ/ωn, as the Lab 1
    page's default fit (with Coulomb friction) gives them, so that a student who fits as the
    page does is compared like with like (:func:`calibration.lab1_model_of`). None when the team
    has no such run or the station was never calibrated: the question's ``expected`` applies.
    """
    row = db.execute(
        select(Run.station_id, Run.twin_of_station_id)
        .where(
            Run.team_id == worksheet.team_id,
            Run.status == RunStatus.COMPLETED,
            Run.purpose == RunPurpose.EXPERIMENT,
            (Run.station_id.is_not(None)) | (Run.twin_of_station_id.is_not(None)),
        )
        .order_by(Run.id.desc())
        .limit(1)
    ).first()
    if row is None:
        return None
    station_id = row.twin_of_station_id if row.twin_of_station_id is not None else row.station_id
    found = calibration.baseline(db, station_id=station_id)
    return None if found is None else quantity_value(quantity, calibration.lab1_model_of(found))


def team_value(db: Session, *, worksheet: Worksheet, quantity: TruthSource) -> float | None:
    """``quantity`` for the worksheet's team's current saved model, or None without one."""
    row = team_models.current(db, team_id=worksheet.team_id)
    if row is None:
        return None
    return quantity_value(quantity, PlantModel(row.k, row.zeta, row.wn_rad_s, row.deadzone))


PULSE = (20.0, 2.5, 10)
"""The paper's pulse: height [power units], the time the angle is read [s], Ts [ms]."""


def pulse_angle(model: PlantModel) -> float:
    """The angle ``model`` gains by the end of the paper's first pulse [deg] (the dead zone
    included: a model calibrated without one has the pulse's apparent gain as its k)."""
    height, at_s, ts_ms = PULSE
    n = round(at_s * 1000 / ts_ms)
    u = np.full(n + 1, height)
    return float(simulate_model(u, ts_ms / 1000.0, model)[n])


def quantity_value(quantity: TruthSource, model: PlantModel) -> float | None:
    """The value of ``quantity`` for ``model`` (None when it has none, e.g. the critical gain
    of a loop no gain destabilizes)."""
    lag = 2.0 * model.zeta / model.wn_rad_s
    match quantity:
        case TruthSource.PLANT_K:
            return model.k
        case TruthSource.PLANT_WN:
            return model.wn_rad_s
        case TruthSource.PLANT_ZETA:
            return model.zeta
        case TruthSource.PLANT_LAG:
            return lag
        case TruthSource.PLANT_WN_AT_ZETA_1:
            return 2.0 / lag
        case TruthSource.PLANT_PULSE_ANGLE:
            return pulse_angle(model)
        case TruthSource.PLANT_AREA_GAIN:
            height, at_s, _ = PULSE
            return pulse_angle(model) / (height * at_s)
        case TruthSource.MODEL_RAMP_ERROR_KP_0_1:
            return ramp_error_per_slope(model, PidGains(0.1))
        case TruthSource.MODEL_RAMP_ERROR_KP_0_5:
            return ramp_error_per_slope(model, PidGains(0.5))
        case TruthSource.MODEL_KP_CRITICAL:
            return critical_gain(model, vary="kp").value
        case TruthSource.MODEL_KP_CRITICAL_10MS:
            return critical_gain(model, vary="kp", ts_ms=10).value
        case TruthSource.MODEL_LAB3_KP_CONTINUOUS:
            return truth_lab3.kp_continuous(model)
        case TruthSource.MODEL_LAB3_K2_CONTINUOUS:
            return truth_lab3.k2_continuous(model)
        case TruthSource.MODEL_LAB3_KP_10MS:
            return truth_lab3.kp_discrete(model)
        case TruthSource.MODEL_LAB3_GM_GAMMA_10:
            return truth_lab3.gain_margin(model, 10.0)
        case TruthSource.MODEL_LAB3_GM_GAMMA_0_84:
            return truth_lab3.gain_margin(model, 0.84)
        case TruthSource.MODEL_LAB3_GM_LEFT_GAMMA_0_84:
            return truth_lab3.gain_margin(model, 0.84, factor=truth_lab3.MISTUNE)


def known_value(db: Session, *, worksheet: Worksheet, quantity: TruthSource) -> float | None:
    """``quantity`` from its model: the team's (``model.*``) or the station's (``plant.*``)."""
    lookup = team_value if quantity.startswith("model.") else station_value
    return lookup(db, worksheet=worksheet, quantity=quantity)


def expected_number(db: Session, *, worksheet: Worksheet, question: NumberQuestion) -> float | None:
    """The value a number answer is checked against (its truth's, else the template's)."""
    return expected_of(question, lambda q: known_value(db, worksheet=worksheet, quantity=q))


def expected_of(
    question: NumberQuestion, known: Callable[[TruthSource], float | None]
) -> float | None:
    """``known(question.truth)`` when that is known, else the template's ``expected``."""
    if question.truth is not None:
        found = known(question.truth)
        if found is not None:
            return found
    return question.expected


def number_is_close(value: float, expected: float, question: NumberQuestion) -> bool:
    """Whether ``value`` is within the question's tolerance of ``expected``."""
    bound = question.tolerance * abs(expected) if question.relative else question.tolerance
    return math.isclose(value, expected, rel_tol=0.0, abs_tol=bound + 1e-12 * abs(expected))


def check(db: Session, *, worksheet: Worksheet, question: Question, value: Any) -> bool | None:
    """True or False for an answer to a question with a known truth; None otherwise (free
    text, evidence, unanswered, or no truth given)."""
    return check_value(question, value, lambda q: known_value(db, worksheet=worksheet, quantity=q))


def check_value(
    question: Question, value: Any, known: Callable[[TruthSource], float | None]
) -> bool | None:
    """:func:`check` with the truths from ``known`` (None: not known, ``expected`` applies)."""
    if value is None:
        return None
    if isinstance(question, NumberQuestion):
        expected = expected_of(question, known)
        return None if expected is None else number_is_close(float(value), expected, question)
    if isinstance(question, ChoiceQuestion) and question.expected is not None:
        return bool(value == question.expected)
    return None


def has_truth(question: Question) -> bool:
    """Whether the question counts towards "the expected observations": an automatic truth,
    or a free-text model answer for the grader to match against."""
    if isinstance(question, NumberQuestion):
        return question.expected is not None or question.truth is not None
    if isinstance(question, ChoiceQuestion):
        return question.expected is not None
    return question.kind == "text" and bool(getattr(question, "model_answer", ""))
