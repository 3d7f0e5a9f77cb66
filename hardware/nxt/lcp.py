"""The LEGO Communication Protocol (LCP): opcodes, status table, telegram builders and parsers.

A telegram is ``type opcode parameters…`` with little-endian integers; a reply is
``02 opcode status values…``. Builders return telegrams without any transport framing and refuse
out-of-range parameters with :class:`~hardware.nxt.errors.ParameterError` before anything is
sent. Parsers take a whole reply telegram, check its type, opcode, status and exact length, and
return a typed value; a failed status raises a fresh instance of its class from
:data:`STATUS_ERRORS`, a malformed reply raises :class:`~hardware.nxt.errors.ProtocolError`.

Only the commands listed in :class:`Opcode` exist here. BOOTCMD (0x97) erases the firmware and is
deliberately absent: nothing in this module can build it.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from types import MappingProxyType
from typing import Final

from hardware.nxt import errors
from hardware.nxt.errors import LcpStatusError, ParameterError, ProtocolError


class CommandType(IntEnum):
    """Byte 0 of a telegram."""

    DIRECT = 0x00
    """Direct command, reply required."""
    SYSTEM = 0x01
    """System command, reply required."""
    REPLY = 0x02
    """A reply from the brick."""
    DIRECT_NO_REPLY = 0x80
    """Direct command, no reply."""
    SYSTEM_NO_REPLY = 0x81
    """System command, no reply."""


NO_REPLY_BIT: Final = 0x80


class Opcode(IntEnum):
    """Byte 1 of a telegram: the command. Values below 0x80 are direct commands."""

    STARTPROGRAM = 0x00
    """Start a program file (``.rxe``)."""
    STOPPROGRAM = 0x01
    """Stop the running program."""
    PLAYTONE = 0x03
    """Play a tone: frequency [Hz], duration [ms]."""
    SETOUTPUTSTATE = 0x04
    """Set a motor port's power, mode, regulation and run state."""
    GETOUTPUTSTATE = 0x06
    """Read a motor port's state and counters."""
    MESSAGEWRITE = 0x09
    """Put a message into one of the brick's inboxes (0–9)."""
    RESETMOTORPOSITION = 0x0A
    """Reset a motor's block tacho or rotation counter."""
    GETBATTERYLEVEL = 0x0B
    """Battery voltage [mV]."""
    KEEPALIVE = 0x0D
    """Reset the sleep timer; returns the sleep limit [ms]."""
    GETCURRENTPROGRAMNAME = 0x11
    """Name of the running program."""
    MESSAGEREAD = 0x13
    """Take a message from one of the brick's queues (0–19)."""
    OPENREAD = 0x80
    """Open a file for reading."""
    OPENWRITE = 0x81
    """Create a file and open it for writing."""
    READ = 0x82
    """Read bytes from an open file."""
    WRITE = 0x83
    """Write bytes to an open file."""
    CLOSE = 0x84
    """Close a file handle."""
    DELETE = 0x85
    """Delete a file."""
    FINDFIRST = 0x86
    """Start a file search with a wildcard pattern."""
    FINDNEXT = 0x87
    """Continue a file search."""
    GETFIRMWAREVERSION = 0x88
    """Protocol and firmware versions."""
    GETDEVICEINFO = 0x9B
    """Brick name, Bluetooth address, free flash."""


class OutputMode(IntFlag):
    """SETOUTPUTSTATE mode bits."""

    IDLE = 0x00
    """Motor off (coast)."""
    MOTORON = 0x01
    """Drive the motor with the set power."""
    BRAKE = 0x02
    """Brake between PWM pulses (electronic braking)."""
    REGULATED = 0x04
    """Enable the firmware's regulation (see :class:`RegulationMode`)."""


class RegulationMode(IntEnum):
    """SETOUTPUTSTATE regulation mode; the firmware regulates only every 100 ms."""

    IDLE = 0
    """No regulation: open loop, the plant for a control lab."""
    MOTOR_SPEED = 1
    """Firmware speed regulation."""
    MOTOR_SYNC = 2
    """Firmware synchronisation of two motors."""


class RunState(IntEnum):
    """SETOUTPUTSTATE run state."""

    IDLE = 0x00
    """Output idle."""
    RAMPUP = 0x10
    """Ramp the power up to the set value over the tacho limit."""
    RUNNING = 0x20
    """Run at the set power."""
    RAMPDOWN = 0x40
    """Ramp the power down over the tacho limit."""


