"""Fast paths of :class:`~hardware.control.runtime.ControllerRuntime`: many samples per call.

``ControllerRuntime.run_loop`` hands every sample that neither ends nor stops the run to a
kernel specialised for the controller's order (0 to 3 states): the references of a whole chunk
of samples are tabulated first (``reference_tables.tabulate``), the coefficients and the state
sit in local variables, and each sample only appends its ``y`` and ``u`` to the log columns; no
``Sample`` object is built. The arithmetic is the runtime's expression for expression (the same
operands in the same order, so the same IEEE-754 doubles and the same ints), which
tests/hardware/test_sim_fastpath.py checks against ``ControllerRuntime.step``.

A kernel returns the measured angle [deg] of the first sample it did not take. It leaves a
sample whose |angle| exceeds the limit or whose command is not finite to ``step``, which then
stops the run with the reason; and it ends early when ``refs`` is emptied under it (that is how
``ControllerRuntime.stop``, called from ``respond``, ends it).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from hardware.control.spec import FloatArray, RunSpec

Respond = Callable[[int], float]
"""Hold the integer power ``u`` for one sample period; return the next measured angle [deg]."""


@dataclass(frozen=True, slots=True)
class Law:
    """A run's control law as Python floats (runtime.py): ``x ← A·x + B·[r, y] + E·u`` and
    ``u_cmd = C·x + D·[r, y]``; ``a`` is n rows of n, ``b`` n rows of 2, ``c`` and ``e`` n
    values, ``d_r``/``d_y`` the two entries of D; ``u_max`` [power units, int] and
    ``max_angle_deg`` [deg] are the run's limits."""

    a: list[list[float]]
    b: list[list[float]]
    c: list[float]
    e: list[float]
    d_r: float
    d_y: float
    u_max: int
    max_angle_deg: float

    @classmethod
    def from_spec(cls, spec: RunSpec) -> Law:
        """The law of ``spec`` (already validated)."""
        ctl = spec.controller
        d_r, d_y = (float(v) for v in ctl.D[0])
        return cls(
            ctl.A.tolist(),
            ctl.B.tolist(),
            ctl.C[0].tolist(),
            ctl.E[:, 0].tolist(),
            d_r,
            d_y,
            spec.limits.u_max,
            spec.limits.max_angle_deg,
        )

    @property
    def order(self) -> int:
        """Number of controller states ``n``."""
        return len(self.c)


Kernel = Callable[
    [Law, list[float], list[float], FloatArray, float, Respond, list[float], list[int]], float
]
"""``kernel(law, x, refs, table, y_deg, respond, log_y, log_u) -> next y_deg``: takes the
samples whose references are ``refs`` (a list, emptied to end the loop early; ``table``: the
same as an array), mutating the state ``x`` in place and appending to the log columns."""


def kernel_for(law: Law) -> Kernel | None:
    """The kernel for ``law``, or None when only ``step`` applies (order > 3, u_max ≤ 0)."""
    if not law.u_max > 0:  # the kernels' saturation relies on it
        return None
    if law.order == 0 and law.d_y == 0.0 and math.isfinite(law.max_angle_deg):
        return _open_loop
    return _KERNELS.get(law.order)


def _order0(
    law: Law,
    x: list[float],
    refs: list[float],
    table: FloatArray,
    y: float,
    respond: Respond,
    ys: list[float],
    us: list[int],
) -> float:
    """No state: ``u_cmd = d_r·r + d_y·y + 0.0``."""
    d_r, d_y = law.d_r, law.d_y
    top, bottom = float(law.u_max), -float(law.u_max)
    limit, floor, inf = law.max_angle_deg, math.floor, math.inf
    low = -limit
    log_y, log_u = ys.append, us.append
    for r in refs:
        if y > limit or y < low:
            break
        u_cmd = d_r * r + d_y * y + 0.0
        if u_cmd >= 0.0:
            if u_cmd > top:
                if u_cmd == inf:
                    break
                u_cmd = top
            u = floor(u_cmd)
            u = u + 1 if u_cmd - u >= 0.5 else u
        elif u_cmd < 0.0:
            if u_cmd < bottom:
                if u_cmd == -inf:
                    break
                u_cmd = bottom
            u = floor(-u_cmd)
            u = -u - 1 if -u_cmd - u >= 0.5 else -u
        else:
            break  # NaN
        log_y(y)
        log_u(u)
        y = respond(u)
    return y


def _order1(
    law: Law,
    x: list[float],
    refs: list[float],
    table: FloatArray,
    y: float,
    respond: Respond,
    ys: list[float],
    us: list[int],
) -> float:
    """One state, updated in place in ``x``."""
    d_r, d_y = law.d_r, law.d_y
    ((a00,),), ((b0r, b0y),), (c0,), (e0,) = law.a, law.b, law.c, law.e
    top, bottom = float(law.u_max), -float(law.u_max)
    limit, floor, inf = law.max_angle_deg, math.floor, math.inf
    low = -limit
    log_y, log_u = ys.append, us.append
    (x0,) = x
    try:
        for r in refs:
            if y > limit or y < low:
                break
            u_cmd = d_r * r + d_y * y + (0.0 + c0 * x0)
            if u_cmd >= 0.0:
                if u_cmd > top:
                    if u_cmd == inf:
                        break
                    u_cmd = top
                u = floor(u_cmd)
                u = u + 1 if u_cmd - u >= 0.5 else u
            elif u_cmd < 0.0:
                if u_cmd < bottom:
                    if u_cmd == -inf:
                        break
                    u_cmd = bottom
                u = floor(-u_cmd)
                u = -u - 1 if -u_cmd - u >= 0.5 else -u
            else:
                break  # NaN
            x0 = 0.0 + a00 * x0 + b0r * r + b0y * y + e0 * u
            log_y(y)
            log_u(u)
            y = respond(u)
    finally:
        x[:] = [x0]
    return y


