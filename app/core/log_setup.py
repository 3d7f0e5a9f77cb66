"""How every nxtlab process logs: INFO and up on stderr, one format."""

from __future__ import annotations

import logging

FORMAT = "%(asctime)s %(levelname)s %(name)s %(message)s"


def configure_logging() -> None:
    """Send the ``nxtlab`` loggers' INFO and up to stderr (a no-op once the root logger has a
    handler; uvicorn's own loggers keep theirs)."""
    logging.basicConfig(level=logging.INFO, format=FORMAT)
