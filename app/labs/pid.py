"""Lab 2: the PID controller, continuous and discrete, in unity feedback with the motor model.

Continuous: C(s) = kp + ki/s + kd·N·s/(s + N), or the ideal kd·s when ``filter_rad_s`` is None.
Discrete: the same controller mapped with Tustin, s = (2/Ts)(z − 1)/(z + 1)::

    C(z) = kp + ki·(Ts/2)·(z + 1)/(z − 1) + kd·c·(z − 1)/(z − p),
    p = (2 − N·Ts)/(2 + N·Ts),   c = 2N/(2 + N·Ts)

A Tustin derivative without a filter has its pole at z = −1 and rings at Nyquist, so the
discrete derivative is always filtered; ``filter_rad_s`` None means N = 1/Ts (a filter time
constant of one sample; p = 1/3 at every Ts). N ≥ 2/Ts puts p ≤ 0 and is warned about.

The **plant** is discretized with the zero-order hold: a Tustin plant keeps kp_crit = 9.5923
at every Ts and hides the effect of sampling (``plant_method='tustin'`` exists to show that).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import control
import numpy as np

from app.labs import validate
from app.labs.errors import LabInputError, LabWarning
from app.labs.plant import PlantModel
from app.labs.validate import FloatArray, polyadd, polymul

PlantMethod = Literal["zoh", "tustin"]
Gain = Literal["kp", "ki", "kd"]
GAINS: tuple[Gain, ...] = ("kp", "ki", "kd")


@dataclass(frozen=True)
class PidGains:
    """kp [unit/deg], ki [unit/(deg·s)], kd [unit·s/deg] acting on e = r − y [deg], and the
    derivative filter N [rad/s] (None: ideal continuous derivative, N = 1/Ts when discrete)."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    filter_rad_s: float | None = None

    def __post_init__(self) -> None:
        """Validate: finite gains, a positive finite filter; raises ``LabInputError``."""
        for name in GAINS:
            object.__setattr__(self, name, validate.finite(name, getattr(self, name)))
        if self.filter_rad_s is not None:
            n = validate.positive("filter_rad_s", self.filter_rad_s)
            object.__setattr__(self, "filter_rad_s", n)

    def gain(self, name: Gain) -> float:
        """The gain called ``name``."""
        return float(getattr(self, name))


@dataclass(frozen=True)
class ControllerPolys:
    """C = (kp·parts['kp'] + ki·parts['ki'] + kd·parts['kd']) / den, polynomials in s or z."""

    den: FloatArray
    parts: dict[Gain, FloatArray]

    def numerator(self, gains: PidGains) -> FloatArray:
        """The numerator of C for ``gains``."""
        total = np.zeros(1)
        for name, part in self.parts.items():
            total = polyadd(total, gains.gain(name) * part)
        return total


def _product(factors: list[FloatArray]) -> FloatArray:
    out = np.ones(1)
    for factor in factors:
        out = polymul(out, factor)
    return out


def derivative_filter(gains: PidGains, ts_ms: int) -> float:
    """N [rad/s] used by the discrete derivative at ``ts_ms``: the given one or 1/Ts."""
    return gains.filter_rad_s if gains.filter_rad_s is not None else 1000.0 / ts_ms


def controller_polys(
    gains: PidGains, ts_ms: int | None = None, structure: tuple[Gain, ...] = ()
) -> ControllerPolys:
    """Polynomials of C(s) (``ts_ms`` None) or of the Tustin C(z). The integrator and the
    derivative are present when their gain is non-zero or their name is in ``structure``."""
    has_i = gains.ki != 0.0 or "ki" in structure
    has_d = gains.kd != 0.0 or "kd" in structure
    if ts_ms is None:
        n = gains.filter_rad_s
        i_factor, d_factor = np.array([1.0, 0.0]), None if n is None else np.array([1.0, n])
        i_part, d_gain, d_zero = np.ones(1), 1.0 if n is None else n, np.array([1.0, 0.0])
    else:
        period_ms = validate.ts_ms(ts_ms)
        ts_s, n = period_ms / 1000.0, derivative_filter(gains, period_ms)
        pole = (2.0 - n * ts_s) / (2.0 + n * ts_s)
        i_factor, d_factor = np.array([1.0, -1.0]), np.array([1.0, -pole])
        i_part, d_gain, d_zero = ts_s / 2 * np.array([1.0, 1.0]), 2 * n / (2 + n * ts_s), i_factor
    factors = {"i": i_factor if has_i else None, "d": d_factor if has_d else None}
    present = [f for f in factors.values() if f is not None]
    den = _product(present)
    parts: dict[Gain, FloatArray] = {"kp": den}
    if has_i:
        others = [f for key, f in factors.items() if key != "i" and f is not None]
        parts["ki"] = polymul(i_part, _product(others))
    if has_d:
        others = [f for key, f in factors.items() if key != "d" and f is not None]
        parts["kd"] = d_gain * polymul(d_zero, _product(others))
    return ControllerPolys(den, parts)


