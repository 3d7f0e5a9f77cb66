"""The term planner's inputs: groups, labs, weekly windows and rules, validated up front.

Every object checks its own fields on construction and raises ``InvalidInput`` naming the field
(``students``, ``length_min``); ``PlanRequest`` checks the combination and names the field as a
dotted path into the request (``stations``, ``windows.0.length_min``, ``groups.2.name``).
Times are naive wall-clock times at the lab; durations are whole minutes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import date, time

from app.core.errors import InvalidInput

MINUTES_PER_DAY = 24 * 60
MINUTES_PER_WEEK = 7 * MINUTES_PER_DAY
WEEKDAYS = ("Mon", "Tue", "Wed", "Thu", "Fri", "Sat", "Sun")


def _require_count(value: object, name: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise InvalidInput(f"must be a whole number ≥ 1, got {value!r}", field=name)


@dataclass(frozen=True)
class Group:
    """A class group that attends its lab sessions together.

    Give either ``teams`` (the number of teams) or ``students``; students are paired into
    ``ceil(students / team_size)`` teams (the paper: at most two students per experiment set).

    Raises:
        InvalidInput: an empty name, both or neither of teams and students, a count below 1.
    """

    name: str
    teams: int | None = None
    students: int | None = None
    team_size: int = 2

    def __post_init__(self) -> None:
        if not self.name.strip():
            raise InvalidInput("must not be empty", field="name")
        if (self.teams is None) == (self.students is None):
            raise InvalidInput("give either teams or students, not both or neither", field="teams")
        _require_count(self.team_size, "team_size")
        if self.teams is not None:
            _require_count(self.teams, "teams")
        if self.students is not None:
            _require_count(self.students, "students")

    @property
    def n_teams(self) -> int:
        """The number of teams (one experiment station each)."""
        if self.teams is not None:
            return self.teams
        assert self.students is not None
        return math.ceil(self.students / self.team_size)


@dataclass(frozen=True)
class Lab:
    """One lab of the course: every team does it once, in a session of ``duration_min``."""

    number: int
    duration_min: int = 90
    title: str = ""

    def __post_init__(self) -> None:
        _require_count(self.number, "number")
        _require_count(self.duration_min, "duration_min")


DEFAULT_LABS = (
    Lab(1, 90, "Modelling"),
    Lab(2, 90, "PID control"),
    Lab(3, 90, "State-space control with an estimator"),
)


@dataclass(frozen=True)
class Window:
    """A weekly slot of lab time: ``weekday`` (0 = Monday … 6 = Sunday), start, length.

    A window may hold several sessions back to back (a 3-h window holds two 1.5-h sessions).
    """

    weekday: int
    start: time
    length_min: int

    def __post_init__(self) -> None:
        if isinstance(self.weekday, bool) or self.weekday not in range(7):
            reason = f"must be 0 (Monday) … 6 (Sunday), got {self.weekday!r}"
            raise InvalidInput(reason, field="weekday")
        _require_count(self.length_min, "length_min")
        if self.length_min > MINUTES_PER_DAY:
            raise InvalidInput(f"must be at most {MINUTES_PER_DAY} min", field="length_min")

    @property
    def start_of_week_min(self) -> int:
        """Minutes from Monday 00:00 to the window's start."""
        return self.weekday * MINUTES_PER_DAY + self.start.hour * 60 + self.start.minute

    def label(self) -> str:
        """A short human label, e.g. ``Tue 14:00–17:00``."""
        end_min = (self.start.hour * 60 + self.start.minute + self.length_min) % MINUTES_PER_DAY
        return f"{WEEKDAYS[self.weekday]} {self.start:%H:%M}–{end_min // 60:02d}:{end_min % 60:02d}"


@dataclass(frozen=True)
class Rules:
    """Optional constraints.

    ``allow_two_labs_per_week``: a team may have more than one lab in the same term week
    (off by default: students need the week's theory between labs).
    ``labs_in_order``: every team does its labs in increasing number, 1 → 2 → 3 (on by default).
    A session never seats more teams than there are stations; that is not optional.
    """

    allow_two_labs_per_week: bool = False
    labs_in_order: bool = True


@dataclass(frozen=True)
class PlanRequest:
    """Everything the planner needs: the course, the stations, the labs and the calendar.

    Week 1 of the term is the seven days from ``term_start``; a plan may use at most
    ``max_weeks`` weeks.

    Raises:
        InvalidInput: no groups, duplicate group names or lab numbers, fewer than one station,
            no windows, overlapping windows, a window too short for any session, a lab that
            fits no window, ``max_weeks`` below 1.
    """

    groups: tuple[Group, ...]
    stations: int
    windows: tuple[Window, ...]
    term_start: date
    labs: tuple[Lab, ...] = DEFAULT_LABS
    max_weeks: int = 14
    rules: Rules = field(default_factory=Rules)

    def __post_init__(self) -> None:
        for name in ("groups", "windows", "labs"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        _require_count(self.stations, "stations")
        _require_count(self.max_weeks, "max_weeks")
        _check_groups(self.groups)
        _check_labs(self.labs)
        _check_windows(self.windows, self.labs)

    @property
    def sorted_labs(self) -> tuple[Lab, ...]:
        """The labs by increasing number."""
        return tuple(sorted(self.labs, key=lambda lab: lab.number))


def _check_groups(groups: tuple[Group, ...]) -> None:
    if not groups:
        raise InvalidInput("give at least one group", field="groups")
    seen: set[str] = set()
    for index, group in enumerate(groups):
        if group.name in seen:
            raise InvalidInput(f"duplicate group name {group.name!r}", field=f"groups.{index}.name")
        seen.add(group.name)


def _check_labs(labs: tuple[Lab, ...]) -> None:
    if not labs:
        raise InvalidInput("give at least one lab", field="labs")
    seen: set[int] = set()
    for index, lab in enumerate(labs):
        if lab.number in seen:
            raise InvalidInput(f"duplicate lab number {lab.number}", field=f"labs.{index}.number")
        seen.add(lab.number)


def _check_windows(windows: tuple[Window, ...], labs: tuple[Lab, ...]) -> None:
    if not windows:
        reason = "no weekly window to hold lab sessions: add at least one"
        raise InvalidInput(reason, field="windows")
    shortest = min(lab.duration_min for lab in labs)
    for index, window in enumerate(windows):
        if window.length_min < shortest:
            reason = f"{window.length_min} min is shorter than a session ({shortest} min)"
            raise InvalidInput(reason, field=f"windows.{index}.length_min")
        for other in range(index):
            if _overlap(windows[other], window):
                reason = f"overlaps windows.{other} ({windows[other].label()})"
                raise InvalidInput(reason, field=f"windows.{index}")
    longest = max(window.length_min for window in windows)
    for index, lab in enumerate(labs):
        if lab.duration_min > longest:
            reason = f"{lab.duration_min} min fits no window (the longest is {longest} min)"
            raise InvalidInput(reason, field=f"labs.{index}.duration_min")


def _overlap(a: Window, b: Window) -> bool:
    """Whether two weekly windows share a minute, across the Sunday → Monday wrap too."""
    b_after_a = (b.start_of_week_min - a.start_of_week_min) % MINUTES_PER_WEEK
    a_after_b = (a.start_of_week_min - b.start_of_week_min) % MINUTES_PER_WEEK
    return b_after_a < a.length_min or a_after_b < b.length_min
