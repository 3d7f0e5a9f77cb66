"""Parametric reference signals and their parsing."""

from __future__ import annotations

import math

import pytest

from hardware.control.errors import SpecError
from hardware.control.references import Pulse, Ramp, Sine, Step, reference_from_dict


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


@pytest.mark.parametrize(
    "reference",
    [Step(3.0, 0.1, 1.0), Pulse(20.0, 2.5, 5.0), Ramp(2.0), Sine(1.0, 2.0, 0.3, -1.0)],
)
def test_to_dict_round_trips(reference: Step | Pulse | Ramp | Sine) -> None:
    """Every reference survives to_dict → reference_from_dict unchanged."""
    assert reference_from_dict(reference.to_dict()) == reference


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
    ],
)
def test_bad_references_name_the_field(data: dict[str, object], field: str) -> None:
    """Invalid references raise SpecError naming the offending field."""
    with pytest.raises(SpecError) as info:
        reference_from_dict(data)
    assert info.value.field == field
