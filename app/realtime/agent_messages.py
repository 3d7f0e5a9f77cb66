"""The agent messages the server accepts on ``/ws/agent``, validated at the boundary.

The wire protocol is documented in ``hardware.station.messages``; these models are the server's
reading of it. Every number is bounded (ids positive 64-bit, the battery in a sane mV range),
every string is length-bounded and free of NUL, ``device.kind`` is one of the known kinds.
Unknown *fields* are ignored (an agent newer than the server may send more); a message of a
known type that does not fit its model is a protocol error (:class:`BadMessage`), and the
endpoint closes that connection with ``CLOSE_BAD_REQUEST``.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from hardware.control.spec import MAX_ORDER, MAX_TS_MS
from hardware.station import frames, messages

MAX_ID = 2**63 - 1
MAX_BATTERY_MV = 15_000  # six AA cells or the NXT's Li-ion pack, with margin
MAX_PENDING = 1_000
MAX_LOG_COLUMNS = len(messages.LOG_COLUMNS) + MAX_ORDER  # t_s, r, y_deg, u and the states
MAX_LOG_SAMPLES = 10_000_000
MAX_LIVE_SAMPLES = 10_000  # a live frame batches 10–50 ms of samples
CLOSE_REASON_BYTES = 120  # a close frame's reason is at most 123 bytes


class BadMessage(ValueError):
    """A message of a known type that is not valid: the connection is closed with ``reason``."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


def _no_nul(text: str) -> str:
    if "\x00" in text:
        raise ValueError("must not contain NUL")
    return text


Id = Annotated[int, Field(strict=True, ge=1, le=MAX_ID)]
Count = Annotated[int, Field(strict=True, ge=0, le=MAX_LOG_SAMPLES)]
Flag = Annotated[bool, Field(strict=True)]
Name = Annotated[str, Field(strict=True, max_length=64), AfterValidator(_no_nul)]
Detail = Annotated[str, Field(strict=True, max_length=500), AfterValidator(_no_nul)]
ColumnName = Annotated[
    str, Field(strict=True, min_length=1, max_length=16), AfterValidator(_no_nul)
]
BatteryMv = Annotated[int, Field(strict=True, ge=0, le=MAX_BATTERY_MV)]


class _Message(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)


class DeviceHello(_Message):
    """The hello's ``device``: what the station is; None leaves the stored value."""

    kind: Literal["sim", "nxt"] | None = None
    simulated: Flag | None = None
    name: Name | None = None
    firmware: Name | None = None
    battery_mv: BatteryMv | None = None


class AgentCapabilities(_Message):
    """What the agent's device can execute, as declared in its hello."""

    max_order: Annotated[int, Field(strict=True, ge=0, le=MAX_ORDER)] = MAX_ORDER
    min_ts_ms: Annotated[int, Field(strict=True, ge=1, le=MAX_TS_MS)] = 1
    references: tuple[Name, ...] = Field(default=(), max_length=32)
    max_log_samples: Annotated[int, Field(strict=True, ge=1, le=MAX_LOG_SAMPLES)] | None = None


class Hello(_Message):
    """The first message of a connection."""

    type: Literal["hello"]
    protocol: Annotated[
        int, Field(strict=True, ge=messages.PROTOCOL_VERSION, le=messages.PROTOCOL_VERSION)
    ]
    agent: Name | None = None
    device: DeviceHello = DeviceHello()
    capabilities: AgentCapabilities | None = None
    pending_results: tuple[Id, ...] = Field(default=(), max_length=MAX_PENDING)
    current_run_id: Id | None = None


class Heartbeat(_Message):
    """Every ``heartbeat_s``; the battery [mV] when known."""

    type: Literal["heartbeat"]
    run_id: Id | None = None
    battery_mv: BatteryMv | None = None


class RunStarted(_Message):
    """The agent began executing the run."""

    type: Literal["run.started"]
    run_id: Id


class RunResult(_Message):
    """A run's outcome; its LOG frame follows."""

    type: Literal["run.result"]
    run_id: Id
    outcome: Literal["completed", "failed", "stopped", "interrupted"]
    reason: Detail | None = None
    n_samples: Count
    columns: tuple[ColumnName, ...] = Field(
        default=messages.LOG_COLUMNS,
        min_length=len(messages.LOG_COLUMNS),
        max_length=MAX_LOG_COLUMNS,
    )


class Identified(_Message):
    """The reply to ``station.identify``."""

    type: Literal["station.identified"]
    ok: Flag
    detail: Detail | None = None


class AgentError(_Message):
    """The agent reports a problem (logged)."""

    type: Literal["error"]
    code: Name | None = None
    message: Detail | None = None


AgentMessage = Annotated[
    Heartbeat | RunStarted | RunResult | Identified | AgentError, Field(discriminator="type")
]
_MESSAGE = TypeAdapter[AgentMessage](AgentMessage)
KNOWN = frozenset({"heartbeat", "run.started", "run.result", "station.identified", "error"})


def close_reason(text: str) -> str:
    """``text`` cut to what a websocket close frame can carry."""
    return text.encode()[:CLOSE_REASON_BYTES].decode(errors="ignore")


def _why(err: ValidationError) -> str:
    first = err.errors()[0]
    where = ".".join(str(p) for p in first["loc"]) or "message"
    return f"{where}: {first['msg']}"


def parse_hello(text: str) -> Hello:
    """The hello; raises :class:`BadMessage` for anything else."""
    try:
        return Hello.model_validate(messages.decode(text))
    except messages.MessageError as err:
        raise BadMessage(f"bad hello: {err}") from err
    except ValidationError as err:
        raise BadMessage(f"bad hello: {_why(err)}") from err


def parse(text: str) -> AgentMessage | None:
    """One message after the hello; None for a type this server does not know (the protocol
    lets both sides ignore those). Raises :class:`BadMessage` for an invalid one."""
    try:
        message = messages.decode(text)
    except messages.MessageError as err:
        raise BadMessage(str(err)) from err
    if message["type"] not in KNOWN:
        return None
    try:
        return _MESSAGE.validate_python(message)
    except ValidationError as err:
        raise BadMessage(f"bad {message['type']}: {_why(err)}") from err


def _columns_ok(n_columns: int) -> bool:
    return len(messages.LOG_COLUMNS) <= n_columns <= MAX_LOG_COLUMNS


def check_live(header: frames.FrameHeader, payload: bytes) -> str | None:
    """Why a live frame (header already checked against its length) is refused, or None:
    the wrong column count, too many samples, or a sample that is not finite."""
    if not _columns_ok(header.n_columns):
        return f"live frame with {header.n_columns} columns (4..{MAX_LOG_COLUMNS})"
    if header.n_samples > MAX_LIVE_SAMPLES:
        return f"live frame with {header.n_samples} samples (at most {MAX_LIVE_SAMPLES})"
    dtype = "<f8" if header.flags & frames.FLAG_F64 else "<f4"
    if not np.isfinite(np.frombuffer(payload, dtype=dtype, offset=frames.HEADER_SIZE)).all():
        return "live frame with a sample that is not finite"
    return None


def check_log(frame: frames.Frame, result: RunResult) -> str | None:
    """Why a run's LOG frame is refused, or None: columns or sample count other than its
    ``run.result`` declared, or a sample that is not finite."""
    n_columns, n_samples = frame.columns.shape
    if n_columns != len(result.columns):
        return f"log with {n_columns} columns, its result names {len(result.columns)}"
    if n_samples != result.n_samples:
        return f"log with {n_samples} samples, its result says {result.n_samples}"
    if not np.isfinite(frame.columns).all():
        return "log with a sample that is not finite"
    return None
