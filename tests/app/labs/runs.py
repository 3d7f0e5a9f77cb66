"""Synthetic Lab 1 runs: pulse-train inputs and the encoder readings of a model plant."""

from __future__ import annotations

import numpy as np

from app.labs.linear_plant import LinearPlant
from app.labs.plant import PlantModel
from app.labs.validate import FloatArray


def pulse_train(
    heights: tuple[float, ...], *, width_s: float, duration_s: float, ts_ms: int
) -> FloatArray:
    """Pulses of ``width_s`` every 2·``width_s``, cycling through ``heights`` [power units]."""
    n = round(duration_s * 1000 / ts_ms)
    t_ms = np.arange(n) * ts_ms
    width_ms = round(width_s * 1000)
    index = t_ms // (2 * width_ms)
    on = t_ms % (2 * width_ms) < width_ms
    return np.where(on, np.asarray(heights, dtype=float)[index % len(heights)], 0.0)


def true_angles(model: PlantModel, u: FloatArray, ts_ms: int) -> FloatArray:
    """θ [deg] at every sample of the open-loop run (u[n] held after sample n)."""
    plant = LinearPlant(model)
    angles = []
    for value in u:
        angles.append(plant.true_angle_deg)
        plant.advance(round(value), ts_ms)
    return np.array(angles)


def encoder(angles: FloatArray, *, noise_deg: float = 0.0, seed: int = 0) -> FloatArray:
    """Whole-degree readings (floor) of ``angles`` plus Gaussian noise of ``noise_deg``."""
    rng = np.random.default_rng(seed)
    return np.floor(angles + rng.normal(0.0, noise_deg, len(angles)))
