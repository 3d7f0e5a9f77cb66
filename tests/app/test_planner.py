"""The term planner: the paper's plan (Section II), splits, what windows buy, bad input."""

from __future__ import annotations

import itertools
from collections import Counter
from collections.abc import Callable
from dataclasses import replace
from datetime import date, datetime, time, timedelta

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from app.core.errors import InvalidInput
from app.scheduling.planner import (
    Group,
    Lab,
    PlanRequest,
    Rules,
    Session,
    TermPlan,
    Window,
    compare_windows,
    format_comparison,
    format_plan,
    paper_request,
    plan_term,
)

TUESDAY = Window(1, time(14, 0), 180)
THURSDAY = Window(3, time(14, 0), 180)
FRIDAY = Window(4, time(9, 0), 180)


def _weeks_of(plan: TermPlan, group: str) -> list[tuple[int, int]]:
    return [(s.lab, s.week) for s in plan.sessions if s.group == group]


def _assert_sessions_never_overlap(sessions: tuple[Session, ...]) -> None:
    ordered = sorted(sessions, key=lambda s: s.start)
    for before, after in itertools.pairwise(ordered):
        assert before.end <= after.start, (before, after)


def _assert_inside_its_window(plan: TermPlan, session: Session) -> None:
    window = plan.request.windows[session.window]
    opens = datetime.combine(session.start.date(), window.start)
    assert session.start.weekday() == window.weekday
    assert opens <= session.start < session.end <= opens + timedelta(minutes=window.length_min)
    assert (session.start.date() - plan.request.term_start).days // 7 + 1 == session.week


def test_the_papers_plan() -> None:
    """4 groups × 3 labs × 1.5 h = 18 instructor hours in six weeks of one 3-h window."""
    plan = plan_term(paper_request())
    assert plan.instructor_h == 18.0
    assert plan.team_h == 4.5
    assert plan.weeks == plan.lower_bound_weeks == 6
    assert len(plan.sessions) == 12
    assert plan.station_utilisation == plan.window_utilisation == 1.0
    for group in "ABCD":
        labs_weeks = _weeks_of(plan, group)
        assert [lab for lab, _ in labs_weeks] == [1, 2, 3]
        weeks = [week for _, week in labs_weeks]
        assert weeks == sorted(set(weeks))
    assert _weeks_of(plan, "A") == [(1, 1), (2, 3), (3, 5)]
    assert _weeks_of(plan, "D") == [(1, 2), (2, 4), (3, 6)]
    for session in plan.sessions:
        assert len(session.teams) == len(session.stations) == 15
        assert session.duration_min == 90
        _assert_inside_its_window(plan, session)
    _assert_sessions_never_overlap(plan.sessions)
    assert plan.sessions[0].start == datetime(2025, 7, 22, 14, 0)
    assert plan.sessions[1].start == datetime(2025, 7, 22, 15, 30)


def test_the_papers_plan_reads_well() -> None:
    """The printed plan lists every session and says why it takes six weeks."""
    text = format_plan(plan_term(paper_request()))
    assert text.count("15 teams on stations 1–15") == 12
    assert "12 sessions: 18 instructor hours (4.5 h of lab per team)." in text
    assert "6 weeks, the shortest possible: every window is full (2 sessions a week)." in text


def test_a_second_window_halves_the_term() -> None:
    """Two 3-h windows a week: three weeks, the same 18 instructor hours."""
    plan = plan_term(paper_request(windows=(TUESDAY, THURSDAY)))
    assert (plan.weeks, plan.instructor_h) == (3, 18.0)
    for group in "ABCD":
        assert _weeks_of(plan, group) == [(1, 1), (2, 2), (3, 3)]
    _assert_sessions_never_overlap(plan.sessions)


def test_compare_windows_shows_what_each_window_buys() -> None:
    """1, 2, 3 windows a week: 6, 3, 3 weeks; the third is held back by one lab a week."""
    options = compare_windows(paper_request(), (TUESDAY, THURSDAY, FRIDAY))
    assert [option.weeks for option in options] == [6, 3, 3]
    assert [option.instructor_h for option in options] == [18.0] * 3
    assert all(option.fits_term for option in options)
    assert "one lab a week" in options[2].note
    text = format_comparison(options).splitlines()
    assert text[1].startswith("2 windows a week (+ Thu 14:00–17:00): 3 weeks (-3), 18")


