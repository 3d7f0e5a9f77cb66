"""PC side of the on-brick runner's mailbox protocol (see PROTOCOL.md next to this module).

Pure functions, no I/O. The runner (``runner.nxc``) executes a
:class:`~hardware.control.spec.RunSpec` on the brick; this module holds the protocol's constants
and turns the spec into the runner's two parameter tables (12 integers, up to 109 IEEE
single-precision floats), split into ≤ 58-character ASCII messages grouped in checksummed
parameter sets. :mod:`hardware.nxt.runner.replies` decodes what the runner sends back
(acknowledgements, status, live sample batches, and the log file); :mod:`hardware.nxt.runner.build`
compiles the runner with ``nbc``.

Numbers: every float travels as the exact float32 value nearest to the spec's float64, written
``m`` or ``mpE`` (the integer ``m`` times 2**E, |m| < 2**24), which the brick rebuilds exactly
by multiplying ``float(m)`` by 2 or 0.5 |E| times. The only representation error is the float32
rounding: relative error ≤ 2**-24 (about 6e-8); magnitudes below 2**-126 are sent as 0.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from fractions import Fraction
from importlib import resources

import numpy as np

from hardware.control.references import Chirp, Pulse, Ramp, Reference, Sine
from hardware.control.spec import FloatArray, RunSpec

RUNNER_VERSION = 1
"""Version of runner.nxc's protocol; it is in the program's file name and every status message."""
RUNNER_PREFIX = "nxr"
"""Every runner file on a brick starts with this; others of ours are stale and may be deleted."""


def source_digest(source: bytes) -> str:
    """The first 6 hex digits of the SHA-256 of the runner's source."""
    return hashlib.sha256(source).hexdigest()[:6]


def runner_filename(source: bytes) -> str:
    """The 15.3 name of the runner compiled from ``source``: ``nxr<version>_<digest>.rxe``."""
    return f"{RUNNER_PREFIX}{RUNNER_VERSION}_{source_digest(source)}.rxe"


RUNNER_FILENAME = runner_filename(
    resources.files("hardware.nxt.runner").joinpath("runner.nxc").read_bytes()
)
"""Name of the compiled runner on the brick. It changes with the protocol version and with any
change to runner.nxc, so a FINDFIRST tells whether the brick has exactly this runner."""
LOG_FILENAME = "nxtlab.log"
"""The runner's log file on the brick, rewritten by every run."""

MAX_MESSAGE_CHARS = 58
PARAM_INBOX = 0
"""LCP inbox for parameter writes, set ends and the go message."""
CONTROL_INBOX = 1
"""LCP inbox for heartbeat, query and abort."""
STATUS_OUTBOX = 10
"""LCP remote inbox (MESSAGEREAD) of acknowledgements and status messages."""
LIVE_OUTBOX = 11
"""LCP remote inbox (MESSAGEREAD) of live sample batches."""

HEARTBEAT = "H"
QUERY = "Q"
ABORT = "X"
HEARTBEAT_PERIOD_MS = 250
"""How often the PC sends HEARTBEAT during a run [ms]."""
DEFAULT_WATCHDOG_MS = 2000
"""Default watchdog bound [ms]: no heartbeat for longer stops the motor (reason WATCHDOG)."""
MIN_WATCHDOG_MS = 100
MAX_WATCHDOG_MS = 60_000

N_INT = 20
"""Slots of the integer table on the brick. Only a chirp uses slots 12..19: the tables of the
other kinds have the first ``N_INT_BASIC``, as before the chirp existed."""
N_INT_BASIC = 12
N_FLT = 109
MAX_SAMPLES = 20_000
"""Most samples one run may log (the log file is 10 bytes per sample)."""
MESSAGES_PER_SET = 4
"""Write messages per parameter set: with its end message a set fits the 5-deep inbox."""
MAX_SETS = 31
MAX_INT = 2**31 - 1
MAX_PULSE_US = 999_999_999
PHASE_UNITS = 2**30
"""Sine and chirp phase: one cycle is 2**30 units, with 30 more bits below that (2**-60
cycles) in a second slot."""
MAX_CHIRP_UHZ = MAX_INT
"""Highest chirp frequency the table holds [µHz], about 2147 Hz: far above the Nyquist frequency
of the shortest Ts (500 Hz at 1 ms)."""
LOG_RECORD_BYTES = 10
LOG_MARK = 127

