"""Numbers and arrays in the JSON-safe forms of :mod:`app.labs.schemas`.

JSON cannot carry NaN or infinity: scalars that are not finite become ``None``, complex
numbers become ``[re, im]`` pairs, long series are decimated to at most ``MAX_POINTS``.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from typing import Literal, ParamSpec, TypeVar

import numpy as np

from app.labs.analysis import Margins
from app.labs.continuous import ContinuousResponse
from app.labs.errors import LabInputError, LabWarning
from app.labs.saturation import Saturation, advice, measure, scaled_largest_step
from app.labs.schemas import MarginsOut, Pair, PredictionOut, SaturationOut, WarningOut
from app.labs.validate import FloatArray
from hardware.control.runtime import RunResult

P = ParamSpec("P")
R = TypeVar("R")
MAX_POINTS = 2000
PredictionKind = Literal["linear", "faithful", "continuous"]
SMALL_GAIN_MARGIN = 1.5


def num(value: object) -> float | None:
    """``value`` as a finite float, or None (NaN, ±inf, None)."""
    if value is None:
        return None
    number = float(value)  # type: ignore[arg-type]
    return number if math.isfinite(number) else None


def pair(value: complex) -> Pair:
    """``[re, im]``, each part None when not finite."""
    z = complex(value)
    return [num(z.real), num(z.imag)]


def pole_text(value: complex, sig: int = 4) -> str:
    """A pole for people: "-5.183", or "-1.2 ± 3.4j" for one of a conjugate pair (never
    Python's "-5.183+0j"); "-inf" for the s-plane image of a deadbeat pole (z = 0)."""
    z = complex(value)
    if not math.isfinite(z.real):
        return "-inf (z = 0: deadbeat)"
    if abs(z.imag) <= 1e-12 * max(1.0, abs(z.real)):
        return f"{z.real:.{sig}g}"
    return f"{z.real:.{sig}g} ± {abs(z.imag):.{sig}g}j"


def pairs(values: Iterable[complex]) -> list[Pair]:
    """Complex numbers as pairs, in order."""
    return [pair(v) for v in np.asarray(list(values), dtype=np.complex128).ravel()]


def values(array: object) -> list[float | None]:
    """A 1-D array as floats, None where not finite."""
    return [num(v) for v in np.asarray(array, dtype=np.float64).ravel()]


def matrix(array: object, field: str) -> list[list[float]]:
    """A 2-D array as rows; ``LabInputError`` on ``field`` if any entry is not finite (the
    design is numerically degenerate)."""
    data = np.atleast_2d(np.asarray(array, dtype=np.float64))
    if not np.all(np.isfinite(data)):
        raise LabInputError(field, "gives a design with non-finite numbers (degenerate)")
    return [[float(v) for v in row] for row in data]


def vector(array: object, field: str) -> list[float]:
    """A 1-D array as floats; ``LabInputError`` on ``field`` if any entry is not finite."""
    return matrix(np.asarray(array, dtype=np.float64).ravel(), field)[0]


def warnings_out(found: Iterable[LabWarning]) -> list[WarningOut]:
    """Warnings in order, each (code, message) once."""
    seen: dict[tuple[str, str], WarningOut] = {}
    for w in found:
        seen.setdefault((w.code, w.message), WarningOut(code=w.code, message=w.message))
    return list(seen.values())


def quiet(function: Callable[P, R]) -> Callable[P, R]:
    """Run ``function`` with numpy's floating-point warnings off (context-local): a diverging
    or deadbeat design produces inf and NaN on purpose, and they never reach a response."""

    @functools.wraps(function)
    def wrapper(*args: P.args, **kwargs: P.kwargs) -> R:
        with np.errstate(all="ignore"):
            return function(*args, **kwargs)

    return wrapper


def guarded_margins(compute: Callable[[], Margins]) -> tuple[MarginsOut, list[LabWarning]]:
    """:func:`margins_out` of ``compute()``, or all null with a warning when the numerics fail
    (python-control raises for some degenerate loops)."""
    try:
        found = compute()
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError) as err:
        return _no_margins(), [
            LabWarning("margins_not_computed", f"No margins for this loop: {err}.")
        ]
    return margins_out(found)


def _no_margins() -> MarginsOut:
    return MarginsOut(
        gain_margin=None,
        gain_margin_db=None,
        gm_omega_rad_s=None,
        phase_margin_deg=None,
        pm_omega_rad_s=None,
    )


def _lower_gain_margin(margins: Margins) -> list[LabWarning]:
    """A warning when the loop also goes unstable if its gain shrinks (conditionally stable)."""
    lower = num(margins.lower_gain_margin)
    if lower is None:
        return []
    message = (
        f"The loop is conditionally stable: it also becomes unstable if its gain drops by a "
        f"factor of {1.0 / lower:.3g} (the phase crosses −180° at "
        f"{margins.lower_gm_omega_rad_s:.4g} rad/s where |L| = {1.0 / lower:.3g})."
    )
    return [LabWarning("lower_gain_margin", message)]


