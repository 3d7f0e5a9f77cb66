"""The application as uvicorn's worker processes load it: built from the environment.

``nxtlab serve --workers N`` hands uvicorn the import string ``app.asgi:app_from_environment``
with ``factory=True``. Each worker process then builds its own application from the same
``NXTLAB_*`` variables and ``.env`` as a single ``nxtlab serve`` does; nothing is built when
this module is imported.
"""

from __future__ import annotations

from fastapi import FastAPI

from app.core.log_setup import configure_logging
from app.core.settings import get_settings
from app.main import create_app


def app_from_environment() -> FastAPI:
    """A new application on this process's settings, logging as ``nxtlab serve`` does (a
    worker process starts without the parent's logging)."""
    configure_logging()
    return create_app(get_settings())
