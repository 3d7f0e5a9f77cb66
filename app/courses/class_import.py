"""Planning a class-list import: what the file's rows mean for a course, checked all at once.

:func:`plan` reads the course once and returns either a plan (what would be created, updated or
left as it is, row by row) or every row that cannot be imported: a student already in another
team of the course, a team over the size limit, a group the course does not have (when groups
are not to be created), an account that is not a student's. Nothing is written here; applying a
plan is :mod:`app.courses.class_import_apply`.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass, field
from typing import Literal

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from app.courses.class_list import ClassListRow, RowError
from app.courses.models import Course, CourseGroup, CourseStudent, Team, TeamMember
from app.users.models import Role, User

Action = Literal["create", "update", "unchanged"]


@dataclass(frozen=True)
class ImportOptions:
    """``max_team_size``: members per team; ``create_groups``: make groups the file names."""

    max_team_size: int = 2
    create_groups: bool = True


@dataclass
class RowPlan:
    """What importing one row does: ``changes`` in words, empty when it changes nothing."""

    row: ClassListRow
    user: User | None
    group: str | None
    team: str | None
    changes: list[str] = field(default_factory=list)
    joins_team: bool = False
    new_account: bool = False

    @property
    def action(self) -> Action:
        """``create`` (a new account), ``update`` or ``unchanged``."""
        if self.new_account:
            return "create"
        return "update" if self.changes else "unchanged"


@dataclass
class ImportPlan:
    """The rows' plans, or the errors that forbid the import; the groups and teams to add."""

    rows: list[RowPlan]
    errors: list[RowError]
    new_groups: list[str]
    new_teams: list[str]
    team_groups: dict[str, str | None]
    """Each named team's group after the import (None: no group)."""


@dataclass
class _Course:
    """The course as the planner needs it, read in a few queries."""

    groups: dict[str, CourseGroup]
    teams: dict[str, Team]
    members: dict[int, set[int]]
    team_of: dict[int, Team]
    listed: dict[int, CourseStudent]

    @classmethod
    def load(cls, db: Session, course: Course) -> _Course:
        groups = db.scalars(select(CourseGroup).where(CourseGroup.course_id == course.id))
        teams = {t.id: t for t in db.scalars(select(Team).where(Team.course_id == course.id))}
        members: dict[int, set[int]] = defaultdict(set)
        pairs = select(TeamMember.team_id, TeamMember.user_id).where(TeamMember.team_id.in_(teams))
        for team_id, user_id in db.execute(pairs):
            members[team_id].add(user_id)
        listed = db.scalars(select(CourseStudent).where(CourseStudent.course_id == course.id))
        return cls(
            groups={g.name: g for g in groups},
            teams={t.name: t for t in teams.values()},
            members=members,
            team_of={u: teams[t] for t, users in members.items() for u in users},
            listed={row.user_id: row for row in listed},
        )

    def group_name(self, group_id: int | None) -> str | None:
        return next((n for n, g in self.groups.items() if g.id == group_id), None)


def _accounts(db: Session, rows: list[ClassListRow]) -> tuple[dict[str, User], dict[str, str]]:
    """Existing users by exact username, and existing spellings by lower-cased username."""
    names = [r.username for r in rows]
    exact = {u.username: u for u in db.scalars(select(User).where(User.username.in_(names)))}
    lowered = select(User.username).where(func.lower(User.username).in_([n.lower() for n in names]))
    return exact, {n.lower(): n for n in db.scalars(lowered)}


