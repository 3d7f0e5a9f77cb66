"""PC side of the on-brick runner's mailbox protocol (see PROTOCOL.md next to this module).

Pure functions, no I/O. The runner (``runner.nxc``) executes a
:class:`~hardware.control.spec.RunSpec` on the brick; this module holds the protocol's constants
holds the protocol's constants, states and reasons, and its number and checksum encodings.
:mod:`hardware.nxt.runner.upload` turns the spec into the runner's two parameter tables (12
integers, up to 109 IEEE single-precision floats), split into ≤ 58-character ASCII messages grouped
in checksummed parameter sets; :mod:`hardware.nxt.runner.replies` decodes what the runner sends
back (acknowledgements, status, live sample batches, and the log file);
:mod:`hardware.nxt.runner.build` compiles the runner with ``nbc``.

Numbers: every float travels as the exact float32 value nearest to the spec's float64, written
``m`` or ``mpE`` (the integer ``m`` times 2**E, |m| < 2**24), which the brick rebuilds exactly
by multiplying ``float(m)`` by 2 or 0.5 |E| times. The only representation error is the float32
rounding: relative error ≤ 2**-24 (about 6e-8); magnitudes below 2**-126 are sent as 0.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Sequence
from enum import IntEnum
from importlib import resources

import numpy as np

from hardware.control.references import Pulse, Reference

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