class Port(IntEnum):
    """Motor output ports."""

    A = 0
    """Output A."""
    B = 1
    """Output B."""
    C = 2
    """Output C."""
    ALL = 0xFF
    """All three outputs (SETOUTPUTSTATE only)."""


MAX_MESSAGE_CHARS: Final = 58
MAILBOX_COUNT: Final = 10
FILENAME_FIELD_BYTES: Final = 20
READ_OVERHEAD: Final = 6
WRITE_OVERHEAD: Final = 3

_STATUS_CLASSES: Final[tuple[type[LcpStatusError], ...]] = (
    errors.PendingTransactionError, errors.MailboxEmptyError, errors.NoMoreHandlesError,
    errors.NoSpaceError, errors.NoMoreFilesError, errors.EndOfFileExpectedError,
    errors.EndOfFileError, errors.NotLinearFileError, errors.BrickFileNotFoundError,
    errors.HandleAlreadyClosedError, errors.NoLinearSpaceError, errors.UndefinedBrickError,
    errors.FileBusyError, errors.NoWriteBuffersError, errors.AppendNotPossibleError,
    errors.FileFullError, errors.BrickFileExistsError, errors.ModuleNotFoundOnBrickError,
    errors.OutOfBoundsError, errors.IllegalFileNameError, errors.IllegalHandleError,
    errors.RequestFailedError, errors.UnknownOpcodeError, errors.InsanePacketError,
    errors.DataOutOfRangeError, errors.CommunicationBusError,
    errors.CommunicationBufferFullError, errors.ChannelNotValidError, errors.ChannelBusyError,
    errors.NoActiveProgramError, errors.IllegalSizeError, errors.IllegalMailboxError,
    errors.InvalidFieldError, errors.BadInputOutputError, errors.InsufficientMemoryError,
    errors.BadArgumentsError,
)  # fmt: skip
STATUS_ERRORS: Final[Mapping[int, type[LcpStatusError]]] = MappingProxyType(
    {cls.code: cls for cls in _STATUS_CLASSES}
)
"""Status byte → exception class, for every non-zero code of the LCP."""

REPLY_SIZES: Final[Mapping[Opcode, int | None]] = MappingProxyType({
    Opcode.STARTPROGRAM: 3, Opcode.STOPPROGRAM: 3, Opcode.PLAYTONE: 3, Opcode.SETOUTPUTSTATE: 3,
    Opcode.GETOUTPUTSTATE: 25, Opcode.MESSAGEWRITE: 3, Opcode.RESETMOTORPOSITION: 3,
    Opcode.GETBATTERYLEVEL: 5, Opcode.KEEPALIVE: 7, Opcode.GETCURRENTPROGRAMNAME: 23,
    Opcode.MESSAGEREAD: 64, Opcode.OPENREAD: 8, Opcode.OPENWRITE: 4, Opcode.READ: None,
    Opcode.WRITE: 6, Opcode.CLOSE: 4, Opcode.DELETE: 23, Opcode.FINDFIRST: 28,
    Opcode.FINDNEXT: 28, Opcode.GETFIRMWAREVERSION: 7, Opcode.GETDEVICEINFO: 33,
})  # fmt: skip
"""Exact length [bytes] of a successful reply telegram; None where it varies (READ)."""

_KNOWN_OPCODES: Final = frozenset(int(op) for op in Opcode)
_U8, _U16, _U32 = struct.Struct("<B"), struct.Struct("<H"), struct.Struct("<I")
_HANDLE_U16 = struct.Struct("<BH")
_TONE = struct.Struct("<HH")
_SET_OUTPUT = struct.Struct("<BbBBbBI")
_OUTPUT_STATE = struct.Struct("<BbBBbBIiii")
_MESSAGE_READ = struct.Struct("<BBB")
_MESSAGE = struct.Struct("<BB59s")
_OPENED = struct.Struct("<BI")
_FOUND = struct.Struct("<B20sI")
_FIRMWARE = struct.Struct("<BBBB")
_DEVICE_INFO = struct.Struct("<15s7sII")


