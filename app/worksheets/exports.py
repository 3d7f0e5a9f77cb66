"""Exports for the course's staff: the gradebook (CSV) and every cited run's data (a zip).

The zip is streamed: entries are written one run at a time through a non-seekable sink (zip
data descriptors), each run read in a short session of its own, so a group's hundreds of runs
never sit in memory together. It holds ``manifest.csv`` (which worksheet and question cited
each run, and the run's facts and SHA-256) and one CSV per run, ``<team>/run-<id>.csv``, in
the columns of ``GET /api/v1/runs/{id}/data``.
"""

from __future__ import annotations

import io
import re
import zipfile
from collections.abc import Iterator

from sqlalchemy import select
from sqlalchemy.orm import Session, sessionmaker

from app.core import csv_export
from app.courses.models import CourseGroup, Team, TeamMember
from app.runs import storage
from app.runs.export import to_csv
from app.runs.models import Run, RunData
from app.users.models import User
from app.worksheets import answers
from app.worksheets.models import Worksheet
from app.worksheets.questions import parse_sections, questions_of
from app.worksheets.selection import Selection, teams, worksheets
from app.worksheets.service import answer_rows

MANIFEST = [
    "run_id",
    "file",
    "team",
    "lab",
    "worksheet_id",
    "questions",
    "status",
    "simulated",
    "ts_ms",
    "n_samples",
    "label",
    "sha256",
]


def _members(db: Session, team_id: int) -> str:
    query = select(User.username).join(TeamMember, TeamMember.user_id == User.id)
    return " ".join(sorted(db.scalars(query.where(TeamMember.team_id == team_id))))


HEAD = ["team", "group", "members", "lab", "status", "due_at", "submitted_at", "in_time"]


def _gradebook_row(
    db: Session, *, ws: Worksheet, team: Team, keys: list[str], group: str
) -> list[object]:
    rows = answer_rows(db, worksheet_id=ws.id)
    questions = questions_of(parse_sections(ws.sections))
    points = [rows[k].points if k in rows else None for k in keys]
    graded = [r.points for r in rows.values() if r.points is not None]
    first = ws.first_submitted_at
    submitted = ws.submitted_at.isoformat() if ws.submitted_at else ""
    in_time = "" if first is None else ("yes" if first <= ws.initial_due_at else "no")
    facts = [team.name, group, _members(db, team.id), ws.lab, ws.status, ws.due_at.isoformat()]
    return [
        *facts,
        submitted,
        in_time,
        *("" if p is None else f"{p:g}" for p in points),
        f"{sum(graded):g}" if graded else "",
        f"{sum(q.points for q in questions.values()):g}",
    ]


def gradebook(db: Session, *, sel: Selection) -> str:
    """One row per team and lab: state, deadline, points per question (with ``sel.lab``), total.

    With a lab selected, teams that never opened its worksheet have a row saying so.
    """
    query = select(CourseGroup.id, CourseGroup.name).where(CourseGroup.course_id == sel.course_id)
    groups: dict[int | None, str] = dict(db.execute(query).all())
    found = worksheets(db, sel)
    keys = list(questions_of(parse_sections(found[0][0].sections))) if found and sel.lab else []
    out = io.StringIO()
    writer = csv_export.Writer(out)
    writer.writerow([*HEAD, *keys, "total", "max_points"])
    for ws, team in found:
        group = groups.get(team.group_id, "")
        writer.writerow(_gradebook_row(db, ws=ws, team=team, keys=keys, group=group))
    opened = {ws.team_id for ws, _ in found}
    for team in teams(db, sel) if sel.lab is not None else []:
        if team.id not in opened:
            facts = [team.name, groups.get(team.group_id, ""), _members(db, team.id), sel.lab]
            writer.writerow([*facts, "not opened", *[""] * (len(HEAD) - 5 + len(keys) + 2)])
    return out.getvalue()


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "team"


def cited_runs(db: Session, *, sel: Selection) -> list[dict[str, str | int]]:
    """The runs the selected worksheets cite, one manifest entry each (run id order per team)."""
    entries: list[dict[str, str | int]] = []
    for ws, team in worksheets(db, sel):
        questions = questions_of(parse_sections(ws.sections))
        rows = answer_rows(db, worksheet_id=ws.id)
        by_run: dict[int, list[str]] = {}
        for key, row in rows.items():
            run_ids, _ = answers.cited(questions, {key: row.value})
            for run_id in run_ids:
                by_run.setdefault(run_id, []).append(key)
        for run_id in sorted(by_run):
            file = f"{_safe(team.name)}-{team.id}/lab{ws.lab}-run-{run_id}.csv"
            entries.append(
                {
                    "run_id": run_id,
                    "file": file,
                    "team": team.name,
                    "lab": ws.lab,
                    "worksheet_id": ws.id,
                    "questions": " ".join(by_run[run_id]),
                }
            )
    return entries


class _Sink(io.RawIOBase):
    """A write-only, non-seekable buffer that the generator empties after each entry."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []

    def writable(self) -> bool:
        return True

    def write(self, data: bytes) -> int:  # type: ignore[override]
        self.chunks.append(bytes(data))
        return len(data)

    def take(self) -> bytes:
        data, self.chunks = b"".join(self.chunks), []
        return data


def _manifest_line(entry: dict[str, str | int], run: Run | None, row: RunData | None) -> list[str]:
    facts = {
        "status": run.status if run else "missing",
        "simulated": "" if run is None or run.simulated is None else str(run.simulated).lower(),
        "ts_ms": str(run.ts_ms) if run else "",
        "n_samples": str(row.n_samples) if row else "0",
        "label": run.label if run else "",
        "sha256": row.sha256 if row else "",
    }
    return [str({**entry, **facts}[name]) for name in MANIFEST]


def stream_zip(
    factory: sessionmaker[Session], entries: list[dict[str, str | int]]
) -> Iterator[bytes]:
    """The zip of ``entries`` (from :func:`cited_runs`), chunk by chunk."""
    sink = _Sink()
    manifest = io.StringIO()
    writer = csv_export.Writer(manifest)
    writer.writerow(MANIFEST)
    with zipfile.ZipFile(sink, mode="w", compression=zipfile.ZIP_DEFLATED) as archive:
        for entry in entries:
            with factory() as db:
                run = db.get(Run, int(entry["run_id"]))
                row = db.get(RunData, int(entry["run_id"]))
                writer.writerow(_manifest_line(entry, run, row))
                if row is not None:
                    text = to_csv(list(row.columns), storage.unpack(row))
                    archive.writestr(str(entry["file"]), text)
            yield sink.take()
        archive.writestr("manifest.csv", manifest.getvalue())
    yield sink.take()