def test_compare_windows_reports_an_option_that_cannot_hold_a_session() -> None:
    """A candidate too short for a session gives a row without a plan, and says why."""
    short = Window(0, time(9, 0), 60)
    options = compare_windows(paper_request(), (TUESDAY, short))
    assert [option.weeks for option in options] == [6, None]
    assert options[1].note.startswith("windows.1.length_min:")
    assert "2 windows a week (+ Mon 09:00–10:00): no plan (windows.1.length_min" in (
        format_comparison(options)
    )


def test_compare_windows_flags_plans_longer_than_the_term() -> None:
    """An option that needs more weeks than the term has is planned anyway and flagged."""
    options = compare_windows(paper_request(max_weeks=4), (TUESDAY, THURSDAY))
    assert [(o.weeks, o.fits_term) for o in options] == [(6, False), (3, True)]
    assert "longer than the term" in format_comparison(options)


def test_a_group_of_forty_is_split_and_costs_more_hours() -> None:
    """20 teams on 15 stations: two sessions of 10 teams per lab, 4.5 h more supervision."""
    paper = paper_request()
    groups = (*paper.groups[:3], Group("D", students=40))
    plan = plan_term(replace(paper, groups=groups))
    big = [s for s in plan.sessions if s.group == "D"]
    assert Counter(s.lab for s in big) == {1: 2, 2: 2, 3: 2}
    assert {s.teams for s in big} == {tuple(range(1, 11)), tuple(range(11, 21))}
    assert all(s.stations == tuple(range(1, 11)) for s in big)
    assert plan.instructor_h == 18.0 + 4.5
    assert plan.weeks == plan.lower_bound_weeks == 8
    assert "Group D: 20 teams > 15 stations, so 2 sessions per lab (10 + 10 teams)." in (
        plan.explanation
    )


def test_one_split_group_alone_doubles_its_hours() -> None:
    """One group of 40 on 15 stations needs 6 sessions (9 h) where 30 students need 4.5 h."""
    alone = replace(paper_request(), groups=(Group("A", students=40),))
    assert plan_term(alone).instructor_h == 9.0
    fits = replace(alone, groups=(Group("A", students=30),))
    assert plan_term(fits).instructor_h == 4.5


def test_two_labs_a_week_only_when_allowed() -> None:
    """One group, one 4.5-h window: three weeks by default, one week when allowed."""
    one_window = (Window(0, time(9, 0), 270),)
    course = replace(paper_request(), groups=(Group("A", teams=15),), windows=one_window)
    assert plan_term(course).weeks == 3
    allowed = plan_term(replace(course, rules=Rules(allow_two_labs_per_week=True)))
    assert allowed.weeks == 1
    assert [s.lab for s in allowed.sessions] == [1, 2, 3]
    _assert_sessions_never_overlap(allowed.sessions)


def test_week_one_starts_on_the_term_start() -> None:
    """A Monday window in a term starting on a Wednesday first falls on the next Monday."""
    course = paper_request(term_start=date(2025, 7, 23), windows=(Window(0, time(9, 0), 180),))
    plan = plan_term(course)
    assert plan.sessions[0].start == datetime(2025, 7, 28, 9, 0)
    assert plan.sessions[0].week == 1


def test_the_plan_is_deterministic() -> None:
    """The same request always gives the same timetable."""
    assert plan_term(paper_request()) == plan_term(paper_request())


def test_a_term_too_short_names_max_weeks() -> None:
    """Six weeks of work in a five-week term: refused, naming max_weeks and the weeks needed."""
    with pytest.raises(InvalidInput, match="needs 6 weeks") as caught:
        plan_term(paper_request(max_weeks=5))
    assert caught.value.field == "max_weeks"


BAD_INPUT: list[tuple[str, Callable[[], object]]] = [
    ("windows", lambda: paper_request(windows=())),
    ("windows.0.length_min", lambda: paper_request(windows=(Window(1, time(14), 60),))),
    ("stations", lambda: replace(paper_request(), stations=0)),
    ("max_weeks", lambda: paper_request(max_weeks=0)),
    ("groups", lambda: replace(paper_request(), groups=())),
    ("groups.1.name", lambda: replace(paper_request(), groups=(Group("A", 1), Group("A", 2)))),
    ("labs", lambda: replace(paper_request(), labs=())),
    ("labs.1.number", lambda: replace(paper_request(), labs=(Lab(1), Lab(1)))),
    ("labs.1.duration_min", lambda: replace(paper_request(), labs=(Lab(1, 60), Lab(2, 200)))),
    ("windows.1", lambda: paper_request(windows=(TUESDAY, Window(1, time(16), 90)))),
    (
        "windows.1",
        lambda: paper_request(windows=(Window(6, time(23), 180), Window(0, time(1), 90))),
    ),
    ("teams", lambda: Group("A", teams=15, students=30)),
    ("teams", lambda: Group("A")),
    ("teams", lambda: Group("A", teams=0)),
    ("students", lambda: Group("A", students=-3)),
    ("name", lambda: Group(" ", teams=1)),
    ("team_size", lambda: Group("A", students=30, team_size=0)),
    ("number", lambda: Lab(0)),
    ("duration_min", lambda: Lab(1, 0)),
    ("weekday", lambda: Window(7, time(9), 90)),
    ("length_min", lambda: Window(0, time(9), 0)),
    ("length_min", lambda: Window(0, time(9), 25 * 60)),
]


