"""The one event every run transition emits, and the viewers' message it becomes.

A transition (``app.runs.lifecycle``, always a compare-and-set) that moved a run is followed by
one :class:`RunChanged`, handed to :meth:`app.runs.transitions.Transitions.emit`: the run's
viewers on every process get its message (``status`` while it lives, ``end`` when it is over),
the stations' viewers and lab walls hear that a station changed, and the dispatcher looks again.
Nobody else builds these messages.
"""

from __future__ import annotations

from dataclasses import dataclass

from app.runs.models import FINISHED, Run, RunStatus
from hardware.station import messages


@dataclass(frozen=True)
class RunChanged:
    """A run's state right after a transition."""

    run_id: int
    status: RunStatus
    station_id: int | None
    reason: str | None
    n_samples: int

    @classmethod
    def of(cls, run: Run) -> RunChanged:
        """The event for ``run`` as it now is."""
        return cls(run.id, RunStatus(run.status), run.station_id, run.status_reason, run.n_samples)

    @property
    def final(self) -> bool:
        """Whether the run is over (its viewers get ``end`` and are closed)."""
        return self.status in FINISHED

    def message(self) -> str:
        """The text message the run's viewers get."""
        if self.final:
            return messages.encode(
                {
                    "type": "end",
                    "status": self.status,
                    "reason": self.reason,
                    "n_samples": self.n_samples,
                }
            )
        return messages.encode({"type": "status", "status": self.status})


def end_message(run: Run | None) -> str:
    """The end message of a finished ``run`` (a viewer of a stored run; None: unknown)."""
    if run is None:
        return messages.encode({"type": "end", "status": "unknown"})
    return RunChanged.of(run).message()