@dataclass(frozen=True, slots=True)
class OutputState:
    """A motor port's state (GETOUTPUTSTATE). Counters in degrees at the output shaft."""

    port: int
    power_pct: int
    mode: OutputMode
    regulation: RegulationMode
    turn_ratio: int
    run_state: RunState
    tacho_limit_deg: int
    tacho_count_deg: int
    block_tacho_count_deg: int
    rotation_count_deg: int


@dataclass(frozen=True, slots=True)
class FirmwareVersion:
    """Protocol and firmware versions (GETFIRMWAREVERSION)."""

    protocol_major: int
    protocol_minor: int
    firmware_major: int
    firmware_minor: int

    @property
    def protocol(self) -> str:
        """The protocol version as ``major.minor``, e.g. ``1.124``."""
        return f"{self.protocol_major}.{self.protocol_minor}"

    @property
    def firmware(self) -> str:
        """The firmware version as ``major.minor``, e.g. ``1.29``."""
        return f"{self.firmware_major}.{self.firmware_minor}"


@dataclass(frozen=True, slots=True)
class BrickInfo:
    """GETDEVICEINFO: name, Bluetooth address ``00:16:53:…``, signal strength, free flash [B]."""

    name: str
    bt_address: str
    signal_strength: int
    free_flash_bytes: int


@dataclass(frozen=True, slots=True)
class MailboxMessage:
    """A message taken from a queue (MESSAGEREAD), without its trailing NUL."""

    local_inbox: int
    text: str


@dataclass(frozen=True, slots=True)
class OpenedFile:
    """A file opened for reading (OPENREAD): its handle and size [bytes]."""

    handle: int
    size_bytes: int


@dataclass(frozen=True, slots=True)
class FileEntry:
    """A file found by FINDFIRST/FINDNEXT: the search handle, the name and its size [bytes]."""

    handle: int
    name: str
    size_bytes: int


def check_range(name: str, value: int, low: int, high: int) -> int:
    """Return ``value`` if ``low ≤ value ≤ high``; raises ParameterError otherwise."""
    if not low <= value <= high:
        raise ParameterError(f"{name} must be in {low}..{high}, got {value}")
    return value


def check_handle(sent: int, got: int) -> None:
    """ProtocolError unless a reply's handle ``got`` is the request's handle ``sent``."""
    if sent != got:
        raise ProtocolError(f"reply for handle {got}, expected {sent}")


def filename_field(name: str, *, pattern: bool = False) -> bytes:
    """``name`` as the 20-byte ASCIIZ 15.3 field, zero padded.

    A name is 1–15 printable ASCII characters, a dot and a 1–3 character extension; ``*``
    wildcards are allowed only when ``pattern`` (FINDFIRST). Raises ParameterError otherwise.
    """
    base, dot, ext = name.partition(".")
    valid = (
        name.isascii()
        and name.isprintable()
        and dot == "."
        and 1 <= len(base) <= 15
        and 1 <= len(ext) <= 3
        and "." not in ext
        and (pattern or "*" not in name)
    )
    if not valid:
        raise ParameterError(f"file name must be ASCII 15.3 (like 'genctl.rxe'), got {name!r}")
    return name.encode("ascii").ljust(FILENAME_FIELD_BYTES, b"\0")


def _message_bytes(text: str) -> bytes:
    if not text.isascii() or "\0" in text or len(text) > MAX_MESSAGE_CHARS:
        raise ParameterError(
            f"a message is at most {MAX_MESSAGE_CHARS} ASCII characters without NUL, got {text!r}"
        )
    return text.encode("ascii") + b"\0"


def _telegram(opcode: Opcode, body: bytes = b"", *, reply: bool = True) -> bytes:
    kind = CommandType.SYSTEM if opcode >= NO_REPLY_BIT else CommandType.DIRECT
    return bytes((kind if reply else kind | NO_REPLY_BIT, opcode)) + body


def start_program(name: str, *, reply: bool = True) -> bytes:
    """STARTPROGRAM ``name`` (ASCIIZ 15.3, e.g. ``genctl.rxe``); raises ParameterError."""
    return _telegram(Opcode.STARTPROGRAM, filename_field(name), reply=reply)


def stop_program(*, reply: bool = True) -> bytes:
    """STOPPROGRAM."""
    return _telegram(Opcode.STOPPROGRAM, reply=reply)


