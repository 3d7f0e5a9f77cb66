"""Lab 3: eq. 4 and eq. 6 designs, estimators, loop margins and step figures
(control-reference.md)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.compile import compile_design, loop_margins
from app.labs.errors import LabInputError
from app.labs.estimator import design_estimator
from app.labs.plant import DiscretePlant, PlantModel
from app.labs.saturation import linear_closed_loop
from app.labs.statespace import (
    DiscreteDesign,
    PoleSpec,
    acker,
    design_continuous,
    design_discrete,
)
from app.labs.step_figures import continuous_step_figures, discrete_step_figures

PAPER = PlantModel.paper()
POLES = PoleSpec(0.5, 40.0, 60.0)
A_REF = [-2.3406400921, 1.7899690562, -0.4493289641]
B_REF = [1.828151e-3, 6.0110546e-3, 1.2254463e-3]
BETA_REF = [-2.0890040073, 1.5155955412, -0.3678794412]
K_REF = [0.2397950815, -0.3133073426, 0.0735122611]
KP_REF = 6.477037748


def test_eq4_continuous_design() -> None:
    """s³ + 100 s² + 4000 s + 96000; K = [20, 2400, 0]; kp = 96000/13344 = 7.194245."""
    design = design_continuous(PAPER, POLES)
    assert_allclose(design.alpha, [100.0, 4000.0, 96000.0], rtol=1e-12)
    assert_allclose(design.K, [[20.0, 2400.0, 0.0]], atol=1e-9)
    assert_allclose(design.kp, 96000 / 13344, rtol=1e-12)
    assert_allclose(design.kp, 7.194245, atol=5e-7)


def test_eq4_closed_loop_has_the_desired_poles_and_12_percent_overshoot() -> None:
    """F − G(K + kp·H) has the poles of eq. 3; overshoot 12.2 % (16 % without the pole at −60)."""
    design = design_continuous(PAPER, POLES)
    f, g, h = PAPER.realization()
    poles = np.linalg.eigvals(f - g @ (design.K + design.kp * h))
    assert_allclose(np.sort_complex(poles), np.sort_complex(design.poles), rtol=1e-9)
    assert_allclose(design.overshoot_pct, 12.2, atol=0.05)
    t = np.linspace(0, 0.5, 50_001)
    y = control.step_response(control.tf([96000.0], [1, 100, 4000, 96000]), t).outputs
    assert_allclose(design.overshoot_pct, (np.max(y) - 1) * 100, atol=1e-4)
    pair_only = control.step_response(control.tf([1600.0], [1, 40, 1600]), t).outputs
    assert_allclose((np.max(pair_only) - 1) * 100, 16.3, atol=0.05)


def test_eq6_discrete_design_at_10_ms() -> None:
    """a, b, β, K, kp of the reference, from the paper's 4×4 system."""
    design = design_discrete(PAPER, POLES, 10)
    assert_allclose(design.plant.a, A_REF, rtol=1e-10)
    assert_allclose(design.plant.b, B_REF, rtol=1e-6)
    assert_allclose(design.beta, BETA_REF, rtol=1e-10)
    assert_allclose(design.K, [K_REF], rtol=1e-9)
    assert_allclose(design.kp, KP_REF, rtol=1e-9)


def test_eq6_reproduces_beta_with_unit_dc_gain() -> None:
    """eig(Φ − Γ(K + kp·H)) gives β; the DC gain is 1; Ktot = acker(Φ, Γ, poles)."""
    design = design_discrete(PAPER, POLES, 10)
    closed = design.closed_loop()
    assert_allclose(np.real(np.poly(closed.A))[1:], BETA_REF, rtol=1e-9)
    assert_allclose(control.dcgain(closed), 1.0, rtol=1e-12)
    plant = design.plant
    k_total = acker(plant.Phi, plant.Gamma, design.z_poles)
    assert_allclose(k_total, design.K + design.kp * plant.H, rtol=1e-9)
    assert_allclose(design.k_total, k_total, rtol=1e-9)
    assert_allclose(design.kp, (1 + np.sum(design.beta)) / np.sum(plant.b), rtol=1e-12)


