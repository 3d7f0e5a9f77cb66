"""PC side of the runner's upload: a :class:`~hardware.control.spec.RunSpec` as the runner's
parameter tables, and the tables as checksummed parameter sets of mailbox messages.

Pure functions, no I/O; the constants, the number tokens and the checksum are
:mod:`hardware.nxt.runner.protocol`'s (PROTOCOL.md: "Parameter tables", and "Upload,
acknowledgement and retry").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine
from hardware.control.spec import FloatArray, RunSpec
from hardware.nxt.runner.protocol import (
    DEFAULT_WATCHDOG_MS,
    MAX_CHIRP_UHZ,
    MAX_INT,
    MAX_MESSAGE_CHARS,
    MAX_PULSE_US,
    MAX_SAMPLES,
    MAX_SETS,
    MAX_WATCHDOG_MS,
    MESSAGES_PER_SET,
    MIN_WATCHDOG_MS,
    PHASE_UNITS,
    ProtocolError,
    checksum,
    encode_float,
    float32,
    kind_code,
)

# ---------------------------------------------------------------- spec → tables


@dataclass(frozen=True)
class RunnerTables:
    """The runner's parameter tables: the used integers (12, or 20 for a chirp) and the used
    floats (float32 values)."""

    ints: tuple[int, ...]
    floats: tuple[float, ...]


def _first_on_ms(delay_s: float, last_ms: int) -> int:
    """Smallest whole ms ``t`` with ``t/1000 >= delay_s`` in float64 (the runtime's test),
    capped at ``last_ms`` (any later value behaves the same during the run)."""
    if delay_s * 1000.0 >= last_ms:
        return last_ms
    t = max(0, math.ceil(delay_s * 1000.0))
    while t > 0 and (t - 1) / 1000.0 >= delay_s:
        t -= 1
    while t / 1000.0 < delay_s:
        t += 1
    return min(t, last_ms)


def spec_tables(
    spec: RunSpec, *, port: int = 0, watchdog_ms: int = DEFAULT_WATCHDOG_MS
) -> RunnerTables:
    """Translate ``spec`` into the runner's tables; raises :class:`ProtocolError`.

    ``port``: motor output 0..2 (A..C). ``watchdog_ms``: heartbeat bound [ms].
    """
    n_samples = spec.n_samples
    if not 1 <= n_samples <= MAX_SAMPLES:
        raise ProtocolError(f"the runner logs 1..{MAX_SAMPLES} samples, the spec has {n_samples}")
    if not 0 <= port <= 2:
        raise ProtocolError("port must be 0, 1 or 2 (A, B, C)")
    if not MIN_WATCHDOG_MS <= watchdog_ms <= MAX_WATCHDOG_MS:
        raise ProtocolError(f"watchdog_ms must be {MIN_WATCHDOG_MS}..{MAX_WATCHDOG_MS}")
    ts = spec.ts_ms
    end_ms = n_samples * ts  # after the last sample instant
    ref = spec.reference
    d_ms = 0 if isinstance(ref, Sine) else _first_on_ms(ref.delay_s, end_ms)
    ref_ints, ref_floats = _reference_slots(ref, ts, d_ms, n_samples)
    limits = spec.limits
    max_angle = min(MAX_INT, math.floor(limits.max_angle_deg))
    ctl = spec.controller
    head = [ts, n_samples, limits.u_max, max_angle, ctl.order, watchdog_ms, port, kind_code(ref)]
    ints = (*head, d_ms, *ref_ints)
    matrices: list[FloatArray] = [ctl.D[0], ctl.C[0], ctl.A.reshape(-1), ctl.B.reshape(-1)]
    matrices += [ctl.E[:, 0], ctl.x0]
    values = [*ref_floats, *(float(v) for m in matrices for v in m)]
    return RunnerTables(ints, tuple(float32(v) for v in values))


def _reference_slots(
    ref: Reference, ts: int, d_ms: int, n_samples: int
) -> tuple[list[int], list[float]]:
    """Integer slots 9.. and float slots 0..2 of ``ref`` (PROTOCOL.md, parameter tables)."""
    if isinstance(ref, Sine):
        cycles = ref.freq_hz * ts / 1000.0
        p1 = round((ref.phase_rad / (2 * math.pi) % 1.0) * PHASE_UNITS) % PHASE_UNITS
        step = round((cycles - math.floor(cycles)) * PHASE_UNITS**2) % PHASE_UNITS**2
        return [p1, *divmod(step, PHASE_UNITS)], [ref.offset, ref.amplitude, 0.0]
    if isinstance(ref, Chirp):
        return _chirp_ints(ref, ts, d_ms, n_samples), [ref.offset, ref.amplitude, 0.0]
    if isinstance(ref, Ramp):
        at_on = ref.offset + ref.slope_per_s * (d_ms / 1000.0 - ref.delay_s)
        return [0, 0, 0], [ref.offset, at_on, ref.slope_per_s / 1000.0]
    on = ref.offset + ref.amplitude
    if isinstance(ref, Pulse):
        odd = 0.0 if ref.amplitude2 is None else ref.offset + ref.amplitude2
        return list(_pulse_ints(ref, d_ms, n_samples * ts)), [ref.offset, on, odd]
    return [0, 0, 0], [ref.offset, on, 0.0]


def _pulse_ints(ref: Pulse, d_ms: int, end_ms: int) -> tuple[int, int, int]:
    delay_us = round(ref.delay_s * 1e6)
    e_us = min(max(d_ms * 1000 - delay_us, 0), 999)
    period_us = round(ref.period_s * 1e6)
    width_us = round(ref.width_s * 1e6)
    if period_us > MAX_PULSE_US:
        # The phase never wraps during the run: any longer period behaves the same.
        if (end_ms - d_ms) * 1000 + e_us >= MAX_PULSE_US:
            raise ProtocolError("a pulse period above 1000 s needs a run shorter than 1000 s")
        width_us = min(width_us, MAX_PULSE_US)
        period_us = MAX_PULSE_US
    return e_us, max(width_us, 0), max(period_us, 1)


def _chirp_ints(ref: Chirp, ts: int, d_ms: int, n_samples: int) -> list[int]:
    """Slots 9..19 of a chirp: its parameters, then the runner's phase recursion.

    The phase φ(τ) = f0·τ + (f1 − f0)·τ²/(2·sweep) [cycles] at the sample instants from the
    first one at or after ``d_ms`` on is computed exactly (in rationals, from the spec's floats)
    and rounded to 2**-60 cycles: at that first sample, the step to the next sample, and the
    change of the step per sample (constant: φ is quadratic), each modulo one cycle.
    """
    delay_us = round(ref.delay_s * 1e6)
    k_on = -(-d_ms // ts)  # the first sample at or after d_ms
    exact = [
        min(max(d_ms * 1000 - delay_us, 0), 999),
        _sweep_end_ms(ref, ts, k_on, n_samples),
        max(1, round(ref.sweep_s * 1000.0)),  # ≤ 1e9: references.MAX_MAGNITUDE
        round(ref.f0_hz * 1e6),
        max(1, round(ref.f1_hz * 1e6)),
    ]
    if max(exact[3:]) > MAX_CHIRP_UHZ:
        raise ProtocolError("the runner takes chirp frequencies up to 2147 Hz")
    step = Fraction(ts, 1000)
    tau = k_on * step - Fraction(ref.delay_s)
    f0 = Fraction(ref.f0_hz)
    rate = (Fraction(ref.f1_hz) - f0) / (2 * Fraction(ref.sweep_s))  # [cycles/s²]
    phase = f0 * tau + rate * tau * tau
    phase_step = f0 * step + rate * (2 * tau * step + step * step)
    recursion = [phase, phase_step, 2 * rate * step * step]
    return exact + [slot for value in recursion for slot in _phase_slots(value)]


def _sweep_end_ms(ref: Chirp, ts: int, k_on: int, n_samples: int) -> int:
    """Time [ms] of the first sample from ``k_on`` on after the sweep (``Chirp.value``'s test
    τ > sweep_s on the runtime's sample times), ``n_samples·ts`` when there is none."""

    def after(k: int) -> bool:
        return k * ts / 1000 - ref.delay_s > ref.sweep_s

    k = min(n_samples, max(k_on, math.ceil((ref.delay_s + ref.sweep_s) * 1000.0 / ts)))
    while k > k_on and after(k - 1):
        k -= 1
    while k < n_samples and not after(k):
        k += 1
    return k * ts


def _phase_slots(cycles: Fraction) -> tuple[int, int]:
    """``cycles`` modulo 1 to the nearest 2**-60: (2**-30-cycle part, 2**-60-cycle part)."""
    units = round(cycles * PHASE_UNITS**2) % PHASE_UNITS**2
    return divmod(units, PHASE_UNITS)


# ---------------------------------------------------------------- tables → messages


@dataclass(frozen=True)
class ParameterSet:
    """One acknowledged unit: write messages, then the end message ``S<index>:<count> <sum>``."""

    index: int
    writes: tuple[str, ...]
    checksum: int

    @property
    def messages(self) -> list[str]:
        """The messages to send, in order (writes, then the end message)."""
        return [*self.writes, f"S{self.index}:{len(self.writes)} {self.checksum}"]


def _write_messages(table: str, tokens: Sequence[str]) -> list[str]:
    messages: list[str] = []
    offset = 0
    while offset < len(tokens):
        text = f"{table}{offset}:{tokens[offset]}"
        used = 1
        while offset + used < len(tokens):
            longer = f"{text} {tokens[offset + used]}"
            if len(longer) > MAX_MESSAGE_CHARS:
                break
            text = longer
            used += 1
        messages.append(text)
        offset += used
    return messages


def encode_tables(tables: RunnerTables) -> list[ParameterSet]:
    """Split the tables into parameter sets (integers first); each message ≤ 58 characters."""
    writes = _write_messages("I", [str(v) for v in tables.ints])
    writes += _write_messages("F", [encode_float(v) for v in tables.floats])
    groups = [writes[i : i + MESSAGES_PER_SET] for i in range(0, len(writes), MESSAGES_PER_SET)]
    if len(groups) > MAX_SETS:
        raise ProtocolError("too many parameter sets")
    # The first write of a set is marked in lower case: it restarts the brick's set checksum.
    groups = [[group[0].lower(), *group[1:]] for group in groups]
    return [ParameterSet(g, tuple(group), checksum(group)) for g, group in enumerate(groups)]


def parameter_sets(
    spec: RunSpec, *, port: int = 0, watchdog_ms: int = DEFAULT_WATCHDOG_MS
) -> list[ParameterSet]:
    """The parameter sets that upload ``spec`` (see :func:`spec_tables` for the options)."""
    return encode_tables(spec_tables(spec, port=port, watchdog_ms=watchdog_ms))


def go_message(n_sets: int) -> str:
    """The message that starts the run once sets 0..n_sets-1 are acknowledged."""
    return f"G{n_sets}"


def encode_spec(
    spec: RunSpec, *, port: int = 0, watchdog_ms: int = DEFAULT_WATCHDOG_MS
) -> list[str]:
    """Every message of an upload in order: each set's messages, then the go message.

    All go to :data:`PARAM_INBOX`. A driver sends one set, waits for its acknowledgement
    (re-sending the set on a NAK or a timeout), then the next, and the go message last.
    """
    sets = parameter_sets(spec, port=port, watchdog_ms=watchdog_ms)
    return [m for s in sets for m in s.messages] + [go_message(len(sets))]
