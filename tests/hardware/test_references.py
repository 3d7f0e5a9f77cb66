"""Parametric reference signals and their parsing."""

from __future__ import annotations

import math
import struct

import pytest

from hardware.control.errors import SpecError
from hardware.control.references import (
    Chirp,
    Pulse,
    Ramp,
    Reference,
    Sine,
    Step,
    reference_from_dict,
)
from hardware.control.spec import RunSpec, spec_from_dict

CHIRP = {"kind": "chirp", "amplitude": 30, "f0_hz": 0.1, "f1_hz": 5, "sweep_s": 20}


def test_step_switches_at_its_delay() -> None:
    """A step is the offset before the delay and offset + amplitude from the delay on."""
    step = Step(amplitude=90.0, delay_s=0.5, offset=10.0)
    assert [step.value(t) for t in (0.0, 0.49, 0.5, 3.0)] == [10.0, 10.0, 100.0, 100.0]


def test_paper_pulse_is_on_for_exactly_250_samples_per_period_at_10_ms() -> None:
    """The Lab 1 pulse (20 for 2.5 s every 5 s) is on for 250 of each 500 samples at Ts = 10 ms."""
    pulse = Pulse(amplitude=20.0, width_s=2.5, period_s=5.0)
    values = [pulse.value(k * 10 / 1000) for k in range(1000)]
    assert values[:250] == [20.0] * 250
    assert values[250:500] == [0.0] * 250
    assert values[500:750] == [20.0] * 250
    assert sum(values) == 20.0 * 500


def test_pulse_with_delay_and_offset() -> None:
    """Before its delay a pulse train is at its offset."""
    pulse = Pulse(amplitude=5.0, width_s=1.0, period_s=2.0, delay_s=1.0, offset=-1.0)
    assert [pulse.value(t) for t in (0.5, 1.0, 1.5, 2.5, 3.2)] == [-1.0, 4.0, 4.0, -1.0, 4.0]


def test_ramp_and_sine_values() -> None:
    """A ramp rises at its slope after the delay; a sine follows its formula."""
    ramp = Ramp(slope_per_s=30.0, delay_s=1.0, offset=2.0)
    assert [ramp.value(t) for t in (0.0, 1.0, 3.0)] == [2.0, 2.0, 62.0]
    sine = Sine(amplitude=10.0, freq_hz=0.5, phase_rad=math.pi / 2, offset=1.0)
    assert sine.value(0.0) == pytest.approx(11.0)
    assert sine.value(1.0) == pytest.approx(-9.0)


def _classic_pulse(pulse: Pulse, t_s: float) -> float:
    """Pulse.value as it was before ``amplitude2``, verbatim."""
    if t_s < pulse.delay_s:
        return pulse.offset
    phase = math.fmod(t_s - pulse.delay_s, pulse.period_s)
    if phase > pulse.period_s - 1e-9:
        phase = 0.0
    on = phase < pulse.width_s - 1e-9
    return pulse.offset + (pulse.amplitude if on else 0.0)


@pytest.mark.parametrize(
    "pulse",
    [Pulse(20.0, 2.5, 5.0), Pulse(-4.0, 0.007, 0.013, 0.021, -0.0), Pulse(1.0, 0.05, 0.1, 0.3)],
)
def test_a_pulse_without_amplitude2_is_the_classic_train_bit_for_bit(pulse: Pulse) -> None:
    """amplitude2 = None keeps the one-height train, including the sign of zeros."""
    times = [k * ts / 1000 for ts in (1, 3, 10) for k in range(3000)]
    values = [struct.pack("<d", pulse.value(t)) for t in times]
    assert values == [struct.pack("<d", _classic_pulse(pulse, t)) for t in times]


def test_a_two_height_pulse_alternates_its_heights() -> None:
    """Even periods (the first is period 0) at amplitude, odd ones at amplitude2."""
    pulse = Pulse(amplitude=20.0, width_s=2.5, period_s=5.0, amplitude2=8.0)
    values = [pulse.value(k * 10 / 1000) for k in range(2000)]
    assert values == ([20.0] * 250 + [0.0] * 250 + [8.0] * 250 + [0.0] * 250) * 2
    delayed = Pulse(5.0, 1.0, 2.0, delay_s=1.0, offset=-1.0, amplitude2=2.0)
    times = (0.5, 1.0, 1.5, 2.5, 3.0, 3.9, 4.5, 5.0, 7.2)
    assert [delayed.value(t) for t in times] == [-1.0, 4.0, 4.0, -1.0, 1.0, 1.0, -1.0, 4.0, 1.0]


def test_two_height_periods_follow_the_edges_on_a_decimal_grid() -> None:
    """Period starts that binary fmod puts just before the period's end count as begun, for the
    height as for the edge (0.3 s is 2.9999999999999996 periods of 0.1 s)."""
    pulse = Pulse(1.0, 0.05, 0.1, amplitude2=2.0)
    values = [pulse.value(k * 10 / 1000) for k in range(400)]
    assert values == ([1.0] * 5 + [0.0] * 5 + [2.0] * 5 + [0.0] * 5) * 20