KIND_CODES = {"step": 0, "pulse": 1, "ramp": 2, "sine": 3, "chirp": 4}
KIND_PULSE2 = 5
"""Kind code of a pulse train with two heights (``Pulse.amplitude2`` set)."""

# integer table slots (runner.nxc I_*)
I_TS, I_N, I_UMAX, I_MAXANG, I_ORDER, I_HB, I_PORT, I_KIND, I_DMS, I_P1, I_P2, I_P3 = range(12)
# chirp only: f0, f1 [µHz]; phase, phase step and its change per sample (2 slots each)
I_F0, I_F1, I_PH, I_PH_LO, I_DPH, I_DPH_LO, I_DDPH, I_DDPH_LO = range(12, 20)


def kind_code(reference: Reference) -> int:
    """The reference kind code of table slot ``I_KIND``."""
    if isinstance(reference, Pulse) and reference.amplitude2 is not None:
        return KIND_PULSE2
    return KIND_CODES[reference.kind]


class ProtocolError(ValueError):
    """A spec the runner cannot represent, or a malformed message or log; says why."""


class State(IntEnum):
    """Runner state in a status message."""

    IDLE = 0
    RUNNING = 1
    DONE = 2


class Reason(IntEnum):
    """Why a run ended (status messages and the log trailer)."""

    NONE = 0
    COMPLETED = 1
    MAX_ANGLE = 2
    NONFINITE = 3
    WATCHDOG = 4
    ABORTED = 5
    BAD_SPEC = 6
    LOG_FILE = 7


# ---------------------------------------------------------------- numbers


def float32(value: float) -> float:
    """The value the brick stores for ``value``: nearest float32, subnormals flushed to 0."""
    with np.errstate(over="ignore"):
        f = float(np.float32(value))
    if math.isfinite(value) and not math.isfinite(f):
        raise ProtocolError(f"{value!r} is outside the runner's float32 range")
    if not math.isfinite(f):
        raise ProtocolError(f"{value!r} is not a finite number")
    return 0.0 if abs(f) < 2.0**-126 else f


def encode_float(value: float) -> str:
    """Token for ``value``: ``m`` or ``mpE`` with odd ``m``, |m| < 2**24, exact for float32."""
    f = float32(value)
    if f == 0.0:
        return "0"
    mantissa, exponent = math.frexp(f)
    m = int(mantissa * 2**24)
    e = exponent - 24
    while m % 2 == 0:
        m //= 2
        e += 1
    return str(m) if e == 0 else f"{m}p{e}"


def decode_float(token: str) -> float:
    """Strict inverse of :func:`encode_float`; raises :class:`ProtocolError`."""
    mantissa, sep, exponent = token.partition("p")
    m = decode_int(mantissa, "mantissa")
    e = decode_int(exponent, "exponent") if sep else 0
    if abs(m) >= 2**24 or not -149 <= e <= 127:
        raise ProtocolError(f"number token {token!r} is out of range")
    return math.ldexp(float(m), e)


def decode_int(text: str, what: str) -> int:
    """A strict decimal 32-bit integer; raises :class:`ProtocolError` naming ``what``."""
    digits = text[1:] if text.startswith("-") else text
    if not digits or not digits.isascii() or not digits.isdigit():
        raise ProtocolError(f"{what} {text!r} is not a decimal integer")
    value = int(text)
    if not -MAX_INT - 1 <= value <= MAX_INT:
        raise ProtocolError(f"{what} {text!r} does not fit 32 bits")
    return value


def checksum(messages: Sequence[str]) -> int:
    """Checksum of a parameter set: Fletcher-16 (mod 255) over each message's ASCII codes,
    each message followed by a separator code 10; returns ``s2·256 + s1`` (0..65279)."""
    s1 = s2 = 0
    for message in messages:
        for code in [*message.encode("ascii"), 10]:
            s1 = (s1 + code) % 255
            s2 = (s2 + s1) % 255
    return s2 * 256 + s1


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