def controller_tf(gains: PidGains, ts_ms: int | None = None) -> control.TransferFunction:
    """C(s), or the Tustin C(z) with ``dt = Ts`` when ``ts_ms`` is given."""
    polys = controller_polys(gains, ts_ms)
    dt = 0 if ts_ms is None else ts_ms / 1000.0
    return control.tf(polys.numerator(gains), polys.den, dt)


def plant_polys(
    model: PlantModel, ts_ms: int | None = None, method: PlantMethod = "zoh"
) -> tuple[FloatArray, FloatArray]:
    """(num, den) of G(s), or of G(z) by ``method`` ('zoh', the default, or 'tustin')."""
    if ts_ms is None:
        return model.numerator, model.denominator
    if method == "zoh":
        discrete = model.zoh(ts_ms)
        return discrete.numerator, discrete.denominator
    if method == "tustin":
        g = control.c2d(model.transfer_function(), validate.ts_ms(ts_ms) / 1000.0, "tustin")
        return np.asarray(g.num[0][0], dtype=np.float64), np.asarray(g.den[0][0], np.float64)
    raise LabInputError("plant_method", "must be 'zoh' or 'tustin'")


def loop_polys(
    model: PlantModel,
    gains: PidGains,
    ts_ms: int | None = None,
    plant_method: PlantMethod = "zoh",
) -> tuple[FloatArray, FloatArray]:
    """(num, den) of the loop L = C·G."""
    num_g, den_g = plant_polys(model, ts_ms, plant_method)
    polys = controller_polys(gains, ts_ms)
    return polymul(polys.numerator(gains), num_g), polymul(polys.den, den_g)


def loop_tf(
    model: PlantModel,
    gains: PidGains,
    ts_ms: int | None = None,
    plant_method: PlantMethod = "zoh",
) -> control.TransferFunction:
    """L = C·G as a transfer function (``dt = Ts`` when discrete)."""
    num, den = loop_polys(model, gains, ts_ms, plant_method)
    return control.tf(num, den, 0 if ts_ms is None else ts_ms / 1000.0)


def closed_loop_tf(
    model: PlantModel,
    gains: PidGains,
    ts_ms: int | None = None,
    plant_method: PlantMethod = "zoh",
) -> control.TransferFunction:
    """T = L/(1 + L) from r to y, unity feedback."""
    num, den = loop_polys(model, gains, ts_ms, plant_method)
    return control.tf(num, polyadd(den, num), 0 if ts_ms is None else ts_ms / 1000.0)


def pid_advice(gains: PidGains, ts_ms: int) -> list[LabWarning]:
    """Warnings about the discrete PID at ``ts_ms``: a derivative filter that rings."""
    if gains.kd == 0.0:
        return []
    n = derivative_filter(gains, ts_ms)
    if n * ts_ms / 1000.0 < 2.0:
        return []
    pole = (2.0 - n * ts_ms / 1000.0) / (2.0 + n * ts_ms / 1000.0)
    return [
        LabWarning(
            "derivative_filter_rings",
            f"N = {n:g} rad/s ≥ 2/Ts puts the Tustin derivative's pole at z = {pole:.3g} ≤ 0: "
            f"the derivative will ring at Nyquist ({math.pi * 1000 / ts_ms:.0f} rad/s).",
        )
    ]
