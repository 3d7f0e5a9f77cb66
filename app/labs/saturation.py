"""Saturation made visible: how much of a prediction sits at the power limit, and the largest
reference step the linear design survives.

The station clips the command to ±``u_max`` (100). A design's figures (overshoot, rise,
settling, margins) describe the linear loop; once u is clipped the response is no longer the
designed one (the paper's 90° pulse asks Lab 3's feed-forward for kp·90 ≈ 583 units at the edge
and the measured overshoot drops from 12 % to 2–4 %). So every prediction reports

- ``share_at_limit``: the share of its samples with |u| ≥ u_max (for a continuous prediction,
  the samples where the linear u would be clipped on a station);
- ``largest_linear_step`` [°]: the largest reference step whose linear response keeps
  |u| < u_max: u_max / max|u| of the loop's unit step (discrete: the compiled controller on the
  zoh model, exactly; continuous: the response scaled, by linearity);
- ``reference_step`` [°]: the reference's largest jump between samples (from 0 before t = 0);

and a ``saturation`` warning when the reference steps beyond the largest linear step (the
designed response is hidden), or when more than ``SHARE_WARN`` of the samples sit at the
limit for another reason (a growing ramp error, an unstable loop's limit cycle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from app.labs.errors import LabWarning
from app.labs.plant import DiscretePlant
from app.labs.step_figures import MAX_SAMPLES, TIME_CONSTANTS, step_samples
from app.labs.validate import FloatArray
from hardware.control.spec import LtiController

SHARE_WARN = 0.05
MAX_HORIZON_S = 120.0


@dataclass(frozen=True)
class Saturation:
    """The saturation facts of one prediction (see the module docstring)."""

    u_max: float
    samples_at_limit: int
    share_at_limit: float
    largest_linear_step: float | None
    reference_step: float


def linear_closed_loop(
    controller: LtiController, plant: DiscretePlant
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, B, C) of r → y for ``controller`` on the zoh ``plant``, without rounding or
    saturation: state [x; x_c], u = C_c·x_c + D_r·r + D_y·y, x_c⁺ = A_c·x_c + B_r·r + B_y·y
    + E·u, y = H·x."""
    phi, gamma, h = plant.Phi, plant.Gamma, plant.H
    a_c, b_c, c_c, d_c, e_c = controller.A, controller.B, controller.C, controller.D, controller.E
    n, m = phi.shape[0], a_c.shape[0]
    d_r, d_y = d_c[:, :1], d_c[:, 1:]
    a = np.zeros((n + m, n + m))
    a[:n, :n] = phi + gamma @ d_y @ h
    a[:n, n:] = gamma @ c_c
    a[n:, :n] = (b_c[:, 1:] + e_c @ d_y) @ h
    a[n:, n:] = a_c + e_c @ c_c
    b = np.vstack([gamma @ d_r, b_c[:, :1] + e_c @ d_r])
    c = np.hstack([h, np.zeros((1, m))])
    return a, b, c


def unit_step_peak_u(controller: LtiController, plant: DiscretePlant) -> float | None:
    """max |u| of the linear loop's unit step (r = 1 from sample 0), until it has settled;
    None when the loop is not stable."""
    a, b, c = linear_closed_loop(controller, plant)
    radius = float(np.max(np.abs(np.linalg.eigvals(a)), initial=0.0))
    if radius >= 1.0:
        return None
    n_plant = plant.Phi.shape[0]
    d_y = controller.D[:, 1:]
    to_u = np.hstack([d_y @ c[:, :n_plant], controller.C])
    decay = -math.log(radius) / plant.ts_s if radius > 0.0 else math.inf
    horizon_s = min(TIME_CONSTANTS / decay, MAX_HORIZON_S)
    n = min(max(math.ceil(horizon_s / plant.ts_s) + 1, 4 * a.shape[0] + 10), MAX_SAMPLES)
    u = step_samples(a, b, to_u, float(controller.D[0, 0]), n)
    return float(np.max(np.abs(u)))


def largest_linear_step(
    controller: LtiController, plant: DiscretePlant, u_max: float
) -> float | None:
    """u_max / :func:`unit_step_peak_u` [°]; None when the loop is unstable or u never moves."""
    peak = unit_step_peak_u(controller, plant)
    if peak is None or peak <= 0.0 or not math.isfinite(peak):
        return None
    return u_max / peak


def reference_step(r: FloatArray) -> float:
    """The largest jump of the reference samples ``r``, from 0 before the first sample."""
    if r.size == 0:
        return 0.0
    return float(np.max(np.abs(np.diff(r, prepend=0.0))))


def measure(
    r: FloatArray, u: FloatArray | None, *, u_max: float, largest_step: float | None
) -> Saturation:
    """The facts of a prediction with reference ``r`` and command ``u`` (None: unknown)."""
    at_limit = 0 if u is None else int(np.count_nonzero(np.abs(u) >= u_max - 1e-9))
    share = at_limit / u.size if u is not None and u.size else 0.0
    return Saturation(float(u_max), at_limit, share, largest_step, reference_step(r))


def scaled_largest_step(r: FloatArray, u: FloatArray | None, u_max: float) -> float | None:
    """For a linear (unclipped) response: the largest step of this reference shape that keeps
    |u| < u_max, by linearity (the reference's step × u_max / max|u|)."""
    if u is None or u.size == 0:
        return None
    peak = float(np.max(np.abs(u)))
    step = reference_step(r)
    if peak <= 0.0 or step <= 0.0 or not math.isfinite(peak):
        return None
    return step * u_max / peak


def advice(found: Saturation) -> list[LabWarning]:
    """The ``saturation`` warning when clipping hides the designed response (see the module)."""
    if found.samples_at_limit == 0:
        return []
    share = f"{100.0 * found.share_at_limit:.3g} %"
    limit = f"±{found.u_max:g}"
    largest = found.largest_linear_step
    if largest is not None and found.reference_step > largest * (1.0 + 1e-9):
        message = (
            f"Saturation hides the designed response: the reference steps by "
            f"{found.reference_step:.4g}°, but the largest step that stays linear is "
            f"{largest:.3g}° (beyond it the controller asks for more than {limit} power units, "
            f"and the motor gets {limit}). {share} of the predicted samples are at the limit: "
            f"expect less overshoot and a slower rise than the design's figures. For the "
            f"designed response use a step of at most {math.floor(largest * 10) / 10:g}°."
        )
        return [LabWarning("saturation", message)]
    if found.share_at_limit >= SHARE_WARN:
        message = (
            f"{share} of the predicted samples are at the power limit {limit}: saturation, "
            "not the linear design, shapes this response (its figures and margins describe "
            "the loop without the limit)."
        )
        return [LabWarning("saturation", message)]
    return []
