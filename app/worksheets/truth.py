"""What an answer should be, and the automatic check of numbers and choices against it.

The truth of a number is the question's ``expected`` value (the paper's nominal value, which
an instructor may override per question in the template), unless the question names a
``truth`` quantity and the calibrated model of the station the team used knows it
(:func:`station_value`).
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from app.runs.models import Run, RunPurpose, RunStatus
from app.stations import calibration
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
    calibrated = calibration.baseline(db, station_id=station_id)
    if calibrated is None:
        return None
    model = calibration.lab1_model_of(calibrated)
    values = {
        TruthSource.PLANT_K: model.k,
        TruthSource.PLANT_WN: model.wn_rad_s,
        TruthSource.PLANT_ZETA: model.zeta,
        TruthSource.PLANT_LAG: 2.0 * model.zeta / model.wn_rad_s,
    }
    return float(values[quantity])


def expected_number(db: Session, *, worksheet: Worksheet, question: NumberQuestion) -> float | None:
    """The value a number answer is checked against (station's, else the template's)."""
    if question.truth is not None:
        calibrated = station_value(db, worksheet=worksheet, quantity=question.truth)
        if calibrated is not None:
            return calibrated
    return question.expected


def number_is_close(value: float, expected: float, question: NumberQuestion) -> bool:
    """Whether ``value`` is within the question's tolerance of ``expected``."""
    bound = question.tolerance * abs(expected) if question.relative else question.tolerance
    return math.isclose(value, expected, rel_tol=0.0, abs_tol=bound + 1e-12 * abs(expected))


def check(db: Session, *, worksheet: Worksheet, question: Question, value: Any) -> bool | None:
    """True or False for an answer to a question with a known truth; None otherwise (free
    text, evidence, unanswered, or no truth given)."""
    if value is None:
        return None
    if isinstance(question, NumberQuestion):
        expected = expected_number(db, worksheet=worksheet, question=question)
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
