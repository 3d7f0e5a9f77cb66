"""The worksheets mark honest students right (issue 15): on every demo station (seeds 1–15,
S01–S15) each lab's experiments run on the simulator as the instructions say, each answer is
derived as an honest student would (tests/app/worksheets/honest_student.py), and the template's
automatic check accepts it: the paper's forms (``PAPER_LABS``) give the expectations, with the
truths of ``truth.quantity_value`` from the station's calibrated baseline (``plant.*``) or the
team's saved model (``model.*``), as ``truth.check`` takes them.

Lab 3 runs with the Lab 3 page's defaults, read off the page itself (``GET /labs/3``). A known
failure would be a strict xfail naming why (``KNOWN``); there is none.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select
from sqlalchemy.orm import Session

from app.core.db import make_engine, make_sessionmaker
from app.core.settings import Settings
from app.demo import N_STATIONS
from app.main import create_app
from app.users.models import User
from app.worksheets import truth
from app.worksheets.papers import PAPER_LABS
from app.worksheets.questions import (
    ChoiceQuestion,
    NumberQuestion,
    Question,
    TruthSource,
    questions_of,
)
from tests.app.worksheets import honest_student as hs
from tests.support import databases
from tests.support.factories import make_lab
from tests.support.forms import log_in
from tests.support.live import settings_for

SEEDS = range(1, N_STATIONS + 1)

KNOWN: dict[tuple[int, str], tuple[set[int], str]] = {}
"""(lab, question) → (the seeds whose honest answer is marked wrong today, why)."""


def checked(lab: int) -> dict[str, Question]:
    """The lab's questions the worksheet checks automatically."""
    return {
        key: q
        for key, q in questions_of(PAPER_LABS[lab].sections).items()
        if isinstance(q, NumberQuestion | ChoiceQuestion) and truth.has_truth(q)
    }


def _cases() -> Iterator[Any]:
    for lab in sorted(PAPER_LABS):
        for key in checked(lab):
            failing, reason = KNOWN.get((lab, key), (set(), ""))
            for seed in SEEDS:
                marks = [pytest.mark.xfail(strict=True, reason=reason)] if seed in failing else []
                yield pytest.param(lab, key, seed, id=f"lab{lab}-{key}-S{seed:02d}", marks=marks)


class Course:
    """A real (migrated SQLite) database with a student, for the API's design functions."""

    def __init__(self, db: Session, user: User, settings: Settings, page: hs.Lab3Page) -> None:
        self.db, self.user, self.settings, self.page = db, user, settings, page
        self.answers: dict[tuple[int, int], hs.Answers] = {}
        self.stations: dict[int, hs.Station] = {}

    def station(self, seed: int) -> hs.Station:
        if seed not in self.stations:
            self.stations[seed] = hs.station(seed)
        return self.stations[seed]

    def answers_of(self, lab: int, seed: int) -> hs.Answers:
        if (lab, seed) not in self.answers:
            st, args = self.station(seed), (self.db, self.user, self.settings)
            if lab == 1:
                found = hs.lab1(st)
            elif lab == 2:
                found = hs.lab2(*args, st)
            else:
                found = hs.lab3(*args, st, self.page)
            self.answers[lab, seed] = found
        return self.answers[lab, seed]


@pytest.fixture(scope="module")
def course(sqlite_factory: databases.SqliteFactory) -> Iterator[Course]:
    url = sqlite_factory.new()
    engine = make_engine(url)
    settings = settings_for(url)
    with make_sessionmaker(engine)() as db:
        make_lab(db)
        student = db.scalars(select(User).where(User.username == "alice")).one()
        yield Course(db, student, settings, lab3_page(settings))
    engine.dispose()


def lab3_page(settings: Settings) -> hs.Lab3Page:
    """The Lab 3 page's defaults, as alice's browser gets the page."""
    with TestClient(create_app(settings)) as client:
        log_in(client, "alice", "pw-alice")
        reply = client.get("/labs/3")
        assert reply.status_code == 200, reply.text
        return hs.Lab3Page.of_html(reply.text)


@pytest.mark.parametrize(("lab", "key", "seed"), list(_cases()))
def test_the_worksheet_accepts_the_honest_answer(
    course: Course, lab: int, key: str, seed: int
) -> None:
    """Every honest reading of the question on this station passes its automatic check."""
    question = checked(lab)[key]
    readings = course.answers_of(lab, seed)[key]
    st = course.station(seed)

    def known(quantity: TruthSource) -> float | None:
        model = st.model if quantity.startswith("model.") else st.baseline
        return truth.quantity_value(quantity, model)

    wrong = [value for value in readings if truth.check_value(question, value, known) is not True]
    expected = (
        truth.expected_of(question, known)
        if isinstance(question, NumberQuestion)
        else getattr(question, "expected", None)
    )
    assert wrong == [], f"{key}: the honest {wrong} marked wrong (expected {expected})"


@pytest.mark.parametrize("lab", sorted(PAPER_LABS))
def test_the_honest_student_answers_every_checked_question(course: Course, lab: int) -> None:
    """A question added to a form with an automatic check needs an honest answer here."""
    assert set(course.answers_of(lab, 1)) == set(checked(lab))
