"""The error replies in the OpenAPI document: what each operation answers besides success.

Four are the same for every route and follow from what the route is, so they are written into
the document here, for every operation at once, from its entry in the document:

- 401 where the route needs a caller (it depends on ``get_current_user``, so on the bearer
  scheme: the operation lists a ``security`` requirement);
- 403 where it needs one and changes something (a cookie session's write without its
  ``X-CSRF-Token``; a role the caller lacks gives the same code);
- 404 where the path names an object (a missing one, or one the caller may not know of);
- 413 where it takes a body (``app.core.limits.BodySizeLimit``).

What a route's own logic answers (a role it requires on a read, a state conflict, a referenced
object in the body) the route declares with ``responses=errors(...)``.
``tests/app/test_api_fuzz.py`` holds the document to what the server answers.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from pydantic import BaseModel, Field

WRITES = frozenset({"POST", "PUT", "PATCH", "DELETE"})
DESCRIPTIONS = {
    401: "No valid credentials: log in, or send `Authorization: Bearer <API token>`.",
    403: "Not allowed: the caller lacks the role or course this needs (or a cookie session's "
    "write lacks its X-CSRF-Token header).",
    404: "No such object, or one the caller may not see.",
    409: "The request conflicts with the object's current state.",
    413: "The request body is larger than this route takes (`max_bytes` says how large).",
}


class ErrorReply(BaseModel):
    """A refusal: a sentence for people and a code for programs."""

    detail: str = Field(description="What was refused and why")
    code: str = Field(description="A stable machine code, e.g. not_found, forbidden, conflict")
    field: str | None = Field(
        default=None,
        description="The request field the refusal is about, when it is about one (e.g. a 409 "
        "for a full team names team_id); absent otherwise",
    )


def errors(*codes: int) -> dict[int | str, dict[str, Any]]:
    """``responses=`` for a route that answers ``codes`` from its own logic."""
    return {code: {"model": ErrorReply, "description": DESCRIPTIONS[code]} for code in codes}


def derived_codes(method: str, operation: dict[str, Any]) -> set[int]:
    """The error codes an operation answers because of what it is (see the module's
    docstring), read from its own entry in the document."""
    codes: set[int] = set()
    if operation.get("security"):  # it depends on get_current_user, hence on the bearer scheme
        codes.add(401)
        if method.upper() in WRITES:
            codes.add(403)
    if any(p.get("in") == "path" for p in operation.get("parameters", ())):
        codes.add(404)
    if "requestBody" in operation:
        codes.add(413)
    return codes


def _error_response(code: int) -> dict[str, Any]:
    schema = {"$ref": "#/components/schemas/ErrorReply"}
    return {"description": DESCRIPTIONS[code], "content": {"application/json": {"schema": schema}}}


def build_openapi(app: FastAPI) -> dict[str, Any]:
    """FastAPI's document for ``app`` with every operation's derived error replies added."""
    if app.openapi_schema is not None:
        return app.openapi_schema
    doc = get_openapi(title=app.title, version=app.version, routes=app.routes)
    schemas = doc.setdefault("components", {}).setdefault("schemas", {})
    schemas.setdefault("ErrorReply", ErrorReply.model_json_schema())
    for item in doc.get("paths", {}).values():
        for method, operation in item.items():
            responses = operation.setdefault("responses", {})
            for code in sorted(derived_codes(method, operation)):
                responses.setdefault(str(code), _error_response(code))
    app.openapi_schema = doc
    return doc


def install(app: FastAPI) -> None:
    """Serve :func:`build_openapi`'s document at ``/openapi.json``."""
    app.openapi = lambda: build_openapi(app)  # type: ignore[method-assign]