def test_a_tustin_plant_has_a_direct_term_so_eq6_does_not_apply() -> None:
    """Convention 4: Tustin gives a numerator of degree 3 (J ≠ 0); zoh gives J = 0."""
    tustin = control.c2d(PAPER.transfer_function(), 0.01, "tustin")
    numerator, denominator = tustin.num[0][0], tustin.den[0][0]
    assert len(numerator) == len(denominator) == 4
    assert abs(numerator[0]) > 1e-6
    assert PAPER.zoh(10).numerator[0] == 0.0


def test_z_poles_map_the_s_poles() -> None:
    """z = e^(s·Ts) of −60 and −20 ± 34.64j."""
    design = design_discrete(PAPER, POLES, 10)
    assert_allclose(design.z_poles, np.exp(POLES.s_poles() * 0.01), rtol=1e-14)
    assert_allclose(POLES.s_poles(), [-60, -20 + 34.641016j, -20 - 34.641016j], rtol=1e-7)


def test_prediction_estimator_gains() -> None:
    """Lp for γ = 10 and γ = 0.84 at 10 ms; estimator s-poles are the design's times γ."""
    design = design_discrete(PAPER, POLES, 10)
    fast = design_estimator(design, gamma=10.0)
    slow = design_estimator(design, gamma=0.84)
    assert_allclose(fast.Lp.ravel(), [465.01718, 272.08267, 89.15250], atol=5e-6)
    assert_allclose(slow.Lp.ravel(), [19.378444, 12.723911, 4.069018], atol=5e-7)
    assert_allclose(fast.s_poles, POLES.s_poles() * 10.0)
    assert_allclose(fast.z_poles, np.exp(POLES.s_poles() * 10.0 * 0.01))
    plant = design.plant
    error_poles = np.linalg.eigvals(plant.Phi - fast.Lp @ plant.H)
    assert_allclose(np.sort_complex(error_poles), np.sort_complex(fast.z_poles), atol=1e-9)
    assert fast.form == "prediction" and fast.L is fast.Lp


def test_current_estimator_gain_satisfies_lp_equals_phi_lc() -> None:
    """Lp = Φ·Lc, and Φ − Φ·Lc·H has the same error poles."""
    design = design_discrete(PAPER, POLES, 10)
    current = design_estimator(design, gamma=0.84, form="current")
    phi, h = design.plant.Phi, design.plant.H
    assert_allclose(phi @ current.Lc, current.Lp, rtol=1e-12)
    assert current.L is current.Lc
    poles = np.linalg.eigvals(phi - phi @ current.Lc @ h)
    assert_allclose(np.sort_complex(poles), np.sort_complex(current.z_poles), atol=1e-9)


def test_aliasing_warning_at_gamma_10() -> None:
    """γ = 10 at Ts = 0.01: |Im s| = 346 > π/Ts = 314, warned; γ = 0.84 is not."""
    design = design_discrete(PAPER, POLES, 10)
    (advice,) = design_estimator(design, gamma=10.0).warnings
    assert advice.code == "estimator_beyond_nyquist"
    assert "346" in advice.message and "314" in advice.message
    assert design_estimator(design, gamma=0.84).warnings == ()
    assert design_estimator(design_discrete(PAPER, POLES, 5), gamma=10.0).warnings == ()


