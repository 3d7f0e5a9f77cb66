"""PC side of the on-brick runner's mailbox protocol (see PROTOCOL.md next to this module).

Pure functions, no I/O except :func:`build_runner`, which runs the ``nbc`` compiler. The runner
(``runner.nxc``) executes a :class:`~hardware.control.spec.RunSpec` on the brick; this module turns
the spec into the runner's two parameter tables (12 integers, up to 109 IEEE single-precision
floats), splits them into ≤ 58-character ASCII messages grouped in checksummed parameter sets, and
decodes what the runner sends back: acknowledgements, status, live sample batches, and the log
file.

Numbers: every float travels as the exact float32 value nearest to the spec's float64, written
``m`` or ``mpE`` (the integer ``m`` times 2**E, |m| < 2**24), which the brick rebuilds exactly
by multiplying ``float(m)`` by 2 or 0.5 |E| times. The only representation error is the float32
rounding: relative error ≤ 2**-24 (about 6e-8); magnitudes below 2**-126 are sent as 0.
"""

from __future__ import annotations

import math
import shutil
import struct
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from pathlib import Path

import numpy as np

from hardware.control.references import Pulse, Ramp, Sine
from hardware.control.spec import FloatArray, RunSpec

RUNNER_VERSION = 1
"""Version of runner.nxc; it is in the program's file name and in every status message."""
RUNNER_FILENAME = f"nxtlab_r{RUNNER_VERSION}.rxe"
"""Name of the compiled runner on the brick (15.3 name): a new version gets a new name."""
LOG_FILENAME = "nxtlab.log"
"""The runner's log file on the brick, rewritten by every run."""
SOURCE_PATH = Path(__file__).with_name("runner.nxc")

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

N_INT = 12
N_FLT = 109
MAX_SAMPLES = 20_000
"""Most samples one run may log (the log file is 10 bytes per sample)."""
MESSAGES_PER_SET = 4
"""Write messages per parameter set: with its end message a set fits the 5-deep inbox."""
MAX_SETS = 31
MAX_INT = 2**31 - 1
MAX_PULSE_US = 999_999_999
PHASE_UNITS = 2**30
"""Sine phase: one cycle is 2**30 units; the per-sample step also has 30 bits below that."""
LOG_RECORD_BYTES = 10
LOG_MARK = 127

KIND_CODES = {"step": 0, "pulse": 1, "ramp": 2, "sine": 3}

# integer table slots (runner.nxc I_*)
I_TS, I_N, I_UMAX, I_MAXANG, I_ORDER, I_HB, I_PORT, I_KIND, I_DMS, I_P1, I_P2, I_P3 = range(12)


class ProtocolError(ValueError):
    """A spec the runner cannot represent, or a malformed message or log; says why."""


class RunnerBuildError(RuntimeError):
    """The runner could not be compiled (nbc missing or a compile error)."""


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
    m = _decode_int(mantissa, "mantissa")
    e = _decode_int(exponent, "exponent") if sep else 0
    if abs(m) >= 2**24 or not -149 <= e <= 127:
        raise ProtocolError(f"number token {token!r} is out of range")
    return math.ldexp(float(m), e)


def _decode_int(text: str, what: str) -> int:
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
    """The runner's parameter tables: 12 integers and the used floats (float32 values)."""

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
    d_ms = p1 = p2 = p3 = 0
    if isinstance(ref, Sine):
        cycles = ref.freq_hz * ts / 1000.0
        p1 = round((ref.phase_rad / (2 * math.pi) % 1.0) * PHASE_UNITS) % PHASE_UNITS
        step = round((cycles - math.floor(cycles)) * PHASE_UNITS**2) % PHASE_UNITS**2
        p2, p3 = divmod(step, PHASE_UNITS)
        ref_floats = [ref.offset, ref.amplitude, 0.0]
    else:
        d_ms = _first_on_ms(ref.delay_s, end_ms)
        if isinstance(ref, Ramp):
            at_on = ref.offset + ref.slope_per_s * (d_ms / 1000.0 - ref.delay_s)
            ref_floats = [ref.offset, at_on, ref.slope_per_s / 1000.0]
        else:
            ref_floats = [ref.offset, ref.offset + ref.amplitude, 0.0]
        if isinstance(ref, Pulse):
            p1, p2, p3 = _pulse_ints(ref, d_ms, end_ms)
    kind = KIND_CODES[ref.kind]
    limits = spec.limits
    max_angle = min(MAX_INT, math.floor(limits.max_angle_deg))
    ctl = spec.controller
    head = [ts, n_samples, limits.u_max, max_angle, ctl.order, watchdog_ms, port, kind]
    ints = (*head, d_ms, p1, p2, p3)
    matrices: list[FloatArray] = [ctl.D[0], ctl.C[0], ctl.A.reshape(-1), ctl.B.reshape(-1)]
    matrices += [ctl.E[:, 0], ctl.x0]
    values = [*ref_floats, *(float(v) for m in matrices for v in m)]
    return RunnerTables(ints, tuple(float32(v) for v in values))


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