def test_chirp_sweeps_from_f0_to_f1_then_rests_at_the_offset() -> None:
    """Offset before the delay, sin(0) at the start, the instantaneous frequency f0 at τ = 0
    and f1 at τ = sweep_s (the phase there is (f0 + f1)·sweep/2 = 24 whole cycles), and the
    offset again after the sweep."""
    chirp = Chirp(amplitude=3.0, f0_hz=2.0, f1_hz=10.0, sweep_s=4.0, delay_s=0.5, offset=1.5)
    end, h = 0.5 + 4.0, 1e-7
    assert [chirp.value(t) for t in (0.0, 0.4999, end + 1e-6, 10.0)] == [1.5] * 4
    assert chirp.value(0.5) == 1.5
    slope_at_start = (chirp.value(0.5 + h) - chirp.value(0.5)) / h
    slope_at_end = (chirp.value(end) - chirp.value(end - h)) / h
    assert slope_at_start == pytest.approx(3.0 * 2 * math.pi * 2.0, rel=1e-5)
    assert slope_at_end == pytest.approx(3.0 * 2 * math.pi * 10.0, rel=1e-5)
    assert chirp.value(end) == pytest.approx(1.5, abs=1e-12)
    # τ = 0.25: φ = 2·0.25 + 8·0.25²/8 = 0.5625 cycles
    assert chirp.value(0.75) == pytest.approx(1.5 + 3.0 * math.sin(2 * math.pi * 0.5625))


def test_a_falling_chirp_and_one_from_zero_frequency() -> None:
    """f1 < f0 sweeps down; f0 = 0 starts at zero frequency."""
    falling = Chirp(1.0, 5.0, 1.0, 2.0)  # τ = 0.5: φ = 2.5 − 4·0.25/4 = 2.25 cycles
    assert falling.value(0.5) == pytest.approx(1.0)
    rising = Chirp(1.0, 0.0, 4.0, 1.0)  # τ = 0.25: φ = 4·0.0625/2 = 0.125 cycles
    assert rising.value(0.25) == pytest.approx(math.sqrt(0.5))


@pytest.mark.parametrize(
    "reference",
    [
        Step(3.0, 0.1, 1.0),
        Pulse(20.0, 2.5, 5.0),
        Pulse(20.0, 2.5, 5.0, 1.0, -2.0, amplitude2=8.0),
        Ramp(2.0),
        Sine(1.0, 2.0, 0.3, -1.0),
        Chirp(30.0, 0.1, 5.0, 20.0, 1.0, 2.5),
    ],
    ids=["step", "pulse", "pulse2", "ramp", "sine", "chirp"],
)
def test_to_dict_round_trips(reference: Reference) -> None:
    """Every reference survives to_dict → reference_from_dict unchanged, inside a spec too."""
    assert reference_from_dict(reference.to_dict()) == reference
    spec = RunSpec(ts_ms=10, duration_s=4.0, reference=reference)
    assert spec_from_dict(spec.to_dict()).reference == reference


def test_a_one_height_pulse_has_no_amplitude2_on_the_wire() -> None:
    """The dict of a classic pulse is what it was; an explicit None means one height."""
    assert "amplitude2" not in Pulse(20.0, 2.5, 5.0).to_dict()
    data = {"kind": "pulse", "amplitude": 20, "width_s": 2.5, "period_s": 5, "amplitude2": None}
    assert reference_from_dict(data) == Pulse(20.0, 2.5, 5.0)
    assert reference_from_dict({**data, "amplitude2": 8}) == Pulse(20.0, 2.5, 5.0, amplitude2=8.0)


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"kind": "square"}, "reference.kind"),
        ({"kind": "step"}, "reference.amplitude"),
        ({"kind": "step", "amplitude": 1, "height": 2}, "reference.height"),
        ({"kind": "step", "amplitude": float("nan")}, "reference.amplitude"),
        ({"kind": "step", "amplitude": True}, "reference.amplitude"),
        ({"kind": "step", "amplitude": "1"}, "reference.amplitude"),
        ({"kind": "step", "amplitude": 1, "delay_s": -1}, "reference.delay_s"),
        ({"kind": "sine", "amplitude": 1, "freq_hz": 0}, "reference.freq_hz"),
        ({"kind": "pulse", "amplitude": 1, "width_s": 3, "period_s": 2}, "reference.width_s"),
        ({"kind": "ramp", "slope_per_s": 1e7}, "reference.slope_per_s"),
        (
            {"kind": "pulse", "amplitude": 1, "width_s": 1, "period_s": 2, "amplitude2": "8"},
            "reference.amplitude2",
        ),
        (
            {"kind": "pulse", "amplitude": 1, "width_s": 1, "period_s": 2, "amplitude2": math.inf},
            "reference.amplitude2",
        ),
        (
            {"kind": "pulse", "amplitude": 1, "width_s": 3, "period_s": 2, "amplitude2": 2},
            "reference.width_s",
        ),
        ({**CHIRP, "f0_hz": -0.5}, "reference.f0_hz"),
        ({**CHIRP, "f1_hz": 0}, "reference.f1_hz"),
        ({**CHIRP, "sweep_s": 0}, "reference.sweep_s"),
        ({**CHIRP, "sweep_s": math.nan}, "reference.sweep_s"),
        ({**CHIRP, "amplitude": math.inf}, "reference.amplitude"),
        ({**CHIRP, "delay_s": -1}, "reference.delay_s"),
        ({k: v for k, v in CHIRP.items() if k != "f1_hz"}, "reference.f1_hz"),
        ({**CHIRP, "freq_hz": 1}, "reference.freq_hz"),
    ],
)
def test_bad_references_name_the_field(data: dict[str, object], field: str) -> None:
    """Invalid references raise SpecError naming the offending field."""
    with pytest.raises(SpecError) as info:
        reference_from_dict(data)
    assert info.value.field == field