def play_tone(freq_hz: int, duration_ms: int, *, reply: bool = True) -> bytes:
    """PLAYTONE: frequency [Hz] and duration [ms], each 0..65535; raises ParameterError."""
    check_range("freq_hz", freq_hz, 0, 0xFFFF)
    check_range("duration_ms", duration_ms, 0, 0xFFFF)
    return _telegram(Opcode.PLAYTONE, _TONE.pack(freq_hz, duration_ms), reply=reply)


def set_output_state(
    port: int,
    power_pct: int,
    mode: int,
    regulation: int,
    turn_ratio: int,
    run_state: int,
    tacho_limit_deg: int,
    *,
    reply: bool = True,
) -> bytes:
    """SETOUTPUTSTATE. Raises ParameterError before sending anything when out of range.

    ``port`` 0–2 or 0xFF (all); ``power_pct`` −100..100; ``mode`` :class:`OutputMode` bits;
    ``regulation`` a :class:`RegulationMode`; ``turn_ratio`` −100..100; ``run_state`` a
    :class:`RunState`; ``tacho_limit_deg`` 0..2³²−1 [deg], 0 runs forever.
    """
    _check_port(port, allow_all=True)
    check_range("power_pct", power_pct, -100, 100)
    check_range("mode", mode, 0, OutputMode.MOTORON | OutputMode.BRAKE | OutputMode.REGULATED)
    _check_member("regulation", regulation, RegulationMode)
    check_range("turn_ratio", turn_ratio, -100, 100)
    _check_member("run_state", run_state, RunState)
    check_range("tacho_limit_deg", tacho_limit_deg, 0, 0xFFFFFFFF)
    body = _SET_OUTPUT.pack(
        port, power_pct, mode, regulation, turn_ratio, run_state, tacho_limit_deg
    )
    return _telegram(Opcode.SETOUTPUTSTATE, body, reply=reply)


def get_output_state(port: int) -> bytes:
    """GETOUTPUTSTATE of ``port`` 0–2; raises ParameterError."""
    return _telegram(Opcode.GETOUTPUTSTATE, _U8.pack(_check_port(port)))


def message_write(inbox: int, text: str, *, reply: bool = True) -> bytes:
    """MESSAGEWRITE ``text`` (≤ 58 ASCII characters) to ``inbox`` 0–9; raises ParameterError."""
    check_range("inbox", inbox, 0, MAILBOX_COUNT - 1)
    data = _message_bytes(text)
    return _telegram(Opcode.MESSAGEWRITE, bytes((inbox, len(data))) + data, reply=reply)


def reset_motor_position(port: int, relative: bool, *, reply: bool = True) -> bytes:
    """RESETMOTORPOSITION of ``port`` 0–2: block tacho if ``relative``, else the rotation count."""
    body = bytes((_check_port(port), int(relative)))
    return _telegram(Opcode.RESETMOTORPOSITION, body, reply=reply)


def get_battery_level() -> bytes:
    """GETBATTERYLEVEL."""
    return _telegram(Opcode.GETBATTERYLEVEL)


def keep_alive(*, reply: bool = True) -> bytes:
    """KEEPALIVE."""
    return _telegram(Opcode.KEEPALIVE, reply=reply)


def get_current_program_name() -> bytes:
    """GETCURRENTPROGRAMNAME."""
    return _telegram(Opcode.GETCURRENTPROGRAMNAME)


def message_read(remote_inbox: int, local_inbox: int, remove: bool) -> bytes:
    """MESSAGEREAD from ``remote_inbox`` 0–19 (10–19: outgoing), ``local_inbox`` 0–9."""
    check_range("remote_inbox", remote_inbox, 0, 2 * MAILBOX_COUNT - 1)
    check_range("local_inbox", local_inbox, 0, MAILBOX_COUNT - 1)
    body = _MESSAGE_READ.pack(remote_inbox, local_inbox, int(remove))
    return _telegram(Opcode.MESSAGEREAD, body)


def open_read(name: str) -> bytes:
    """OPENREAD ``name`` (ASCIIZ 15.3); raises ParameterError."""
    return _telegram(Opcode.OPENREAD, filename_field(name))


def open_write(name: str, size_bytes: int) -> bytes:
    """OPENWRITE ``name`` (ASCIIZ 15.3) of ``size_bytes`` 0..2³²−1; raises ParameterError."""
    check_range("size_bytes", size_bytes, 0, 0xFFFFFFFF)
    return _telegram(Opcode.OPENWRITE, filename_field(name) + _U32.pack(size_bytes))