def test_gain_margins_of_the_three_experiments() -> None:
    """Loop broken at y, Ts = 0.01: γ = 10 → 2.97, γ = 0.84 → 2.30, K = 0 → 1.075."""
    design = design_discrete(PAPER, POLES, 10)
    margin = {}
    for gamma in (10.0, 0.84):
        controller = compile_design(design, design_estimator(design, gamma=gamma))
        margin[gamma] = loop_margins(controller, design.plant).gain_margin
    output_only = compile_design(design.output_feedback_only(), None)
    margin[0.0] = loop_margins(output_only, design.plant).gain_margin
    assert_allclose([margin[10.0], margin[0.84], margin[0.0]], [2.97, 2.30, 1.075], atol=5e-3)
    assert_allclose(margin[0.0], 6.964028511840 / KP_REF, rtol=1e-9)  # kp_crit / kp


def test_separation_principle_keeps_slow_estimator_loops_stable() -> None:
    """γ = 0.84 cannot destabilize the linear loop: its poles are the design's and the
    estimator's."""
    design = design_discrete(PAPER, POLES, 10)
    estimator = design_estimator(design, gamma=0.84)
    plant, k = design.plant, design.K
    a = np.block(
        [
            [plant.Phi - design.kp * plant.Gamma @ plant.H, -plant.Gamma @ k],
            [
                estimator.Lp @ plant.H - design.kp * plant.Gamma @ plant.H,
                plant.Phi - plant.Gamma @ k - estimator.Lp @ plant.H,
            ],
        ]
    )
    expected = np.concatenate([design.z_poles, estimator.z_poles])
    assert_allclose(np.sort_complex(np.linalg.eigvals(a)), np.sort_complex(expected), atol=1e-9)


def test_acker_refuses_an_uncontrollable_pair() -> None:
    """A singular controllability matrix raises LabInputError naming the poles."""
    a = np.diag([0.5, 0.5, 0.2])
    b = np.array([[1.0], [1.0], [0.0]])
    with pytest.raises(LabInputError) as caught:
        acker(a, b, [0.1, 0.2, 0.3])
    assert caught.value.field == "poles"
    assert "controllable" in caught.value.reason
    with pytest.raises(LabInputError, match="3 poles"):
        acker(np.eye(3), b, [0.1, 0.2])


def test_unobservable_model_refuses_an_estimator() -> None:
    """A numerator zero at z = 1 cancels the integrator's pole: no estimator can be placed."""
    design = design_discrete(PAPER, POLES, 10)
    cancelled = DiscretePlant(10, design.plant.a, np.array([1.0, -0.8, -0.2]))  # (z−1)(z+0.2)
    bad = DiscreteDesign(cancelled, POLES, design.beta, design.K, design.kp, design.z_poles)
    with pytest.raises(LabInputError) as caught:
        design_estimator(bad, gamma=2.0)
    assert caught.value.field == "poles"
    assert "observable" in caught.value.reason


@pytest.mark.parametrize(
    ("args", "field"),
    [
        ((0.0, 40.0, 60.0), "zeta_bar"),
        ((1.5, 40.0, 60.0), "zeta_bar"),
        ((0.5, float("nan"), 60.0), "wn_bar_rad_s"),
        ((0.5, 40.0, -1.0), "p_rad_s"),
    ],
)
def test_bad_pole_specs_name_the_field(args: tuple[float, float, float], field: str) -> None:
    """ζ̄ outside (0, 1], non-finite or non-positive ω̄n and p."""
    with pytest.raises(LabInputError) as caught:
        PoleSpec(*args)
    assert caught.value.field == field


def test_bad_estimator_inputs() -> None:
    """γ ≤ 0, an unknown form, ts ≤ 0; state feedback without an estimator."""
    design = design_discrete(PAPER, POLES, 10)
    for kwargs, field in [({"gamma": 0.0}, "gamma"), ({"gamma": 1.0, "form": "x"}, "form")]:
        with pytest.raises(LabInputError) as caught:
            design_estimator(design, **kwargs)  # type: ignore[arg-type]
        assert caught.value.field == field
    with pytest.raises(LabInputError, match="ts_ms"):
        design_discrete(PAPER, POLES, 0)
    with pytest.raises(LabInputError) as caught:
        compile_design(design, None)
    assert caught.value.field == "estimator"


