"""``POST /api/v1/courses/{id}/import``: a class list from CSV, all or nothing.

The body is the CSV file itself (``Content-Type: text/csv``) or a ``multipart/form-data``
upload in the field ``file``. Any bad row makes it a 422 listing every bad row (line, column,
reason) and nothing changes; ``dry_run=true`` checks and reports without saving.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import UploadFile

from app.core import csv_export, openapi_errors
from app.core.deps import CurrentUser, SessionDep, SettingsDep
from app.core.errors import Conflict, InvalidInput
from app.core.inputs import Id
from app.courses import access, class_import, class_import_apply, class_list
from app.courses.class_import import ImportOptions, ImportPlan
from app.courses.class_import_apply import Credential
from app.courses.class_list import RowError
from app.courses.import_schemas import (
    CredentialRead,
    ImportRejected,
    ImportResult,
    ImportRowRead,
)
from app.users.models import User

router = APIRouter(prefix="/api/v1/courses", tags=["courses"])
MAX_BYTES = 1_000_000
BODY: dict[str, Any] = {
    "requestBody": {
        "required": True,
        "content": {
            "text/csv": {"schema": {"type": "string"}},
            "multipart/form-data": {
                "schema": {
                    "type": "object",
                    "properties": {"file": {"type": "string", "format": "binary"}},
                    "required": ["file"],
                }
            },
        },
    }
}


async def _file_bytes(request: Request) -> bytes:
    kind = request.headers.get("content-type", "")
    if kind.startswith("multipart/form-data"):
        async with request.form(max_files=1, max_fields=5) as form:
            upload = form.get("file")
            if not isinstance(upload, UploadFile):
                raise InvalidInput("send the class list in the form field 'file'", field="file")
            data = await upload.read(MAX_BYTES + 1)
    elif kind.startswith("application/json") or kind.startswith("application/x-www-form"):
        raise InvalidInput("send the class list as text/csv or a multipart upload", field="file")
    else:
        data = await request.body()
    if len(data) > MAX_BYTES:
        raise InvalidInput(f"the file is larger than {MAX_BYTES // 1000} kB", field="file")
    return data


def _rejected(errors: list[RowError]) -> JSONResponse:
    detail = [
        {
            "loc": ["body", "line", e.line, *([e.field] if e.field else [])],
            "msg": e.reason,
            "type": e.kind,
            "line": e.line,
            "field": e.field,
        }
        for e in errors
    ]
    return JSONResponse({"detail": detail}, status_code=422)


def _credentials_csv(credentials: list[Credential]) -> str:
    rows = [[c.username, c.display_name, c.password] for c in credentials]
    return csv_export.to_text([["username", "display_name", "initial_password"], *rows])


def _result(plan: ImportPlan, credentials: list[Credential], dry_run: bool) -> ImportResult:
    actions = [p.action for p in plan.rows]
    return ImportResult(
        dry_run=dry_run,
        created=actions.count("create"),
        updated=actions.count("update"),
        unchanged=actions.count("unchanged"),
        groups_created=plan.new_groups,
        teams_created=plan.new_teams,
        rows=[
            ImportRowRead(
                line=p.row.line,
                username=p.row.username,
                action=p.action,
                changes=p.changes,
                group=p.group,
                team=p.team,
            )
            for p in plan.rows
        ],
        credentials=[
            CredentialRead(
                username=c.username, display_name=c.display_name, initial_password=c.password
            )
            for c in credentials
        ],
        credentials_csv=_credentials_csv(credentials) if credentials else "",
    )


def _import(
    db: Session, user: User, course_id: int, data: bytes, options: ImportOptions, dry_run: bool
) -> ImportResult | JSONResponse:
    course = access.require_course(db, user=user, course_id=course_id, manage=True)
    rows, errors = class_list.parse(data)
    plan = class_import.plan(db, course=course, rows=rows, options=options)
    if errors or plan.errors:
        return _rejected(sorted(errors + plan.errors, key=lambda e: e.line))
    if dry_run:
        return _result(plan, [], dry_run=True)
    try:
        credentials = class_import_apply.apply(db, course=course, plan=plan)
        db.commit()
    except IntegrityError as err:
        db.rollback()
        raise Conflict("the course changed during the import: please import again") from err
    return _result(plan, credentials, dry_run=False)


@router.post(
    "/{course_id}/import",
    response_model=ImportResult,
    responses={
        **openapi_errors.errors(409),
        422: {"model": ImportRejected, "description": "bad rows; nothing was changed"},
    },
    openapi_extra=BODY,
)
async def import_class_list(
    course_id: Id,
    request: Request,
    db: SessionDep,
    settings: SettingsDep,
    user: CurrentUser,
    dry_run: bool = False,
    max_team_size: Annotated[int | None, Query(ge=1, le=10)] = None,
    create_groups: bool = True,
) -> ImportResult | JSONResponse:
    """Import a class list (the course's instructors): ``username,display_name,email,group,team``
    with a header line, ``,`` or ``;``, UTF-8 (a BOM is fine). New students get an account with
    a random initial password, returned once in ``credentials`` (and ``credentials_csv``); named
    groups and teams are created. Importing the same file again changes nothing. Teams hold at
    most ``max_team_size`` students (default ``NXTLAB_MAX_TEAM_SIZE``, 2); with
    ``create_groups=false`` a group the course lacks is an error."""
    data = await _file_bytes(request)
    size = max_team_size if max_team_size is not None else settings.max_team_size
    options = ImportOptions(max_team_size=size, create_groups=create_groups)
    reply = await run_in_threadpool(_import, db, user, course_id, data, options, dry_run)
    if isinstance(reply, ImportResult) and reply.credentials:
        return JSONResponse(reply.model_dump(mode="json"), headers={"Cache-Control": "no-store"})
    return reply