def read(handle: int, n_bytes: int) -> bytes:
    """READ ``n_bytes`` 1..65535 from ``handle`` 0..255; raises ParameterError."""
    check_range("handle", handle, 0, 0xFF)
    check_range("n_bytes", n_bytes, 1, 0xFFFF)
    return _telegram(Opcode.READ, _HANDLE_U16.pack(handle, n_bytes))


def write(handle: int, data: bytes) -> bytes:
    """WRITE ``data`` (1..65535 bytes; the transport limits it further) to ``handle``."""
    check_range("handle", handle, 0, 0xFF)
    check_range("len(data)", len(data), 1, 0xFFFF)
    return _telegram(Opcode.WRITE, bytes((handle,)) + data)


def close(handle: int) -> bytes:
    """CLOSE ``handle`` 0..255; raises ParameterError."""
    return _telegram(Opcode.CLOSE, _U8.pack(check_range("handle", handle, 0, 0xFF)))


def delete(name: str) -> bytes:
    """DELETE ``name`` (ASCIIZ 15.3); raises ParameterError."""
    return _telegram(Opcode.DELETE, filename_field(name))


def find_first(pattern: str) -> bytes:
    """FINDFIRST ``pattern`` (15.3 with ``*`` wildcards, e.g. ``*.rxe``); raises ParameterError."""
    return _telegram(Opcode.FINDFIRST, filename_field(pattern, pattern=True))


def find_next(handle: int) -> bytes:
    """FINDNEXT with the search ``handle`` 0..255; raises ParameterError."""
    return _telegram(Opcode.FINDNEXT, _U8.pack(check_range("handle", handle, 0, 0xFF)))


def get_firmware_version() -> bytes:
    """GETFIRMWAREVERSION."""
    return _telegram(Opcode.GETFIRMWAREVERSION)


def get_device_info() -> bytes:
    """GETDEVICEINFO."""
    return _telegram(Opcode.GETDEVICEINFO)


def check_status(opcode: int, status: int) -> None:
    """Raise a fresh instance of the class for a non-zero ``status`` (LcpStatusError subclass)."""
    if status:
        raise STATUS_ERRORS.get(status, LcpStatusError)(opcode, status)


def reply_values(reply: bytes, opcode: Opcode) -> bytes:
    """The values after ``02 opcode status`` of a successful reply to ``opcode``.

    Raises ProtocolError for a truncated reply, a type byte other than 0x02, an unknown or
    unexpected opcode, or a length other than :data:`REPLY_SIZES`; raises the status's
    LcpStatusError subclass for a failed status.
    """
    if len(reply) < 3:
        raise ProtocolError(f"truncated reply of {len(reply)} bytes: {reply.hex(' ')!r}")
    if reply[0] != CommandType.REPLY:
        raise ProtocolError(f"type byte 0x{reply[0]:02X} is not a reply")
    if reply[1] not in _KNOWN_OPCODES:
        raise ProtocolError(f"reply with unknown opcode 0x{reply[1]:02X}")
    if reply[1] != opcode:
        raise ProtocolError(f"reply to {Opcode(reply[1]).name} while waiting for {opcode.name}")
    check_status(opcode, reply[2])
    size = REPLY_SIZES[opcode]
    if size is not None and len(reply) != size:
        raise ProtocolError(f"{opcode.name} reply of {len(reply)} bytes, expected {size}")
    return reply[3:]


def parse_ack(reply: bytes, opcode: Opcode) -> None:
    """Check a reply that carries no values (STARTPROGRAM, SETOUTPUTSTATE, …)."""
    reply_values(reply, opcode)


def parse_output_state(reply: bytes) -> OutputState:
    """GETOUTPUTSTATE reply → OutputState; ProtocolError on an unknown enum value."""
    fields = _OUTPUT_STATE.unpack(reply_values(reply, Opcode.GETOUTPUTSTATE))
    port, power, mode, regulation, turn, run_state, limit, tacho, block, rotation = fields
    try:
        return OutputState(
            port, power, OutputMode(mode), RegulationMode(regulation), turn,
            RunState(run_state), limit, tacho, block, rotation,
        )  # fmt: skip
    except ValueError as err:
        raise ProtocolError(f"GETOUTPUTSTATE reply: {err}") from err


