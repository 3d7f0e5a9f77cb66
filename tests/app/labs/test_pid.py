"""Lab 2: PID loops, critical gains, ramp errors, margins and plot data (control-reference.md)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.analysis import bode, margins, root_locus
from app.labs.critical import closed_loop_poles, critical_gain, stability
from app.labs.errors import LabInputError
from app.labs.pid import (
    PidGains,
    controller_polys,
    controller_tf,
    loop_tf,
    pid_advice,
    plant_polys,
)
from app.labs.pid_response import ramp_error_per_slope, ramp_responses
from app.labs.plant import PlantModel

PAPER = PlantModel.paper()


def test_critical_proportional_gain_continuous() -> None:
    """kp_crit = 2ζωn/k = 9.5923, oscillating at ωn = 40 rad/s: kp = 10 (Fig. 5a) is unstable."""
    crit = critical_gain(PAPER)
    assert crit.value is not None and crit.omega_rad_s is not None
    assert_allclose(crit.value, 80 / 8.34, rtol=1e-12)
    assert_allclose(crit.value, 9.5923, atol=5e-5)
    assert_allclose(crit.omega_rad_s, 40.0, rtol=1e-9)
    assert not stability(PAPER, PidGains(10.0)).stable
    assert stability(PAPER, PidGains(9.5)).stable
    assert not stability(PAPER, PidGains(0.0)).stable  # the integrator: marginal
    assert not stability(PAPER, PidGains(0.0), ts_ms=10).stable


def test_critical_proportional_gain_with_a_zoh_plant() -> None:
    """At Ts = 0.01 with a zero-order-hold plant: kp_crit = 6.9640."""
    crit = critical_gain(PAPER, ts_ms=10)
    assert crit.value is not None
    assert_allclose(crit.value, 6.9640, atol=5e-5)
    assert crit.warnings == ()


@pytest.mark.parametrize("ts_ms", [1, 10, 50])
def test_a_tustin_plant_hides_the_effect_of_sampling(ts_ms: int) -> None:
    """A Tustin plant keeps kp_crit = 9.5923 at every Ts, and the result warns."""
    crit = critical_gain(PAPER, ts_ms=ts_ms, plant_method="tustin")
    assert crit.value is not None
    assert_allclose(crit.value, 9.5923, atol=5e-5)
    assert [w.code for w in crit.warnings] == ["tustin_plant"]


def test_critical_integral_gain_at_kp_half() -> None:
    """ki_crit at kp = 0.5: 9.4788 continuous, 8.5265 at Ts = 0.01 (zoh plant, Tustin PI)."""
    continuous = critical_gain(PAPER, vary="ki", gains=PidGains(0.5))
    discrete = critical_gain(PAPER, vary="ki", gains=PidGains(0.5), ts_ms=10)
    assert continuous.value is not None and discrete.value is not None
    assert_allclose(continuous.value, 9.4788, atol=5e-5)
    assert_allclose(discrete.value, 8.5265, atol=5e-5)
    assert not stability(PAPER, PidGains(0.5, ki=10.0)).stable
    assert not stability(PAPER, PidGains(0.5, ki=10.0), ts_ms=10).stable


def test_critical_gains_say_none_when_there_is_none() -> None:
    """An ideal derivative never destabilizes this loop; at kp = 10 no ki is stable."""
    never = critical_gain(PAPER, vary="kd", gains=PidGains(1.0))
    assert never.value is None and never.reason == "stable for every gain"
    always = critical_gain(PAPER, vary="ki", gains=PidGains(10.0))
    assert always.value is None and always.reason == "unstable for every gain"


def test_pi_kp_has_a_stable_interval_with_both_ends() -> None:
    """With ki = 5 fixed the loop is unstable for small kp, stable in an interval, unstable
    above it: both ends are reported, and the verdict flips just across each."""
    for ts_ms in (None, 10):
        crit = critical_gain(PAPER, vary="kp", gains=PidGains(0.0, ki=5.0), ts_ms=ts_ms)
        assert crit.lower is not None and crit.value is not None
        assert 0.0 < crit.lower < 0.5 < crit.value
        assert "stable only for kp in" in crit.reason
        for kp, stable in [
            (crit.lower * 0.99, False),
            (crit.lower * 1.01, True),
            (crit.value * 0.99, True),
            (crit.value * 1.01, False),
        ]:
            assert stability(PAPER, PidGains(kp, ki=5.0), ts_ms=ts_ms).stable is stable


def test_critical_gains_match_a_brute_force_scan() -> None:
    """kd at kp = 1 (discrete, filtered) and kp with kd = 0.02: boundary of a fine scan."""
    for vary, gains in [("kd", PidGains(1.0)), ("kp", PidGains(0.0, kd=0.02))]:
        crit = critical_gain(PAPER, vary=vary, gains=gains, ts_ms=10)  # type: ignore[arg-type]
        assert crit.value is not None
        for factor, stable in [(0.999, True), (1.001, False)]:
            probe = PidGains(**{**gains.__dict__, vary: crit.value * factor})
            assert stability(PAPER, probe, ts_ms=10).stable is stable


def test_closed_loop_poles_equal_python_controls_feedback() -> None:
    """Poles of unity feedback, continuous and discrete, PID with a filtered derivative."""
    gains = PidGains(0.8, ki=2.0, kd=0.01, filter_rad_s=150.0)
    for ts_ms in (None, 10):
        loop = control.feedback(controller_tf(gains, ts_ms) * _plant(ts_ms), 1)
        ours = np.sort_complex(closed_loop_poles(PAPER, gains, ts_ms))
        assert_allclose(ours, np.sort_complex(loop.poles()), rtol=1e-8, atol=1e-10)


def _plant(ts_ms: int | None) -> control.TransferFunction:
    g = PAPER.transfer_function()
    return g if ts_ms is None else control.c2d(g, ts_ms / 1000.0, "zoh")


def test_discrete_pid_is_the_tustin_map_of_the_filtered_pid() -> None:
    """C(z) equals c2d(C(s), 'tustin') with the derivative filter N (default 1/Ts)."""
    for gains in [PidGains(0.5, 3.0, 0.02, 80.0), PidGains(1.0, 0.0, 0.05)]:
        n = gains.filter_rad_s or 100.0
        cs = control.tf([gains.kd * n, 0], [1, n]) + control.tf([gains.kp, gains.ki], [1, 0])
        reference = control.c2d(cs, 0.01, "tustin")
        points = np.exp(1j * np.array([0.1, 0.7, 2.0, 3.0]))
        assert_allclose(controller_tf(gains, 10)(points), reference(points), rtol=1e-10)


def test_ramp_errors_of_p_control() -> None:
    """e_ss/R = 1/(k·kp): 1.19904 s at kp = 0.1 and 0.23981 s at kp = 0.5; 0 with ki."""
    slow, fast = (ramp_error_per_slope(PAPER, PidGains(kp)) for kp in (0.1, 0.5))
    assert slow is not None and fast is not None
    assert_allclose([slow, fast], [1.19904, 0.23981], atol=5e-6)
    assert_allclose(slow, 1 / (8.34 * 0.1), rtol=1e-12)
    assert ramp_error_per_slope(PAPER, PidGains(0.5, ki=5.0)) == 0.0
    assert ramp_error_per_slope(PAPER, PidGains(10.0)) is None


def test_pi_at_half_with_ki_5_is_stable_with_a_slow_pair() -> None:
    """PI kp = 0.5, ki = 5: stable, slowest poles at −1.0546 ± 6.85j (the reference's ≈ −1.06)."""
    result = stability(PAPER, PidGains(0.5, ki=5.0))
    assert result.stable
    assert_allclose(result.slowest_s.real, -1.05462, atol=5e-6)
    assert_allclose(result.slowest_s.real, -1.06, atol=0.01)
    assert_allclose(abs(result.slowest_s.imag), 6.85346, atol=5e-6)


def test_margins_of_the_continuous_loop() -> None:
    """G with kp = 1: gain margin 9.5923 at 40 rad/s, phase margin 67.33° at 8.018 rad/s."""
    m = margins(loop_tf(PAPER, PidGains(1.0)))
    assert_allclose([m.gain_margin, m.gm_omega_rad_s], [9.5923, 40.0], atol=5e-5)
    assert_allclose([m.phase_margin_deg, m.pm_omega_rad_s], [67.33, 8.018], atol=5e-3)
    assert_allclose(m.gain_margin_db, 20 * np.log10(9.5923), atol=1e-4)


def test_margins_of_the_discrete_loop_come_from_its_frequency_response() -> None:
    """At Ts = 0.01 the phase margin is 65.04°, and the gain margin is kp_crit = 6.9640;
    python-control's default method falls back to a coarse grid and reports a PM of inf."""
    m = margins(loop_tf(PAPER, PidGains(1.0), ts_ms=10))
    assert_allclose(m.phase_margin_deg, 65.04, atol=5e-3)
    assert_allclose(m.gain_margin, 6.9640, atol=5e-5)
    with pytest.warns(UserWarning, match="Falling back"):  # the pitfall margins() avoids
        _, pm, *_ = control.stability_margins(loop_tf(PAPER, PidGains(1.0), ts_ms=10))
    assert pm == np.inf


def test_root_locus_data_crosses_at_the_critical_gain() -> None:
    """Loci of 1 + kp·G: at kp_crit a pair sits on the imaginary axis at ±40j."""
    data = root_locus(loop_tf(PAPER, PidGains(1.0)), np.array([0.1, 80 / 8.34, 20.0]))
    assert data.loci.shape == (3, 3)
    assert_allclose(np.max(data.loci[1].real), 0.0, atol=1e-9)
    assert_allclose(np.sort(np.abs(data.loci[1].imag))[-1], 40.0, rtol=1e-9)
    assert_allclose(np.sort_complex(data.poles), [-40, -40, 0], atol=1e-6)


def test_bode_data_of_the_discrete_loop_stays_below_nyquist() -> None:
    """|L| and the unwrapped phase; the default grid ends below π/Ts."""
    data = bode(loop_tf(PAPER, PidGains(1.0), ts_ms=10))
    assert data.omega_rad_s[-1] < np.pi / 0.01
    assert np.all(np.diff(data.phase_deg) < 1.0)  # unwrapped: no 360° jumps
    at = bode(loop_tf(PAPER, PidGains(1.0)), np.array([8.017852871]))
    assert_allclose(at.magnitude, [1.0], rtol=1e-8)
    assert_allclose(at.phase_deg, [-180 + 67.33096], atol=1e-4)


def test_fig5_ramp_responses() -> None:
    """Fig. 5a: kp = 0.1 and 0.5 track with lags 1.199 s and 0.240 s; kp = 10 diverges."""
    designs = [PidGains(0.1), PidGains(0.5), PidGains(10.0), PidGains(0.5, ki=5.0)]
    responses = ramp_responses(PAPER, designs, slope_per_s=100.0, duration_s=60.0, ts_ms=10)
    slow, medium, unstable, pi = responses
    for response, lag in [(slow, 1.19904), (medium, 0.23981)]:
        assert_allclose(response.r[-1] - response.y_continuous[-1], 100 * lag, rtol=1e-3)
        assert_allclose(response.r[-1] - response.y_discrete[-1], 100 * lag, rtol=1e-3)
    assert not unstable.continuous.stable and not unstable.discrete.stable
    assert np.max(np.abs(unstable.y_continuous[-100:] - unstable.r[-100:])) > 1e3
    assert_allclose(pi.y_discrete[-1], pi.r[-1], atol=1e-3)
    # Smaller Ts brings the discrete loop closer to the continuous one.
    fine = ramp_responses(PAPER, [PidGains(0.5, ki=5.0)], slope_per_s=100, duration_s=5, ts_ms=1)
    coarse = ramp_responses(PAPER, [PidGains(0.5, ki=5.0)], slope_per_s=100, duration_s=5, ts_ms=20)
    gap = [float(np.max(np.abs(r.y_discrete - r.y_continuous))) for r in (fine[0], coarse[0])]
    assert gap[0] < gap[1] / 5


def test_an_unfiltered_tustin_derivative_has_its_pole_at_minus_one() -> None:
    """As N → ∞ the Tustin derivative's pole goes to z = −1 (it rings at Nyquist)."""
    for n, pole in [(100.0, 1 / 3), (1e9, -1.0)]:
        polys = controller_polys(PidGains(0.0, kd=0.01, filter_rad_s=n), 10)
        assert_allclose(np.roots(polys.den), [pole], atol=1e-6)


def test_derivative_filter_advice() -> None:
    """N ≥ 2/Ts puts the Tustin derivative pole at z ≤ 0: a warning; the default does not."""
    assert pid_advice(PidGains(1.0, kd=0.01), 10) == []
    (advice,) = pid_advice(PidGains(1.0, kd=0.01, filter_rad_s=400.0), 10)
    assert advice.code == "derivative_filter_rings"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"kp": float("nan")}, "kp"),
        ({"kp": 1.0, "ki": float("inf")}, "ki"),
        ({"kp": 1.0, "kd": "0.1"}, "kd"),
        ({"kp": 1.0, "filter_rad_s": 0.0}, "filter_rad_s"),
    ],
)
def test_bad_gains_name_the_field(kwargs: dict[str, object], field: str) -> None:
    """Non-finite or non-numeric gains, a non-positive filter: LabInputError(field)."""
    with pytest.raises(LabInputError) as caught:
        PidGains(**kwargs)  # type: ignore[arg-type]
    assert caught.value.field == field


def test_bad_sample_periods_and_options_are_refused() -> None:
    """ts_ms ≤ 0 or fractional, an unknown plant method, an empty design list."""
    for ts_ms in (0, 7.5):
        with pytest.raises(LabInputError, match="ts_ms"):
            critical_gain(PAPER, ts_ms=ts_ms)  # type: ignore[arg-type]
    with pytest.raises(LabInputError) as caught:
        plant_polys(PAPER, 10, "euler")  # type: ignore[arg-type]
    assert caught.value.field == "plant_method"
    with pytest.raises(LabInputError) as caught:
        ramp_responses(PAPER, [], slope_per_s=1.0, duration_s=1.0, ts_ms=10)
    assert caught.value.field == "designs"
