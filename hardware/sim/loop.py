"""Fast closed-loop simulation: the universal runtime against a simulated plant, off the clock.

The semantics are the station's (hardware/station/sim_device.py): the plant is reset to rest at
0°, then for k = 0, 1, … the runtime takes sample k at ``t = k·Ts`` with ``y`` = the integer
encoder reading, and the power it returns is held for Ts while the plant integrates at 1 ms
resolution (``advance(u, ts_ms)``, exact over the whole period). The plant is stopped at the
end. This is what the server's prediction and bulk simulation use.

Speed: ``ControllerRuntime.run_loop`` takes the samples through a kernel for the controller's
order, and the plant answers through a fused responder (:func:`responder`): for an
:class:`~hardware.sim.plant.NxtPlant`, :func:`hardware.sim.plant_fast.sampling`; for a plant
with a ``sampling`` method (:class:`SampledPlant`), that method. The kernels and
``plant_fast`` are bit-identical to the plain loop of ``step`` and ``advance``
(tests/hardware/test_sim_fastpath.py); a ``SampledPlant`` promises the same of its own.
"""

from __future__ import annotations

from contextlib import AbstractContextManager, nullcontext
from functools import partial
from typing import Protocol, runtime_checkable

from hardware.control.runtime import ControllerRuntime, RunResult
from hardware.control.runtime_kernels import Respond
from hardware.control.spec import RunSpec
from hardware.sim.plant import NxtPlant
from hardware.sim.plant_fast import sampling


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


@runtime_checkable
class SampledPlant(Protocol):
    """A plant that supplies its own fused responder (the labs' model plant does)."""

    def sampling(self, ts_ms: int) -> AbstractContextManager[Respond]:
        """A context whose value is ``respond(u)``: exactly (bit for bit, exceptions included)
        ``advance(u, ts_ms)`` then ``float(angle_deg)``. The plant's state must be current
        again once the context exits, also after an exception; meanwhile only ``respond`` is
        called."""
        ...


def simulate(spec: RunSpec, plant: Plant) -> RunResult:
    """Run ``spec`` (already validated) on ``plant`` as fast as possible; station semantics.

    The plant is reset first and left at power 0. A run ends early, like on a station, when the
    runtime stops it (angle limit, non-finite controller output).
    """
    runtime = ControllerRuntime(spec)
    plant.reset()
    try:
        if not runtime.done:
            with responder(plant, spec.ts_ms) as respond:
                runtime.run_loop(float(plant.angle_deg), respond)
    finally:
        plant.stop()
    return RunResult(runtime.outcome or "stopped", runtime.reason, runtime.columns())


def responder(plant: Plant, ts_ms: int) -> AbstractContextManager[Respond]:
    """``respond(u)``: ``plant.advance(u, ts_ms)``, then the reading ``float(plant.angle_deg)``.

    For an ``NxtPlant`` (exactly that class: a subclass may override ``advance``) this is the
    bit-identical fast path :func:`~hardware.sim.plant_fast.sampling`; a :class:`SampledPlant`
    gives its own ``sampling(ts_ms)``. Either writes its state back to the plant when the
    context exits. Any other plant is called through ``advance`` and ``angle_deg``.
    """
    if type(plant) is NxtPlant:
        return sampling(plant, ts_ms)
    if isinstance(plant, SampledPlant):
        return plant.sampling(ts_ms)
    return nullcontext(partial(_advance_and_read, plant, ts_ms))


def _advance_and_read(plant: Plant, ts_ms: int, u_power: int) -> float:
    plant.advance(u_power, ts_ms)
    return float(plant.angle_deg)
