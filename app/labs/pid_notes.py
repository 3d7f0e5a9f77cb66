"""What a Lab 2 prediction cannot show: how the loop looks on the motor.

Two notes travel with every PID design (``PidDesignOut.notes``), so a script reads them as the
page does:

- ``limit_cycle``: an unstable loop (the design's or a compared gain set's) does not grow
  without bound on a station. The power saturates at ±100 and the angle settles into a limit
  cycle that still follows the ramp *on average* (kp = 10 at Ts = 10 ms on the nominal simulated
  motor: ±15–18° around the 90 °/s ramp, mean error about 2°, power at the limit about half the
  time), which a student must not read as "it follows the ramp, so it is stable".
- ``encoder_masks_ts``: "smaller Ts lets the discrete output come closer to the continuous one"
  (the paper's fact 3) holds for the prediction, but on the motor the encoder's whole degrees
  mask it: :data:`ENCODER_RMS_DEG` (tests/app/labs/test_pid_notes.py recomputes them).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Final

from app.labs.errors import LabWarning

ENCODER_RMS_DEG: Final = ((1, 0.40), (5, 0.41), (10, 0.43), (20, 0.46), (50, 0.62))
"""(Ts [ms], RMS [°]) of the angle measured on the paper's model (k = 8.34, ζ = 1, ωn = 40, no
friction) through the 1° encoder against the continuous loop's prediction: kp = 0.5 on the
90 °/s ramp for 5 s."""


def limit_cycle_note(unstable: Sequence[str]) -> LabWarning:
    """The ``limit_cycle`` note for the unstable gain sets named in ``unstable``."""
    which = "; ".join(unstable)
    return LabWarning(
        "limit_cycle",
        f"Unstable ({which}): on the motor the power saturates at ±100 and the angle settles "
        "into a limit cycle, an oscillation of tens of degrees around the ramp that still "
        "follows it on average. Following the ramp on average does not make a loop stable: "
        "look at the oscillation around the ramp and at u sitting at ±100.",
    )


def encoder_note() -> LabWarning:
    """The ``encoder_masks_ts`` note of a discrete design."""
    rms = ", ".join(f"{value:.2f}° at {ts} ms" for ts, value in ENCODER_RMS_DEG)
    return LabWarning(
        "encoder_masks_ts",
        "A smaller Ts brings the prediction closer to the continuous one, but on the motor the "
        "1° encoder hides most of the difference: measured through whole degrees, the paper's "
        f"model differs from the continuous prediction by {rms} RMS (kp 0.5 on the 90 °/s "
        "ramp), and friction adds more. Compare Ts choices by the critical gain and the "
        "margins, or at 50 ms, where the sampled loop is visibly different.",
    )


def pid_notes(*, unstable: Sequence[str], discrete: bool) -> list[LabWarning]:
    """The notes of a design: ``unstable`` names its unstable gain sets (the design's first)."""
    notes = [limit_cycle_note(unstable)] if unstable else []
    if discrete:
        notes.append(encoder_note())
    return notes
