"""The universal controller runtime (architecture §2), checked against hand-derived sequences."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from numpy.testing import assert_allclose

from hardware.control.references import Step
from hardware.control.runtime import (
    ControllerRuntime,
    round_half_away,
    samples_to_columns,
    saturate,
)
from hardware.control.spec import Limits, RunSpec, spec_from_dict
from hardware.station.messages import LOG_COLUMNS


def _spec(controller: dict[str, Any] | None = None, **overrides: Any) -> RunSpec:
    data: dict[str, Any] = {
        "ts_ms": 10,
        "duration_s": 1.0,
        "reference": {"kind": "step", "amplitude": 1.0},
    }
    if controller is not None:
        data["controller"] = controller
    data.update(overrides)
    return spec_from_dict(data)


@pytest.mark.parametrize(
    ("value", "expected"),
    [(0.0, 0), (0.49, 0), (0.5, 1), (1.5, 2), (2.5, 3), (-0.5, -1), (-2.5, -3), (-2.4, -2)],
)
def test_round_half_away_from_zero(value: float, expected: int) -> None:
    """Halves round away from zero, unlike Python's round-half-even."""
    assert round_half_away(value) == expected
    assert isinstance(round_half_away(value), int)


def test_saturate_clamps_to_u_max() -> None:
    """Commands beyond ±u_max are clamped, huge ones included."""
    assert [saturate(u, 50) for u in (49.5, 50.4, 1e300, -1e300, -50.6)] == [50, 50, 50, -50, -50]


def test_open_loop_applies_the_rounded_reference() -> None:
    """With D = [1, 0] and no state, u = round(r); the angle does not matter."""
    runtime = ControllerRuntime(_spec(reference={"kind": "step", "amplitude": -2.5}))
    sample = runtime.step(0.0, 123.0)
    assert (sample.t_s, sample.r, sample.y_deg, sample.u) == (0.0, -2.5, 123.0, -3)


def test_open_loop_respects_u_max() -> None:
    """The open-loop power is saturated to limits.u_max."""
    spec = _spec(reference={"kind": "step", "amplitude": 80}, limits={"u_max": 30})
    assert ControllerRuntime(spec).step(0.0, 0.0).u == 30


def test_proportional_law_acts_on_the_error() -> None:
    """D = [kp, −kp] gives u = kp·(r − y)."""
    runtime = ControllerRuntime(
        _spec({"D": [[2.0, -2.0]]}, reference={"kind": "step", "amplitude": 90})
    )
    assert [runtime.step(0.01 * k, y).u for k, y in enumerate((0.0, 60.0, 88.0, 95.0))] == [
        100,
        60,
        4,
        -10,
    ]


def test_discrete_integrator_accumulates_the_error() -> None:
    """x ← x + Ts·e, u = ki·x: u_k = round(ki·Ts·k) for a unit step and y = 0."""
    ts, ki = 0.01, 10.0
    ctl = {"A": [[1.0]], "B": [[ts, -ts]], "C": [[ki]], "D": [[0.0, 0.0]], "E": [[0.0]]}
    runtime = ControllerRuntime(_spec(ctl))
    us = [runtime.step(0.01 * k, 0.0).u for k in range(40)]
    assert us == [math.floor(ki * ts * k + 0.5) for k in range(40)]


def test_state_sees_the_saturated_u() -> None:
    """E feeds back the applied u: x_{k+1} = x_k + u_k with u_k = clamp(1 + x_k, ±10)."""
    ctl = {"A": [[1.0]], "B": [[0.0, 0.0]], "C": [[1.0]], "D": [[1.0, 0.0]], "E": [[1.0]]}
    runtime = ControllerRuntime(_spec(ctl, limits={"u_max": 10}))
    us = [runtime.step(0.01 * k, 0.0).u for k in range(6)]
    assert us == [1, 2, 4, 8, 10, 10]
    assert runtime.state == [35.0]  # 1 + 2 + 4 + 8 + 10 + 10; unsaturated it would be 63


def test_initial_state_x0_is_used() -> None:
    """The controller starts from x0."""
    ctl = {"A": [[0.5]], "B": [[0.0, 0.0]], "C": [[1.0]], "D": [[0.0, 0.0]], "x0": [40.0]}
    runtime = ControllerRuntime(_spec(ctl))
    assert [runtime.step(0.01 * k, 0.0).u for k in range(4)] == [40, 20, 10, 5]


def test_non_finite_command_stops_the_run_with_u_zero() -> None:
    """An overflowing (unstable) controller state stops the run with u = 0 and a reason."""
    ctl = {"A": [[1e200]], "B": [[0.0, 0.0]], "C": [[1.0]], "D": [[0.0, 0.0]], "x0": [1e200]}
    runtime = ControllerRuntime(_spec(ctl))
    assert runtime.step(0.0, 0.0).u == 100
    assert runtime.step(0.01, 0.0).u == 0
    assert runtime.done
    assert runtime.outcome == "stopped"
    assert runtime.reason is not None
    assert "finite" in runtime.reason


def test_angle_limit_stops_the_run() -> None:
    """|y| above max_angle_deg ends the run, outcome stopped, the last u = 0."""
    runtime = ControllerRuntime(_spec(limits={"max_angle_deg": 100.0}))
    assert runtime.step(0.0, -100.0).u == 1
    assert runtime.step(0.01, -101.0).u == 0
    assert runtime.outcome == "stopped"
    assert runtime.reason is not None
    assert "limit" in runtime.reason
    with pytest.raises(RuntimeError):
        runtime.step(0.02, 0.0)


def test_run_completes_after_n_samples() -> None:
    """A 1 s run at Ts = 10 ms completes after exactly 100 samples."""
    runtime = ControllerRuntime(_spec())
    for k in range(100):
        assert not runtime.done
        runtime.step(runtime.time_of(k), 0.0)
    assert runtime.outcome == "completed"
    assert runtime.reason is None
    assert runtime.time_of(99) == pytest.approx(0.99)


def test_duration_shorter_than_ts_fails_at_once() -> None:
    """A run that would log no sample fails with a reason instead of hanging."""
    runtime = ControllerRuntime(
        RunSpec(ts_ms=100, duration_s=0.01, reference=Step(1.0), limits=Limits())
    )
    assert runtime.done
    assert runtime.outcome == "failed"


def test_samples_to_columns_has_the_log_column_order() -> None:
    """The column array is (4, N) in the order t_s, r, y_deg, u."""
    runtime = ControllerRuntime(_spec({"D": [[1.0, -1.0]]}))
    for k in range(3):
        runtime.step(runtime.time_of(k), float(-k))
    columns = samples_to_columns(runtime.samples)
    assert LOG_COLUMNS == ("t_s", "r", "y_deg", "u")
    expected = np.array([[0.0, 0.01, 0.02], [1, 1, 1], [0, -1, -2], [1, 2, 3]], dtype=float)
    assert_allclose(columns, expected)
    assert samples_to_columns([]).shape == (4, 0)
