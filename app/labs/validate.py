"""Checks shared by the labs' entry points; each raises ``LabInputError`` naming the field."""

from __future__ import annotations

import math
from numbers import Integral, Real

import numpy as np
import numpy.typing as npt

from app.labs.errors import LabInputError
from hardware.control.spec import MAX_TS_MS

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]


def finite(field: str, value: object) -> float:
    """``value`` as a finite float; booleans and non-numbers are refused."""
    if isinstance(value, bool) or not isinstance(value, Real):
        raise LabInputError(field, "must be a number")
    number = float(value)
    if not math.isfinite(number):
        raise LabInputError(field, "must be a finite number")
    return number


def positive(field: str, value: object) -> float:
    """``value`` as a finite float greater than 0."""
    number = finite(field, value)
    if number <= 0.0:
        raise LabInputError(field, "must be greater than 0")
    return number


def non_negative(field: str, value: object) -> float:
    """``value`` as a finite float, at least 0."""
    number = finite(field, value)
    if number < 0.0:
        raise LabInputError(field, "must not be negative")
    return number


def ts_ms(value: object, field: str = "ts_ms") -> int:
    """A sample period in whole milliseconds, 1..``MAX_TS_MS`` (as run specs require)."""
    if isinstance(value, bool) or not isinstance(value, Integral):
        raise LabInputError(field, "must be a whole number of milliseconds")
    period = int(value)
    if not 1 <= period <= MAX_TS_MS:
        raise LabInputError(field, f"must be between 1 and {MAX_TS_MS} ms")
    return period


def series(field: str, values: object) -> FloatArray:
    """A 1-D array of finite floats."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise LabInputError(field, "must be a list of numbers") from err
    if array.ndim != 1:
        raise LabInputError(field, "must be a one-dimensional list of numbers")
    if not np.all(np.isfinite(array)):
        raise LabInputError(field, "must contain only finite numbers")
    return array


def floats(values: object) -> FloatArray:
    """``values`` as a float64 array (no checks: for results of numpy arithmetic)."""
    return np.asarray(values, dtype=np.float64)


def polymul(p: object, q: object) -> FloatArray:
    """Product of two real polynomials, highest power first."""
    return floats(np.polymul(floats(p), floats(q)))


def polyadd(p: object, q: object) -> FloatArray:
    """Sum of two real polynomials, highest power first."""
    return floats(np.polyadd(floats(p), floats(q)))
