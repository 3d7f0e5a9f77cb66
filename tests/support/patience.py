"""How long a test waits for a condition before it fails.

Waits are for conditions, never fixed sleeps, and their deadlines are generous: a loaded machine
(both cores busy with other suites, a CPU hog beside the run) may take many times longer than an
idle one, and a wait that ends early only costs time in a test that is failing anyway.
"""

from __future__ import annotations

PATIENCE_S = 60.0
"""The shortest deadline [s] of any wait for something that should happen."""


def patient(timeout_s: float) -> float:
    """``timeout_s`` [s], at least :data:`PATIENCE_S`."""
    return max(timeout_s, PATIENCE_S)