def _order2(
    law: Law,
    x: list[float],
    refs: list[float],
    table: FloatArray,
    y: float,
    respond: Respond,
    ys: list[float],
    us: list[int],
) -> float:
    """Two states, updated in place in ``x``."""
    d_r, d_y = law.d_r, law.d_y
    (a00, a01), (a10, a11) = law.a
    (b0r, b0y), (b1r, b1y) = law.b
    (c0, c1), (e0, e1) = law.c, law.e
    top, bottom = float(law.u_max), -float(law.u_max)
    limit, floor, inf = law.max_angle_deg, math.floor, math.inf
    low = -limit
    log_y, log_u = ys.append, us.append
    x0, x1 = x
    try:
        for r in refs:
            if y > limit or y < low:
                break
            u_cmd = d_r * r + d_y * y + (0.0 + c0 * x0 + c1 * x1)
            if u_cmd >= 0.0:
                if u_cmd > top:
                    if u_cmd == inf:
                        break
                    u_cmd = top
                u = floor(u_cmd)
                u = u + 1 if u_cmd - u >= 0.5 else u
            elif u_cmd < 0.0:
                if u_cmd < bottom:
                    if u_cmd == -inf:
                        break
                    u_cmd = bottom
                u = floor(-u_cmd)
                u = -u - 1 if -u_cmd - u >= 0.5 else -u
            else:
                break  # NaN
            x0, x1 = (
                0.0 + a00 * x0 + a01 * x1 + b0r * r + b0y * y + e0 * u,
                0.0 + a10 * x0 + a11 * x1 + b1r * r + b1y * y + e1 * u,
            )
            log_y(y)
            log_u(u)
            y = respond(u)
    finally:
        x[:] = [x0, x1]
    return y


def _order3(
    law: Law,
    x: list[float],
    refs: list[float],
    table: FloatArray,
    y: float,
    respond: Respond,
    ys: list[float],
    us: list[int],
) -> float:
    """Three states (the Lab 3 designs), updated in place in ``x``."""
    d_r, d_y = law.d_r, law.d_y
    (a00, a01, a02), (a10, a11, a12), (a20, a21, a22) = law.a
    (b0r, b0y), (b1r, b1y), (b2r, b2y) = law.b
    (c0, c1, c2), (e0, e1, e2) = law.c, law.e
    top, bottom = float(law.u_max), -float(law.u_max)
    limit, floor, inf = law.max_angle_deg, math.floor, math.inf
    low = -limit
    log_y, log_u = ys.append, us.append
    x0, x1, x2 = x
    try:
        for r in refs:
            if y > limit or y < low:
                break
            u_cmd = d_r * r + d_y * y + (0.0 + c0 * x0 + c1 * x1 + c2 * x2)
            if u_cmd >= 0.0:
                if u_cmd > top:
                    if u_cmd == inf:
                        break
                    u_cmd = top
                u = floor(u_cmd)
                u = u + 1 if u_cmd - u >= 0.5 else u
            elif u_cmd < 0.0:
                if u_cmd < bottom:
                    if u_cmd == -inf:
                        break
                    u_cmd = bottom
                u = floor(-u_cmd)
                u = -u - 1 if -u_cmd - u >= 0.5 else -u
            else:
                break  # NaN
            x0, x1, x2 = (
                0.0 + a00 * x0 + a01 * x1 + a02 * x2 + b0r * r + b0y * y + e0 * u,
                0.0 + a10 * x0 + a11 * x1 + a12 * x2 + b1r * r + b1y * y + e1 * u,
                0.0 + a20 * x0 + a21 * x1 + a22 * x2 + b2r * r + b2y * y + e2 * u,
            )
            log_y(y)
            log_u(u)
            y = respond(u)
    finally:
        x[:] = [x0, x1, x2]
    return y


def _open_loop(
    law: Law,
    x: list[float],
    refs: list[float],
    table: FloatArray,
    y: float,
    respond: Respond,
    ys: list[float],
    us: list[int],
) -> float:
    """Open loop (no state, ``d_y = 0``): ``d_y·y`` is ±0.0 for a finite y, so ``u_cmd`` is
    ``d_r·r + 0.0`` exactly and the powers of the chunk are computed at once. A finite limit
    makes ``low <= y <= limit`` false for ±inf and NaN, where ``step`` would stop."""
    limit = law.max_angle_deg
    low, log_y, start = -limit, ys.append, len(ys)
    powers = _saturated(law.d_r * table[: len(refs)] + 0.0, law.u_max)
    try:
        for u in powers:
            if not (refs and low <= y <= limit):  # refs: emptied by stop()
                break
            log_y(y)
            y = respond(u)
    finally:
        us.extend(powers[: len(ys) - start])
    return y


def _saturated(u_cmd: FloatArray, u_max: float) -> list[int]:
    """``saturate(c, u_max)`` (runtime.py) of each command ``c`` up to the first non-finite
    one, as array operations on the same doubles (u_max > 0)."""
    finite = np.isfinite(u_cmd)
    if not finite.all():
        u_cmd = u_cmd[: int(np.argmin(finite))]
    top = float(u_max)
    clamped = np.where(u_cmd > top, top, np.where(u_cmd < -top, -top, u_cmd))
    magnitude = np.abs(clamped)
    whole = np.floor(magnitude)
    whole = np.where(magnitude - whole >= 0.5, whole + 1.0, whole)
    powers: list[int] = np.where(clamped >= 0.0, whole, -whole).astype(np.int64).tolist()
    return powers


_KERNELS: dict[int, Kernel] = {0: _order0, 1: _order1, 2: _order2, 3: _order3}