# ---------------------------------------------------------------- replies


@dataclass(frozen=True)
class Ack:
    """Reply to a set end: ``ok`` (``A<g>:<sum>``) or not (``N<g>:<count> <sum>``)."""

    set_index: int
    checksum: int
    ok: bool
    count: int | None = None


@dataclass(frozen=True)
class Status:
    """``V<version>:<state> <reason> <samples> <max_late_ms>``."""

    version: int
    state: State
    reason: Reason
    samples: int
    max_late_ms: int


@dataclass(frozen=True)
class Batch:
    """Live samples ``B<first>:<y>,<u> ...``: angles [deg] and powers from sample ``first``."""

    first_index: int
    y_deg: tuple[int, ...]
    u: tuple[int, ...]


def _split(message: str, tag: str) -> tuple[int, str]:
    if len(message) > MAX_MESSAGE_CHARS:
        raise ProtocolError(f"message longer than {MAX_MESSAGE_CHARS} characters")
    if not message.startswith(tag):
        raise ProtocolError(f"expected a {tag!r} message, got {message[:8]!r}")
    head, sep, body = message[1:].partition(":")
    if not sep:
        raise ProtocolError(f"{message[:12]!r}: missing ':'")
    number = _decode_int(head, "index")
    if number < 0:
        raise ProtocolError(f"{message[:12]!r}: negative index")
    return number, body


def _ints(body: str, count: int, what: str) -> list[int]:
    parts = body.split(" ")
    if len(parts) != count:
        raise ProtocolError(f"{what}: expected {count} fields, got {len(parts)}")
    return [_decode_int(p, what) for p in parts]


def parse_ack(message: str) -> Ack:
    """Decode an acknowledgement (``A…``) or negative acknowledgement (``N…``)."""
    if message.startswith("A"):
        g, body = _split(message, "A")
        (value,) = _ints(body, 1, "ack")
        return Ack(g, value, ok=True)
    g, body = _split(message, "N")
    count, value = _ints(body, 2, "nak")
    return Ack(g, value, ok=False, count=count)


def parse_status(message: str) -> Status:
    """Decode a status message ``V<version>:<state> <reason> <samples> <max_late_ms>``."""
    version, body = _split(message, "V")
    state, reason, samples, late = _ints(body, 4, "status")
    try:
        return Status(version, State(state), Reason(reason), samples, late)
    except ValueError as err:
        raise ProtocolError(f"status {message!r}: {err}") from err


def parse_batch(message: str) -> Batch:
    """Decode a live batch ``B<first>:<y>,<u> <y>,<u> ...`` (at least one sample)."""
    first, body = _split(message, "B")
    ys: list[int] = []
    us: list[int] = []
    for pair in body.split(" "):
        y_text, sep, u_text = pair.partition(",")
        if not sep:
            raise ProtocolError(f"batch sample {pair!r} is not '<y>,<u>'")
        u = _decode_int(u_text, "batch u")
        if abs(u) > 100:
            raise ProtocolError(f"batch u {u} is outside -100..100")
        ys.append(_decode_int(y_text, "batch y"))
        us.append(u)
    return Batch(first, tuple(ys), tuple(us))


# ---------------------------------------------------------------- log file


@dataclass(frozen=True)
class RunnerLog:
    """The decoded log file: header fields, the samples as columns, and the trailer."""

    version: int
    ts_ms: int
    planned_samples: int
    r: FloatArray
    y_deg: FloatArray
    u: FloatArray
    late_ms: FloatArray
    max_late_ms: int
    reason: Reason

    @property
    def t_s(self) -> FloatArray:
        """Nominal sample times ``k·Ts`` [s] (``late_ms`` says how late each sample was read)."""
        return np.arange(len(self.r), dtype=np.float64) * self.ts_ms / 1000.0

    def columns(self) -> FloatArray:
        """The (4, N) array ``t_s, r, y_deg, u`` (as ``runtime.samples_to_columns``)."""
        return np.ascontiguousarray(np.vstack([self.t_s, self.r, self.y_deg, self.u]))


