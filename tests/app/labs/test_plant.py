"""The motor model: realizations, the zoh G(z) and its canonical state, the exact model plant."""

from __future__ import annotations

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

from app.labs.errors import LabInputError
from app.labs.linear_plant import LinearPlant
from app.labs.plant import PlantModel

PAPER = PlantModel.paper()
A_REF = [-2.3406400921, 1.7899690562, -0.4493289641]
B_REF = [1.828151e-3, 6.0110546e-3, 1.2254463e-3]


def test_transfer_function_is_paper_eq_1() -> None:
    """G(s) = 13344 / (s³ + 80 s² + 1600 s) for k = 8.34, ζ = 1, ωn = 40."""
    g = PAPER.transfer_function()
    assert_allclose(g.num[0][0], [13344.0], rtol=1e-12)
    assert_allclose(g.den[0][0], [1.0, 80.0, 1600.0, 0.0], rtol=1e-12)


def test_realization_is_the_papers_control_canonical_form() -> None:
    """F, G, H as printed in Section III-C, and they realize G(s)."""
    f, g, h = PAPER.realization()
    assert_allclose(f, [[-80.0, -1600.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    assert_allclose(g, [[1.0], [0.0], [0.0]])
    assert_allclose(h, [[0.0, 0.0, 13344.0]])
    points = np.array([1j, 3.0 + 40j, 100j, -7.0])
    realized = control.ss(f, g, h, 0)(points)
    assert_allclose(realized, PAPER.transfer_function()(points), rtol=1e-12)


def test_zoh_at_10_ms_matches_the_reference() -> None:
    """a and b of G(z) at Ts = 0.01 (control-reference.md, Lab 3)."""
    plant = PAPER.zoh(10)
    assert_allclose(plant.a, A_REF, rtol=1e-10)
    assert_allclose(plant.b, B_REF, rtol=1e-6)
    assert_allclose(plant.numerator, [0.0, *plant.b])


@pytest.mark.parametrize("ts_ms", [1, 10, 37, 100])
@pytest.mark.parametrize("model", [PAPER, PlantModel(5.0, 0.3, 20.0), PlantModel(2.0, 1.7, 90.0)])
def test_zoh_equals_python_control_c2d(model: PlantModel, ts_ms: int) -> None:
    """Same G(z) as c2d(..., 'zoh'), whose numerator lacks the leading zero."""
    reference = control.c2d(model.transfer_function(), ts_ms / 1000.0, "zoh")
    num = reference.num[0][0]
    assert len(num) == 3  # python-control drops the leading zero MATLAB's tfdata keeps
    plant = model.zoh(ts_ms)
    assert_allclose(plant.b, num, rtol=1e-8, atol=1e-14)
    assert_allclose(plant.denominator, reference.den[0][0], rtol=1e-10, atol=1e-14)


def test_discrete_canonical_form_realizes_g_of_z() -> None:
    """Φ has −a in its first row, Γ = e1, H = b, and (Φ, Γ, H) gives back G(z)."""
    plant = PAPER.zoh(10)
    assert_allclose(plant.Phi[0], -np.array(A_REF), rtol=1e-10)
    assert_allclose(plant.Phi[1:], [[1, 0, 0], [0, 1, 0]])
    assert_allclose(plant.Gamma, [[1.0], [0.0], [0.0]])
    assert_allclose(plant.H, [B_REF], rtol=1e-6)
    tf = control.ss2tf(plant.state_space())
    assert_allclose(tf.num[0][0], plant.b, rtol=1e-9)
    assert_allclose(tf.den[0][0], plant.denominator, rtol=1e-10)


def test_canonical_state_is_not_the_state_of_c2d_of_f_g_h() -> None:
    """Convention 3: the discretized paper realization has another Φ (same G(z))."""
    f, g, h = PAPER.realization()
    other = control.c2d(control.ss(f, g, h, 0), 0.01, "zoh")
    assert not np.allclose(other.A, PAPER.zoh(10).Phi)


@pytest.mark.parametrize("ts_ms", [1, 10, 20])
def test_model_plant_samples_equal_the_zoh_transfer_function(ts_ms: int) -> None:
    """LinearPlant held for Ts gives the c2d response exactly; the encoder floors it."""
    model = PlantModel(6.0, 0.6, 30.0)
    rng = np.random.default_rng(1)
    u = rng.integers(-60, 60, size=200)
    plant = LinearPlant(model)
    true, read = [], []
    for value in u:
        true.append(plant.true_angle_deg)
        read.append(plant.angle_deg)
        for _ in range(ts_ms // 2):  # split the hold: exact at any split
            plant.advance(int(value), 2)
        plant.advance(int(value), ts_ms % 2)
    reference = control.forced_response(
        control.c2d(model.transfer_function(), ts_ms / 1000.0, "zoh"), U=u.astype(float)
    )
    assert_allclose(true, reference.outputs, rtol=1e-9, atol=1e-9)
    assert_allclose(read, np.floor(true))


def test_model_plant_dead_zone_and_saturation() -> None:
    """The dead zone removes d from |u|; power clamps at 100 unless disabled; 0 ms is a no-op."""
    model = PlantModel(8.34, 1.0, 40.0, deadzone=5.0)
    slow = LinearPlant(model)
    slow.advance(5, 1000)
    assert slow.true_angle_deg == 0.0
    clamped, free = LinearPlant(PAPER), LinearPlant(PAPER, power_max=None)
    clamped.advance(500, 1000)
    free.advance(500, 1000)
    assert clamped.power == 100
    assert free.true_angle_deg == pytest.approx(5 * clamped.true_angle_deg, rel=1e-12)
    angle = free.true_angle_deg
    free.advance(-7, 0)  # sets the power, moves nothing
    assert free.true_angle_deg == angle and free.power == -7
    with pytest.raises(ValueError, match="n_ms"):
        free.advance(1, -1)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"k": 0.0}, "k"),
        ({"k": float("nan")}, "k"),
        ({"zeta": -0.1}, "zeta"),
        ({"wn_rad_s": float("inf")}, "wn_rad_s"),
        ({"wn_rad_s": -1.0}, "wn_rad_s"),
        ({"deadzone": -1.0}, "deadzone"),
        ({"k": True}, "k"),
    ],
)
def test_bad_model_parameters_name_the_field(kwargs: dict[str, object], field: str) -> None:
    """Non-finite, non-positive or non-numeric parameters raise LabInputError(field)."""
    values: dict[str, object] = {"k": 8.34, "zeta": 1.0, "wn_rad_s": 40.0, **kwargs}
    with pytest.raises(LabInputError) as caught:
        PlantModel(**values)  # type: ignore[arg-type]
    assert caught.value.field == field


@pytest.mark.parametrize("ts_ms", [0, -10, 10.5, 2000, "10", True])
def test_bad_sample_period_is_refused(ts_ms: object) -> None:
    """ts_ms must be a whole number of milliseconds in 1..1000."""
    with pytest.raises(LabInputError) as caught:
        PAPER.zoh(ts_ms)  # type: ignore[arg-type]
    assert caught.value.field == "ts_ms"
    assert caught.value.status_code == 422