@pytest.mark.parametrize(("field", "build"), BAD_INPUT, ids=[f for f, _ in BAD_INPUT])
def test_bad_input_names_the_field(field: str, build: Callable[[], object]) -> None:
    """Impossible or malformed input is refused with InvalidInput naming the field."""
    with pytest.raises(InvalidInput) as caught:
        build()
    assert caught.value.field == field
    assert caught.value.message


@st.composite
def courses(draw: st.DrawFn) -> PlanRequest:
    """Small random courses: 1–4 groups, 1–16 stations, 1–3 labs, 1–3 windows on distinct days."""
    groups = tuple(
        Group(f"G{index}", teams=draw(st.integers(1, 25)))
        for index in range(draw(st.integers(1, 4)))
    )
    labs = tuple(
        Lab(number, draw(st.sampled_from([45, 60, 90, 120])))
        for number in range(1, draw(st.integers(1, 3)) + 1)
    )
    shortest, longest = (f(lab.duration_min for lab in labs) for f in (min, max))
    days = draw(st.lists(st.integers(0, 6), min_size=1, max_size=3, unique=True))
    windows = tuple(
        Window(day, time(draw(st.integers(8, 14)), draw(st.sampled_from([0, 30]))), length)
        for day, length in zip(
            days,
            [draw(st.integers(longest, 300))]
            + [draw(st.integers(shortest, 300)) for _ in days[1:]],
            strict=True,
        )
    )
    return PlanRequest(
        groups=groups,
        stations=draw(st.integers(1, 16)),
        windows=windows,
        term_start=date(2025, 1, 1) + timedelta(days=draw(st.integers(0, 365))),
        labs=labs,
        max_weeks=10_000,
        rules=Rules(draw(st.booleans()), draw(st.booleans())),
    )


def _assert_every_team_does_every_lab_once(plan: TermPlan) -> None:
    for group in plan.request.groups:
        for lab in plan.request.labs:
            seats = Counter(
                team
                for s in plan.sessions
                if s.group == group.name and s.lab == lab.number
                for team in s.teams
            )
            assert seats == Counter(range(1, group.n_teams + 1))


def _assert_rules_hold(plan: TermPlan) -> None:
    per_team: dict[tuple[str, int], list[Session]] = {}
    for session in sorted(plan.sessions, key=lambda s: s.start):
        for team in session.teams:
            per_team.setdefault((session.group, team), []).append(session)
    for sessions in per_team.values():
        if plan.request.rules.labs_in_order:
            assert [s.lab for s in sessions] == sorted(s.lab for s in sessions)
        if not plan.request.rules.allow_two_labs_per_week:
            assert len({s.week for s in sessions}) == len(sessions)


@settings(max_examples=150, deadline=None)
@given(courses())
def test_every_plan_seats_every_team_once_per_lab(course: PlanRequest) -> None:
    """Random small courses: every team does every lab once, within stations and windows."""
    plan = plan_term(course)
    _assert_every_team_does_every_lab_once(plan)
    _assert_rules_hold(plan)
    _assert_sessions_never_overlap(plan.sessions)
    for session in plan.sessions:
        assert 1 <= len(session.teams) == len(session.stations) <= course.stations
        assert set(session.stations) <= set(range(1, course.stations + 1))
        assert len(set(session.stations)) == len(session.stations)
        assert (
            session.duration_min
            == {lab.number: lab.duration_min for lab in course.labs}[session.lab]
        )
        _assert_inside_its_window(plan, session)
    assert plan.weeks >= plan.lower_bound_weeks
    assert plan.instructor_h == sum(s.duration_min for s in plan.sessions) / 60
    assert 0 < plan.station_utilisation <= 1 and 0 < plan.window_utilisation <= 1