_RECORD = struct.Struct("<fibb")
_HEADER = struct.Struct("<3sBHi")
_TRAILER = struct.Struct("<iibb")


def log_size_bytes(n_samples: int) -> int:
    """Size [bytes] of the log file the runner creates for ``n_samples`` samples."""
    return (n_samples + 2) * LOG_RECORD_BYTES


def parse_log(data: bytes) -> RunnerLog:
    """Decode the runner's log file strictly; bytes after the trailer are ignored.

    Layout (little-endian, 10-byte records): header ``"NXL" version:u8 ts_ms:u16 n:i32``;
    per sample ``r:f32 y:i32 u:i8 late:i8``; trailer ``count:i32 max_late:i32 127:i8
    reason:i8``. Raises :class:`ProtocolError` on a bad header, a missing trailer, a count that
    does not match, or a power outside -100..100.
    """
    if len(data) < 2 * LOG_RECORD_BYTES:
        raise ProtocolError("log file is shorter than a header and a trailer")
    magic, version, ts_ms, planned = _HEADER.unpack_from(data, 0)
    if magic != b"NXL":
        raise ProtocolError("log file does not start with 'NXL'")
    rows: list[tuple[float, int, int, int]] = []
    offset = LOG_RECORD_BYTES
    while True:
        if offset + LOG_RECORD_BYTES > len(data):
            raise ProtocolError(f"log file has no trailer after {len(rows)} samples")
        r, y, u, late = _RECORD.unpack_from(data, offset)
        if u == LOG_MARK:
            count, max_late, _, reason = _TRAILER.unpack_from(data, offset)
            break
        if abs(u) > 100:
            raise ProtocolError(f"log sample {len(rows)}: power {u} is outside -100..100")
        rows.append((r, y, u, late))
        offset += LOG_RECORD_BYTES
    if count != len(rows) or count > planned:
        raise ProtocolError(f"log trailer counts {count} samples, the file holds {len(rows)}")
    try:
        why = Reason(reason)
    except ValueError as err:
        raise ProtocolError(f"log trailer has an unknown reason code {reason}") from err
    table = np.array(rows, dtype=np.float64).reshape(len(rows), 4).T
    return RunnerLog(version, ts_ms, planned, table[0], table[1], table[2], table[3], max_late, why)


def encode_log(
    ts_ms: int,
    planned: int,
    samples: Sequence[tuple[float, int, int, int]],
    reason: Reason,
    *,
    version: int = RUNNER_VERSION,
) -> bytes:
    """A log file as the runner writes it, from ``(r, y, u, late_ms)`` samples (for tests and
    the virtual brick)."""
    out = bytearray(_HEADER.pack(b"NXL", version, ts_ms, planned))
    for r, y, u, late in samples:
        out += _RECORD.pack(float(np.float32(r)), y, u, min(late, 126))
    max_late = max((s[3] for s in samples), default=0)
    out += _TRAILER.pack(len(samples), max_late, LOG_MARK, int(reason))
    return bytes(out)


# ---------------------------------------------------------------- build


def build_runner(out_dir: Path, *, nbc: str | None = None) -> Path:
    """Compile runner.nxc with nbc into ``out_dir/RUNNER_FILENAME`` and return that path.

    ``nbc``: the compiler's name or path (default: ``nbc`` on the PATH).

    Raises :class:`RunnerBuildError` when nbc is not installed (Debian package ``nbc``) or the
    compilation fails (with the compiler's messages).
    """
    compiler = shutil.which(nbc or "nbc")
    if compiler is None:
        raise RunnerBuildError("nbc (NXC compiler) not found: install it with apt-get install nbc")
    out_dir.mkdir(parents=True, exist_ok=True)
    target = out_dir / RUNNER_FILENAME
    target.unlink(missing_ok=True)
    cmd = [compiler, "-sm-", "-Z2", f"-O={target}", str(SOURCE_PATH)]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=120, check=False)  # noqa: S603
    if result.returncode != 0 or not target.is_file():
        messages = (result.stdout + result.stderr).strip()
        raise RunnerBuildError(f"nbc failed to compile {SOURCE_PATH.name}:\n{messages}")
    return target
