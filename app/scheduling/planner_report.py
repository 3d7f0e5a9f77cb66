"""Words and tables for the term planner: why a plan is as long as it is, and what it costs."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from app.scheduling.planner_result import Session, TermPlan, WindowOption


@dataclass(frozen=True)
class Bounds:
    """Lower bounds on the weeks of any plan under the request's rules.

    ``sessions_a_week``: at most this many of the shortest sessions fit in a week's windows;
    ``by_sessions``: sessions ÷ sessions that fit in a week's windows; ``by_minutes``: session
    minutes ÷ window minutes a week; ``by_one_lab_a_week``: with one lab a week, as many weeks
    as labs (1 when two labs a week are allowed).
    """

    sessions_a_week: int
    by_sessions: int
    by_minutes: int
    by_one_lab_a_week: int

    @property
    def best(self) -> int:
        """The strongest of the bounds."""
        return max(self.by_sessions, self.by_minutes, self.by_one_lab_a_week)


def weeks_note(weeks: int, bounds: Bounds) -> str:
    """Why a plan takes ``weeks`` weeks: the bounds it meets, or how far it is from them."""
    if weeks > bounds.best:
        return f"not proven shortest: no plan can take fewer than {bounds.best} weeks"
    reasons = []
    if bounds.by_sessions == weeks:
        reasons.append(f"every window is full ({bounds.sessions_a_week} sessions a week)")
    elif bounds.by_minutes == weeks:
        reasons.append("the window minutes are used up")
    if bounds.by_one_lab_a_week == weeks:
        reasons.append(f"one lab a week per team needs {weeks} weeks")
    return "the shortest possible: " + " and ".join(reasons)


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" if count == 1 else f"{count} {word}s"


def _split_lines(plan: TermPlan) -> list[str]:
    lines = []
    for group in plan.request.groups:
        ours = (s for s in plan.sessions if s.group == group.name)
        parts = sorted({s.part: len(s.teams) for s in ours}.items())
        if len(parts) > 1:
            sizes = " + ".join(str(size) for _, size in parts)
            lines.append(
                f"Group {group.name}: {group.n_teams} teams > {plan.request.stations} stations, "
                f"so {len(parts)} sessions per lab ({sizes} teams)."
            )
    return lines or ["Every group fits the stations: one session per group and lab."]


def explain(plan: TermPlan, bounds: Bounds) -> tuple[str, ...]:
    """The plan in a few sentences: the course, the splits, the hours, the weeks, the use."""
    request = plan.request
    teams = sum(group.n_teams for group in request.groups)
    lengths = " + ".join(str(lab.duration_min) for lab in request.sorted_labs)
    windows = ", ".join(window.label() for window in request.windows)
    per_week = _plural(len(request.windows), "window")
    fit = _plural(bounds.sessions_a_week, "session")
    return (
        f"{_plural(len(request.groups), 'group')}, {teams} teams, {request.stations} stations, "
        f"{_plural(len(request.labs), 'lab')} ({lengths} min).",
        *_split_lines(plan),
        f"{len(plan.sessions)} sessions: {plan.instructor_h:g} instructor hours "
        f"({plan.team_h:g} h of lab per team).",
        f"{per_week} a week ({windows}): at most {fit} a week.",
        f"{plan.weeks} weeks, {weeks_note(plan.weeks, bounds)}.",
        f"Stations busy {plan.station_utilisation:.0%} of session time; "
        f"windows used {plan.window_utilisation:.0%}.",
    )


def _session_line(session: Session) -> str:
    stations = f"{session.stations[0]}–{session.stations[-1]}"
    return (
        f"week {session.week:>2}  {session.start:%a %d %b %Y %H:%M}–{session.end:%H:%M}  "
        f"lab {session.lab}  group {session.who:<6}  "
        f"{len(session.teams):>2} teams on stations {stations}"
    )


def format_plan(plan: TermPlan) -> str:
    """The timetable, one session a line, followed by the explanation."""
    return "\n".join([*(_session_line(s) for s in plan.sessions), "", *plan.explanation])


def _option_line(option: WindowOption, index: int, previous: int | None) -> str:
    added = ("+ " if index else "") + option.windows[-1].label()
    head = f"{_plural(len(option.windows), 'window')} a week ({added})"
    if option.weeks is None:
        return f"{head}: no plan ({option.note})"
    gain = "" if previous is None else f" ({option.weeks - previous:+d})"
    fits = "" if option.fits_term else ", longer than the term"
    return (
        f"{head}: {option.weeks} weeks{gain}{fits}, {option.instructor_h:g} instructor h; "
        f"{option.note}"
    )


def format_comparison(options: Sequence[WindowOption]) -> str:
    """One line per option: windows a week, weeks (and the change from the line before), why."""
    lines, previous = [], None
    for index, option in enumerate(options):
        lines.append(_option_line(option, index, previous))
        previous = option.weeks
    return "\n".join(lines)
