"""``/docs`` (Swagger UI) and ``/redoc`` from the vendored copies: they work without internet.

FastAPI's pages load their scripts from a CDN, blank on a lab network without a way out; these
load them from ``frontend/static/vendor/`` and pass the server's Content-Security-Policy (the
Swagger UI start-up script carries the response's nonce; ReDoc styles itself with inline
``<style>`` elements, so its page alone allows inline styles, never inline scripts).
"""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.openapi.docs import get_redoc_html, get_swagger_ui_html
from fastapi.responses import HTMLResponse

from app.core.headers import content_security_policy, csp_nonce

SWAGGER_UI = "/static/vendor/swagger-ui-dist-5.36.0"
REDOC = "/static/vendor/redoc-2.5.4"
FAVICON = f"{SWAGGER_UI}/favicon-32x32.png"

router = APIRouter(include_in_schema=False)


def _page(request: Request, page: HTMLResponse, *, inline_styles: bool = False) -> HTMLResponse:
    nonce = csp_nonce(request.scope)
    html = bytes(page.body).decode().replace("<script>", f'<script nonce="{nonce}">')
    host = request.headers.get("host", "")
    policy = content_security_policy(nonce=nonce, host=host, inline_styles=inline_styles)
    return HTMLResponse(html, headers={"Content-Security-Policy": policy})


def _openapi_url(request: Request) -> str:
    return request.app.openapi_url or "/openapi.json"


@router.get("/docs")
def read_swagger_ui(request: Request) -> HTMLResponse:
    """The interactive API reference (Swagger UI)."""
    page = get_swagger_ui_html(
        openapi_url=_openapi_url(request),
        title="nxtlab API",
        swagger_js_url=f"{SWAGGER_UI}/swagger-ui-bundle.js",
        swagger_css_url=f"{SWAGGER_UI}/swagger-ui.css",
        swagger_favicon_url=FAVICON,
        swagger_ui_parameters={"validatorUrl": None},
    )
    return _page(request, page)


@router.get("/redoc")
def read_redoc(request: Request) -> HTMLResponse:
    """The API reference as one long page (ReDoc)."""
    page = get_redoc_html(
        openapi_url=_openapi_url(request),
        title="nxtlab API",
        redoc_js_url=f"{REDOC}/redoc.standalone.js",
        redoc_favicon_url=FAVICON,
        with_google_fonts=False,
    )
    return _page(request, page, inline_styles=True)