def parse_battery_level(reply: bytes) -> int:
    """GETBATTERYLEVEL reply → battery voltage [mV]."""
    return int(_U16.unpack(reply_values(reply, Opcode.GETBATTERYLEVEL))[0])


def parse_keep_alive(reply: bytes) -> int:
    """KEEPALIVE reply → sleep limit [ms]."""
    return int(_U32.unpack(reply_values(reply, Opcode.KEEPALIVE))[0])


def parse_current_program_name(reply: bytes) -> str:
    """GETCURRENTPROGRAMNAME reply → the running program's file name."""
    return _asciiz(reply_values(reply, Opcode.GETCURRENTPROGRAMNAME))


def parse_message_read(reply: bytes) -> MailboxMessage:
    """MESSAGEREAD reply → message; MailboxEmptyError on 0x40, ProtocolError if size > 59."""
    local_inbox, size, data = _MESSAGE.unpack(reply_values(reply, Opcode.MESSAGEREAD))
    if size > len(data):
        raise ProtocolError(f"MESSAGEREAD claims {size} bytes of at most {len(data)}")
    return MailboxMessage(local_inbox, _asciiz(data[:size]))


def parse_open_read(reply: bytes) -> OpenedFile:
    """OPENREAD reply → handle and file size [bytes]."""
    return OpenedFile(*_OPENED.unpack(reply_values(reply, Opcode.OPENREAD)))


def parse_open_write(reply: bytes) -> int:
    """OPENWRITE reply → handle."""
    return int(reply_values(reply, Opcode.OPENWRITE)[0])


def parse_read(reply: bytes) -> tuple[int, bytes]:
    """READ reply → (handle, data); ProtocolError when the count disagrees with the data."""
    values = reply_values(reply, Opcode.READ)
    if len(values) < _HANDLE_U16.size:
        raise ProtocolError(f"truncated READ reply of {len(reply)} bytes")
    handle, n_bytes = _HANDLE_U16.unpack_from(values)
    data = values[_HANDLE_U16.size :]
    if len(data) != n_bytes:
        raise ProtocolError(f"READ reply claims {n_bytes} bytes but carries {len(data)}")
    return handle, data


def parse_write(reply: bytes) -> tuple[int, int]:
    """WRITE reply → (handle, bytes written)."""
    handle, written = _HANDLE_U16.unpack(reply_values(reply, Opcode.WRITE))
    return handle, written


def parse_close(reply: bytes) -> int:
    """CLOSE reply → handle."""
    return int(reply_values(reply, Opcode.CLOSE)[0])


def parse_delete(reply: bytes) -> str:
    """DELETE reply → the deleted file's name."""
    return _asciiz(reply_values(reply, Opcode.DELETE))


def parse_find(reply: bytes, opcode: Opcode = Opcode.FINDFIRST) -> FileEntry:
    """FINDFIRST/FINDNEXT reply (``opcode``) → FileEntry; BrickFileNotFoundError at the end."""
    handle, name, size = _FOUND.unpack(reply_values(reply, opcode))
    return FileEntry(handle, _asciiz(name), size)


def parse_firmware_version(reply: bytes) -> FirmwareVersion:
    """GETFIRMWAREVERSION reply → FirmwareVersion."""
    p_minor, p_major, f_minor, f_major = _FIRMWARE.unpack(
        reply_values(reply, Opcode.GETFIRMWAREVERSION)
    )
    return FirmwareVersion(p_major, p_minor, f_major, f_minor)


def parse_device_info(reply: bytes) -> BrickInfo:
    """GETDEVICEINFO reply → BrickInfo (address from the first 6 of its 7 bytes)."""
    name, address, signal, free = _DEVICE_INFO.unpack(reply_values(reply, Opcode.GETDEVICEINFO))
    return BrickInfo(_asciiz(name), ":".join(f"{b:02X}" for b in address[:6]), signal, free)


def _asciiz(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("latin-1")


def _check_port(port: int, *, allow_all: bool = False) -> int:
    if port == Port.ALL and allow_all:
        return port
    return check_range("port", port, Port.A, Port.C)


def _check_member(name: str, value: int, enum: type[IntEnum]) -> None:
    if value not in {int(member) for member in enum}:
        raise ParameterError(f"{name} must be one of {[int(m) for m in enum]}, got {value}")