class _Planner:
    def __init__(self, db: Session, course: Course, rows: list[ClassListRow], opts: ImportOptions):
        self.course, self.opts, self.rows = _Course.load(db, course), opts, rows
        self.users, self.spellings = _accounts(db, rows)
        self.errors: list[RowError] = []
        # The first spelling of a group or team name (the course's, else the file's) wins, so
        # "a" and "A" or "team 1" and "Team 1" are one group and one team.
        self.spellings_of = {
            "group": {n.lower(): n for n in self.course.groups},
            "team": {n.lower(): n for n in self.course.teams},
        }
        self.team_groups: dict[str, tuple[str | None, int | None]] = {
            name: (self.course.group_name(t.group_id), None)
            for name, t in self.course.teams.items()
            if t.group_id is not None
        }

    def error(self, row: ClassListRow, column: str | None, reason: str, kind: str) -> None:
        self.errors.append(RowError(row.line, column, reason, kind))

    def account(self, row: ClassListRow) -> User | None:
        user = self.users.get(row.username)
        other = self.spellings.get(row.username.lower())
        if user is None and other is not None:
            reason = f"an account {other!r} exists: usernames may not differ only in case"
            self.error(row, "username", reason, "conflict")
        if user is not None and user.role != Role.STUDENT:
            reason = f"{row.username!r} is an {user.role}'s account, not a student's"
            self.error(row, "username", reason, "conflict")
        return user

    def spell(self, kind: str, name: str | None) -> str | None:
        if name is None:
            return None
        return self.spellings_of[kind].setdefault(name.lower(), name)

    def team_name(self, row: ClassListRow, user: User | None, named: str | None) -> str | None:
        current = self.course.team_of.get(user.id) if user else None
        if named and current is not None and current.name != named:
            reason = f"{row.username} is already in team {current.name!r} of this course"
            self.error(row, "team", reason, "conflict")
            return current.name  # checked where they are, so the one error is not repeated
        return named or (current.name if current else None)

    def group_name(
        self, row: ClassListRow, user: User | None, team: str | None, named: str | None
    ) -> str | None:
        if named and named not in self.course.groups and not self.opts.create_groups:
            known = ", ".join(sorted(self.course.groups)) or "none"
            reason = f"the course has no group {named!r} (its groups: {known})"
            self.error(row, "group", reason, "unknown_group")
        if team is not None:
            defined = self.team_groups.get(team)
            if defined is None and named:
                self.team_groups[team] = (named, row.line)
            elif defined is not None and named and named != defined[0]:
                where = f" (line {defined[1]})" if defined[1] else ""
                reason = f"team {team!r} is in group {defined[0]!r}{where}, not {named!r}"
                self.error(row, "group", reason, "conflict")
            if defined is not None:
                return defined[0]
        listed = self.course.listed.get(user.id) if user else None
        return named or (self.course.group_name(listed.group_id) if listed else None)

    def plan_row(self, row: ClassListRow) -> RowPlan:
        user = self.account(row)
        team = self.team_name(row, user, self.spell("team", row.team))
        group = self.group_name(row, user, team, self.spell("group", row.group))
        return RowPlan(row, user, group, team, new_account=user is None)

    def is_member(self, p: RowPlan) -> bool:
        team = self.course.teams.get(p.team or "")
        return team is not None and p.user is not None and p.user.id in self.course.members[team.id]

    def check_sizes(self, plans: list[RowPlan]) -> None:
        joining: dict[str, list[RowPlan]] = defaultdict(list)
        for p in plans:
            if p.team and not self.is_member(p):
                joining[p.team].append(p)
        limit = self.opts.max_team_size
        for name, newcomers in joining.items():
            team = self.course.teams.get(name)
            present = len(self.course.members[team.id]) if team else 0
            total = present + len(newcomers)
            for p in newcomers[max(limit - present, 0) :]:
                reason = f"team {name!r} would have {total} members (at most {limit})"
                self.error(p.row, "team", reason, "team_size")


def plan(
    db: Session, *, course: Course, rows: list[ClassListRow], options: ImportOptions
) -> ImportPlan:
    """Check ``rows`` against the course and work out what importing them would change."""
    planner = _Planner(db, course, rows, options)
    plans = [planner.plan_row(row) for row in rows]
    planner.check_sizes(plans)
    for p in plans:
        defined = planner.team_groups.get(p.team or "")
        if defined is not None:  # a team's group may be named on a later row than this one
            p.group = defined[0]
        p.joins_team = p.team is not None and not planner.is_member(p)
        p.changes = _changes(planner.course, p)
    groups = {p.group for p in plans if p.group} | {g for g, _ in planner.team_groups.values() if g}
    teams = {p.team for p in plans if p.team}
    return ImportPlan(
        rows=plans,
        errors=sorted(planner.errors, key=lambda e: e.line),
        new_groups=sorted(groups - set(planner.course.groups)),
        new_teams=sorted(teams - set(planner.course.teams)),
        team_groups={t: planner.team_groups.get(t, (None, None))[0] for t in teams},
    )


def _changes(course: _Course, p: RowPlan) -> list[str]:
    row, user = p.row, p.user
    if user is None:
        changes = ["new account"]
    else:
        changes = [] if row.display_name in (None, user.display_name) else ["display name"]
        changes += [] if row.email in (None, user.email) else ["e-mail"]
    listed = course.listed.get(user.id) if user else None
    if listed is None:
        changes.append("added to the class list")
    if p.group and (listed is None or course.group_name(listed.group_id) != p.group):
        changes.append(f"group {p.group}")
    if p.joins_team:
        changes.append(f"team {p.team}")
    return changes