def _textbook_closed_loop(ts_ms: int, gamma: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """r → y of eq. 6 with the prediction estimator, state [x; x̂], from the paper's equations."""
    design = design_discrete(PAPER, POLES, ts_ms)
    lp = design_estimator(design, gamma=gamma).Lp
    p, k, kp = design.plant, design.K, design.kp
    a = np.block(
        [
            [p.Phi - kp * p.Gamma @ p.H, -p.Gamma @ k],
            [lp @ p.H - kp * p.Gamma @ p.H, p.Phi - p.Gamma @ k - lp @ p.H],
        ]
    )
    return a, np.vstack([p.Gamma * kp, p.Gamma * kp]), np.hstack([p.H, np.zeros((1, 3))])


def _crossing(t: np.ndarray, y: np.ndarray, level: float) -> float:
    i = int(np.argmax(y >= level))
    return float(t[i - 1] + (level - y[i - 1]) / (y[i] - y[i - 1]) * (t[i] - t[i - 1]))


def test_discrete_step_figures_are_those_of_the_sampled_step() -> None:
    """Ts = 10 ms, γ = 0.84: the compiled loop's figures are the samples' overshoot, 10–90 %
    rise and 1 % settling (interpolated between samples): 12.14 %, 0.0507 s, 0.2345 s."""
    design = design_discrete(PAPER, POLES, 10)
    controller = compile_design(design, design_estimator(design, gamma=0.84))
    found = discrete_step_figures(*linear_closed_loop(controller, design.plant), 0.0, 0.01)
    assert found is not None
    a, b, c = _textbook_closed_loop(10, 0.84)
    t = np.arange(300) * 0.01
    y = control.step_response(control.ss(a, b, c, 0, 0.01), t).outputs
    assert_allclose(found.overshoot_pct, (np.max(y) - 1.0) * 100.0, rtol=1e-9)
    rise = _crossing(t, y, 0.9) - _crossing(t, y, 0.1)
    assert_allclose(found.rise_s, rise, rtol=1e-9)
    last = int(np.flatnonzero(np.abs(y - 1.0) > 0.01)[-1])
    assert t[last] < found.settling_s <= t[last + 1]
    assert_allclose(
        [found.overshoot_pct, found.rise_s, found.settling_s], [12.144, 0.05074, 0.23450], rtol=1e-3
    )


def test_discrete_step_figures_approach_eq4_as_ts_shrinks() -> None:
    """At 1 ms the sampled step has eq. 4's 12.17 % overshoot, rise and settling within 0.2 %."""
    f, g, h = PAPER.realization()
    eq4 = design_continuous(PAPER, POLES)
    continuous = continuous_step_figures(f - g @ (eq4.K + eq4.kp * h), g * eq4.kp, h)
    design = design_discrete(PAPER, POLES, 1)
    controller = compile_design(design, design_estimator(design, gamma=10.0))
    sampled = discrete_step_figures(*linear_closed_loop(controller, design.plant), 0.0, 0.001)
    assert continuous is not None and sampled is not None
    assert_allclose(continuous.overshoot_pct, eq4.overshoot_pct, rtol=1e-12)
    assert_allclose(
        [sampled.overshoot_pct, sampled.rise_s, sampled.settling_s],
        [continuous.overshoot_pct, continuous.rise_s, continuous.settling_s],
        rtol=2e-3,
    )


def test_an_unstable_loop_has_no_step_figures() -> None:
    """K = 0 at 20 ms is unstable (kp above kp_crit): no figures, continuous or discrete."""
    design = design_discrete(PAPER, POLES, 20).output_feedback_only()
    controller = compile_design(design, None)
    assert discrete_step_figures(*linear_closed_loop(controller, design.plant), 0.0, 0.02) is None
    f, g, h = PAPER.realization()
    assert continuous_step_figures(f - g @ (20.0 * h), g * 20.0, h) is None
