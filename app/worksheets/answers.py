"""Checking an answer's value against its question's kind, and evidence against the team.

Value shapes by kind: ``text`` a string; ``number`` a finite number; ``choice`` an option key;
``run`` a list of run ids; ``plot`` ``{"run_id": id, "plot": "angle" | "input"}``; ``model`` a
team model id; null clears an answer. Evidence is stored by reference and must be the
worksheet's team's own: anything else is a 422 naming ``answers.<key>`` (another team's run and
a run that does not exist get the same answer, so nothing about other teams leaks).
"""

from __future__ import annotations

import math
from typing import Any

from sqlalchemy.orm import Session

from app.core.errors import InvalidInput
from app.core.inputs import MAX_ID, control_characters
from app.labs.models import TeamModel
from app.runs.models import Run, RunData
from app.worksheets.questions import (
    PLOT_KINDS,
    ChoiceQuestion,
    ModelQuestion,
    NumberQuestion,
    PlotQuestion,
    Question,
    RunQuestion,
    TextQuestion,
)


def _is_id(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 < value <= MAX_ID


def _team_run(db: Session, *, team_id: int, run_id: Any, field: str) -> int:
    if not _is_id(run_id):
        raise InvalidInput("a run id must be a positive integer", field=field)
    run = db.get(Run, run_id)
    if run is None or run.team_id != team_id:
        raise InvalidInput(f"run {run_id} is not one of your team's runs", field=field)
    if db.get(RunData, run.id) is None:
        raise InvalidInput(f"run {run_id} has no stored data yet ({run.status})", field=field)
    return int(run_id)


def _runs(db: Session, q: RunQuestion, value: Any, *, team_id: int, field: str) -> list[int]:
    if not isinstance(value, list) or not value:
        raise InvalidInput("attach a list of run ids", field=field)
    if len(value) > q.max_items:
        raise InvalidInput(f"attach at most {q.max_items} runs", field=field)
    ids = [_team_run(db, team_id=team_id, run_id=v, field=field) for v in value]
    if len(set(ids)) != len(ids):
        raise InvalidInput("a run is attached twice", field=field)
    return ids


def _plot(db: Session, value: Any, *, team_id: int, field: str) -> dict[str, Any]:
    if not isinstance(value, dict) or set(value) != {"run_id", "plot"}:
        raise InvalidInput('give {"run_id": …, "plot": "angle" | "input"}', field=field)
    if value["plot"] not in PLOT_KINDS:
        raise InvalidInput(f"plot must be one of {', '.join(PLOT_KINDS)}", field=field)
    run_id = _team_run(db, team_id=team_id, run_id=value["run_id"], field=field)
    return {"run_id": run_id, "plot": value["plot"]}


def _model(db: Session, value: Any, *, team_id: int, field: str) -> int:
    if not _is_id(value):
        raise InvalidInput("a model id must be a positive integer", field=field)
    row = db.get(TeamModel, value)
    if row is None or row.team_id != team_id:
        raise InvalidInput(f"model {value} is not one of your team's models", field=field)
    return int(value)


def _number(value: Any, field: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InvalidInput("must be a number", field=field)
    if not math.isfinite(value) or abs(value) > 1e12:
        raise InvalidInput("must be a finite number", field=field)
    return float(value)


def clean(db: Session, *, question: Question, value: Any, team_id: int) -> Any:
    """``value`` in its stored form for ``question``; ``InvalidInput`` (field ``answers.<key>``)
    for a value of the wrong type or evidence that is not the team's."""
    field = f"answers.{question.key}"
    if value is None:
        return None
    if isinstance(question, TextQuestion):
        if not isinstance(value, str):
            raise InvalidInput("must be text", field=field)
        if len(value) > question.max_length:
            raise InvalidInput(f"at most {question.max_length} characters", field=field)
        if reason := control_characters(value, multiline=True):
            raise InvalidInput(reason, field=field)
        return value
    if isinstance(question, NumberQuestion):
        return _number(value, field)
    if isinstance(question, ChoiceQuestion):
        keys = [o.key for o in question.options]
        if value not in keys:
            raise InvalidInput(f"must be one of {', '.join(keys)}", field=field)
        return value
    if isinstance(question, RunQuestion):
        return _runs(db, question, value, team_id=team_id, field=field)
    if isinstance(question, PlotQuestion):
        return _plot(db, value, team_id=team_id, field=field)
    assert isinstance(question, ModelQuestion)
    return _model(db, value, team_id=team_id, field=field)


def cited(questions: dict[str, Question], values: dict[str, Any]) -> tuple[set[int], set[int]]:
    """(run ids, model ids) the answers cite."""
    runs: set[int] = set()
    models: set[int] = set()
    for key, value in values.items():
        question = questions.get(key)
        if value is None or question is None:
            continue
        if isinstance(question, RunQuestion):
            runs.update(value)
        elif isinstance(question, PlotQuestion):
            runs.add(value["run_id"])
        elif isinstance(question, ModelQuestion):
            models.add(value)
    return runs, models
