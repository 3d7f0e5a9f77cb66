"""What an answer should be, and the automatic check of numbers and choices against it.

The truth of a number is the question's ``expected`` value (the paper's nominal value, which
an instructor may override per question in the template), unless the question names a
``truth`` quantity and the station's calibrated model knows it: :func:`station_value` is the one
place where that model plugs in.
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy.orm import Session

from app.worksheets.models import Worksheet
from app.worksheets.questions import ChoiceQuestion, NumberQuestion, Question, TruthSource


def station_value(db: Session, *, worksheet: Worksheet, quantity: TruthSource) -> float | None:
    """The calibrated value of ``quantity`` for the station the team used, or None.

    Stations have no calibrated model yet, so this is always None and the question's
    ``expected`` value is the truth. When calibrated station models exist, look up the station of
    the team's runs in this lab (e.g. the newest completed run of ``worksheet.team_id``) and
    return its model's k, ωn, ζ or 2ζ/ωn here; nothing else needs to change.
    """
    return None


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