UNSTABLE_LOOP = "Margins describe a stable loop; this one is unstable: no margins (null)."


def margins_out(margins: Margins) -> tuple[MarginsOut, list[LabWarning]]:
    """The margins with ``None`` for an infinite or absent one, and a warning saying so; all
    ``None`` with the ``margins_unstable_loop`` warning when the closed loop is unstable."""
    if not margins.stable:
        return _no_margins(), [LabWarning("margins_unstable_loop", UNSTABLE_LOOP)]
    gm, pm = num(margins.gain_margin), num(margins.phase_margin_deg)
    notes = _lower_gain_margin(margins)
    if gm is None:
        notes.append(
            LabWarning(
                "gain_margin_infinite",
                "The loop's phase never crosses −180°: the gain margin is infinite (null).",
            )
        )
    if gm is not None and 1.0 < gm < SMALL_GAIN_MARGIN:
        notes.append(
            LabWarning(
                "small_gain_margin",
                f"The gain margin is only {gm:.3g}: the loop rings, and modelling errors or the "
                "encoder's 1° steps can make it oscillate or limit-cycle.",
            )
        )
    if pm is None:
        notes.append(
            LabWarning(
                "phase_margin_undefined",
                "|L| never crosses 1: there is no phase margin (null).",
            )
        )
    out = MarginsOut(
        gain_margin=gm,
        gain_margin_db=num(20.0 * math.log10(gm)) if gm is not None and gm > 0 else None,
        gm_omega_rad_s=num(margins.gm_omega_rad_s) if gm is not None else None,
        phase_margin_deg=pm,
        pm_omega_rad_s=num(margins.pm_omega_rad_s) if pm is not None else None,
    )
    return out, notes


def _series(columns: list[FloatArray | None]) -> tuple[list[list[float] | None], int, int, int]:
    """(decimated columns, samples kept: all up to the first non-finite one, stride, all)."""
    present = [c for c in columns if c is not None]
    n = len(present[0]) if present else 0
    finite = np.ones(n, dtype=bool)
    for column in present:
        finite &= np.isfinite(column)
    stop = n if bool(np.all(finite)) else int(np.argmin(finite))
    stride = max(1, math.ceil(stop / MAX_POINTS))
    out = [None if c is None else [float(v) for v in c[:stop:stride]] for c in columns]
    return out, stop, stride, n


def _prediction(
    columns: list[FloatArray | None],
    *,
    model: PredictionKind,
    seed: int | None,
    outcome: str,
    reason: str | None,
    saturation: Saturation | None,
) -> PredictionOut:
    (t, r, y, u), stop, stride, n = _series(columns)
    if stop < n:
        outcome, reason = "stopped", "the response is no longer finite (it diverges)"
    return PredictionOut(
        model=model,
        seed=seed,
        outcome=outcome,
        reason=reason,
        t_s=t or [],
        r=r or [],
        y_deg=y or [],
        u=u,
        n_samples=stop,
        stride=stride,
        saturation=None if saturation is None else saturation_out(saturation),
    )


def saturation_out(found: Saturation) -> SaturationOut:
    """The saturation facts as the API shows them (a non-finite step is null)."""
    return SaturationOut(
        u_max=found.u_max,
        samples_at_limit=found.samples_at_limit,
        share_at_limit=found.share_at_limit,
        largest_linear_step=num(found.largest_linear_step),
        reference_step=found.reference_step,
    )


def prediction(
    result: RunResult,
    *,
    model: PredictionKind,
    seed: int | None,
    saturation: Saturation | None = None,
) -> PredictionOut:
    """A simulated run's columns ``t_s, r, y_deg, u`` as a prediction."""
    cols = result.columns
    return _prediction(
        [cols[0], cols[1], cols[2], cols[3]],
        model=model,
        seed=seed,
        outcome=result.outcome,
        reason=result.reason,
        saturation=saturation,
    )


def saturation_advice(out: PredictionOut) -> list[LabWarning]:
    """The ``saturation`` warning of a prediction already built (e.g. a continuous one)."""
    if out.saturation is None:
        return []
    return advice(Saturation(**out.saturation.model_dump()))


def continuous_saturation(response: ContinuousResponse, u_max: float) -> Saturation:
    """Where the continuous loop's linear u would be clipped at ``u_max``, and the largest step
    of its reference that stays linear (by linearity)."""
    finite = response.u is None or bool(np.all(np.isfinite(response.u)))
    largest = scaled_largest_step(response.r, response.u, u_max) if finite else None
    return measure(response.r, response.u, u_max=u_max, largest_step=largest)


def continuous_prediction(response: ContinuousResponse, *, u_max: float) -> PredictionOut:
    """A continuous-time response as a prediction (``model`` ``continuous``)."""
    return _prediction(
        [response.t_s, response.r, response.y_deg, response.u],
        model="continuous",
        seed=None,
        outcome=response.outcome,
        reason=response.reason,
        saturation=continuous_saturation(response, u_max),
    )
