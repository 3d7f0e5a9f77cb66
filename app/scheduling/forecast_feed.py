"""The lab's latest queue forecast, computed once per dispatcher pass by the leader, on every
process.

Each pass the leader computes every queued run's position and start estimate once
(``QueueNotifier``) and sends it to every process (``LiveRuns.forecast``), with ``upto``: the
newest run id that existed when the pass began. A process answers the API's queue positions from
it (:meth:`ForecastFeed.wait_for`) where the answers come in bursts: the reply to a submission
waits (≤ ``WAIT_S``) for the pass the submission woke, and a new viewer's first ``queue`` message
reads it, instead of each computing a forecast of its own (≈ 100 ms at 200 stations). Reading a
run (``GET``) still computes one, so that a change the dispatcher was not woken for (a session
that starts) shows at once. With no recent forecast (no leader running, e.g. a test without a
dispatcher) the caller computes one itself.
"""

from __future__ import annotations

import asyncio
import json
import time
from dataclasses import dataclass
from datetime import datetime

from app.scheduling.forecast import Estimate

WAIT_S = 1.0
"""How long a reply waits for the pass that includes its run [s]."""


@dataclass(frozen=True)
class Forecast:
    """One pass's forecast: every queued run's estimate, and the newest run id it saw."""

    upto: int
    estimates: dict[int, Estimate]

    def encode(self) -> bytes:
        runs = {
            str(k): [v.position, v.eta.isoformat() if v.eta else None]
            for k, v in self.estimates.items()
        }
        return json.dumps({"upto": self.upto, "runs": runs}).encode()

    @classmethod
    def decode(cls, body: bytes) -> Forecast:
        """The forecast in ``body``; ``ValueError`` when it is not one."""
        try:
            raw = json.loads(body)
            estimates = {
                int(k): Estimate(int(p), datetime.fromisoformat(e) if e else None)
                for k, (p, e) in raw["runs"].items()
            }
            return cls(int(raw["upto"]), estimates)
        except (KeyError, TypeError, AttributeError) as err:
            raise ValueError(f"not a forecast: {err}") from err

    def covers(self, run_ids: set[int]) -> bool:
        """Whether every run in ``run_ids`` existed when the pass began."""
        return not run_ids or max(run_ids) <= self.upto


class ForecastFeed:
    """This process's copy of the latest forecast (see the module)."""

    def __init__(self, *, max_age_s: float) -> None:
        self.max_age_s = max_age_s
        self._latest: Forecast | None = None
        self._at = 0.0
        self._changed: asyncio.Event | None = None

    def update(self, forecast: Forecast) -> None:
        """A new pass's forecast (on the event loop)."""
        self._latest, self._at = forecast, time.monotonic()
        if self._changed is not None:
            self._changed.set()
            self._changed = None

    def fresh(self) -> bool:
        """Whether a leader has sent a forecast lately."""
        return self._latest is not None and time.monotonic() - self._at <= self.max_age_s

    async def wait_for(self, run_ids: set[int]) -> dict[int, Estimate] | None:
        """The estimates of ``run_ids`` from the first fresh forecast that covers them (runs no
        longer queued are absent); None when none came within ``WAIT_S`` or no leader sends."""
        deadline = time.monotonic() + WAIT_S
        while self.fresh():
            latest = self._latest
            assert latest is not None
            if latest.covers(run_ids):
                return {k: v for k, v in latest.estimates.items() if k in run_ids}
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            if self._changed is None:
                self._changed = asyncio.Event()
            try:
                await asyncio.wait_for(self._changed.wait(), left)
            except TimeoutError:
                return None
        return None
