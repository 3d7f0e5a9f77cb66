"""Fast closed-loop simulation: the universal runtime against a simulated plant, off the clock.

The semantics are the station's (hardware/station/sim_device.py): the plant is reset to rest at
0°, then for k = 0, 1, … the runtime takes sample k at ``t = k·Ts`` with ``y`` = the integer
encoder reading, and the power it returns is held for Ts while the plant integrates at 1 ms
resolution (``advance(u, ts_ms)``, exact over the whole period). The plant is stopped at the
end. This is what the server's prediction and bulk simulation use.
"""

from __future__ import annotations

from typing import Protocol

from hardware.control.runtime import ControllerRuntime, RunResult, samples_to_columns
from hardware.control.spec import RunSpec


class Plant(Protocol):
    """What :func:`simulate` needs from a plant (:class:`~hardware.sim.plant.NxtPlant` has it)."""

    @property
    def angle_deg(self) -> int:
        """The encoder reading [deg]."""
        ...

    def reset(self) -> None:
        """Back to rest at 0°, power 0."""
        ...

    def stop(self) -> None:
        """Power 0 without advancing time."""
        ...

    def advance(self, u_power: int, n_ms: int) -> None:
        """Integrate ``n_ms`` ms [≥ 0] with the integer power ``u_power`` held."""
        ...


def simulate(spec: RunSpec, plant: Plant) -> RunResult:
    """Run ``spec`` (already validated) on ``plant`` as fast as possible; station semantics.

    The plant is reset first and left at power 0. A run ends early, like on a station, when the
    runtime stops it (angle limit, non-finite controller output).
    """
    runtime = ControllerRuntime(spec)
    ts_ms = spec.ts_ms
    step, advance, time_of = runtime.step, plant.advance, runtime.time_of
    plant.reset()
    try:
        for k in range(runtime.n_samples if not runtime.done else 0):
            u = step(time_of(k), float(plant.angle_deg)).u
            if runtime.done:
                break
            advance(u, ts_ms)
    finally:
        plant.stop()
    return RunResult(
        runtime.outcome or "stopped", runtime.reason, samples_to_columns(runtime.samples)
    )
