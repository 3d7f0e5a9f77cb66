"""The server's error root and its translation to HTTP responses."""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.exception_handlers import http_exception_handler
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from starlette.exceptions import HTTPException

from hardware.control.errors import SpecError


class DomainError(Exception):
    """A refusal a user should see: HTTP status, a machine code and a human message.

    ``field`` (a dotted path into the request body) is set for bad input, and for a refusal
    about one field (a 409's body then carries it as ``field``).
    """

    status_code = 400
    code = "bad_request"

    def __init__(self, message: str, *, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


class NotFound(DomainError):
    """The thing does not exist, or the caller may not know that it does."""

    status_code = 404
    code = "not_found"


class Forbidden(DomainError):
    """The caller is known but not allowed to do this."""

    status_code = 403
    code = "forbidden"


class Unauthorized(DomainError):
    """No valid credentials."""

    status_code = 401
    code = "unauthorized"


class Conflict(DomainError):
    """The request conflicts with the current state (e.g. cancelling a finished run)."""

    status_code = 409
    code = "conflict"


class InvalidInput(DomainError):
    """Input that passed parsing but not the domain's checks."""

    status_code = 422
    code = "invalid"


def invalid_from_spec(err: SpecError, prefix: str = "") -> InvalidInput:
    """Translate a hardware ``SpecError`` into a 422 naming the request field."""
    field = f"{prefix}{err.field}" if prefix else err.field
    return InvalidInput(err.reason, field=field)


def _body(err: DomainError) -> dict[str, object]:
    if err.status_code == 422:
        loc = ["body", *(err.field or "").split(".")] if err.field else ["body"]
        return {"detail": [{"loc": loc, "msg": err.message, "type": err.code}]}
    body: dict[str, object] = {"detail": err.message, "code": err.code}
    if err.field:  # e.g. a 409 about one field: a full team is ``team_id``, a taken name ``name``
        body["field"] = err.field
    return body


async def _handle_domain_error(_request: Request, err: Exception) -> JSONResponse:
    assert isinstance(err, DomainError)
    headers = {"WWW-Authenticate": "Bearer"} if err.status_code == 401 else None
    return JSONResponse(_body(err), status_code=err.status_code, headers=headers)


def _safe_error(error: Any) -> dict[str, Any]:
    safe: dict[str, Any] = {
        "loc": list(error.get("loc", ())),
        "msg": str(error.get("msg", "")),
        "type": str(error.get("type", "invalid")),
    }
    if "ctx" in error:
        safe["ctx"] = {key: str(value) for key, value in error["ctx"].items()}
    return safe


async def _handle_validation_error(_request: Request, err: Exception) -> JSONResponse:
    # The rejected input is left out: it may hold NaN or infinity, which JSON cannot carry.
    assert isinstance(err, RequestValidationError)
    return JSONResponse({"detail": [_safe_error(e) for e in err.errors()]}, status_code=422)


async def _handle_http_exception(request: Request, err: Exception) -> Response:
    # FastAPI answers a body it cannot decode (a JSON body that is not UTF-8, a broken
    # multipart form) with a bare 400; say which part and why, as for a JSON syntax error.
    assert isinstance(err, HTTPException)
    if err.status_code == 400:
        problem = {
            "loc": ["body"],
            "msg": "the body cannot be read: send UTF-8 JSON (or the form the route documents)",
            "type": "body_unreadable",
        }
        return JSONResponse({"detail": [problem]}, status_code=422)
    return await http_exception_handler(request, err)


def install_error_handlers(app: FastAPI) -> None:
    """Register the translation of ``DomainError``, validation errors and unreadable bodies to
    JSON responses."""
    app.add_exception_handler(DomainError, _handle_domain_error)
    app.add_exception_handler(RequestValidationError, _handle_validation_error)
    app.add_exception_handler(HTTPException, _handle_http_exception)
